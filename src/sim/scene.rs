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
//! of spacing h and meshed by [`super::lattice`] (the boundary between the dual cells of
//! differently labelled lattice vertices: only triple lines meeting at quadruple points, the
//! generic structure of a foam, and closed cell surfaces). A few Laplacian sweeps round off the
//! lattice steps; the target volumes are the volumes after them.
//!
//! **Tensions.** Cell–cell interfaces: log-uniform in `tension_range` (default [0.5, 0.9]);
//! cell–medium: uniform in `medium_tension` (default [0.9, 1.1]). All strictly positive; every
//! junction line's three tensions must satisfy the strict triangle inequality with a 5 % margin
//! (γ_a < 0.95 (γ_b + γ_c)), otherwise no equilibrium angle exists: the draw is repeated
//! (deterministically) until they do.
//!
//! **Topological transitions.** The initial packing's topology is usually not the equilibrium's
//! for more than about 5 cells: the descent drives some junction line to zero length. Such a
//! relaxation stops ([`super::RelaxOutcome::LineCollapse`]), the line is replaced by the new
//! contact a T1 transition makes ([`super::transition`]; the new interface's tension is drawn
//! from the same distribution, from a separate deterministic stream, so the initial interfaces'
//! tensions do not depend on it), and the relaxation continues on the new topology with the same
//! tensions and target volumes — up to `max_transitions` times. An attempt whose transition
//! cannot be performed (a non-generic neighbourhood) or that needs more transitions is retried
//! with the next attempt's seed (attempt k > 0 seeds its stream with `mix64(seed ⊕ mix64(k))`),
//! up to `attempts` times; the truth file records the attempt and the transitions. The reported iterations and
//! time cover the whole attempt. Tensions of interfaces absent from the final mesh are dropped
//! from [`SimulationResult::tensions`] and the truth.
//!
//! **When the surgery does not apply.** The T1 surgery needs a clean, generic neighbourhood; at
//! the moment a line collapses the triangles next to it are often folded, or both ends of the
//! line have the same fourth cell (a small face losing its sides one after another). Then the
//! transition is performed by resampling ([`super::resample`]): the labelling is sampled on a
//! lattice of half the initial spacing, the cells of the line give the ball around it to the
//! fourth cells, and the mesh is rebuilt and remeshed to the target edge length. Measured
//! (`examples/bench_sim.rs sweep`, default scenes, 5000 triangles, seeds 0–9, 10 attempts
//! each): 7, 8, 9, 10 and 11 cells converge for 10 of 10 seeds (before the resampling: 8, 3, 2,
//! 0 and 0 of 10).

use super::minimise::{RelaxOptions, RelaxOutcome, Relaxed, relax_or_collapse};
use super::resample::resampled_transition;
use super::transition::{TransitionRecord, t1_transition};
use super::remesh::{RemeshOptions, remesh, smooth_laplacian};
use crate::core::rng::SplitMix64;
use super::shell::Shell;
use super::truth::Truth;
use super::{SimError, Tensions, Volumes};
use crate::core::vector::*;
use crate::geometry::MeshGeometry;
use crate::core::Label;
use crate::mesh::MultiMaterialMesh;
use super::lattice::{Lattice, lattice_mesh};

/// A scene to simulate.
///
/// CLI mapping (`mechatlas simulate`): `--cells N` → [`cells`](Self::cells) (2–1000);
/// `--seed S` → [`seed`](Self::seed); `--tension-range lo,hi` →
/// [`tension_range`](Self::tension_range) (cell–cell γ, log-uniform; the largest tension must
/// stay below 1.9× the smallest, medium tensions included); `--shell a,b,c` →
/// `shell: Some(Shell { ellipsoid: Ellipsoid { centre: [0.0; 3], semi_axes: [a, b, c] },
/// stiffness: DEFAULT_SHELL_STIFFNESS })` (the cluster is centred on the origin, lengths in
/// cell radii); `-o FOAM.vtp` writes [`SimulationResult::relaxed`]`.mesh`; `--truth
/// TRUTH.json` writes [`SimulationResult::truth`]`.to_json()`. A run whose
/// `truth.residuals.converged` is false should make the CLI exit non-zero.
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
    /// Attempts with derived seeds after a failed attempt (default 10): a junction-line collapse
    /// beyond `max_transitions`, or one where no T1 transition applies.
    pub attempts: usize,
    /// T1 transitions allowed per attempt (default 40).
    pub max_transitions: usize,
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
            attempts: 10,
            max_transitions: 40,
        }
    }
}

/// A simulated foam and its ground truth.
#[derive(Debug, Clone)]
pub struct SimulationResult {
    /// The relaxed foam: mesh, pressures, volumes, residuals.
    pub relaxed: Relaxed,
    /// The tension of each interface the scene drew.
    pub tensions: Tensions,
    /// The target volume of each cell.
    pub target_volumes: Volumes,
    /// The attempt that succeeded (0 = first).
    pub attempt: usize,
    /// The T1 transitions of that attempt, in order.
    pub transitions: Vec<TransitionRecord>,
    /// The ground truth as written to the truth file.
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

/// Refuses a shell whose volume is below the cells' total target volume: the cells keep their
/// volumes, so they cannot all fit and the relaxation could never reach an equilibrium.
fn check_shell_holds_cells(shell: &Shell, cells_volume: f64) -> Result<(), SimError> {
    let volume = shell.ellipsoid.volume();
    if volume < cells_volume {
        let needed = cells_volume / (4.0 / 3.0 * std::f64::consts::PI);
        return Err(SimError::Shell(format!(
            "the shell with semi-axes {:?} holds a volume of {volume:.4}, less than the cells' total volume {cells_volume:.4}: \
             the cells keep their volumes, so they cannot fit and the relaxation would never end; \
             give semi-axes A,B,C with A·B·C ≥ {needed:.4} (cell radii)",
            shell.ellipsoid.semi_axes
        )));
    }
    Ok(())
}

/// Lattice spacing of a resampling transition ([`super::resample`]), relative to the initial
/// cluster's: finer than the initial lattice, so the rebuild keeps small cells and thin
/// contacts (measured on 10-cell clusters: at the initial spacing a rebuild lost a whole cell in
/// 8 of 10 attempts; at half of it none did, and 2 of 2 clusters converged). The remesher
/// brings the finer mesh back to the target edge length within a few passes.
const RESAMPLING_SPACING: f64 = 0.5;

/// Remeshing passes (at most) bringing a resampled mesh to the target edge length at once.
const COARSENING_PASSES: usize = 8;

/// Seed of attempt `k`: `seed` itself for the first attempt, else `mix64(seed ⊕ mix64(k))`.
///
/// (Not `seed ⊕ k·γ`: SplitMix64's state advances by γ, so for even `k` that seed starts the
/// first attempt's stream shifted by a few draws, and the "new" attempt rebuilt nearly the same
/// cluster — measured: attempts 0, 2, 4, 6, 8 of a 10-cell scene failed on the same line.)
fn attempt_seed(seed: u64, k: usize) -> u64 {
    if k == 0 { seed } else { crate::core::rng::mix64(seed ^ crate::core::rng::mix64(k as u64)) }
}

/// Builds the scene, relaxes it and returns the equilibrium with its truth (module docs).
pub fn simulate(scene: &SceneSpec) -> Result<SimulationResult, SimError> {
    scene.check()?;
    let mut last = None;
    let mut unconverged = None;
    for attempt in 0..scene.attempts.max(1) {
        match simulate_attempt(scene, attempt) {
            Ok(result) if result.relaxed.converged => return Ok(result),
            // A run that used up its iterations (e.g. after a transition that left a poor
            // neighbourhood) is retried too; the first such result is returned if none converges.
            Ok(result) => {
                unconverged.get_or_insert(result);
            }
            Err(e @ (SimError::JunctionCollapse { .. } | SimError::Transition(_))) => last = Some(e),
            Err(e) => return Err(e),
        }
    }
    if let Some(result) = unconverged {
        return Ok(result);
    }
    Err(last.unwrap_or_else(|| SimError::Scene("no attempt was made".into())))
}

/// One attempt of [`simulate`]: build, relax, and perform a T1 transition whenever a junction
/// line collapses (module docs), at most `max_transitions` times.
fn simulate_attempt(scene: &SceneSpec, attempt: usize) -> Result<SimulationResult, SimError> {
    let start = std::time::Instant::now();
    let seed = attempt_seed(scene.seed, attempt);
    let mut rng = SplitMix64::new(seed);
    let centres = place_centres(scene.cells, scene.cell_radius, &mut rng);
    let (mut mesh, spacing) = cluster_mesh_and_spacing(&centres, scene.cell_radius, scene.triangles)?;
    let mut tensions = draw_tensions(&mesh, scene.tension_range, scene.medium_tension, &mut rng)?;
    // New contacts made by transitions draw from their own stream, so the tensions of the
    // initial interfaces do not depend on whether transitions happen.
    let mut contact_rng = SplitMix64::new(seed ^ 0xD1B5_4A32_D192_ED03);
    let geometry = MeshGeometry::new(&mesh);
    let volumes: Volumes =
        mesh.topology().cells.iter().zip(geometry.cell_volumes()).map(|(c, &v)| (c.label, v)).collect();
    let mut options = scene.options.clone();
    if scene.shell.is_some() {
        options.shell = scene.shell;
    }
    if let Some(shell) = &options.shell {
        check_shell_holds_cells(shell, volumes.values().sum())?;
    }
    if let Some(r) = options.remesh.as_mut() {
        if r.target_edge_length.is_none() {
            r.target_edge_length = Some(target_edge_length(&mesh, scene.triangles));
        }
    }
    let edge = options.remesh.as_ref().and_then(|r| r.target_edge_length).unwrap_or_else(|| target_edge_length(&mesh, scene.triangles));
    let mut transitions: Vec<TransitionRecord> = Vec::new();
    let (mut iterations, mut remesh_passes) = (0usize, 0usize);
    loop {
        match relax_or_collapse(&mesh, &tensions, &volumes, &options)? {
            RelaxOutcome::Finished(mut relaxed) => {
                relaxed.iterations += iterations;
                relaxed.remesh_passes += remesh_passes;
                relaxed.seconds = start.elapsed().as_secs_f64();
                let present: Vec<[Label; 2]> = relaxed.mesh.topology().interfaces.iter().map(|i| i.labels).collect();
                tensions.retain(|k, _| present.contains(k));
                let mut truth = Truth::new(&relaxed, &tensions, &volumes, &options);
                truth.seed = Some(scene.seed);
                truth.attempt = Some(attempt);
                truth.transitions = transitions.clone();
                return Ok(SimulationResult { relaxed, tensions, target_volumes: volumes, attempt, transitions, truth });
            }
            RelaxOutcome::LineCollapse(collapse) => {
                let materials = collapse.mesh.topology().lines[collapse.line].materials.clone();
                if transitions.len() >= scene.max_transitions {
                    return Err(SimError::JunctionCollapse { materials, length: collapse.length, limit: collapse.limit });
                }
                iterations += collapse.iterations;
                remesh_passes += collapse.remesh_passes;
                // The local surgery first (it keeps the relaxed shape); resampling when its
                // neighbourhood is not the generic one.
                let (next, mut record) = match t1_transition(&collapse.mesh, collapse.line, edge) {
                    Ok(done) => done,
                    Err(SimError::Transition(_)) => {
                        let (mut rebuilt, record) = resampled_transition(&collapse.mesh, collapse.line, RESAMPLING_SPACING * spacing)?;
                        // The finer lattice mesh is brought to the target edge length before the
                        // descent resumes (it has about 4× the triangles).
                        let coarsen = RemeshOptions { target_edge_length: Some(edge), min_line_length: 0.0, ..RemeshOptions::default() };
                        for _ in 0..COARSENING_PASSES {
                            let (next, report) = remesh(&rebuilt, &coarsen)?;
                            rebuilt = next;
                            if report.collapses == 0 || report.discarded {
                                break;
                            }
                        }
                        (rebuilt, record)
                    }
                    Err(e) => return Err(e),
                };
                record.iteration = iterations;
                transitions.push(record);
                draw_new_tensions(&next, &mut tensions, scene.tension_range, scene.medium_tension, &mut contact_rng)?;
                mesh = next;
            }
        }
    }
}

/// Edge length of equilateral triangles tiling the mesh's area with `triangles` triangles:
/// `L = √(4 A / (√3 T))`.
fn target_edge_length(mesh: &MultiMaterialMesh, triangles: usize) -> f64 {
    let area: f64 = MeshGeometry::new(mesh).interface_areas().iter().sum();
    (4.0 * area / (3f64.sqrt() * triangles as f64)).sqrt()
}

/// Seeded random aggregation of `n` cell centres (module docs), centred on their centroid.
pub(crate) fn place_centres(n: usize, r: f64, rng: &mut SplitMix64) -> Vec<[f64; 3]> {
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
    Ok(cluster_mesh_and_spacing(centres, r, triangles)?.0)
}

/// [`cluster_mesh`] and the lattice spacing it used.
fn cluster_mesh_and_spacing(centres: &[[f64; 3]], r: f64, triangles: usize) -> Result<(MultiMaterialMesh, f64), SimError> {
    // Area estimate for the first spacing; the trial build corrects it.
    let area_guess = 4.0 * std::f64::consts::PI * r * r * centres.len() as f64;
    let mut h = (area_guess / triangles as f64).sqrt() * 2.0;
    let trial = dual_lattice_mesh(centres, r, h)?;
    h *= (trial.num_triangles() as f64 / triangles as f64).sqrt();
    let mesh = dual_lattice_mesh(centres, r, h)?;
    let smoothed = smooth_laplacian(&mesh, 10, 0.5)?;
    Ok((smoothed, h))
}

/// Kuhn lattice dual surface of the union-of-balls labelling (module docs) at spacing `h`.
fn dual_lattice_mesh(centres: &[[f64; 3]], r: f64, h: f64) -> Result<MultiMaterialMesh, SimError> {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for c in centres {
        for d in 0..3 {
            lo[d] = lo[d].min(c[d] - r);
            hi[d] = hi[d].max(c[d] + r);
        }
    }
    let lattice = Lattice::covering(lo, hi, h)?;
    let labels = lattice.sample(|p| label_at(p, centres, r));
    lattice_mesh(&lattice, labels)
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
        if admissible(mesh, &tensions) {
            return Ok(tensions);
        }
    }
    Err(SimError::Scene("no admissible tensions (triangle inequality at every junction) in 1000 draws".into()))
}

/// Draws the tension of every interface of `mesh` that `tensions` lacks (contacts made by a
/// transition) from the same distributions as [`draw_tensions`], repeated (deterministically)
/// until every triple line of `mesh` satisfies the strict triangle inequality with the 5 %
/// margin; the tensions already drawn are kept.
pub(crate) fn draw_new_tensions(
    mesh: &MultiMaterialMesh,
    tensions: &mut Tensions,
    cell_range: [f64; 2],
    medium_range: [f64; 2],
    rng: &mut SplitMix64,
) -> Result<(), SimError> {
    let topo = mesh.topology();
    let missing: Vec<[Label; 2]> = topo.interfaces.iter().map(|i| i.labels).filter(|k| !tensions.contains_key(k)).collect();
    if missing.is_empty() {
        return Ok(());
    }
    for _ in 0..1000 {
        for &k in &missing {
            let g = if k[0] == 0 { rng.range(medium_range[0], medium_range[1]) } else { rng.log_uniform(cell_range[0], cell_range[1]) };
            tensions.insert(k, g);
        }
        if admissible(mesh, tensions) {
            return Ok(());
        }
    }
    Err(SimError::Scene(format!("no admissible tensions for the new contacts {missing:?} (triangle inequality at every junction) in 1000 draws")))
}

/// Every triple line's three tensions satisfy `γ_a < 0.95 (γ_b + γ_c)` (module docs).
fn admissible(mesh: &MultiMaterialMesh, tensions: &Tensions) -> bool {
    mesh.topology().lines.iter().filter(|l| l.is_triple()).all(|l| {
        let m = &l.materials;
        let g = |a: Label, b: Label| tensions.get(&[a.min(b), a.max(b)]).copied().unwrap_or(1.0);
        let t = [g(m[0], m[1]), g(m[0], m[2]), g(m[1], m[2])];
        (0..3).all(|i| t[i] < 0.95 * (t[(i + 1) % 3] + t[(i + 2) % 3]))
    })
}
