//! Per-case metrics of the comparison study: tension and pressure errors against the truth
//! (with the gauge matched), contact-angle errors against the equilibrium angles the true
//! tensions imply, and mesh quality against the truth mesh (minimum triangle angle, junction-
//! line position error, symmetric Hausdorff distance).

use super::scene::{SceneTruth, equilibrium_angles};
use crate::core::vector::*;
use crate::geometry::{AngleEstimator, MeshGeometry};
use crate::core::{Label, LabelPair};
use crate::mesh::MultiMaterialMesh;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Errors of one set of inferred values against the truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ValueErrors {
    /// Median relative error `|s·x̂ − x| / |x|` over the matched items (`None` if none).
    pub median: Option<f64>,
    /// Mean relative error over the matched items (`None` if none).
    pub mean: Option<f64>,
    /// Largest relative error over the matched items (`None` if none).
    pub max: Option<f64>,
    /// Every matched item's relative error, keyed like the truth (`"a-b"` or the cell label).
    pub errors: BTreeMap<String, f64>,
    /// Truth items the inference did not return (absent from the mesh, or undetermined).
    pub missing: Vec<String>,
    /// Inferred items absent from the truth (spurious contacts of the mesh).
    pub spurious: Vec<String>,
    /// The gauge factor `s` applied to the inferred values.
    pub scale: f64,
}

fn summarise(errors: BTreeMap<String, f64>, missing: Vec<String>, spurious: Vec<String>, scale: f64) -> ValueErrors {
    let mut v: Vec<f64> = errors.values().copied().collect();
    v.sort_by(f64::total_cmp);
    let median = (!v.is_empty()).then(|| {
        let n = v.len();
        if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
    });
    let mean = (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    let max = v.last().copied();
    ValueErrors { median, mean, max, errors, missing, spurious, scale }
}

/// Tension errors. Inferred tensions are relative (SN eq. 18: mean 1), the truth absolute: the
/// gauge factor is `s = Σ γ / Σ γ̂` over the interfaces present in both, i.e. both sets are
/// brought to the same mean over the common interfaces before `|s γ̂ − γ| / γ` is taken.
pub fn tension_errors(inferred: &[([Label; 2], f64)], truth: &SceneTruth) -> ValueErrors {
    let mut common = Vec::new();
    let mut spurious = Vec::new();
    for &([a, b], g) in inferred {
        let key = LabelPair::key_unordered(a, b);
        match truth.tensions.get(&key) {
            Some(&t) if g.is_finite() => common.push((key, g, t)),
            Some(_) => {}
            None => spurious.push(key),
        }
    }
    let missing: Vec<String> = truth.tensions.keys().filter(|k| !common.iter().any(|c| &c.0 == *k)).cloned().collect();
    let (sum_t, sum_g): (f64, f64) = common.iter().fold((0.0, 0.0), |acc, c| (acc.0 + c.2, acc.1 + c.1));
    let scale = if sum_g.abs() > 0.0 { sum_t / sum_g } else { f64::NAN };
    let errors = if scale.is_finite() {
        common.iter().map(|(k, g, t)| (k.clone(), (scale * g - t).abs() / t.abs())).collect()
    } else {
        BTreeMap::new()
    };
    summarise(errors, missing, spurious, if scale.is_finite() { scale } else { 0.0 })
}

/// Pressure errors with the tension gauge factor `scale` of the tensions the pressures were
/// computed from (pressures are in units of gauge tension per length, SN eq. 45): `|s p̂ − p| /
/// |p|` per cell (the exterior, fixed at 0, is not counted). Mesh coordinates must be in the
/// truth's length unit.
pub fn pressure_errors(inferred: &[(Label, f64)], truth: &SceneTruth, scale: f64) -> ValueErrors {
    let mut errors = BTreeMap::new();
    let mut spurious = Vec::new();
    for &(cell, p) in inferred {
        if cell == 0 {
            continue;
        }
        let key = cell.to_string();
        match truth.pressures.get(&key) {
            Some(&t) if p.is_finite() && t != 0.0 => {
                errors.insert(key, (scale * p - t).abs() / t.abs());
            }
            Some(_) => {}
            None => spurious.push(key),
        }
    }
    let missing: Vec<String> = truth.pressures.keys().filter(|k| k.as_str() != "0" && !errors.contains_key(*k)).cloned().collect();
    summarise(errors, missing, spurious, scale)
}

/// Contact-angle error of a mesh: for every triple line whose three interfaces are in the
/// truth, `|θ_r − θ_r*|` for each of its regions r, θ* the equilibrium angle of the true
/// tensions ([`equilibrium_angles`]) and θ the line's mean angle with `estimator`. Returns the
/// errors in degrees (one per region of each line).
pub fn contact_angle_errors(geometry: &MeshGeometry<'_>, estimator: AngleEstimator, truth: &SceneTruth) -> Vec<f64> {
    let mut out = Vec::new();
    for line in geometry.line_angles() {
        if line.materials.len() != 3 {
            continue;
        }
        let [i, j, k] = [line.materials[0], line.materials[1], line.materials[2]];
        let (Some(gij), Some(gik), Some(gjk)) = (truth.tension(i, j), truth.tension(i, k), truth.tension(j, k)) else {
            continue;
        };
        let Some(expected) = equilibrium_angles(gij, gik, gjk) else { continue };
        let measured = line.means(estimator);
        if measured.len() != 3 {
            continue;
        }
        for r in 0..3 {
            out.push((measured[r] - expected[r]).abs().to_degrees());
        }
    }
    out
}

/// Smallest interior angle over all triangles, degrees.
pub fn min_triangle_angle_deg(mesh: &MultiMaterialMesh) -> f64 {
    let v = mesh.vertices();
    let mut min = f64::INFINITY;
    for t in mesh.triangles() {
        let p = [v[t[0] as usize], v[t[1] as usize], v[t[2] as usize]];
        for c in 0..3 {
            let a = sub(p[(c + 1) % 3], p[c]);
            let b = sub(p[(c + 2) % 3], p[c]);
            let angle = norm(cross(a, b)).atan2(dot(a, b));
            min = min.min(angle);
        }
    }
    min.to_degrees()
}

/// Distance from `p` to the closed triangle `(a, b, c)` (Voronoi-region case analysis on the
/// barycentric coordinates of the projection).
pub fn point_triangle_distance(p: [f64; 3], a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> f64 {
    let ab = sub(b, a);
    let ac = sub(c, a);
    let ap = sub(p, a);
    let d1 = dot(ab, ap);
    let d2 = dot(ac, ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return norm(ap);
    }
    let bp = sub(p, b);
    let d3 = dot(ab, bp);
    let d4 = dot(ac, bp);
    if d3 >= 0.0 && d4 <= d3 {
        return norm(bp);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let t = d1 / (d1 - d3);
        return norm(sub(p, add(a, scale(ab, t))));
    }
    let cp = sub(p, c);
    let d5 = dot(ab, cp);
    let d6 = dot(ac, cp);
    if d6 >= 0.0 && d5 <= d6 {
        return norm(cp);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let t = d2 / (d2 - d6);
        return norm(sub(p, add(a, scale(ac, t))));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let t = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return norm(sub(p, add(b, scale(sub(c, b), t))));
    }
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    norm(sub(p, add(a, add(scale(ab, v), scale(ac, w)))))
}

/// Distance from a point to a segment.
pub fn point_segment_distance(p: [f64; 3], a: [f64; 3], b: [f64; 3]) -> f64 {
    let ab = sub(b, a);
    let l2 = dot(ab, ab);
    let t = if l2 > 0.0 { (dot(sub(p, a), ab) / l2).clamp(0.0, 1.0) } else { 0.0 };
    norm(sub(p, add(a, scale(ab, t))))
}

/// A uniform grid of triangles (or segments) for nearest-primitive queries: each primitive is
/// binned into every cell its bounding box touches; a query searches cubic shells of cells
/// around the point's cell until the best distance found is below the inner radius of the next
/// shell.
struct PrimitiveGrid {
    lo: [f64; 3],
    cell: f64,
    dims: [usize; 3],
    start: Vec<u32>,
    items: Vec<u32>,
}

impl PrimitiveGrid {
    fn new(boxes: &[([f64; 3], [f64; 3])], cell: f64) -> Self {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for (a, b) in boxes {
            for k in 0..3 {
                lo[k] = lo[k].min(a[k]);
                hi[k] = hi[k].max(b[k]);
            }
        }
        let dims = [0, 1, 2].map(|k| (((hi[k] - lo[k]) / cell).floor() as usize + 1).clamp(1, 512));
        let index = |p: [f64; 3]| -> [usize; 3] { [0, 1, 2].map(|k| (((p[k] - lo[k]) / cell).floor().max(0.0) as usize).min(dims[k] - 1)) };
        let n = dims[0] * dims[1] * dims[2];
        let mut count = vec![0u32; n + 1];
        let flat = |c: [usize; 3]| (c[2] * dims[1] + c[1]) * dims[0] + c[0];
        let visit = |b: &([f64; 3], [f64; 3]), f: &mut dyn FnMut(usize)| {
            let (i0, i1) = (index(b.0), index(b.1));
            for z in i0[2]..=i1[2] {
                for y in i0[1]..=i1[1] {
                    for x in i0[0]..=i1[0] {
                        f(flat([x, y, z]));
                    }
                }
            }
        };
        for b in boxes {
            visit(b, &mut |c| count[c + 1] += 1);
        }
        for i in 0..n {
            count[i + 1] += count[i];
        }
        let mut fill = count.clone();
        let mut items = vec![0u32; count[n] as usize];
        for (t, b) in boxes.iter().enumerate() {
            visit(b, &mut |c| {
                items[fill[c] as usize] = t as u32;
                fill[c] += 1;
            });
        }
        Self { lo, cell, dims, start: count, items }
    }

    /// Smallest `dist(p, primitive)` over all primitives.
    fn nearest(&self, p: [f64; 3], dist: &dyn Fn(u32) -> f64) -> f64 {
        let c = [0, 1, 2].map(|k| ((p[k] - self.lo[k]) / self.cell).floor() as i64);
        let mut best = f64::INFINITY;
        let max_shell = *self.dims.iter().max().unwrap_or(&1) as i64 + c.iter().map(|v| v.abs()).max().unwrap_or(0) + 1;
        for shell in 0..=max_shell {
            for z in c[2] - shell..=c[2] + shell {
                for y in c[1] - shell..=c[1] + shell {
                    for x in c[0] - shell..=c[0] + shell {
                        let on_shell = (x - c[0]).abs() == shell || (y - c[1]).abs() == shell || (z - c[2]).abs() == shell;
                        if !on_shell {
                            continue;
                        }
                        if x < 0 || y < 0 || z < 0 {
                            continue;
                        }
                        let (x, y, z) = (x as usize, y as usize, z as usize);
                        if x >= self.dims[0] || y >= self.dims[1] || z >= self.dims[2] {
                            continue;
                        }
                        let f = (z * self.dims[1] + y) * self.dims[0] + x;
                        for &t in &self.items[self.start[f] as usize..self.start[f + 1] as usize] {
                            best = best.min(dist(t));
                        }
                    }
                }
            }
            // Every primitive not yet seen lies outside the cube of half-width (shell + ½)
            // cells around p's cell, at least `shell · cell` away from p.
            if best <= shell as f64 * self.cell {
                break;
            }
        }
        best
    }
}

fn triangle_boxes(mesh: &MultiMaterialMesh) -> Vec<([f64; 3], [f64; 3])> {
    let v = mesh.vertices();
    mesh.triangles()
        .iter()
        .map(|t| {
            let p = [v[t[0] as usize], v[t[1] as usize], v[t[2] as usize]];
            let lo = [0, 1, 2].map(|k| p[0][k].min(p[1][k]).min(p[2][k]));
            let hi = [0, 1, 2].map(|k| p[0][k].max(p[1][k]).max(p[2][k]));
            (lo, hi)
        })
        .collect()
}

/// One-sided distances from every vertex of `from` to the surface of `to`.
pub fn vertex_to_surface_distances(from: &MultiMaterialMesh, to: &MultiMaterialMesh) -> Vec<f64> {
    use rayon::prelude::*;
    if to.num_triangles() == 0 {
        return vec![f64::INFINITY; from.vertices().len()];
    }
    // Cells of two mean edge lengths; a degenerate (zero-length) mesh falls back to unit cells.
    let edge = crate::geometry::MeshGeometry::new(to).mean_edge_length();
    let grid = PrimitiveGrid::new(&triangle_boxes(to), if edge > 0.0 { 2.0 * edge } else { 1.0 });
    let tv = to.vertices();
    let tt = to.triangles();
    from.vertices()
        .par_iter()
        .map(|&p| {
            grid.nearest(p, &|t| {
                let t = tt[t as usize];
                point_triangle_distance(p, tv[t[0] as usize], tv[t[1] as usize], tv[t[2] as usize])
            })
        })
        .collect()
}

/// Symmetric Hausdorff distance between two surfaces, evaluated at their vertices:
/// `max(max_{v∈A} d(v, B), max_{w∈B} d(w, A))`, and the mean of both one-sided vertex distances.
pub fn hausdorff(a: &MultiMaterialMesh, b: &MultiMaterialMesh) -> (f64, f64) {
    let ab = vertex_to_surface_distances(a, b);
    let ba = vertex_to_surface_distances(b, a);
    let max = ab.iter().chain(&ba).copied().fold(0.0, f64::max);
    let n = (ab.len() + ba.len()).max(1);
    (max, (ab.iter().sum::<f64>() + ba.iter().sum::<f64>()) / n as f64)
}

/// Junction-line position error: for every vertex of a triple line of `mesh`, the distance to
/// the nearest segment of the truth's junction lines with the same three materials; lines
/// without a counterpart in the truth are counted in the second return value.
pub fn junction_position_errors(mesh: &MultiMaterialMesh, truth: &MultiMaterialMesh) -> (Vec<f64>, usize) {
    let mut truth_lines: BTreeMap<Vec<Label>, Vec<[[f64; 3]; 2]>> = BTreeMap::new();
    let tt = truth.topology();
    for line in &tt.lines {
        let segs = truth_lines.entry(line.materials.clone()).or_default();
        for &e in &line.edges {
            let [a, b] = tt.edges[e as usize];
            segs.push([truth.vertices()[a as usize], truth.vertices()[b as usize]]);
        }
    }
    let topo = mesh.topology();
    let mut out = Vec::new();
    let mut unmatched = 0;
    for line in &topo.lines {
        let Some(segs) = truth_lines.get(&line.materials) else {
            unmatched += 1;
            continue;
        };
        let mut vertices: Vec<u32> = line.edges.iter().flat_map(|&e| topo.edges[e as usize]).collect();
        vertices.sort_unstable();
        vertices.dedup();
        for v in vertices {
            let p = mesh.vertices()[v as usize];
            out.push(segs.iter().map(|s| point_segment_distance(p, s[0], s[1])).fold(f64::INFINITY, f64::min));
        }
    }
    (out, unmatched)
}

/// Mean of a slice (`None` when empty).
pub fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::builders::icosphere;
    use crate::study::scene::SceneKind;

    fn truth() -> SceneTruth {
        let tensions = [("0-1", 1.0), ("0-2", 2.0), ("1-2", 3.0)].iter().map(|(k, v)| (k.to_string(), *v)).collect();
        let pressures = [("0", 0.0), ("1", 1.0), ("2", 2.0)].iter().map(|(k, v)| (k.to_string(), *v)).collect();
        SceneTruth { name: "t".into(), kind: SceneKind::Analytic, cells: 2, tensions, pressures }
    }

    #[test]
    fn tension_errors_match_the_gauge() {
        // Inferred = truth / 2 (mean-1 gauge): zero error after the gauge.
        let e = tension_errors(&[([0, 1], 0.5), ([0, 2], 1.0), ([1, 2], 1.5)], &truth());
        assert!((e.scale - 2.0).abs() < 1e-12);
        assert!(e.median.unwrap() < 1e-12);
        // One value 10 % high: s = 6 / (0.55 + 1 + 1.5); errors relative to the truth.
        let e = tension_errors(&[([0, 1], 0.55), ([0, 2], 1.0), ([1, 2], 1.5), ([2, 3], 1.0)], &truth());
        let s: f64 = 6.0 / 3.05;
        assert!((e.errors["0-1"] - (s * 0.55 - 1.0).abs()).abs() < 1e-12);
        assert!((e.errors["1-2"] - (s * 1.5 - 3.0).abs() / 3.0).abs() < 1e-12);
        assert_eq!(e.spurious, vec!["2-3".to_string()]);
        let p = pressure_errors(&[(0, 0.0), (1, 0.5), (2, 1.1)], &truth(), 2.0);
        assert!((p.errors["1"]).abs() < 1e-12);
        assert!((p.errors["2"] - 0.1).abs() < 1e-12);
        assert_eq!(p.errors.len(), 2);
        let missing = tension_errors(&[([0, 1], 1.0)], &truth());
        assert_eq!(missing.missing.len(), 2);
    }

    #[test]
    fn distances_against_brute_force_and_spheres() {
        // Triangle distance: a point above the interior, beyond an edge, beyond a vertex.
        let (a, b, c) = ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
        assert!((point_triangle_distance([0.2, 0.2, 0.5], a, b, c) - 0.5).abs() < 1e-12);
        assert!((point_triangle_distance([0.5, -1.0, 0.0], a, b, c) - 1.0).abs() < 1e-12);
        assert!((point_triangle_distance([2.0, 0.0, 0.0], a, b, c) - 1.0).abs() < 1e-12);
        assert!((point_triangle_distance([1.0, 1.0, 0.0], a, b, c) - 0.5f64.sqrt()).abs() < 1e-12);
        // Two concentric icospheres of radius 1 and 1.1: every distance is ≈ 0.1, the inner
        // sphere's vertices to the outer's facets slightly more (facets sit inside the sphere).
        let inner = icosphere([0.0; 3], 1.0, 3, 1);
        let outer = icosphere([0.0; 3], 1.1, 3, 1);
        let d = vertex_to_surface_distances(&inner, &outer);
        for x in &d {
            assert!((x - 0.1).abs() < 0.01, "{x}");
        }
        // Grid query equals brute force.
        let tv = outer.vertices();
        for &p in inner.vertices().iter().step_by(37) {
            let brute = outer
                .triangles()
                .iter()
                .map(|t| point_triangle_distance(p, tv[t[0] as usize], tv[t[1] as usize], tv[t[2] as usize]))
                .fold(f64::INFINITY, f64::min);
            let fast = vertex_to_surface_distances(&MultiMaterialMesh::new(vec![p, add(p, [1e-3, 0.0, 0.0]), add(p, [0.0, 1e-3, 0.0])], vec![[0, 1, 2]], vec![[0, 1]]).unwrap(), &outer)[0];
            assert!((brute - fast).abs() < 1e-12, "{brute} vs {fast}");
        }
        let (h, m) = hausdorff(&inner, &outer);
        assert!(h > 0.09 && h < 0.11 && m > 0.09 && m < 0.11, "{h} {m}");
        assert!((min_triangle_angle_deg(&inner) - 50.0).abs() < 15.0);
    }
}
