//! Scenes for the simulator: deterministic initial clusters of N cells and random tensions.
//!
//! **Cluster.** Cell centres are placed by seeded random aggregation: each new centre sits at
//! 1.15–1.45 cell radii from a randomly chosen earlier one, at least 1.15 radii from all, and no
//! pair is at an ambiguous distance (1.6–2.05 radii, where a barely touching contact would make a
//! tiny junction line prone to vanish); among 8 valid candidates the one closest to the
//! cluster's centroid is kept (compact clusters). A point belongs to the nearest centre within
//! one radius, else to the medium — a union of balls cut by bisector planes.
//!
//! **Mesh.** That labelling is sampled on the vertices of a Kuhn (Freudenthal) tetrahedral lattice
//! of spacing h, and the multimaterial surface is the boundary between the dual cells of
//! differently labelled lattice vertices, built tetrahedron by tetrahedron: for each lattice edge
//! ij with different labels, the quad (edge midpoint, centroid of face ijk, tetrahedron centroid,
//! centroid of face ijl). Every mesh edge then carries at most three triangles, so junctions are
//! only triple lines meeting at quadruple points (a tetrahedron with four labels), the generic
//! structure of a foam, and every cell surface is closed. A few Laplacian sweeps round off the
//! lattice steps; the target volumes are the volumes after them.
//!
//! **Tensions.** Cell–cell interfaces: log-uniform in `tension_range` (default [0.5, 0.9]);
//! cell–medium: uniform in `medium_tension` (default [0.9, 1.1]). All strictly positive; every
//! junction line's three tensions must satisfy the strict triangle inequality with a 5 % margin
//! (γ_a < 0.95 (γ_b + γ_c)), otherwise no equilibrium angle exists: the draw is repeated
//! (deterministically) until they do.
//!
//! **Known limitation.** Clusters whose junction lines meet at quadruple points (any cluster
//! where four regions, the medium included, meet at a point: a triangle of three cells and
//! beyond) do not reach the default tolerance: the junction points slide along their lines and
//! the triangles next to them degrade faster than the remesher repairs them (measured in
//! `examples/bench_sim.rs`). Chains of cells (no quadruple point) and doublets converge. The
//! result's `converged` flag and the truth's `residuals` say which case a run is in; callers
//! must check them.
//!
//! A relaxation that ends in a junction-line collapse (a T1 transition would be needed) is
//! retried with the next attempt's seed (`seed`, attempt k: `SplitMix64(seed ⊕ k·φ)`), up to
//! `attempts` times; the truth file records which attempt succeeded.

use super::minimise::{RelaxOptions, Relaxed, relax};
use super::remesh::smooth_laplacian;
use super::rng::SplitMix64;
use super::shell::Shell;
use super::truth::Truth;
use super::{SimError, Tensions, Volumes};
use crate::geometry::vector::*;
use crate::geometry::MeshGeometry;
use crate::mesh::{Label, MultiMaterialMesh};
use std::collections::HashMap;

/// A scene to simulate.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneSpec {
    /// Number of cells (≥ 2).
    pub cells: usize,
    /// Seed of every random choice (positions, tensions).
    pub seed: u64,
    /// Cell–cell tensions are log-uniform in `[lo, hi]` (0 < lo ≤ hi; default [0.5, 0.9]).
    pub tension_range: [f64; 2],
    /// Cell–medium tensions are uniform in `[lo, hi]` (default [0.9, 1.1]).
    pub medium_tension: [f64; 2],
    /// Approximate number of triangles of the mesh (default 5000).
    pub triangles: usize,
    /// Cell radius of the initial packing (default 1; sets the length unit).
    pub cell_radius: f64,
    /// Optional rigid shell (centred on the cluster's centroid at the origin).
    pub shell: Option<Shell>,
    /// Relaxation options (the shell above overrides `options.shell`).
    pub options: RelaxOptions,
    /// Attempts with derived seeds after a junction-line collapse (default 6).
    pub attempts: usize,
}

impl Default for SceneSpec {
    fn default() -> Self {
        Self {
            cells: 4,
            seed: 0,
            tension_range: [0.5, 0.9],
            medium_tension: [0.9, 1.1],
            triangles: 5000,
            cell_radius: 1.0,
            shell: None,
            options: RelaxOptions::default(),
            attempts: 6,
        }
    }
}

/// A simulated foam and its ground truth.
#[derive(Debug, Clone)]
pub struct SimulationResult {
    pub relaxed: Relaxed,
    pub tensions: Tensions,
    pub target_volumes: Volumes,
    /// The attempt that succeeded (0 = first).
    pub attempt: usize,
    pub truth: Truth,
}

impl SceneSpec {
    fn check(&self) -> Result<(), SimError> {
        if self.cells < 2 {
            return Err(SimError::Scene(format!("{} cells requested; at least 2 are needed", self.cells)));
        }
        if self.cells > 1000 {
            return Err(SimError::Scene(format!("{} cells requested; at most 1000 are supported", self.cells)));
        }
        let [lo, hi] = self.tension_range;
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi) {
            return Err(SimError::Scene(format!("tension range {lo},{hi} must satisfy 0 < lo ≤ hi")));
        }
        let [mlo, mhi] = self.medium_tension;
        if !(mlo.is_finite() && mhi.is_finite() && mlo > 0.0 && mlo <= mhi) {
            return Err(SimError::Scene(format!("medium tension range {mlo},{mhi} must satisfy 0 < lo ≤ hi")));
        }
        if hi >= 0.95 * 2.0 * lo.min(mlo) {
            return Err(SimError::Scene(format!(
                "tension range {lo},{hi} with medium tensions {mlo},{mhi}: the largest tension must stay below 1.9 × the smallest, \
                 or some junction has no equilibrium angle"
            )));
        }
        if !(200..=5_000_000).contains(&self.triangles) {
            return Err(SimError::Scene(format!("{} triangles requested; 200 to 5 000 000 are accepted", self.triangles)));
        }
        if !(self.cell_radius.is_finite() && self.cell_radius > 0.0) {
            return Err(SimError::Scene(format!("cell radius {} must be finite and > 0", self.cell_radius)));
        }
        if let Some(s) = &self.shell {
            s.check()?;
        }
        Ok(())
    }
}

/// Seed of attempt `k`.
fn attempt_seed(seed: u64, k: usize) -> u64 {
    seed ^ (k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

/// Builds the scene, relaxes it and returns the equilibrium with its truth (module docs).
pub fn simulate(scene: &SceneSpec) -> Result<SimulationResult, SimError> {
    scene.check()?;
    let mut last = None;
    for attempt in 0..scene.attempts.max(1) {
        let mut rng = SplitMix64::new(attempt_seed(scene.seed, attempt));
        let centres = place_centres(scene.cells, scene.cell_radius, &mut rng);
        let mesh = cluster_mesh(&centres, scene.cell_radius, scene.triangles)?;
        let tensions = draw_tensions(&mesh, scene.tension_range, scene.medium_tension, &mut rng)?;
        let geometry = MeshGeometry::new(&mesh);
        let volumes: Volumes =
            mesh.topology().cells.iter().zip(geometry.cell_volumes()).map(|(c, &v)| (c.label, v)).collect();
        let mut options = scene.options.clone();
        if scene.shell.is_some() {
            options.shell = scene.shell;
        }
        if let Some(r) = options.remesh.as_mut() {
            if r.target_edge_length.is_none() {
                let area: f64 = geometry.interface_areas().iter().sum();
                r.target_edge_length = Some((4.0 * area / (3f64.sqrt() * scene.triangles as f64)).sqrt());
            }
        }
        match relax(&mesh, &tensions, &volumes, &options) {
            Ok(relaxed) => {
                let mut truth = Truth::new(&relaxed, &tensions, &volumes, &options);
                truth.seed = Some(scene.seed);
                truth.attempt = Some(attempt);
                return Ok(SimulationResult { relaxed, tensions, target_volumes: volumes, attempt, truth });
            }
            Err(e @ SimError::JunctionCollapse { .. }) => last = Some(e),
            Err(e) => return Err(e),
        }
    }
    Err(last.unwrap_or_else(|| SimError::Scene("no attempt was made".into())))
}

/// Seeded random aggregation of `n` cell centres (module docs), centred on their centroid.
pub fn place_centres(n: usize, r: f64, rng: &mut SplitMix64) -> Vec<[f64; 3]> {
    let mut centres: Vec<[f64; 3]> = vec![[0.0; 3]];
    let mut strict = true;
    while centres.len() < n {
        let centroid = scale(centres.iter().fold([0.0; 3], |a, c| add(a, *c)), 1.0 / centres.len() as f64);
        let mut best: Option<([f64; 3], f64)> = None;
        let mut valid = 0;
        for _ in 0..20_000 {
            let parent = centres[(rng.next_u64() % centres.len() as u64) as usize];
            let c = add(parent, scale(rng.unit_vector(), rng.range(1.15, 1.45) * r));
            let ok = centres.iter().all(|o| {
                let d = norm(sub(c, *o)) / r;
                d >= 1.15 && (!strict || d <= 1.6 || d >= 2.05)
            });
            if !ok {
                continue;
            }
            let dist = norm(sub(c, centroid));
            if best.is_none_or(|b| dist < b.1) {
                best = Some((c, dist));
            }
            valid += 1;
            if valid == 8 {
                break;
            }
        }
        match best {
            Some((c, _)) => centres.push(c),
            None => strict = false, // crowded: drop the ambiguous-distance rule
        }
    }
    let centroid = scale(centres.iter().fold([0.0; 3], |a, c| add(a, *c)), 1.0 / n as f64);
    centres.iter().map(|c| sub(*c, centroid)).collect()
}

/// Label of point `p`: the nearest centre within radius `r` (label = index + 1), else 0.
fn label_at(p: [f64; 3], centres: &[[f64; 3]], r: f64) -> Label {
    let mut best = (f64::INFINITY, 0);
    for (i, c) in centres.iter().enumerate() {
        let d = dot(sub(p, *c), sub(p, *c));
        if d < best.0 {
            best = (d, i as Label + 1);
        }
    }
    if best.0 < r * r { best.1 } else { 0 }
}

/// The multimaterial mesh of the union-of-balls cluster, with about `triangles` triangles after
/// [`smooth_laplacian`] (module docs). The lattice spacing is calibrated by one trial build.
pub fn cluster_mesh(centres: &[[f64; 3]], r: f64, triangles: usize) -> Result<MultiMaterialMesh, SimError> {
    // Area estimate for the first spacing; the trial build corrects it.
    let area_guess = 4.0 * std::f64::consts::PI * r * r * centres.len() as f64;
    let mut h = (area_guess / triangles as f64).sqrt() * 2.0;
    let trial = dual_lattice_mesh(centres, r, h)?;
    h *= (trial.num_triangles() as f64 / triangles as f64).sqrt();
    let mesh = dual_lattice_mesh(centres, r, h)?;
    let smoothed = smooth_laplacian(&mesh, 10, 0.5)?;
    Ok(smoothed)
}

/// Kuhn lattice dual surface of the labelling (module docs) at spacing `h`.
fn dual_lattice_mesh(centres: &[[f64; 3]], r: f64, h: f64) -> Result<MultiMaterialMesh, SimError> {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for c in centres {
        for d in 0..3 {
            lo[d] = lo[d].min(c[d] - r);
            hi[d] = hi[d].max(c[d] + r);
        }
    }
    // Lattice origin offset by an irrational fraction of h: no lattice vertex lies on a bisector
    // plane or sphere by accident.
    let origin = [0, 1, 2].map(|d| lo[d] - 2.0 * h - 0.318_309_886 * h * (d as f64 + 1.0) / 3.0);
    let dims = [0, 1, 2].map(|d| ((hi[d] - origin[d]) / h).ceil() as usize + 3);
    let total = dims[0] * dims[1] * dims[2];
    if total > 200_000_000 {
        return Err(SimError::Scene(format!("lattice of {total} vertices is too large; request fewer triangles")));
    }
    let index = |i: usize, j: usize, k: usize| (i * dims[1] + j) * dims[2] + k;
    let position = |g: usize| {
        let k = g % dims[2];
        let j = (g / dims[2]) % dims[1];
        let i = g / (dims[1] * dims[2]);
        [origin[0] + i as f64 * h, origin[1] + j as f64 * h, origin[2] + k as f64 * h]
    };
    let labels: Vec<Label> = (0..total).map(|g| label_at(position(g), centres, r)).collect();
    let mut vertices: Vec<[f64; 3]> = Vec::new();
    let mut edge_mid: HashMap<(usize, usize), u32> = HashMap::new();
    let mut face_mid: HashMap<[usize; 3], u32> = HashMap::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    let mut materials: Vec<[Label; 2]> = Vec::new();
    const PERMS: [[usize; 3]; 6] = [[0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]];
    for i in 0..dims[0] - 1 {
        for j in 0..dims[1] - 1 {
            for k in 0..dims[2] - 1 {
                // Skip cubes with a single label (the vast majority).
                let corners = [0, 1].map(|a| [0, 1].map(|b| [0, 1].map(|c| labels[index(i + a, j + b, k + c)])));
                let first = corners[0][0][0];
                if corners.iter().flatten().flatten().all(|&l| l == first) {
                    continue;
                }
                for perm in PERMS {
                    let mut p = [i, j, k];
                    let mut g = [0usize; 4];
                    g[0] = index(p[0], p[1], p[2]);
                    for (s, &axis) in perm.iter().enumerate() {
                        p[axis] += 1;
                        g[s + 1] = index(p[0], p[1], p[2]);
                    }
                    let l = g.map(|q| labels[q]);
                    if l.iter().all(|&q| q == l[0]) {
                        continue;
                    }
                    let xs = g.map(position);
                    let centre = scale(add(add(xs[0], xs[1]), add(xs[2], xs[3])), 0.25);
                    vertices.push(centre);
                    let ct = (vertices.len() - 1) as u32;
                    for a in 0..4 {
                        for b in a + 1..4 {
                            if l[a] == l[b] {
                                continue;
                            }
                            let others: Vec<usize> = (0..4).filter(|&c| c != a && c != b).collect();
                            let key = (g[a].min(g[b]), g[a].max(g[b]));
                            let m = *edge_mid.entry(key).or_insert_with(|| {
                                vertices.push(scale(add(xs[a], xs[b]), 0.5));
                                (vertices.len() - 1) as u32
                            });
                            let mut f = [0u32; 2];
                            for (s, &c) in others.iter().enumerate() {
                                let mut key = [g[a], g[b], g[c]];
                                key.sort_unstable();
                                f[s] = *face_mid.entry(key).or_insert_with(|| {
                                    vertices.push(scale(add(add(xs[a], xs[b]), xs[c]), 1.0 / 3.0));
                                    (vertices.len() - 1) as u32
                                });
                            }
                            let towards = sub(xs[b], xs[a]);
                            for tri in [[m, f[0], ct], [m, ct, f[1]]] {
                                let [p0, p1, p2] = tri.map(|v| vertices[v as usize]);
                                let n = cross(sub(p1, p0), sub(p2, p0));
                                let t = if dot(n, towards) >= 0.0 { tri } else { [tri[0], tri[2], tri[1]] };
                                triangles.push(t);
                                materials.push([l[a], l[b]]);
                            }
                        }
                    }
                }
            }
        }
    }
    if triangles.is_empty() {
        return Err(SimError::Scene("the cluster produced no surface (lattice too coarse)".into()));
    }
    Ok(MultiMaterialMesh::new(vertices, triangles, materials)?.without_unused_vertices())
}

/// Draws the tensions of every interface of `mesh` (module docs).
pub fn draw_tensions(
    mesh: &MultiMaterialMesh,
    cell_range: [f64; 2],
    medium_range: [f64; 2],
    rng: &mut SplitMix64,
) -> Result<Tensions, SimError> {
    let topo = mesh.topology();
    for _ in 0..1000 {
        let tensions: Tensions = topo
            .interfaces
            .iter()
            .map(|i| {
                let g = if i.labels[0] == 0 {
                    rng.range(medium_range[0], medium_range[1])
                } else {
                    rng.log_uniform(cell_range[0], cell_range[1])
                };
                (i.labels, g)
            })
            .collect();
        let admissible = topo.lines.iter().filter(|l| l.is_triple()).all(|l| {
            let m = &l.materials;
            let g = |a: Label, b: Label| tensions.get(&[a.min(b), a.max(b)]).copied().unwrap_or(1.0);
            let t = [g(m[0], m[1]), g(m[0], m[2]), g(m[1], m[2])];
            (0..3).all(|i| t[i] < 0.95 * (t[(i + 1) % 3] + t[(i + 2) % 3]))
        });
        if admissible {
            return Ok(tensions);
        }
    }
    Err(SimError::Scene("no admissible tensions (triangle inequality at every junction) in 1000 draws".into()))
}
