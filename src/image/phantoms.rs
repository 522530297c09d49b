//! Analytic label-image phantoms with their exact truth (volumes, contact angles, tension
//! ratios), for the tests of both meshers and for the demo.
//!
//! A voxel takes the label of the region containing its **centre** `(k·sx, j·sy, i·sz)`; the
//! geometry is placed relative to the box centre `c = ((nx−1)sx, (ny−1)sy, (nz−1)sz)/2` and is
//! given in physical units, so anisotropic spacing changes the sampling, not the shape. An image
//! with `nz == 1` is 2D (z ignored; balls become disks, volumes become areas).
//!
//! Formulas (r radius, h cap height, a = r − h the distance of the cutting plane from the
//! centre): ball `4πr³/3` (2D `πr²`); cap `πh²(3r − h)/3` (2D segment `r²·acos(a/r) − a·√(r² − a²)`).
//!
//! Contact angles are the angles of the material sectors at a junction, measured in the plane
//! normal to the junction line (2D: at the junction point); they sum to 2π. Tension ratios follow
//! from force balance at a triple junction (Lami's theorem): the tension of the interface between
//! materials i and j is proportional to the sine of the angle of the third material,
//! `γ_ij ∝ sin θ_k`; they are reported normalised to mean 1.

use rayon::prelude::*;

use super::{ImageError, LabelImage};
use crate::core::rng::SplitMix64;
use crate::core::Label;

/// Angles of the materials meeting at one junction.
#[derive(Debug, Clone, PartialEq)]
pub struct JunctionTruth {
    /// Materials at the junction, ascending.
    pub labels: Vec<Label>,
    /// `(material, sector angle in radians)`, same order as `labels`; the angles sum to 2π.
    pub angles: Vec<(Label, f64)>,
    /// How many such junctions exist (2D: junction points; 3D: 1 per junction line).
    pub count: usize,
}

/// Exact truth of a phantom.
#[derive(Debug, Clone, PartialEq)]
pub struct PhantomTruth {
    /// `(label, volume)` of each cell (not the exterior 0) inside the image box: physical volume
    /// in 3D, area in 2D, of the continuous shape (the voxel count approximates it).
    pub volumes: Vec<(Label, f64)>,
    /// Junctions with known angles.
    pub junctions: Vec<JunctionTruth>,
    /// `([a, b], γ_ab)` with a < b, normalised to mean 1, where force balance determines them.
    pub tensions: Vec<([Label; 2], f64)>,
}

/// A label image and its truth.
#[derive(Debug, Clone, PartialEq)]
pub struct Phantom {
    /// The label image.
    pub image: LabelImage,
    /// Its exact tensions, pressures and geometry.
    pub truth: PhantomTruth,
}

fn invalid(reason: impl Into<String>) -> ImageError {
    ImageError::InvalidPhantom { reason: reason.into() }
}

/// Ball volume (3D) or disk area (2D).
pub fn ball_measure(r: f64, dims: usize) -> f64 {
    if dims == 2 { std::f64::consts::PI * r * r } else { 4.0 / 3.0 * std::f64::consts::PI * r.powi(3) }
}

/// Volume (3D) or area (2D) of the part of a ball of radius `r` beyond a plane at distance
/// `a = r − h` from its centre (`h` ∈ [0, 2r]).
pub fn cap_measure(r: f64, h: f64, dims: usize) -> f64 {
    let h = h.clamp(0.0, 2.0 * r);
    if dims == 2 {
        let a = r - h;
        r * r * (a / r).clamp(-1.0, 1.0).acos() - a * (r * r - a * a).max(0.0).sqrt()
    } else {
        std::f64::consts::PI * h * h * (3.0 * r - h) / 3.0
    }
}

/// Box centre `(x, y, z)` of a grid.
pub fn box_centre(shape: [usize; 3], spacing: [f64; 3]) -> [f64; 3] {
    [
        (shape[2] - 1) as f64 * spacing[2] / 2.0,
        (shape[1] - 1) as f64 * spacing[1] / 2.0,
        (shape[0] - 1) as f64 * spacing[0] / 2.0,
    ]
}

/// Labels every voxel centre `(x, y, z)` with `label_at`; parallel over z slices.
pub fn rasterise(
    shape: [usize; 3],
    spacing: [f64; 3],
    label_at: impl Fn([f64; 3]) -> Label + Sync,
) -> Result<LabelImage, ImageError> {
    if shape.contains(&0) {
        return Err(ImageError::Empty { shape });
    }
    let [_, ny, nx] = shape;
    let mut data = vec![0; shape.iter().product()];
    data.par_chunks_mut(ny * nx).enumerate().for_each(|(i, slice)| {
        for j in 0..ny {
            for k in 0..nx {
                slice[j * nx + k] = label_at([k as f64 * spacing[2], j as f64 * spacing[1], i as f64 * spacing[0]]);
            }
        }
    });
    LabelImage::new(data, shape, spacing)
}

fn dist2(a: [f64; 3], b: [f64; 3], dims: usize) -> f64 {
    let dz = if dims == 2 { 0.0 } else { a[2] - b[2] };
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + dz * dz
}

fn dims_of(shape: [usize; 3]) -> usize {
    if shape[0] == 1 { 2 } else { 3 }
}

fn normalised(mut t: Vec<([Label; 2], f64)>) -> Vec<([Label; 2], f64)> {
    let mean = t.iter().map(|x| x.1).sum::<f64>() / t.len() as f64;
    for x in &mut t {
        x.1 /= mean;
    }
    t
}

/// Symmetric doublet: balls of radius `radius` centred at `c ∓ (separation/2) x̂`
/// (0 < separation < 2·radius), their union cut by the bisector plane `x = c_x`: label 1 for
/// `x < c_x`, 2 for `x ≥ c_x`, 0 outside.
///
/// Truth: each cell `ball − cap(h = r − D/2)`; at the triple line (circle of radius
/// `ρ = √(r² − D²/4)`; in 2D two points) each cell's angle is `θ_c = acos(−D/(2r))` and the
/// exterior's `2π − 2θ_c`; force balance gives `γ_12/γ_01 = D/r`.
pub fn symmetric_doublet(
    shape: [usize; 3],
    spacing: [f64; 3],
    radius: f64,
    separation: f64,
) -> Result<Phantom, ImageError> {
    if !(radius > 0.0 && separation > 0.0 && separation < 2.0 * radius) {
        return Err(invalid(format!("a doublet needs 0 < separation ({separation}) < 2·radius ({radius})")));
    }
    let dims = dims_of(shape);
    let c = box_centre(shape, spacing);
    let c1 = [c[0] - separation / 2.0, c[1], c[2]];
    let c2 = [c[0] + separation / 2.0, c[1], c[2]];
    let r2 = radius * radius;
    let image = rasterise(shape, spacing, |p| {
        if dist2(p, c1, dims) < r2 || dist2(p, c2, dims) < r2 { if p[0] < c[0] { 1 } else { 2 } } else { 0 }
    })?;
    let v = ball_measure(radius, dims) - cap_measure(radius, radius - separation / 2.0, dims);
    let theta_c = (-separation / (2.0 * radius)).acos();
    let theta_e = 2.0 * std::f64::consts::PI - 2.0 * theta_c;
    let truth = PhantomTruth {
        volumes: vec![(1, v), (2, v)],
        junctions: vec![JunctionTruth {
            labels: vec![0, 1, 2],
            angles: vec![(0, theta_e), (1, theta_c), (2, theta_c)],
            count: if dims == 2 { 2 } else { 1 },
        }],
        tensions: normalised(vec![([0, 1], theta_c.sin()), ([0, 2], theta_c.sin()), ([1, 2], theta_e.sin())]),
    };
    Ok(Phantom { image, truth })
}

/// Asymmetric doublet with a curved interface: balls B1 (radius r1, label 1) and B2 (radius
/// r2 < r1, label 2) whose centres are `separation` = D apart along x (their midpoint at the box
/// centre), and an interface that is the cap of a third sphere S3 of radius `r3` through their
/// intersection circle, bulging into cell 1 (centre on the B2 side), r3 > r2.
///
/// With x measured from the centre of B1: the circle lies in the plane `x0 = (D² + r1² − r2²)/(2D)`
/// with radius `ρ = √(r1² − x0²)`; S3 is centred at `c3 = x0 + √(r3² − ρ²)`. A point of B1 ∪ B2
/// is in cell 2 when `x ≥ x0` or it lies inside S3, else in cell 1. Volumes:
/// `V1 = B1 − cap(r1, r1 − x0) − cap(r3, r3 − (c3 − x0))`, `V2 = B2 − cap(r2, r2 − (D − x0)) +
/// cap(r3, r3 − (c3 − x0))`. Angles at the junction point `P = (x0, ρ)` of the meridian plane,
/// from the arc tangents leaving P — exterior arc of B1 `(−ρ, x0)/r1`, exterior arc of B2
/// `(ρ, D − x0)/r2`, interface `(−ρ, x0 − c3)/r3` — as differences of their polar angles
/// (counter-clockwise: exterior from B's tangent to A's, cell 1 from A's to the interface's,
/// cell 2 from the interface's to B's).
pub fn asymmetric_doublet_general(
    shape: [usize; 3],
    spacing: [f64; 3],
    r1: f64,
    r2: f64,
    separation: f64,
    r3: f64,
) -> Result<Phantom, ImageError> {
    let d = separation;
    if !(r1 > r2 && r2 > 0.0 && d > r1 - r2 && d < r1 + r2) {
        return Err(invalid(format!("need r1 ({r1}) > r2 ({r2}) > 0 and r1 − r2 < separation ({d}) < r1 + r2")));
    }
    let x0 = (d * d + r1 * r1 - r2 * r2) / (2.0 * d);
    let rho = (r1 * r1 - x0 * x0).sqrt();
    if !(r3 > r2 && r3 > rho) {
        return Err(invalid(format!(
            "the interface radius r3 ({r3}) must exceed r2 ({r2}) and the junction radius {rho}"
        )));
    }
    let c3 = x0 + (r3 * r3 - rho * rho).sqrt();
    let dims = dims_of(shape);
    let c = box_centre(shape, spacing);
    let origin = [c[0] - d / 2.0, c[1], c[2]];
    let b2 = [origin[0] + d, c[1], c[2]];
    let s3 = [origin[0] + c3, c[1], c[2]];
    let image = rasterise(shape, spacing, |p| {
        let in1 = dist2(p, origin, dims) < r1 * r1;
        let in2 = dist2(p, b2, dims) < r2 * r2;
        if !(in1 || in2) {
            0
        } else if p[0] - origin[0] >= x0 || dist2(p, s3, dims) < r3 * r3 {
            2
        } else {
            1
        }
    })?;
    let cap3 = cap_measure(r3, r3 - (c3 - x0), dims);
    let v1 = ball_measure(r1, dims) - cap_measure(r1, r1 - x0, dims) - cap3;
    let v2 = ball_measure(r2, dims) - cap_measure(r2, r2 - (d - x0), dims) + cap3;
    let polar = |t: [f64; 2]| t[1].atan2(t[0]).rem_euclid(2.0 * std::f64::consts::PI);
    let phi_a = polar([-rho, x0]);
    let phi_b = polar([rho, d - x0]);
    let phi_c = polar([-rho, x0 - c3]);
    let tau = 2.0 * std::f64::consts::PI;
    let theta_e = (phi_a - phi_b).rem_euclid(tau);
    let theta_1 = (phi_c - phi_a).rem_euclid(tau);
    let theta_2 = (phi_b - phi_c).rem_euclid(tau);
    let truth = PhantomTruth {
        volumes: vec![(1, v1), (2, v2)],
        junctions: vec![JunctionTruth {
            labels: vec![0, 1, 2],
            angles: vec![(0, theta_e), (1, theta_1), (2, theta_2)],
            count: if dims == 2 { 2 } else { 1 },
        }],
        tensions: normalised(vec![([0, 1], theta_2.sin()), ([0, 2], theta_1.sin()), ([1, 2], theta_e.sin())]),
    };
    Ok(Phantom { image, truth })
}

/// Equal-tension ("double bubble") asymmetric doublet: r1 > r2, separation
/// `D = √(r1² + r2² − r1·r2)` (the exterior normals meet at 60°), interface radius
/// `r3 = r1·r2/(r1 − r2)` (Laplace: 1/r3 = 1/r2 − 1/r1); all three angles are 2π/3.
pub fn asymmetric_doublet(shape: [usize; 3], spacing: [f64; 3], r1: f64, r2: f64) -> Result<Phantom, ImageError> {
    if !(r1 > r2 && r2 > 0.0) {
        return Err(invalid(format!("need r1 ({r1}) > r2 ({r2}) > 0")));
    }
    let d = (r1 * r1 + r2 * r2 - r1 * r2).sqrt();
    asymmetric_doublet_general(shape, spacing, r1, r2, d, r1 * r2 / (r1 - r2))
}

/// A ball (disk in 2D) of radius `radius` at the box centre split into sectors by half-planes
/// through the z axis (through the centre point in 2D) at polar angles
/// `start_angle + Σ_{m<n} sector_angles[m]` (`atan2(y − c_y, x − c_x)`); sector n gets label
/// n + 1. The angles must be positive and sum to 2π.
///
/// Truth: volumes `ball · θ_n/2π`; the central junction (line or point) with angles θ_n; where
/// each dividing half-plane meets the sphere, a junction of the two neighbouring cells and the
/// exterior with angles π (exterior) and π/2 (each cell).
pub fn sectors(
    shape: [usize; 3],
    spacing: [f64; 3],
    radius: f64,
    start_angle: f64,
    sector_angles: &[f64],
) -> Result<Phantom, ImageError> {
    let tau = 2.0 * std::f64::consts::PI;
    let total: f64 = sector_angles.iter().sum();
    if sector_angles.len() < 2
        || sector_angles.iter().any(|&a| !(a > 0.0))
        || (total - tau).abs() > 1e-9
        || !(radius > 0.0)
    {
        return Err(invalid("sectors need ≥ 2 positive angles summing to 2π and a positive radius"));
    }
    let dims = dims_of(shape);
    let c = box_centre(shape, spacing);
    let n = sector_angles.len();
    let mut bounds = vec![0.0];
    for a in sector_angles {
        bounds.push(bounds.last().copied().unwrap_or(0.0) + a);
    }
    let image = rasterise(shape, spacing, |p| {
        if dist2(p, c, dims) >= radius * radius {
            return 0;
        }
        let phi = ((p[1] - c[1]).atan2(p[0] - c[0]) - start_angle).rem_euclid(tau);
        let m = bounds[1..].iter().position(|&b| phi < b).unwrap_or(n - 1);
        (m + 1) as Label
    })?;
    let ball = ball_measure(radius, dims);
    let mut junctions = vec![JunctionTruth {
        labels: (1..=n as Label).collect(),
        angles: sector_angles.iter().enumerate().map(|(m, &a)| ((m + 1) as Label, a)).collect(),
        count: 1,
    }];
    let half_pi = std::f64::consts::FRAC_PI_2;
    for m in 0..n {
        let (a, b) = ((m + 1) as Label, ((m + 1) % n + 1) as Label);
        let (lo, hi) = (a.min(b), a.max(b));
        junctions.push(JunctionTruth {
            labels: vec![0, lo, hi],
            angles: vec![(0, std::f64::consts::PI), (lo, half_pi), (hi, half_pi)],
            count: 1,
        });
    }
    let mut tensions = Vec::new();
    if n == 3 {
        for m in 0..3 {
            let (a, b) = ((m + 1) as Label, ((m + 1) % 3 + 1) as Label);
            let third = 3 - m - (m + 1) % 3; // the remaining sector index (0 + 1 + 2 = 3)
            tensions.push(([a.min(b), a.max(b)], sector_angles[third].sin()));
        }
        tensions.sort_by_key(|t| t.0);
    }
    let truth = PhantomTruth {
        volumes: sector_angles.iter().enumerate().map(|(m, &a)| ((m + 1) as Label, ball * a / tau)).collect(),
        junctions,
        tensions: if tensions.is_empty() { tensions } else { normalised(tensions) },
    };
    Ok(Phantom { image, truth })
}

/// Three equal sectors (120° each) of a ball or disk, the first boundary at `start_angle`.
pub fn three_sectors(
    shape: [usize; 3],
    spacing: [f64; 3],
    radius: f64,
    start_angle: f64,
) -> Result<Phantom, ImageError> {
    let a = 2.0 * std::f64::consts::PI / 3.0;
    sectors(shape, spacing, radius, start_angle, &[a, a, a])
}

/// Four equal sectors (90° each) of a ball or disk.
pub fn four_sectors(
    shape: [usize; 3],
    spacing: [f64; 3],
    radius: f64,
    start_angle: f64,
) -> Result<Phantom, ImageError> {
    let a = std::f64::consts::FRAC_PI_2;
    sectors(shape, spacing, radius, start_angle, &[a, a, a, a])
}

/// A cell cut by the image box: a ball (disk) of radius `radius` (label 1) centred at
/// `x = offset` (from the first voxel centre; y, z at the box centre), with
/// `|offset| < radius`, so the face `x = −sx/2` of the image box (the outer edge of the first voxel
/// layer) cuts it. Truth: `V = ball − cap(h = r − (offset + sx/2))` (the part beyond the face is
/// not in the image).
pub fn border_cell(shape: [usize; 3], spacing: [f64; 3], radius: f64, offset: f64) -> Result<Phantom, ImageError> {
    let dims = dims_of(shape);
    let c = box_centre(shape, spacing);
    let a = offset + spacing[2] / 2.0;
    if !(radius > 0.0 && a.abs() < radius) {
        return Err(invalid(format!(
            "the box face must cut the ball: |offset + sx/2| ({}) < radius ({radius})",
            a.abs()
        )));
    }
    let centre = [offset, c[1], c[2]];
    let image = rasterise(shape, spacing, |p| if dist2(p, centre, dims) < radius * radius { 1 } else { 0 })?;
    let v = ball_measure(radius, dims) - cap_measure(radius, radius - a, dims);
    Ok(Phantom { image, truth: PhantomTruth { volumes: vec![(1, v)], junctions: vec![], tensions: vec![] } })
}

/// Disjoint disks in a 2D image (`shape[0] == 1`): disk n (centre `(x, y)`, radius r) gets
/// label n + 1. Truth: areas πr² (each disk must lie inside the box of voxel centres, and the
/// disks must not overlap).
pub fn disks_2d(shape: [usize; 3], spacing: [f64; 3], disks: &[([f64; 2], f64)]) -> Result<Phantom, ImageError> {
    if shape[0] != 1 {
        return Err(invalid("disks_2d needs a 2D shape (nz = 1)"));
    }
    let (w, h) = ((shape[2] - 1) as f64 * spacing[2], (shape[1] - 1) as f64 * spacing[1]);
    for (n, &(c, r)) in disks.iter().enumerate() {
        if !(r > 0.0 && c[0] - r >= 0.0 && c[0] + r <= w && c[1] - r >= 0.0 && c[1] + r <= h) {
            return Err(invalid(format!("disk {n} (centre {c:?}, radius {r}) must lie inside the box")));
        }
        for (m, &(c2, r2)) in disks.iter().enumerate().take(n) {
            if ((c[0] - c2[0]).powi(2) + (c[1] - c2[1]).powi(2)).sqrt() < r + r2 {
                return Err(invalid(format!("disks {m} and {n} overlap")));
            }
        }
    }
    let image = rasterise(shape, spacing, |p| {
        disks
            .iter()
            .position(|&(c, r)| (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) < r * r)
            .map_or(0, |n| (n + 1) as Label)
    })?;
    let volumes = disks.iter().enumerate().map(|(n, &(_, r))| ((n + 1) as Label, ball_measure(r, 2))).collect();
    Ok(Phantom { image, truth: PhantomTruth { volumes, junctions: vec![], tensions: vec![] } })
}

/// A Voronoi aggregate in a ball, the shape of a dense tissue: `cells` seeds uniform in the ball
/// of radius `0.45 n` centred in an `n³` grid of unit voxels (the stream [`SplitMix64`] from
/// `seed`, by rejection from the cube), every voxel whose centre `(k + ½, j + ½, i + ½)` lies
/// inside the ball labelled with its nearest seed (seed index + 1; ties to the lower index), the
/// rest the exterior 0. There is no analytic truth beyond the image itself: what a mesh of it must
/// reproduce is its adjacency ([`crate::image::adjacency::face_contacts`]) and its voxel volumes.
/// Cost ≈ `n³` × the seeds in a few buckets of side the mean seed spacing.
pub fn voronoi_ball(cells: usize, n: usize, seed: u64) -> Result<LabelImage, ImageError> {
    if cells == 0 || n < 4 {
        return Err(invalid(format!("a Voronoi ball needs at least one cell and n ≥ 4 (got {cells} cells, n = {n})")));
    }
    let centre = 0.5 * n as f64;
    let radius = 0.45 * n as f64;
    let mut rng = SplitMix64::new(seed);
    let mut seeds: Vec<[f64; 3]> = Vec::with_capacity(cells);
    while seeds.len() < cells {
        let p = [rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)];
        if p.iter().map(|x| x * x).sum::<f64>() <= 1.0 {
            seeds.push(p.map(|x| centre + radius * x));
        }
    }
    // Buckets of side ≈ the mean seed spacing; a voxel's nearest seed is among the buckets within
    // the searched ring, grown until the searched cube holds the ball through the best seed.
    let spacing = (4.0 / 3.0 * std::f64::consts::PI * radius.powi(3) / cells as f64).cbrt();
    let nb = ((n as f64 / spacing).ceil() as usize).max(1);
    let side = n as f64 / nb as f64;
    let bucket_of = |x: f64| ((x / side) as usize).min(nb - 1);
    let mut buckets = vec![Vec::new(); nb * nb * nb];
    for (s, p) in seeds.iter().enumerate() {
        buckets[(bucket_of(p[0]) * nb + bucket_of(p[1])) * nb + bucket_of(p[2])].push(s);
    }
    let nearest = |p: [f64; 3]| -> usize {
        let b = p.map(bucket_of);
        let (mut best, mut best_d) = (0usize, f64::INFINITY);
        let mut ring = 1usize;
        loop {
            for bz in b[0].saturating_sub(ring)..=(b[0] + ring).min(nb - 1) {
                for by in b[1].saturating_sub(ring)..=(b[1] + ring).min(nb - 1) {
                    for bx in b[2].saturating_sub(ring)..=(b[2] + ring).min(nb - 1) {
                        for &s in &buckets[(bz * nb + by) * nb + bx] {
                            let d: f64 = (0..3).map(|a| (p[a] - seeds[s][a]).powi(2)).sum();
                            if d < best_d || (d == best_d && s < best) {
                                best = s;
                                best_d = d;
                            }
                        }
                    }
                }
            }
            if best_d.sqrt() <= ring as f64 * side || ring >= nb {
                return best;
            }
            ring += 1;
        }
    };
    let mut data = vec![0 as Label; n * n * n];
    data.par_chunks_mut(n * n).enumerate().for_each(|(i, slice)| {
        for (yx, label) in slice.iter_mut().enumerate() {
            let p = [i as f64 + 0.5, (yx / n) as f64 + 0.5, (yx % n) as f64 + 0.5];
            if p.iter().map(|x| (x - centre).powi(2)).sum::<f64>() <= radius * radius {
                *label = nearest(p) as Label + 1;
            }
        }
    });
    LabelImage::new(data, [n; 3], [1.0; 3])
}
