//! Analytic meshes: icospheres, axisymmetric doublets (two caps and an interface through one
//! junction circle) and fans of half-planes. They are the independent truth of the geometry and
//! inference tests, and initial shapes for simulations; each comes with its exact quantities.

use crate::core::Label;

use super::MultiMaterialMesh;
use crate::core::vector::*;
use std::f64::consts::PI;

/// A sphere of radius `radius` centred at `centre`, from an icosahedron subdivided `level` times
/// (20·4^level triangles, vertices exactly on the sphere). Materials `[0, label]`.
pub fn icosphere(centre: [f64; 3], radius: f64, level: u32, label: Label) -> MultiMaterialMesh {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut v: Vec<[f64; 3]> = vec![
        [-1.0, t, 0.0], [1.0, t, 0.0], [-1.0, -t, 0.0], [1.0, -t, 0.0],
        [0.0, -1.0, t], [0.0, 1.0, t], [0.0, -1.0, -t], [0.0, 1.0, -t],
        [t, 0.0, -1.0], [t, 0.0, 1.0], [-t, 0.0, -1.0], [-t, 0.0, 1.0],
    ];
    let mut f: Vec<[u32; 3]> = vec![
        [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
        [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
        [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
    ];
    for p in v.iter_mut() {
        *p = normalize(*p);
    }
    for _ in 0..level {
        let mut midpoint = std::collections::HashMap::new();
        let mut next = Vec::with_capacity(f.len() * 4);
        for tri in &f {
            let mut m = [0u32; 3];
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                m[k] = *midpoint.entry((a.min(b), a.max(b))).or_insert_with(|| {
                    v.push(normalize(scale(add(v[a as usize], v[b as usize]), 0.5)));
                    (v.len() - 1) as u32
                });
            }
            next.push([tri[0], m[0], m[2]]);
            next.push([tri[1], m[1], m[0]]);
            next.push([tri[2], m[2], m[1]]);
            next.push(m);
        }
        f = next;
    }
    let vertices = v.iter().map(|p| add(centre, scale(*p, radius))).collect();
    let n = f.len();
    // The faces are wound outward; outward of `label` means "from label into 0".
    MultiMaterialMesh::new(vertices, f, vec![[label, 0]; n]).expect("icosphere is well formed")
}

/// An axisymmetric spherical cap (or disc) through the junction circle `x = x_j`, radius `r`,
/// around the x axis, with signed sagitta `h`: its apex is at `(x_j + h, 0, 0)`; `h = 0` is the
/// flat disc. Radius of curvature `ρ = (r² + h²) / (2|h|)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cap {
    /// Signed sagitta `h`: the apex's offset along x from the junction plane (0: a flat disc).
    pub sagitta: f64,
}

impl Cap {
    /// Radius of curvature (infinite for a disc).
    pub fn radius_of_curvature(&self, r: f64) -> f64 {
        if self.sagitta == 0.0 { f64::INFINITY } else { (r * r + self.sagitta * self.sagitta) / (2.0 * self.sagitta.abs()) }
    }
    /// Volume between the cap and the plane of the junction circle: `π|h|(3r² + h²)/6`.
    pub fn volume(&self, r: f64) -> f64 {
        PI * self.sagitta.abs() * (3.0 * r * r + self.sagitta * self.sagitta) / 6.0
    }
    /// Area of the cap: `π (r² + h²)`.
    pub fn area(&self, r: f64) -> f64 {
        PI * (r * r + self.sagitta * self.sagitta)
    }
    /// Unit direction, in the meridian half-plane `(x, radial)`, in which the surface leaves the
    /// junction circle towards its apex.
    pub fn departure(&self, r: f64) -> [f64; 2] {
        if self.sagitta == 0.0 {
            return [0.0, -1.0];
        }
        let s = self.sagitta.signum();
        let rho = self.radius_of_curvature(r);
        let omega = self.junction_angle(r, rho);
        [s * omega.sin(), -omega.cos()]
    }
    fn junction_angle(&self, r: f64, rho: f64) -> f64 {
        // Angle at the sphere centre between the apex direction and the junction circle.
        // Relative to the centre, the junction is at (sρ − h, r) and the apex at (sρ, 0):
        // cos ω = (ρ − |h|)/ρ, sin ω = r/ρ.
        r.atan2(rho - self.sagitta.abs())
    }
    /// Point at parameter `u ∈ [0, 1]` from the junction (0) to the apex (1), azimuth `psi`.
    fn point(&self, x_j: f64, r: f64, u: f64, psi: f64) -> [f64; 3] {
        if self.sagitta == 0.0 {
            let rad = r * (1.0 - u);
            return [x_j, rad * psi.cos(), rad * psi.sin()];
        }
        let s = self.sagitta.signum();
        let rho = self.radius_of_curvature(r);
        let x_c = x_j + self.sagitta - s * rho;
        let omega = self.junction_angle(r, rho) * (1.0 - u);
        let rad = rho * omega.sin();
        [x_c + s * rho * omega.cos(), rad * psi.cos(), rad * psi.sin()]
    }
}

/// An axisymmetric doublet: cell `1` on the −x side bounded by the outer cap `outer_1`
/// (sagitta < 0), cell `2` on the +x side bounded by `outer_2` (sagitta > 0), and the interface
/// `(1, 2)` cap `interface` through the same junction circle (`x = 0`, radius `r`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Doublet {
    /// Radius of the junction circle (in the plane `x = 0`), > 0.
    pub r: f64,
    /// Cell 1's outer cap, on the −x side (sagitta < 0).
    pub outer_1: Cap,
    /// Cell 2's outer cap, on the +x side (sagitta > 0).
    pub outer_2: Cap,
    /// The cap of the interface `(1, 2)` between the cells.
    pub interface: Cap,
}

impl Doublet {
    /// The symmetric doublet of two spheres of radius `radius` whose centres are `2d` apart, cut
    /// by their bisector plane: cell-cell contact angle `θ_1 = θ_2 = arccos(−d/R)`.
    pub fn symmetric(radius: f64, d: f64) -> Self {
        let r = (radius * radius - d * d).sqrt();
        Self { r, outer_1: Cap { sagitta: -(radius + d) }, outer_2: Cap { sagitta: radius + d }, interface: Cap { sagitta: 0.0 } }
    }
    /// The equilibrium doublet with tensions `gammas = [γ_01, γ_02, γ_12]` and junction circle
    /// of radius `r`, whose interface leaves the junction circle in the direction of polar angle
    /// `interface_direction` in the meridian half-plane `(x, radial)` (`−π/2`: straight towards
    /// the axis, a flat interface; the symmetric doublet when `γ_01 = γ_02`).
    ///
    /// Construction: the region angles follow from the Neumann triangle of the tensions (Lami,
    /// SN eq. 24): `θ_k = π − α_ij`, `α_ij` the triangle's angle opposite side `γ_ij`, i.e.
    /// `cos α_ij = (γ_ik² + γ_jk² − γ_ij²)/(2 γ_ik γ_jk)`. Counter-clockwise around the junction
    /// the departure directions are cap 1 at `a_i − θ_1`, the interface at `a_i`, cap 2 at
    /// `a_i + θ_2`. A cap leaving the circle in direction `(d_x, d_r)` has junction angle
    /// `ω = atan2(|d_x|, −d_r)` and sagitta `h = sign(d_x) · r · tan(ω/2)` (flat when `d_x = 0`).
    /// Every interface is then a sphere (constant mean curvature) and the force balance holds on
    /// the junction circle; its axial component, `Σ ± γ_m ρ/R_m = 0`, is Laplace's condition
    /// `p_1 − p_2 = (p_1 − p_0) − (p_2 − p_0)`, so the shape is an exact equilibrium with
    /// pressures `p_k = 2 γ_0k / R_k` (`R_k` the radius of outer cap `k`, exterior 0) for every
    /// `interface_direction`; that angle sets the volume ratio.
    ///
    /// Returns `None` when the tensions violate the triangle inequality (no junction can be in
    /// equilibrium) or the direction does not give cell 1 on the −x side and cell 2 on the +x
    /// side (`d_x < 0` for cap 1, `d_x > 0` for cap 2) with the interface between them.
    pub fn from_tensions(r: f64, gammas: [f64; 3], interface_direction: f64) -> Option<Self> {
        let [g01, g02, g12] = gammas;
        if !(r > 0.0 && gammas.iter().all(|g| g.is_finite() && *g >= 0.0) && g01 > 0.0 && g02 > 0.0) {
            return None;
        }
        // Triangle angle opposite side `a` of sides (a, b, c); g12 = 0 is the degenerate 180° case.
        let opposite = |a: f64, b: f64, c: f64| {
            let cos = (b * b + c * c - a * a) / (2.0 * b * c);
            (cos.abs() <= 1.0 + 1e-12).then(|| cos.clamp(-1.0, 1.0).acos())
        };
        let theta_1 = PI - opposite(g02, g01, g12).unwrap_or(f64::NAN);
        let theta_2 = PI - opposite(g01, g02, g12).unwrap_or(f64::NAN);
        if g12 > 0.0 && !(theta_1.is_finite() && theta_2.is_finite()) {
            return None;
        }
        // γ_12 = 0: the two cells' surfaces continue each other (θ_0 = π); the cell angles are
        // the limit of the triangle (γ_01 = γ_02 required).
        let (theta_1, theta_2) = if g12 == 0.0 {
            if (g01 - g02).abs() > 1e-12 * g01 {
                return None;
            }
            (PI / 2.0, PI / 2.0)
        } else {
            (theta_1, theta_2)
        };
        let cap = |a: f64| -> Option<Cap> {
            let (dx, dr) = (a.cos(), a.sin());
            if dx.abs() < 1e-12 {
                return (dr < 0.0).then_some(Cap { sagitta: 0.0 });
            }
            let omega = dx.abs().atan2(-dr);
            Some(Cap { sagitta: dx.signum() * r * (omega / 2.0).tan() })
        };
        let (a1, a2) = (interface_direction - theta_1, interface_direction + theta_2);
        let (outer_1, interface, outer_2) = (cap(a1)?, cap(interface_direction)?, cap(a2)?);
        let ok = outer_1.sagitta < 0.0 && outer_2.sagitta > 0.0 && [outer_1, outer_2, interface].iter().all(|c| c.sagitta.is_finite());
        ok.then_some(Self { r, outer_1, outer_2, interface })
    }

    /// The same doublet scaled by `factor > 0` about the junction plane's centre.
    pub fn scaled(&self, factor: f64) -> Self {
        let s = |c: Cap| Cap { sagitta: c.sagitta * factor };
        Self { r: self.r * factor, outer_1: s(self.outer_1), outer_2: s(self.outer_2), interface: s(self.interface) }
    }

    /// Radii of curvature `(R_1, R_2, R_12)` of the outer caps and of the interface (∞ if flat).
    pub fn radii(&self) -> (f64, f64, f64) {
        (
            self.outer_1.radius_of_curvature(self.r),
            self.outer_2.radius_of_curvature(self.r),
            self.interface.radius_of_curvature(self.r),
        )
    }

    /// Bounding box `([x_min, x_max], radial extent)`: the apexes bound x; a cap larger than a
    /// hemisphere (`|h| > r`) reaches its full radius of curvature radially.
    pub fn extent(&self) -> ([f64; 2], f64) {
        let radial = |c: Cap| if c.sagitta.abs() > self.r { c.radius_of_curvature(self.r) } else { self.r };
        ([self.outer_1.sagitta, self.outer_2.sagitta], radial(self.outer_1).max(radial(self.outer_2)))
    }

    /// The region containing point `p` (junction plane `x = 0`, axis along x): 1, 2 or the
    /// exterior 0. The body of a cap (between its disc and its surface) is its ball on the apex
    /// side of the plane; cell 1 is body(cap 1) plus body(interface) when the interface bulges
    /// into cell 2 (minus it when it bulges into cell 1), cell 2 the complement within body(cap 2)
    /// ∪ body(interface). Points exactly on a surface go to the outer region of that test.
    pub fn region(&self, p: [f64; 3]) -> Label {
        let body = |c: Cap| {
            if c.sagitta == 0.0 {
                return false;
            }
            let rho = c.radius_of_curvature(self.r);
            let xc = c.sagitta - c.sagitta.signum() * rho;
            let d2 = (p[0] - xc).powi(2) + p[1] * p[1] + p[2] * p[2];
            d2 < rho * rho && c.sagitta.signum() * p[0] > 0.0
        };
        let in_interface = body(self.interface);
        let bulges_into_2 = self.interface.sagitta > 0.0;
        if (body(self.outer_1) && !(in_interface && !bulges_into_2)) || (in_interface && bulges_into_2) {
            1
        } else if body(self.outer_2) || in_interface {
            2
        } else {
            0
        }
    }

    /// Exact volumes `(V_1, V_2)`.
    pub fn volumes(&self) -> (f64, f64) {
        let vi = self.interface.volume(self.r) * self.interface.sagitta.signum();
        (self.outer_1.volume(self.r) + vi, self.outer_2.volume(self.r) - vi)
    }
    /// Exact interior angles `(θ_0, θ_1, θ_2)` of the medium and the two cells at the junction.
    pub fn angles(&self) -> (f64, f64, f64) {
        let ang = |d: [f64; 2]| d[1].atan2(d[0]);
        let a1 = ang(self.outer_1.departure(self.r));
        let a2 = ang(self.outer_2.departure(self.r));
        let ai = ang(self.interface.departure(self.r));
        let wrap = |x: f64| x.rem_euclid(2.0 * PI);
        // Counter-clockwise in the (x, radial) half-plane around the junction: cap 2, the medium
        // (at larger radius), cap 1, cell 1, the interface, cell 2.
        let theta_2 = wrap(a2 - ai);
        let theta_1 = wrap(ai - a1);
        (2.0 * PI - theta_1 - theta_2, theta_1, theta_2)
    }

    /// Meshes the doublet with `segments` vertices around the junction circle and rings spaced
    /// about `2πr/segments` along each cap.
    pub fn mesh(&self, segments: usize) -> MultiMaterialMesh {
        let segments = segments.max(3);
        let step = 2.0 * PI * self.r / segments as f64;
        let mut vertices: Vec<[f64; 3]> = Vec::new();
        let psi = |k: usize| 2.0 * PI * k as f64 / segments as f64;
        for k in 0..segments {
            vertices.push([0.0, self.r * psi(k).cos(), self.r * psi(k).sin()]);
        }
        let mut triangles = Vec::new();
        let mut materials = Vec::new();
        let caps: [(Cap, [Label; 2], f64); 3] = [
            // (cap, labels with normal from [0] into [1], expected sign of the apex normal's x)
            (self.outer_1, [1, 0], -1.0),
            (self.outer_2, [2, 0], 1.0),
            (self.interface, [1, 2], 1.0),
        ];
        for (cap, labels, apex_sign) in caps {
            let length = arc_length(cap, self.r);
            let rings = ((length / step).round() as usize).max(2);
            let mut prev: Vec<u32> = (0..segments as u32).collect();
            let first = triangles.len();
            for i in 1..rings {
                let u = i as f64 / rings as f64;
                let ring: Vec<u32> = (0..segments)
                    .map(|k| {
                        // Offset alternate rings by half a step for better-shaped triangles.
                        let shift = if i % 2 == 1 { 0.5 } else { 0.0 };
                        vertices.push(cap.point(0.0, self.r, u, 2.0 * PI * (k as f64 + shift) / segments as f64));
                        (vertices.len() - 1) as u32
                    })
                    .collect();
                for k in 0..segments {
                    let k1 = (k + 1) % segments;
                    if i % 2 == 1 {
                        triangles.push([prev[k], prev[k1], ring[k]]);
                        triangles.push([ring[k], prev[k1], ring[k1]]);
                    } else {
                        triangles.push([prev[k], ring[k1], ring[k]]);
                        triangles.push([prev[k], prev[k1], ring[k1]]);
                    }
                }
                prev = ring;
            }
            vertices.push(cap.point(0.0, self.r, 1.0, 0.0));
            let apex = (vertices.len() - 1) as u32;
            for k in 0..segments {
                triangles.push([prev[k], prev[(k + 1) % segments], apex]);
            }
            // Orient the whole cap from the apex fan's normal.
            let t = triangles[triangles.len() - 1];
            let n = triangle_normal(vertices[t[0] as usize], vertices[t[1] as usize], vertices[t[2] as usize]);
            let flip = n[0] * apex_sign < 0.0;
            for tri in &mut triangles[first..] {
                if flip {
                    tri.swap(1, 2);
                }
            }
            materials.extend(std::iter::repeat_n(labels, triangles.len() - first));
        }
        MultiMaterialMesh::new(vertices, triangles, materials).expect("doublet is well formed")
    }
}

fn arc_length(cap: Cap, r: f64) -> f64 {
    if cap.sagitta == 0.0 {
        return r;
    }
    let rho = cap.radius_of_curvature(r);
    rho * cap.junction_angle(r, rho)
}

/// Half-planes meeting along the z axis (from `z = 0` to `z = length`), at polar angles
/// `directions` (radians, ascending in [0, 2π)), each a strip of width `width`. Region `i`
/// (label `i + 1`) lies between half-plane `i` and half-plane `i + 1` (cyclically), so its
/// interior angle is the difference of their polar angles. An open mesh, for angle tests.
pub fn half_plane_fan(directions: &[f64], width: f64, length: f64, rows: usize) -> MultiMaterialMesh {
    let n = directions.len();
    let rows = rows.max(1);
    let mut vertices = Vec::new();
    for i in 0..=rows {
        vertices.push([0.0, 0.0, length * i as f64 / rows as f64]);
    }
    let mut triangles = Vec::new();
    let mut materials = Vec::new();
    for (p, &phi) in directions.iter().enumerate() {
        let base = vertices.len() as u32;
        for i in 0..=rows {
            vertices.push([width * phi.cos(), width * phi.sin(), length * i as f64 / rows as f64]);
        }
        let before = ((p + n - 1) % n + 1) as Label;
        let after = (p + 1) as Label;
        for i in 0..rows as u32 {
            triangles.push([i, base + i, i + 1]);
            triangles.push([i + 1, base + i, base + i + 1]);
            materials.push([before, after]);
            materials.push([before, after]);
        }
    }
    MultiMaterialMesh::new(vertices, triangles, materials).expect("fan is well formed")
}
