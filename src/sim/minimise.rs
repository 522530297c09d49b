//! Constrained minimisation of the surface energy (SN §B.2.1, eq. 12–14; shell eq. 16–17).
//!
//! Energy `E = Σ_m γ_m 𝒜_m (+ κ/2 Σ_{α outside} |x_α − x_S|²)` under `𝒱_k = 𝒱_k⁰` for every
//! cell. At each iterate the pressures are the projection of the SN: `G_P P = B_Γ Γ`, i.e.
//! `p = G_P⁻¹ b` with `b_k = Σ_α ∇_α𝒱_k · ∇_α E` (for tensions alone `b = B_Γ Γ`), which makes
//! the vertex force `F_α = ∇_α E − Σ_k p_k ∇_α𝒱_k` (eq. 14) orthogonal to every volume gradient.
//! The descent direction is built from these projected forces and projected on the tangent space
//! of the constraints; after each trial step the volumes are restored by Newton's method on
//! `𝒱(x + Σ_k λ_k ∇𝒱_k) = 𝒱⁰` (`G_P λ = 𝒱⁰ − 𝒱`, repeated until the relative error is at
//! rounding level, ≤ 1e-12), so every accepted iterate satisfies the constraints.
//!
//! Descent: L-BFGS by default, Polak–Ribière+ conjugate gradient (the SN's choice) on request.
//! L-BFGS is the default because on these ill-conditioned area functionals (condition number
//! ∝ (R/h)²) it needs far fewer iterations for the same Armijo line search, and PR+ CG stalls
//! short of the default residual on the doublet of `examples/bench_sim.rs` (the measurement is
//! in docs/benchmarks.md). Memory: 8 vector pairs.
//!
//! Degrees of freedom: see [`Motion`] — by default the descent moves interface vertices along
//! their normals and junction-line vertices across their lines (the remesher places vertices
//! tangentially), junction points freely.
//!
//! Convergence (both must hold): the **force residual** `max_α |F_α| / (γ̄ h̄)` — the largest
//! vertex force (its components along the allowed motions) relative to the force a mean
//! tension γ̄ exerts across one mean edge length h̄ — is below `force_tolerance` (default 1e-6;
//! the all-component value is reported as [`Relaxed::full_force_residual`]), and the **volume error**
//! `max_k |𝒱_k − 𝒱_k⁰| / 𝒱_k⁰` is below `volume_tolerance` (default 1e-8).

use super::remesh::{self, RemeshOptions};
use super::shell::Shell;
use super::{SimError, Tensions, Volumes};
use crate::core::vector::*;
use crate::core::Label;
use crate::geometry::{MeshGeometry, VertexGradients, VolumeOrigin};
use crate::mesh::MultiMaterialMesh;
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use std::collections::{BTreeMap, VecDeque};
use std::time::Instant;

/// Vertices per parallel block; fixed, so every reduction is identical for any thread count.
const BLOCK: usize = 2048;

/// The descent method.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Descent {
    /// Limited-memory BFGS keeping `memory` vector pairs (default 8).
    Lbfgs {
        /// Number of vector pairs kept (≥ 1).
        memory: usize,
    },
    /// Nonlinear conjugate gradient, Polak–Ribière+ with restarts (SN §B.2.1).
    ConjugateGradient,
}

/// Options of [`relax`].
#[derive(Debug, Clone, PartialEq)]
pub struct RelaxOptions {
    /// Stop when `max_α |F_α| / (γ̄ h̄)` is below this (default 1e-6).
    pub force_tolerance: f64,
    /// Required `max_k |𝒱_k − 𝒱_k⁰| / 𝒱_k⁰` (default 1e-8).
    pub volume_tolerance: f64,
    /// Total descent iterations allowed (default 20 000).
    pub max_iterations: usize,
    /// The descent method (default L-BFGS with memory 8).
    pub descent: Descent,
    /// Mesh maintenance during the motion; `None` keeps the input connectivity throughout.
    pub remesh: Option<RemeshOptions>,
    /// Descent iterations between two remeshing passes (default 40).
    pub remesh_interval: usize,
    /// Remeshing stops once the force residual is below this (default 1e-3); the descent then
    /// converges on a fixed connectivity, so the final state is an equilibrium of the final mesh.
    pub remesh_until: f64,
    /// At most this many remeshing passes (default 100).
    pub max_remesh_passes: usize,
    /// Which vertex motions the descent uses (default [`Motion::Normal`]).
    pub motion: Motion,
    /// Optional rigid shell (SN §B.2.2).
    pub shell: Option<Shell>,
}

/// The degrees of freedom of the descent.
///
/// `Normal` (default): an interface vertex moves along its vertex normal, a junction-line vertex
/// in the plane orthogonal to its line, a junction point freely. The motions left out are
/// re-parametrisations of the same shape: the physical force balance lives in the remaining
/// components, and the remesher owns the tangential placement, so the descent does not spend
/// its iterations on the nearly singular tangential modes of the discrete area (measured: they
/// make full-motion convergence orders of magnitude slower and degrade triangles near junction
/// points). Pressures are then the projection of SN §B.2.1 restricted to these motions
/// (`G_P`, `B_Γ Γ` built from the projected gradients). `Full`: every vertex moves freely
/// (the plain eq. 14 on all components).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    /// Interface vertices along their normal, junction-line vertices orthogonal to their line,
    /// junction points freely (the default).
    Normal,
    /// Every vertex along all three components.
    Full,
}

impl Default for RelaxOptions {
    fn default() -> Self {
        Self {
            force_tolerance: 1e-6,
            volume_tolerance: 1e-8,
            max_iterations: 20_000,
            descent: Descent::Lbfgs { memory: 8 },
            remesh: Some(RemeshOptions::default()),
            remesh_interval: 40,
            remesh_until: 1e-3,
            max_remesh_passes: 100,
            motion: Motion::Normal,
            shell: None,
        }
    }
}

/// The outcome of [`relax`].
#[derive(Debug, Clone)]
pub struct Relaxed {
    /// The final mesh (connectivity may differ from the input when remeshing was on).
    pub mesh: MultiMaterialMesh,
    /// Pressure of every cell (the Lagrange multipliers; exterior 0 is not listed).
    pub pressures: BTreeMap<Label, f64>,
    /// Final volume of every cell.
    pub volumes: Volumes,
    /// Final energy `Σ γ_m 𝒜_m` (plus the shell penalty, if any).
    pub energy: f64,
    /// Final shell penalty energy (0 without a shell).
    pub shell_energy: f64,
    /// Final `max_α |F_α| / (γ̄ h̄)` over the motions of [`RelaxOptions::motion`] (the
    /// convergence criterion).
    pub force_residual: f64,
    /// Final `max_α |F_α| / (γ̄ h̄)` over all components, with the pressures of the full
    /// projection (equal to `force_residual` for [`Motion::Full`]).
    pub full_force_residual: f64,
    /// Final `max_k |𝒱_k − 𝒱_k⁰| / 𝒱_k⁰`.
    pub volume_error: f64,
    /// Mean edge length `h̄` of the final mesh (the residual's length scale).
    pub mean_edge_length: f64,
    /// Descent iterations over the whole run.
    pub iterations: usize,
    /// Remeshing passes performed.
    pub remesh_passes: usize,
    /// Whether both convergence criteria hold.
    pub converged: bool,
    /// Wall-clock time of the run.
    pub seconds: f64,
    /// Largest distance of a vertex outside the shell (0 without a shell).
    pub max_shell_distance: f64,
}

/// Checks the inputs of a relaxation: a valid mesh, a positive tension for every interface and a
/// positive target volume for every cell.
pub(crate) fn check_inputs(mesh: &MultiMaterialMesh, tensions: &Tensions, volumes: &Volumes) -> Result<(), SimError> {
    let report = mesh.validate();
    if !report.is_valid() {
        let first = report.violations.iter().find(|v| !v.is_warning()).map(|v| v.to_string()).unwrap_or_default();
        return Err(SimError::InvalidMesh(first));
    }
    let topo = mesh.topology();
    for i in &topo.interfaces {
        let [a, b] = i.labels;
        match tensions.get(&[a, b]) {
            None => return Err(SimError::MissingTension { a, b }),
            Some(&value) if !(value.is_finite() && value > 0.0) => return Err(SimError::BadTension { a, b, value }),
            _ => {}
        }
    }
    for c in &topo.cells {
        match volumes.get(&c.label) {
            None => return Err(SimError::MissingVolume { label: c.label }),
            Some(&value) if !(value.is_finite() && value > 0.0) => {
                return Err(SimError::BadVolume { label: c.label, value });
            }
            _ => {}
        }
    }
    Ok(())
}

/// Relaxes `mesh` to the equilibrium of `E = Σ γ_m 𝒜_m` (eq. 12) under the volume constraints
/// `𝒱_k = target_volumes[k]` (eq. 13), with the optional shell of `options` (eq. 16–17).
///
/// Schedule: descent phases of `remesh_interval` iterations separated by remeshing passes while
/// the force residual is above `remesh_until`; then descent on the final connectivity until the
/// residual is below `force_tolerance` or `max_iterations` is reached. The returned
/// [`Relaxed::converged`] says whether both criteria of the module documentation hold.
/// Fails on invalid input, on a junction line shrinking to zero (a topological transition would
/// be needed; [`relax_or_collapse`] returns the mesh at that moment instead) and when the volume
/// constraints cannot be restored.
pub fn relax(
    mesh: &MultiMaterialMesh,
    tensions: &Tensions,
    target_volumes: &Volumes,
    options: &RelaxOptions,
) -> Result<Relaxed, SimError> {
    match relax_or_collapse(mesh, tensions, target_volumes, options)? {
        RelaxOutcome::Finished(relaxed) => Ok(relaxed),
        RelaxOutcome::LineCollapse(c) => {
            let materials = c.mesh.topology().lines[c.line].materials.clone();
            Err(SimError::JunctionCollapse { materials, length: c.length, limit: c.limit })
        }
    }
}

/// How [`relax_or_collapse`] ended.
#[derive(Debug, Clone)]
pub enum RelaxOutcome {
    /// The descent ended (converged, or at its iteration budget: see [`Relaxed::converged`]).
    Finished(Relaxed),
    /// A junction line became shorter than `min_line_length · L` (see [`RemeshOptions`]): the
    /// topology of the mesh is not that of the equilibrium and a transition is needed.
    LineCollapse(LineCollapse),
}

/// The state of a relaxation stopped by a collapsing junction line.
#[derive(Debug, Clone)]
pub struct LineCollapse {
    /// The mesh when the line was found too short (volumes at their targets up to the descent's
    /// restoration, valid connectivity).
    pub mesh: MultiMaterialMesh,
    /// The shortest line below the limit: an index into `mesh.topology().lines`.
    pub line: usize,
    /// Length of that line, mesh units.
    pub length: f64,
    /// The limit it fell below, mesh units.
    pub limit: f64,
    /// Descent iterations and remeshing passes spent until then.
    pub iterations: usize,
    /// See `iterations`: remeshing passes.
    pub remesh_passes: usize,
}

/// [`relax`], but a junction line shrinking below `min_line_length · L` ends the run with the
/// mesh of that moment ([`RelaxOutcome::LineCollapse`]) rather than an error, so that the caller
/// can perform the topological transition and continue (see [`super::transition`]).
pub fn relax_or_collapse(
    mesh: &MultiMaterialMesh,
    tensions: &Tensions,
    target_volumes: &Volumes,
    options: &RelaxOptions,
) -> Result<RelaxOutcome, SimError> {
    let start = Instant::now();
    check_inputs(mesh, tensions, target_volumes)?;
    if let Some(shell) = &options.shell {
        shell.check()?;
    }
    let mut mesh = mesh.clone();
    let target_edge = options
        .remesh
        .as_ref()
        .and_then(|r| r.target_edge_length)
        .unwrap_or_else(|| MeshGeometry::new(&mesh).mean_edge_length());
    let mut iterations = 0usize;
    let mut remesh_passes = 0usize;
    let mut remeshing = options.remesh.is_some();
    // Shell continuation: a shape far outside its shell would meet penalty forces hundreds of
    // times the tension forces and fold its triangles; the shell starts scaled up to contain
    // the input and shrinks by 3 % per descent phase down to its true size.
    let mut shell_scale = options.shell.map_or(1.0, |s| {
        mesh.vertices().iter().map(|&p| (s.ellipsoid.level(p) + 1.0).max(0.0).sqrt()).fold(1.0, f64::max)
    });
    loop {
        let phase_shell = options.shell.map(|s| Shell {
            ellipsoid: super::shell::Ellipsoid {
                centre: s.ellipsoid.centre,
                semi_axes: s.ellipsoid.semi_axes.map(|a| a * shell_scale),
            },
            ..s
        });
        let shrinking = shell_scale > 1.0;
        shell_scale = (shell_scale * 0.97).max(1.0);
        let problem = Problem::new(&mesh, tensions, target_volumes, phase_shell, options.motion)?;
        let staged = remeshing || shrinking;
        let (phase_iterations, goal) = if staged {
            (options.remesh_interval.min(options.max_iterations - iterations), options.remesh_until)
        } else {
            (options.max_iterations - iterations, options.force_tolerance)
        };
        let outcome = problem.descend(mesh.vertices().to_vec(), phase_iterations, goal, options.descent)?;
        iterations += outcome.iterations;
        mesh = mesh.with_vertices(outcome.x)?;
        let line_limit = options.remesh.as_ref().map(|r| r.min_line_length * target_edge);
        if let Some(limit) = line_limit {
            if let Some((line, length)) = remesh::shortest_line_below(&mesh, limit) {
                return Ok(RelaxOutcome::LineCollapse(LineCollapse { mesh, line, length, limit, iterations, remesh_passes }));
            }
        }
        if !staged || iterations >= options.max_iterations {
            break;
        }
        if remeshing {
            let remesh_options = options.remesh.clone().unwrap_or_default();
            let ro = RemeshOptions { target_edge_length: Some(target_edge), ..remesh_options };
            let (next, _) = remesh::remesh(&mesh, &ro)?;
            mesh = next;
            remesh_passes += 1;
            if (outcome.residual <= options.remesh_until && !shrinking) || remesh_passes >= options.max_remesh_passes {
                remeshing = false;
            }
        }
    }
    let problem = Problem::new(&mesh, tensions, target_volumes, options.shell, options.motion)?;
    let mut x = mesh.vertices().to_vec();
    problem.restore_volumes(&mut x)?;
    let mesh = mesh.with_vertices(x)?;
    let problem = Problem::new(&mesh, tensions, target_volumes, options.shell, options.motion)?;
    let eval = problem.evaluate(mesh.vertices().to_vec())?;
    let h = MeshGeometry::new(&mesh).mean_edge_length();
    let residual = problem.residual(&eval, h);
    let full_force_residual = if options.motion == Motion::Full {
        residual
    } else {
        let full = Problem::new(&mesh, tensions, target_volumes, options.shell, Motion::Full)?;
        full.residual(&full.evaluate(mesh.vertices().to_vec())?, h)
    };
    let topo = mesh.topology();
    let pressures = topo.cells.iter().zip(&eval.pressures).map(|(c, &p)| (c.label, p)).collect();
    let volumes: Volumes = topo.cells.iter().zip(&eval.volumes).map(|(c, &v)| (c.label, v)).collect();
    let volume_error = problem.volume_error(&eval.volumes);
    let max_shell_distance = match &options.shell {
        Some(s) => mesh.vertices().iter().map(|&p| s.ellipsoid.outside_distance(p)).fold(0.0, f64::max),
        None => 0.0,
    };
    Ok(RelaxOutcome::Finished(Relaxed {
        converged: residual <= options.force_tolerance && volume_error <= options.volume_tolerance,
        pressures,
        volumes,
        energy: eval.energy,
        shell_energy: eval.shell_energy,
        force_residual: residual,
        full_force_residual,
        volume_error,
        mean_edge_length: h,
        iterations,
        remesh_passes,
        seconds: start.elapsed().as_secs_f64(),
        max_shell_distance,
        mesh,
    }))
}

/// One iterate: positions and everything the descent needs there.
pub(crate) struct Eval {
    pub x: Vec<[f64; 3]>,
    pub energy: f64,
    pub shell_energy: f64,
    pub volumes: Vec<f64>,
    /// Volume gradients about each vertex, projected on the allowed motions.
    pub grad_volume: VertexGradients,
    pub gram: DMatrix<f64>,
    pub pressures: Vec<f64>,
    /// Projected vertex forces `∇_α E − Σ_k p_k ∇_α𝒱_k` (eq. 14).
    pub force: Vec<[f64; 3]>,
    proj: Vec<Projector>,
}

struct DescentOutcome {
    x: Vec<[f64; 3]>,
    iterations: usize,
    residual: f64,
}

/// The constrained problem on one fixed connectivity.
pub(crate) struct Problem<'a> {
    mesh: &'a MultiMaterialMesh,
    triangle_tension: Vec<f64>,
    targets: Vec<f64>,
    mean_tension: f64,
    shell: Option<Shell>,
    motion: Vec<VertexMotion>,
}

/// Allowed motion of one vertex (see [`Motion`]).
#[derive(Debug, Clone, Copy, PartialEq)]
enum VertexMotion {
    Free,
    Normal,
    /// Orthogonal to the line through these two neighbours.
    AcrossLine(u32, u32),
}

/// The per-vertex projector at one iterate.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Projector {
    Identity,
    /// `n nᵀ`.
    Onto([f64; 3]),
    /// `I − t tᵀ`.
    Remove([f64; 3]),
}

impl Projector {
    #[inline]
    fn apply(&self, w: [f64; 3]) -> [f64; 3] {
        match self {
            Projector::Identity => w,
            Projector::Onto(n) => scale(*n, dot(*n, w)),
            Projector::Remove(t) => sub(w, scale(*t, dot(*t, w))),
        }
    }
}

impl<'a> Problem<'a> {
    pub fn new(
        mesh: &'a MultiMaterialMesh,
        tensions: &Tensions,
        volumes: &Volumes,
        shell: Option<Shell>,
        motion: Motion,
    ) -> Result<Self, SimError> {
        let topo = mesh.topology();
        let mut triangle_tension = vec![0.0; mesh.num_triangles()];
        let mut sum = 0.0;
        for i in &topo.interfaces {
            let [a, b] = i.labels;
            let g = *tensions.get(&[a, b]).ok_or(SimError::MissingTension { a, b })?;
            sum += g;
            for &t in &i.triangles {
                triangle_tension[t as usize] = g;
            }
        }
        let mut targets = Vec::with_capacity(topo.cells.len());
        for c in &topo.cells {
            targets.push(*volumes.get(&c.label).ok_or(SimError::MissingVolume { label: c.label })?);
        }
        let mean_tension = if topo.interfaces.is_empty() { 1.0 } else { sum / topo.interfaces.len() as f64 };
        let motion = match motion {
            Motion::Full => vec![VertexMotion::Free; mesh.num_vertices()],
            Motion::Normal => {
                let strata = remesh::strata(mesh);
                let line_nb = remesh::line_neighbours(mesh);
                strata
                    .iter()
                    .zip(&line_nb)
                    .map(|(s, nb)| match s {
                        remesh::Stratum::Surface(_) => VertexMotion::Normal,
                        remesh::Stratum::Line(_) if nb[0] != u32::MAX => VertexMotion::AcrossLine(nb[0], nb[1]),
                        _ => VertexMotion::Free,
                    })
                    .collect()
            }
        };
        Ok(Self { mesh, triangle_tension, targets, mean_tension, shell, motion })
    }

    fn num_cells(&self) -> usize {
        self.targets.len()
    }

    /// Cell volumes at `x` (SN eq. 6).
    fn volumes(&self, x: &[[f64; 3]]) -> Vec<f64> {
        MeshGeometry::at(self.mesh, x).cell_volumes().to_vec()
    }

    /// Energy (eq. 12, 16) and its gradient `Σ_m γ_m ∇𝒜_m` (eq. 4) plus the shell penalty's,
    /// at the positions of `geometry`.
    fn energy_gradient(&self, geometry: &MeshGeometry<'_>) -> (f64, f64, Vec<[f64; 3]>) {
        let areas = geometry.triangle_areas();
        let nt = areas.len();
        let area_energy: f64 = (0..nt.div_ceil(BLOCK))
            .into_par_iter()
            .map(|b| (b * BLOCK..((b + 1) * BLOCK).min(nt)).map(|t| self.triangle_tension[t] * areas[t]).sum::<f64>())
            .collect::<Vec<f64>>()
            .iter()
            .sum();
        let mut grad = geometry.weighted_area_gradient(&self.triangle_tension);
        let x = geometry.positions();
        let shell_parts: Vec<f64> = grad
            .par_chunks_mut(BLOCK)
            .enumerate()
            .map(|(b, chunk)| {
                let mut shell_energy = 0.0;
                if let Some(shell) = &self.shell {
                    for (i, g) in chunk.iter_mut().enumerate() {
                        let (e, gs) = shell.penalty(x[b * BLOCK + i]);
                        shell_energy += e;
                        *g = add(*g, gs);
                    }
                }
                shell_energy
            })
            .collect();
        let shell_energy: f64 = shell_parts.iter().sum();
        (area_energy + shell_energy, shell_energy, grad)
    }

    /// `G_P[k][q] = Σ_α ∇_α𝒱_k · ∇_α𝒱_q` (SN §B.2.1).
    fn gram(&self, gv: &VertexGradients) -> DMatrix<f64> {
        let nc = self.num_cells();
        let n = self.mesh.num_vertices();
        let parts: Vec<Vec<f64>> = (0..n.div_ceil(BLOCK))
            .into_par_iter()
            .map(|b| {
                let mut g = vec![0.0; nc * nc];
                for v in b * BLOCK..((b + 1) * BLOCK).min(n) {
                    let r = slots(gv, v);
                    for i in r.clone() {
                        for j in r.clone() {
                            g[gv.quantities[i] as usize * nc + gv.quantities[j] as usize] += dot(gv.vectors[i], gv.vectors[j]);
                        }
                    }
                }
                g
            })
            .collect();
        let mut g = vec![0.0; nc * nc];
        for p in parts {
            g.iter_mut().zip(p).for_each(|(a, b)| *a += b);
        }
        DMatrix::from_row_slice(nc, nc, &g)
    }

    /// `c_k = Σ_α ∇_α𝒱_k · w_α`.
    fn project_coefficients(&self, gv: &VertexGradients, w: &[[f64; 3]]) -> DVector<f64> {
        let nc = self.num_cells();
        let n = self.mesh.num_vertices();
        let parts: Vec<Vec<f64>> = (0..n.div_ceil(BLOCK))
            .into_par_iter()
            .map(|b| {
                let mut c = vec![0.0; nc];
                for v in b * BLOCK..((b + 1) * BLOCK).min(n) {
                    for i in slots(gv, v) {
                        c[gv.quantities[i] as usize] += dot(gv.vectors[i], w[v]);
                    }
                }
                c
            })
            .collect();
        let mut c = vec![0.0; nc];
        for p in parts {
            c.iter_mut().zip(p).for_each(|(a, b)| *a += b);
        }
        DVector::from_vec(c)
    }

    /// `w_α ← w_α + Σ_k λ_k ∇_α𝒱_k`.
    fn add_volume_combination(&self, gv: &VertexGradients, lambda: &DVector<f64>, w: &mut [[f64; 3]]) {
        w.par_chunks_mut(BLOCK).enumerate().for_each(|(b, chunk)| {
            for (i, wv) in chunk.iter_mut().enumerate() {
                let v = b * BLOCK + i;
                for s in slots(gv, v) {
                    *wv = add(*wv, scale(gv.vectors[s], lambda[gv.quantities[s] as usize]));
                }
            }
        });
    }

    fn solve(gram: &DMatrix<f64>, rhs: DVector<f64>) -> Result<DVector<f64>, SimError> {
        let sol = match gram.clone().cholesky() {
            Some(ch) => ch.solve(&rhs),
            None => gram.clone().lu().solve(&rhs).ok_or(SimError::SingularVolumeGram)?,
        };
        if sol.iter().all(|v| v.is_finite()) { Ok(sol) } else { Err(SimError::SingularVolumeGram) }
    }

    /// The projector of every vertex at the positions of `geometry` (identity everywhere for
    /// [`Motion::Full`]).
    fn projectors(&self, geometry: &MeshGeometry<'_>) -> Vec<Projector> {
        let topo = self.mesh.topology();
        let (x, normals) = (geometry.positions(), geometry.triangle_normals());
        self.motion
            .par_iter()
            .enumerate()
            .map(|(v, m)| match *m {
                VertexMotion::Free => Projector::Identity,
                VertexMotion::Normal => {
                    let mut n = [0.0; 3];
                    for &t in topo.vertex_triangles(v as u32) {
                        n = add(n, normals[t as usize]);
                    }
                    Projector::Onto(normalize(n))
                }
                VertexMotion::AcrossLine(a, b) => Projector::Remove(normalize(sub(x[b as usize], x[a as usize]))),
            })
            .collect()
    }

    /// Applies the projectors to a vertex field and to the volume gradients.
    fn project_fields(&self, proj: &[Projector], w: &mut [[f64; 3]], gv: &mut VertexGradients) {
        if self.motion.iter().all(|m| *m == VertexMotion::Free) {
            return;
        }
        w.par_iter_mut().zip(proj.par_iter()).for_each(|(x, p)| *x = p.apply(*x));
        for (v, p) in proj.iter().enumerate() {
            if *p != Projector::Identity {
                for s in slots(gv, v) {
                    gv.vectors[s] = p.apply(gv.vectors[s]);
                }
            }
        }
    }

    /// `max_k |𝒱_k − 𝒱_k⁰| / 𝒱_k⁰`.
    pub fn volume_error(&self, volumes: &[f64]) -> f64 {
        volumes.iter().zip(&self.targets).map(|(v, t)| (v - t).abs() / t).fold(0.0, f64::max)
    }

    /// Newton's method on the volume constraints along the volume gradients:
    /// `x ← x + Σ_k λ_k ∇𝒱_k(x)`, `G_P(x) λ = 𝒱⁰ − 𝒱(x)`, until the relative error stops
    /// decreasing below 1e-12 (rounding level). Returns the final relative error.
    pub fn restore_volumes(&self, x: &mut [[f64; 3]]) -> Result<f64, SimError> {
        let mut previous = f64::INFINITY;
        for it in 0..30 {
            let geometry = MeshGeometry::at(self.mesh, x);
            let vols = geometry.cell_volumes();
            let err = self.volume_error(vols);
            if !err.is_finite() {
                return Err(SimError::NonFinite);
            }
            if err <= 1e-14 || (err <= 1e-12 && err >= 0.5 * previous) {
                return Ok(err);
            }
            if it >= 8 && err > 0.5 * previous {
                if err <= 1e-10 {
                    return Ok(err);
                }
                return Err(SimError::VolumeRestore { error: err, iterations: it });
            }
            previous = err;
            let mut gv = geometry.volume_gradients_about(VolumeOrigin::EachVertex);
            let proj = self.projectors(&geometry);
            self.project_fields(&proj, &mut [], &mut gv);
            let gram = self.gram(&gv);
            let rhs = DVector::from_iterator(self.num_cells(), self.targets.iter().zip(vols).map(|(t, v)| t - v));
            let lambda = Self::solve(&gram, rhs)?;
            drop(geometry);
            self.add_volume_combination(&gv, &lambda, x);
        }
        let err = self.volume_error(&self.volumes(x));
        if err <= 1e-10 { Ok(err) } else { Err(SimError::VolumeRestore { error: err, iterations: 30 }) }
    }

    /// Energy, volumes, pressures (projection `G_P P = b`) and projected forces at `x`.
    pub fn evaluate(&self, x: Vec<[f64; 3]>) -> Result<Eval, SimError> {
        if !x.iter().all(|p| p.iter().all(|c| c.is_finite())) {
            return Err(SimError::NonFinite);
        }
        let geometry = MeshGeometry::at(self.mesh, &x);
        let (energy, shell_energy, mut force) = self.energy_gradient(&geometry);
        let volumes = geometry.cell_volumes().to_vec();
        let mut grad_volume = geometry.volume_gradients_about(VolumeOrigin::EachVertex);
        let proj = self.projectors(&geometry);
        drop(geometry);
        self.project_fields(&proj, &mut force, &mut grad_volume);
        let gram = self.gram(&grad_volume);
        let b = self.project_coefficients(&grad_volume, &force);
        let p = Self::solve(&gram, b)?;
        self.add_volume_combination(&grad_volume, &(-&p), &mut force);
        Ok(Eval { x, energy, shell_energy, volumes, grad_volume, gram, pressures: p.iter().copied().collect(), force, proj })
    }

    /// Removes from `d` its components along the volume gradients at `eval`.
    fn project_tangent(&self, eval: &Eval, d: &mut [[f64; 3]]) -> Result<(), SimError> {
        d.par_iter_mut().zip(eval.proj.par_iter()).for_each(|(x, p)| *x = p.apply(*x));
        let c = self.project_coefficients(&eval.grad_volume, d);
        let mu = Self::solve(&eval.gram, c)?;
        self.add_volume_combination(&eval.grad_volume, &(-mu), d);
        Ok(())
    }

    /// `max_α |F_α| / (γ̄ h̄)`.
    pub fn residual(&self, eval: &Eval, mean_edge: f64) -> f64 {
        let m = eval.force.par_iter().map(|f| norm(*f)).reduce(|| 0.0, f64::max);
        m / (self.mean_tension * mean_edge.max(f64::MIN_POSITIVE))
    }

    /// Armijo backtracking along `d` from `cur`, each trial restored onto the constraints.
    /// Energy differences below the rounding level of `E` are treated as ties (accepted), so
    /// the descent can keep reducing the force below the precision floor of the energy.
    fn line_search(&self, cur: &Eval, d: &[[f64; 3]], t0: f64, max_move: f64) -> Result<Option<(Eval, f64)>, SimError> {
        let slope = dot_all(&cur.force, d);
        if !(slope < 0.0) {
            return Ok(None);
        }
        let dmax = d.par_iter().map(|v| norm(*v)).reduce(|| 0.0, f64::max);
        let mut t = t0.min(max_move / dmax.max(f64::MIN_POSITIVE));
        let noise = 1e-13 * cur.energy.abs();
        for _ in 0..40 {
            let mut x: Vec<[f64; 3]> = cur.x.par_iter().zip(d.par_iter()).map(|(p, q)| add(*p, scale(*q, t))).collect();
            let accepted = match self.restore_volumes(&mut x) {
                Ok(_) => {
                    let ev = self.evaluate(x)?;
                    if ev.energy <= cur.energy + 1e-4 * t * slope + noise {
                        return Ok(Some((ev, t)));
                    }
                    Some(ev.energy)
                }
                Err(SimError::VolumeRestore { .. }) | Err(SimError::NonFinite) => None,
                Err(e) => return Err(e),
            };
            t = match accepted {
                Some(e) => {
                    let curvature = e - cur.energy - slope * t;
                    let quad = if curvature > 0.0 { -slope * t * t / (2.0 * curvature) } else { 0.5 * t };
                    quad.clamp(0.1 * t, 0.5 * t)
                }
                None => 0.25 * t,
            };
        }
        Ok(None)
    }

    /// Descent from `x` for at most `max_iterations`, stopping once the residual is ≤ `goal`.
    fn descend(&self, mut x: Vec<[f64; 3]>, max_iterations: usize, goal: f64, descent: Descent) -> Result<DescentOutcome, SimError> {
        self.restore_volumes(&mut x)?;
        let h = MeshGeometry::at(self.mesh, &x).mean_edge_length();
        let max_move = 0.25 * h;
        let mut cur = self.evaluate(x)?;
        let mut residual = self.residual(&cur, h);
        let mut memory: VecDeque<(Vec<[f64; 3]>, Vec<[f64; 3]>, f64)> = VecDeque::new();
        let mut previous_direction: Option<Vec<[f64; 3]>> = None;
        let mut previous_force: Option<Vec<[f64; 3]>> = None;
        let mut previous_step = f64::NAN;
        let mut previous_slope = f64::NAN;
        let mut failures = 0;
        let mut iterations = 0;
        while iterations < max_iterations && residual > goal {
            let g = &cur.force;
            let mut d: Vec<[f64; 3]> = match descent {
                Descent::Lbfgs { .. } => lbfgs_direction(g, &memory),
                Descent::ConjugateGradient => match (&previous_direction, &previous_force) {
                    (Some(dp), Some(gp)) => {
                        // Polak–Ribière+: β = max(0, g·(g − g_prev) / |g_prev|²).
                        let gg = dot_all(gp, gp);
                        let beta = if gg > 0.0 { ((dot_all(g, g) - dot_all(g, gp)) / gg).max(0.0) } else { 0.0 };
                        g.par_iter().zip(dp.par_iter()).map(|(a, b)| sub(scale(*b, beta), *a)).collect()
                    }
                    _ => g.par_iter().map(|a| scale(*a, -1.0)).collect(),
                },
            };
            self.project_tangent(&cur, &mut d)?;
            let mut slope = dot_all(g, &d);
            if !(slope < 0.0) {
                memory.clear();
                d = g.par_iter().map(|a| scale(*a, -1.0)).collect();
                self.project_tangent(&cur, &mut d)?;
                slope = dot_all(g, &d);
            }
            let t0 = match descent {
                Descent::Lbfgs { .. } if !memory.is_empty() => 1.0,
                Descent::ConjugateGradient if previous_step.is_finite() => {
                    (previous_step * previous_slope / slope).clamp(1e-3 * previous_step, 10.0 * previous_step).max(f64::MIN_POSITIVE)
                }
                _ => f64::INFINITY, // capped by `max_move`
            };
            match self.line_search(&cur, &d, t0, max_move)? {
                Some((next, t)) => {
                    failures = 0;
                    let s = sub_all(&next.x, &cur.x);
                    let y = sub_all(&next.force, &cur.force);
                    let sy = dot_all(&s, &y);
                    match descent {
                        Descent::Lbfgs { memory: m } => {
                            if sy > 1e-12 * dot_all(&s, &s).sqrt() * dot_all(&y, &y).sqrt() {
                                memory.push_back((s, y, 1.0 / sy));
                                while memory.len() > m.max(1) {
                                    memory.pop_front();
                                }
                            }
                        }
                        Descent::ConjugateGradient => {}
                    }
                    previous_step = t;
                    previous_slope = slope;
                    previous_direction = Some(d);
                    previous_force = Some(std::mem::replace(&mut cur, next).force);
                    residual = self.residual(&cur, h);
                    iterations += 1;
                }
                None => {
                    failures += 1;
                    memory.clear();
                    previous_direction = None;
                    previous_force = None;
                    previous_step = f64::NAN;
                    if failures >= 2 {
                        break; // the precision floor: no descent step can be found
                    }
                }
            }
        }
        Ok(DescentOutcome { x: cur.x, iterations, residual })
    }
}

/// The entries of vertex `v` in the vertex-major volume gradients.
fn slots(gv: &VertexGradients, v: usize) -> std::ops::Range<usize> {
    gv.offsets[v] as usize..gv.offsets[v + 1] as usize
}

/// The L-BFGS two-loop recursion: `d = −H g` with `H₀ = (s·y)/(y·y)` of the newest pair.
fn lbfgs_direction(g: &[[f64; 3]], memory: &VecDeque<(Vec<[f64; 3]>, Vec<[f64; 3]>, f64)>) -> Vec<[f64; 3]> {
    let mut q = g.to_vec();
    let mut alphas = Vec::with_capacity(memory.len());
    for (s, y, rho) in memory.iter().rev() {
        let a = rho * dot_all(s, &q);
        axpy_all(&mut q, -a, y);
        alphas.push(a);
    }
    if let Some((s, y, _)) = memory.back() {
        let gamma = dot_all(s, y) / dot_all(y, y);
        q.par_iter_mut().for_each(|v| *v = scale(*v, gamma));
    }
    for ((s, y, rho), a) in memory.iter().zip(alphas.iter().rev()) {
        let b = rho * dot_all(y, &q);
        axpy_all(&mut q, a - b, s);
    }
    q.par_iter_mut().for_each(|v| *v = scale(*v, -1.0));
    q
}

/// `Σ_α a_α · b_α`, summed in fixed blocks (thread-count independent).
pub(crate) fn dot_all(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    a.par_chunks(BLOCK)
        .zip(b.par_chunks(BLOCK))
        .map(|(x, y)| x.iter().zip(y).map(|(p, q)| dot(*p, *q)).sum::<f64>())
        .collect::<Vec<f64>>()
        .iter()
        .sum()
}

fn sub_all(a: &[[f64; 3]], b: &[[f64; 3]]) -> Vec<[f64; 3]> {
    a.par_iter().zip(b.par_iter()).map(|(p, q)| sub(*p, *q)).collect()
}

fn axpy_all(y: &mut [[f64; 3]], a: f64, x: &[[f64; 3]]) {
    y.par_iter_mut().zip(x.par_iter()).for_each(|(p, q)| *p = add(*p, scale(*q, a)));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::builders::Doublet;

    /// The energy gradient and the volume gradients against central finite differences.
    #[test]
    fn gradients_match_finite_differences() {
        let mesh = Doublet::symmetric(1.0, 0.4).mesh(10);
        let t: Tensions = BTreeMap::from([([0, 1], 1.0), ([0, 2], 1.3), ([1, 2], 0.7)]);
        let v: Volumes = BTreeMap::from([(1, 1.0), (2, 1.0)]);
        let p = Problem::new(&mesh, &t, &v, None, Motion::Full).expect("problem");
        let x = mesh.vertices().to_vec();
        let geometry = MeshGeometry::at(&mesh, &x);
        let (_, _, ge) = p.energy_gradient(&geometry);
        let gv = geometry.volume_gradients_about(VolumeOrigin::EachVertex);
        let h = 1e-6;
        for vtx in [0usize, 3, 17, x.len() - 1] {
            for d in 0..3 {
                let mut xp = x.clone();
                let mut xm = x.clone();
                xp[vtx][d] += h;
                xm[vtx][d] -= h;
                let (ep, _, _) = p.energy_gradient(&MeshGeometry::at(&mesh, &xp));
                let (em, _, _) = p.energy_gradient(&MeshGeometry::at(&mesh, &xm));
                assert!(((ep - em) / (2.0 * h) - ge[vtx][d]).abs() < 1e-6, "energy, vertex {vtx} axis {d}");
                let (vp, vm) = (p.volumes(&xp), p.volumes(&xm));
                for (slot, &cell) in gv.quantities[slots(&gv, vtx)].iter().enumerate() {
                    let fd = (vp[cell as usize] - vm[cell as usize]) / (2.0 * h);
                    assert!((fd - gv.vectors[gv.offsets[vtx] as usize + slot][d]).abs() < 1e-6, "volume, vertex {vtx}");
                }
            }
        }
    }

    /// Restored volumes hit their targets; projected forces are orthogonal to the (projected)
    /// volume gradients, as the pressure projection requires.
    #[test]
    fn volume_restoration_and_force_orthogonality() {
        let mesh = Doublet::symmetric(1.0, 0.4).mesh(16);
        let t: Tensions = BTreeMap::from([([0, 1], 1.0), ([0, 2], 1.0), ([1, 2], 1.0)]);
        let v: Volumes = BTreeMap::from([(1, 2.0), (2, 1.5)]);
        for motion in [Motion::Full, Motion::Normal] {
            let p = Problem::new(&mesh, &t, &v, None, motion).expect("problem");
            let mut x = mesh.vertices().to_vec();
            let err = p.restore_volumes(&mut x).expect("restores");
            assert!(err <= 1e-12, "{err}");
            let e = p.evaluate(x).expect("evaluates");
            let c = p.project_coefficients(&e.grad_volume, &e.force);
            let scale = dot_all(&e.force, &e.force).sqrt();
            assert!(c.iter().all(|ck| ck.abs() < 1e-10 * scale.max(1.0)), "{c:?}");
        }
    }
}
