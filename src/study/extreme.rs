//! The named suite of stiff and extreme cases: every tension method (six) and
//! pressure method (two) run on scenes chosen to break them — tension ratios 1:10 and 1:20, a
//! cell 50× smaller than its neighbour, a near-flat interface, contact angles near 0° and 180°,
//! a doublet's single triple line, cells cut by the image border, anisotropic voxels and noisy
//! segmentations — each against an independently known truth, reporting per method what it
//! returns (values or an explicit refusal), its error, relative residual, condition number, rank
//! and warnings, and a verdict: no crash, no NaN, no silent garbage.
//!
//! **Truth.** Every scene is an exact equilibrium doublet built from its tensions
//! ([`Doublet::from_tensions`]): cells 1 and 2 in the medium 0, tensions `γ_01, γ_02, γ_12`,
//! region angles from the Neumann triangle (Lami, SN eq. 24), spherical caps, pressures
//! `p_k = 2 γ_0k / R_k` (exterior 0). For the symmetric doublet (`γ_01 = γ_02 = 1`) force balance
//! along the axis at the junction gives the Young–Dupré relation
//! `γ_12 = 2 γ_01 cos(ψ/2)`, `ψ = θ_0` the medium's contact angle (the external angle between
//! the two cells' surfaces): `ψ → 180°` as `γ_12 → 0` (a sphere split by a flat wall),
//! `ψ → 0°` as `γ_12 → 2` (two spheres barely touching); the cells' angles are
//! `θ_1 = θ_2 = π − ψ/2`. Ratio 1:10 (`γ_12 = 0.1`) is `ψ = 174.27°`, 1:20 is `ψ = 177.13°`.
//!
//! **Sources.** Each case runs on (a) the analytic mesh ([`Doublet::mesh`]) where the scene has
//! one, with the extrapolated angle estimator (second order, the right choice on smooth
//! meshes), and (b) the meshes of its label image (rasterised from [`Doublet::region`]: a voxel takes
//! the label of its centre) by the Delaunay-watershed mesher and, with the `cgal` feature and
//! when requested, CGAL Mesh_3. Image variants: anisotropic spacing (`LabelImage.spacing`), a
//! scene shifted partly out of the box (cells cut by the border), one cell's mask eroded or
//! dilated by 1–2 voxels (over- and under-segmented membranes), boundary voxels flipped at random
//! (seeded). Image meshes use the default (first-ring) angle estimator.
//!
//! **Metrics.** Tensions and truth are both normalised to arithmetic mean 1 over the truth's
//! interfaces (Lami-log's geometric gauge included); the tension error is the largest absolute
//! difference, i.e. relative to the mean tension (meaningful also for a tension near 0).
//! Pressures are compared after scaling the truth by the estimate's mean tension (the gauge):
//! error = `max |p̂ − k p| / max |k p|`. Relative residual: `‖W r‖/‖γ̂‖` for the linear angle
//! methods, `‖W r‖` (log units) for Lami-log, `‖K γ̂‖/(‖K‖_F ‖γ̂‖)` for variational YD with
//! `K = G_Γ − B_P G_P⁺ B_Γ` (SN eq. 35).
//!
//! **Verdicts** (per method): `accurate` (error ≤ [`TENSION_TOLERANCE`]); `refused` (the method
//! returned an explicit error); `explained` (a larger error, but the condition number times the
//! measured angle error accounts for it — `error ≤ 3 · cond · δθ + 0.02`, `δθ` the largest
//! junction-angle error in radians; the tension system's relative perturbation is about `δθ`
//! for Young–Dupré-type coefficients — or a warning flags ill-conditioning, rank deficiency, a
//! refused junction, an undetermined tension, a negative tension or inconsistent angles — or the
//! relative residual exceeds [`RESIDUAL_FLAG`], i.e. the equations themselves say the data are
//! inconsistent); `silent` (a large error nothing flags: silent garbage); `non-finite` (a NaN or ∞ anywhere in its output); `crashed`
//! (a panic, caught). The variational method does not use junction angles; only its warnings can
//! explain its errors.

use std::f64::consts::PI;
use std::panic::{AssertUnwindSafe, catch_unwind};

use serde::{Deserialize, Serialize};

use crate::geometry::{AngleEstimator, MeshGeometry};
use crate::image::LabelImage;
use crate::image::phantoms::rasterise;
use crate::inference::LabelledValues;
use crate::inference::{
    InferenceReport, InferenceRequest, JunctionData, PressureMethod, TensionMethod, TensionOptions, TensionResult,
    TripleJunction, adapter, infer, infer_tensions,
};
use crate::mesh::builders::Doublet;
use crate::core::Label;
use crate::mesh::{MeshCounts, MultiMaterialMesh};
use crate::mesher::{Mesher, MesherKind, dw::DwOptions, mesh_image};
use crate::core::rng::SplitMix64;

mod cases;

pub use cases::case_names;
use cases::{Spec, Variant, specs};

/// Largest tension error (relative to the mean tension) still called accurate.
pub const TENSION_TOLERANCE: f64 = 0.1;

/// A relative residual above this says the method's equations are far from satisfied (the
/// data are inconsistent), which flags its result.
pub const RESIDUAL_FLAG: f64 = 0.02;

/// Options of [`run_extreme_suite`].
#[derive(Debug, Clone)]
pub struct ExtremeOptions {
    /// Radius of the larger cell, in voxels of the finest axis (the scale of every image).
    pub radius_voxels: f64,
    /// Segments around the junction circle of the analytic meshes.
    pub analytic_segments: usize,
    /// The Delaunay-watershed mesher's options (always run).
    pub dw: DwOptions,
    /// CGAL Mesh_3 as a second mesher on every image, when `Some`.
    #[cfg(feature = "cgal")]
    pub cgal: Option<crate::mesher::cgal::CgalParams>,
    /// Only the CI subset of cases (see [`case_names`]).
    pub quick: bool,
    /// Seed of the random boundary flips.
    pub seed: u64,
}

impl ExtremeOptions {
    /// The CI subset: cells of radius 16 voxels (boxes ≤ 70³), DW only, 64 junction segments.
    pub fn quick() -> Self {
        Self {
            radius_voxels: 16.0,
            analytic_segments: 64,
            dw: DwOptions::default(),
            #[cfg(feature = "cgal")]
            cgal: None,
            quick: true,
            seed: 9,
        }
    }
    /// The full suite: cells of radius 28 voxels (boxes ≤ 121 × 65 × 65), 96 segments, and CGAL
    /// with its defaults when the feature is on.
    pub fn full() -> Self {
        Self {
            radius_voxels: 28.0,
            analytic_segments: 96,
            dw: DwOptions::default(),
            #[cfg(feature = "cgal")]
            cgal: Some(crate::mesher::cgal::CgalParams::default()),
            quick: false,
            seed: 9,
        }
    }
}

impl Default for ExtremeOptions {
    fn default() -> Self {
        Self::full()
    }
}

/// The known truth of a case (tensions at mean 1).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CaseTruth {
    /// `"0-1"`, `"0-2"`, `"1-2"` → γ, arithmetic mean 1.
    pub tensions: LabelledValues,
    /// `"1"`, `"2"` → pressure in the gauge of `tensions`, per length unit of the image.
    pub pressures: LabelledValues,
    /// Region angles `(θ_0, θ_1, θ_2)` at the junction circle, degrees.
    pub angles_deg: [f64; 3],
    /// Volumes `(V_1, V_2)` of the continuous shape, physical units (before any cut or noise).
    pub volumes: [f64; 2],
    /// Length `2πr` of the junction circle.
    pub junction_length: f64,
    /// How the truth follows from the construction.
    pub relation: String,
}

/// What a mesh source produced (absent when meshing failed): counts of [`MeshCounts`] and the
/// validation verdict, the fields of the suite's report.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MeshSummary {
    /// The mesh's sizes (flattened into this object in JSON).
    #[serde(flatten)]
    pub counts: MeshCounts,
    /// Whether `MultiMaterialMesh::validate` passes.
    pub valid: bool,
}

/// One pressure solve from one tension method.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PressureOutcome {
    /// `"laplace"` or `"variational"`.
    pub method: String,
    /// Pressures as returned, cell label → pressure (the tension method's gauge).
    pub values: LabelledValues,
    /// `max |p̂ − k p| / max |k p|` (see the module documentation); `None` when a cell is
    /// undetermined or the solve was refused.
    pub error: Option<f64>,
    /// Condition number of the pressure system, when the solve ran.
    pub condition_number: Option<f64>,
    /// Numerical rank of the pressure system, when the solve ran.
    pub rank: Option<usize>,
    /// The explicit error, if the solve refused.
    pub refusal: Option<String>,
    /// The solver's and the pipeline's warnings.
    pub warnings: Vec<String>,
    /// Every returned pressure and metric is finite.
    pub finite: bool,
}

/// Verdict on one method in one run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// Tension error ≤ [`TENSION_TOLERANCE`].
    Accurate,
    /// The method returned an explicit error.
    Refused,
    /// A larger error that the condition number times the angle error, a warning or a large
    /// relative residual accounts for.
    Explained,
    /// A large error nothing flags: silent garbage.
    Silent,
    /// A NaN or ∞ somewhere in the method's output.
    NonFinite,
    /// The method panicked (the panic was caught).
    Crashed,
}

impl Verdict {
    /// The verdict as printed in the report: lower case when sound, upper case (`SILENT`,
    /// `NON-FINITE`, `CRASHED`) when not.
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Accurate => "accurate",
            Verdict::Refused => "refused",
            Verdict::Explained => "explained",
            Verdict::Silent => "SILENT",
            Verdict::NonFinite => "NON-FINITE",
            Verdict::Crashed => "CRASHED",
        }
    }
    /// Whether the outcome is acceptable under "no crash, no NaN, no silent garbage".
    pub fn is_sound(self) -> bool {
        matches!(self, Verdict::Accurate | Verdict::Refused | Verdict::Explained)
    }
}

/// One tension method (with both pressure methods after it) on one mesh.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MethodOutcome {
    /// `yd`, `pyd`, `lami`, `ilami`, `loglami`, `variational`.
    pub method: String,
    /// Tensions as returned (the method's own gauge).
    pub values: LabelledValues,
    /// Standard error of each tension, same keys as `values`; `null` where not estimable.
    pub std_errors: LabelledValues<Option<f64>>,
    /// Largest `|γ̂ − γ|` after both are normalised to mean 1; `None` if refused or a truth
    /// interface is undetermined.
    pub error: Option<f64>,
    /// Relative residual of the tension system (see the module documentation for each method's
    /// definition).
    pub relative_residual: Option<f64>,
    /// Condition number of the tension system.
    pub condition_number: Option<f64>,
    /// Numerical rank of the tension system.
    pub rank: Option<usize>,
    /// Number of unknown tensions.
    pub unknowns: Option<usize>,
    /// Number of equations (rows) of the tension system.
    pub equations: Option<usize>,
    /// Junctions the method left out, as `"i-j-k"`.
    pub refused_junctions: Vec<String>,
    /// Interfaces (`"a-b"`) whose tension the system does not determine.
    pub undetermined: Vec<String>,
    /// The explicit error when the method refused, or the panic message.
    pub refusal: Option<String>,
    /// The method's and the pipeline's warnings.
    pub warnings: Vec<String>,
    /// Both pressure methods (Laplace, variational) run after this tension method.
    pub pressures: Vec<PressureOutcome>,
    /// Why a large error is `explained` (or what is missing for a `silent` one).
    pub explanation: Option<String>,
    /// Every number of this method's output (tensions, errors, residual, condition, pressures)
    /// is finite.
    pub finite: bool,
    /// The verdict on this method (see the module documentation).
    pub verdict: Verdict,
}

/// One mesh source of a case: the analytic mesh or one mesher on the case's image.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SourceRun {
    /// e.g. `analytic mesh (64 segments)` or `dw on 54×30×30 voxels, spacing (z,y,x) [2, 1, 1]`.
    pub source: String,
    /// Counts and validity of the mesh; `None` when meshing failed.
    pub mesh: Option<MeshSummary>,
    /// The mesher's error or panic, when no mesh came out.
    pub failure: Option<String>,
    /// Mesher and geometry warnings.
    pub warnings: Vec<String>,
    /// Measured mean region angles `(θ_0, θ_1, θ_2)` of the 0-1-2 line (the longest if several).
    pub measured_angles_deg: Option<[f64; 3]>,
    /// Largest `|θ̂ − θ|`, degrees.
    pub angle_error_deg: Option<f64>,
    /// Length of that line over the truth's `2πr` (a line off the true junction shows here).
    pub junction_length_ratio: Option<f64>,
    /// Each tension method run on this mesh.
    pub methods: Vec<MethodOutcome>,
    /// Wall time of the run (meshing and every method), seconds.
    pub seconds: f64,
}

/// One named case.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CaseReport {
    /// Short identifier of the case, e.g. `ratio-1-10`.
    pub name: String,
    /// What the case stresses, in one sentence.
    pub description: String,
    /// The truth every run is compared against.
    pub truth: CaseTruth,
    /// One run per mesh source (analytic mesh, each mesher on the image).
    pub runs: Vec<SourceRun>,
    /// No crash, no NaN, no silent garbage in any run.
    pub sound: bool,
    /// The case's verdict as printed: the runs grouped by verdict, or `FAIL: ...` when the scene
    /// could not be built.
    pub verdict: String,
}

/// The whole suite.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ExtremeReport {
    /// Whether the quick suite ran ([`ExtremeOptions::quick`]).
    pub quick: bool,
    /// Cell radius in voxels of the case images ([`ExtremeOptions::radius_voxels`]).
    pub radius_voxels: f64,
    /// Segments around the axis of the analytic meshes ([`ExtremeOptions::analytic_segments`]).
    pub analytic_segments: usize,
    /// Names of the meshers run on the images (`dw`, and `cgal` when requested).
    pub meshers: Vec<String>,
    /// The `accurate` threshold used ([`TENSION_TOLERANCE`]).
    pub tension_tolerance: f64,
    /// One report per named case.
    pub cases: Vec<CaseReport>,
    /// Every case sound.
    pub sound: bool,
    /// Wall time of the whole suite, seconds.
    pub seconds: f64,
}

/// Truth of a doublet scene (tensions normalised to mean 1, pressures in that gauge).
fn truth_of(d: &Doublet, gammas: [f64; 3]) -> CaseTruth {
    let mean = gammas.iter().sum::<f64>() / 3.0;
    let g = gammas.map(|x| x / mean);
    let (r1, r2, _) = d.radii();
    let (t0, t1, t2) = d.angles();
    let (v1, v2) = d.volumes();
    CaseTruth {
        tensions: LabelledValues(vec![("0-1".into(), g[0]), ("0-2".into(), g[1]), ("1-2".into(), g[2])]),
        pressures: LabelledValues(vec![("1".into(), 2.0 * g[0] / r1), ("2".into(), 2.0 * g[1] / r2)]),
        angles_deg: [t0.to_degrees(), t1.to_degrees(), t2.to_degrees()],
        volumes: [v1, v2],
        junction_length: 2.0 * PI * d.r,
        relation: format!(
            "equilibrium doublet from the Neumann triangle of (γ_01, γ_02, γ_12) = ({:.4}, {:.4}, {:.4}) \
             (θ_k = π − the triangle's angle opposite γ_ij); p_k = 2γ_0k/R_k with R = ({:.3}, {:.3}); \
             symmetric case: γ_12 = 2γ_01 cos(θ_0/2)",
            g[0], g[1], g[2], r1, r2
        ),
    }
}

/// Rasterises `d` (scaled to the image) into a box with `spacing`, applying `variant`.
fn scene_image(d: &Doublet, spacing: [f64; 3], variant: Variant, seed: u64) -> Result<LabelImage, String> {
    let ([x0, x1], radial) = d.extent();
    let margin = 3.0;
    let cut = match variant {
        Variant::BorderCut(f) => f * x1,
        _ => 0.0,
    };
    // Physical extents along x (axis) and y, z (radial), with margins in voxels of each axis.
    let count = |len: f64, s: f64| ((len / s).ceil() as usize) + 1 + 2 * margin as usize;
    let nx = count(x1 - cut - x0, spacing[2]) - if cut > 0.0 { margin as usize } else { 0 };
    let ny = count(2.0 * radial, spacing[1]);
    let nz = count(2.0 * radial, spacing[0]);
    let shape = [nz, ny, nx];
    // Doublet coordinates of voxel centre p: x from the first voxel centre, y, z about the box centre.
    let x_start = x0 - margin * spacing[2];
    let (cy, cz) = ((ny - 1) as f64 * spacing[1] / 2.0, (nz - 1) as f64 * spacing[0] / 2.0);
    let image =
        rasterise(shape, spacing, |p| d.region([p[0] + x_start, p[1] - cy, p[2] - cz])).map_err(|e| e.to_string())?;
    let image = match variant {
        Variant::Dilate { label, voxels } => (0..voxels).fold(image, |im, _| dilate(&im, label)),
        Variant::Erode { label, voxels } => (0..voxels).fold(image, |im, _| erode(&im, label)),
        Variant::Flip(p) => flip_boundary(&image, p, seed),
        _ => image,
    };
    LabelImage::new(image.labels.to_vec(), image.shape, image.spacing).map_err(|e| e.to_string())
}

/// The 6-neighbours of voxel `v` (fixed order −z, +z, −y, +y, −x, +x) inside the image.
fn neighbours(image: &LabelImage, v: usize) -> impl Iterator<Item = usize> + '_ {
    let [i, j, k] = image.voxel(v);
    let [nz, ny, nx] = image.shape;
    let cand = [
        (i > 0).then(|| image.index(i - 1, j, k)),
        (i + 1 < nz).then(|| image.index(i + 1, j, k)),
        (j > 0).then(|| image.index(i, j - 1, k)),
        (j + 1 < ny).then(|| image.index(i, j + 1, k)),
        (k > 0).then(|| image.index(i, j, k - 1)),
        (k + 1 < nx).then(|| image.index(i, j, k + 1)),
    ];
    cand.into_iter().flatten()
}

fn dilate(image: &LabelImage, label: Label) -> LabelImage {
    let mut out = image.labels.to_vec();
    for v in 0..image.len() {
        if image.label(v) != label && neighbours(image, v).any(|n| image.label(n) == label) {
            out[v] = label;
        }
    }
    image.relabelled(out)
}

fn erode(image: &LabelImage, label: Label) -> LabelImage {
    let mut out = image.labels.to_vec();
    for v in 0..image.len() {
        if image.label(v) != label {
            continue;
        }
        // Commonest differing neighbour label; ties to the smaller label.
        let mut counts: Vec<(Label, usize)> = Vec::new();
        for n in neighbours(image, v) {
            let l = image.label(n);
            if l == label {
                continue;
            }
            match counts.iter_mut().find(|c| c.0 == l) {
                Some(c) => c.1 += 1,
                None => counts.push((l, 1)),
            }
        }
        if let Some(&(l, _)) = counts.iter().max_by(|a, b| a.1.cmp(&b.1).then(b.0.cmp(&a.0))) {
            out[v] = l;
        }
    }
    image.relabelled(out)
}

fn flip_boundary(image: &LabelImage, p: f64, seed: u64) -> LabelImage {
    let mut rng = SplitMix64::new(seed);
    let mut out = image.labels.to_vec();
    for v in 0..image.len() {
        let differing: Vec<Label> =
            neighbours(image, v).map(|n| image.label(n)).filter(|&l| l != image.label(v)).collect();
        if differing.is_empty() {
            continue;
        }
        // Two draws per boundary voxel in scan order: the same seed gives the same image.
        let (u, pick) = (rng.uniform(), rng.next_u64());
        if u < p {
            out[v] = differing[(pick % differing.len() as u64) as usize];
        }
    }
    image.relabelled(out)
}

fn panic_message(e: Box<dyn std::any::Any + Send>) -> String {
    e.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| e.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "panic".into())
}

fn all_finite<'a>(values: impl IntoIterator<Item = &'a f64>) -> bool {
    values.into_iter().all(|v| v.is_finite())
}

/// Warnings that flag a result as unreliable (as opposed to informational ones such as "no
/// standard errors").
fn is_flagging(w: &str) -> bool {
    ["ill-conditioned", "rank-deficient", "refused", "undetermined", "inconsistent", "left out", "singular", "negative", "unreliable"]
        .iter()
        .any(|k| w.contains(k))
}

/// `‖K‖_F` of the variational operator `K = G_Γ − B_P G_P⁺ B_Γ` (SN eq. 35), for its relative
/// residual.
fn variational_operator_norm(geometry: &MeshGeometry<'_>) -> f64 {
    let g = adapter::gram_blocks(geometry);
    let to_na = |m: &faer::sparse::SparseColMat<usize, f64>| {
        let m = m.to_dense();
        nalgebra::DMatrix::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)])
    };
    let (gg, bp, gp) = (to_na(&g.g_gamma), to_na(&g.b_p), to_na(&g.g_p));
    let pinv = gp.clone().pseudo_inverse(1e-12 * gp.norm().max(f64::MIN_POSITIVE)).unwrap_or_else(|_| gp.clone() * 0.0);
    (gg - &bp * pinv * bp.transpose()).norm()
}

/// Tensions normalised to mean 1 over the truth's interfaces, or `None` if one is missing.
fn normalised_on(values: &LabelledValues, keys: &[&str]) -> Option<Vec<f64>> {
    let v: Option<Vec<f64>> = keys.iter().map(|k| values.get(k)).collect();
    let v = v?;
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    (mean.is_finite() && mean != 0.0).then(|| v.iter().map(|x| x / mean).collect())
}

fn tension_result(report: &InferenceReport) -> Option<&TensionResult> {
    report.tensions.as_ref()?.first()
}

fn empty_outcome(method: TensionMethod) -> MethodOutcome {
    MethodOutcome {
        method: method.name().into(),
        values: LabelledValues::default(),
        std_errors: LabelledValues::default(),
        error: None,
        relative_residual: None,
        condition_number: None,
        rank: None,
        unknowns: None,
        equations: None,
        refused_junctions: Vec::new(),
        undetermined: Vec::new(),
        refusal: None,
        warnings: Vec::new(),
        pressures: Vec::new(),
        explanation: None,
        finite: true,
        verdict: Verdict::Accurate,
    }
}

/// Copies a tension result's values and diagnostics; `k_norm` (variational only) gives `‖K‖_F`.
fn fill_tensions(out: &mut MethodOutcome, t: &TensionResult, k_norm: Option<&dyn Fn() -> f64>) {
    out.values = t.values.clone();
    out.std_errors = t.std_errors.clone();
    out.condition_number = t.condition_number;
    out.rank = Some(t.rank);
    out.unknowns = Some(t.unknowns);
    out.equations = Some(t.equations);
    out.refused_junctions = t.refused_junctions.clone();
    out.undetermined = t.undetermined.clone();
    let norm = t.values.iter().map(|(_, v)| v * v).sum::<f64>().sqrt();
    // Dividing by a zero norm would put a NaN of the suite's own making into the report.
    let relative = |scale: f64| (scale > 0.0).then(|| t.residual / scale);
    out.relative_residual = match (t.method, k_norm) {
        (TensionMethod::LamiLog, _) => Some(t.residual),
        (_, Some(k)) => relative(k() * norm),
        _ => relative(norm),
    };
}

/// The finiteness check and the verdict (see the module documentation).
fn finish(out: &mut MethodOutcome, method: TensionMethod, angle_error_rad: Option<f64>) {
    out.finite = all_finite(out.values.0.iter().map(|x| &x.1))
        && all_finite(out.std_errors.estimable().map(|x| x.1).collect::<Vec<_>>().iter())
        && out.error.is_none_or(f64::is_finite)
        && out.relative_residual.is_none_or(f64::is_finite)
        && out.condition_number.is_none_or(f64::is_finite)
        && out.pressures.iter().all(|p| p.finite);
    out.verdict = if !out.finite {
        Verdict::NonFinite
    } else {
        match out.error {
            Some(e) if e <= TENSION_TOLERANCE => Verdict::Accurate,
            error => {
                let mut reasons = Vec::new();
                if let Some(w) = out.warnings.iter().find(|w| is_flagging(w)) {
                    reasons.push(format!("warning: {w}"));
                }
                if let Some(r) = out.relative_residual.filter(|&r| r > RESIDUAL_FLAG) {
                    reasons
                        .push(format!("relative residual {r:.3} > {RESIDUAL_FLAG}: the equations are not satisfied"));
                }
                if let (Some(e), Some(c), Some(da)) = (error, out.condition_number, angle_error_rad) {
                    if method != TensionMethod::Variational && e <= 3.0 * c * da + 0.02 {
                        reasons.push(format!(
                            "condition {c:.3} × angle error {:.2}° allows {:.3} ≥ error {e:.3}: the mesh's angles, not the solve",
                            da.to_degrees(),
                            3.0 * c * da + 0.02
                        ));
                    }
                }
                if error.is_none() {
                    reasons.push("a truth interface is undetermined".into());
                }
                if reasons.is_empty() {
                    out.explanation = Some(match (error, out.condition_number, angle_error_rad) {
                        (Some(e), c, da) => format!(
                            "error {e:.3} with condition {} and angle error {} and no flagging warning",
                            fmt_opt(c),
                            da.map_or("—".into(), |d| format!("{:.2}°", d.to_degrees()))
                        ),
                        _ => "unexplained".into(),
                    });
                    Verdict::Silent
                } else {
                    out.explanation = Some(reasons.join("; "));
                    Verdict::Explained
                }
            }
        }
    };
}

/// Runs one tension method and both pressure methods after it.
fn run_method(
    geometry: &MeshGeometry<'_>,
    method: TensionMethod,
    truth: &CaseTruth,
    estimator: AngleEstimator,
    angle_error_rad: Option<f64>,
    k_norm: &dyn Fn() -> f64,
) -> MethodOutcome {
    let keys: Vec<&str> = truth.tensions.iter().map(|(k, _)| k).collect();
    let truth_t: Vec<f64> = truth.tensions.iter().map(|(_, v)| v).collect();
    let request = |pressure: Option<PressureMethod>| InferenceRequest {
        tensions: vec![method],
        pressure,
        stress: false,
        angle_estimator: estimator,
        ..InferenceRequest::default()
    };
    let mut out = empty_outcome(method);
    let tensions = catch_unwind(AssertUnwindSafe(|| infer(geometry, &request(None))));
    let report = match tensions {
        Err(e) => {
            out.refusal = Some(format!("panic: {}", panic_message(e)));
            out.verdict = Verdict::Crashed;
            return out;
        }
        Ok(Err(e)) => {
            out.refusal = Some(e.to_string());
            out.verdict = Verdict::Refused;
            return out;
        }
        Ok(Ok((report, _))) => report,
    };
    out.warnings = report.warnings.iter().map(ToString::to_string).collect();
    let Some(t) = tension_result(&report) else {
        out.refusal = Some("no tension result in the report".into());
        out.verdict = Verdict::Refused;
        return out;
    };
    fill_tensions(&mut out, t, (method == TensionMethod::Variational).then_some(k_norm));
    let estimate = normalised_on(&t.values, &keys);
    out.error = estimate.as_ref().map(|e| e.iter().zip(&truth_t).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max));
    let gauge = keys
        .iter()
        .map(|k| t.values.get(k))
        .collect::<Option<Vec<f64>>>()
        .map(|v| v.iter().sum::<f64>() / v.len() as f64);

    for pm in [PressureMethod::Laplace, PressureMethod::Variational] {
        let name = if pm == PressureMethod::Laplace { "laplace" } else { "variational" };
        let mut po = PressureOutcome {
            method: name.into(),
            values: LabelledValues::default(),
            error: None,
            condition_number: None,
            rank: None,
            refusal: None,
            warnings: Vec::new(),
            finite: true,
        };
        match catch_unwind(AssertUnwindSafe(|| infer(geometry, &request(Some(pm))))) {
            Err(e) => {
                po.refusal = Some(format!("panic: {}", panic_message(e)));
                out.verdict = Verdict::Crashed;
            }
            Ok(Err(e)) => po.refusal = Some(e.to_string()),
            Ok(Ok((r, _))) => match r.pressures {
                None => po.refusal = Some(format!("no pressures: {}", r.warnings.iter().map(ToString::to_string).collect::<Vec<_>>().join("; "))),
                Some(p) => {
                    po.values = p.values.clone();
                    po.condition_number = p.condition_number;
                    po.rank = Some(p.rank);
                    po.warnings = p.warnings.iter().map(ToString::to_string).collect();
                    po.finite = all_finite(p.values.0.iter().map(|x| &x.1))
                        && all_finite(p.std_errors.estimable().map(|x| x.1).collect::<Vec<_>>().iter())
                        && p.residual.is_finite()
                        && p.condition_number.is_none_or(f64::is_finite);
                    if let Some(k) = gauge {
                        let pairs: Option<Vec<(f64, f64)>> =
                            truth.pressures.iter().map(|(c, v)| p.values.get(c).map(|e| (e, k * v))).collect();
                        po.error = pairs.and_then(|pairs| {
                            let scale = pairs.iter().map(|x| x.1.abs()).fold(0.0, f64::max);
                            (scale > 0.0).then(|| pairs.iter().map(|(e, t)| (e - t).abs()).fold(0.0, f64::max) / scale)
                        });
                    }
                    po.finite &= po.error.is_none_or(f64::is_finite);
                }
            },
        }
        out.pressures.push(po);
    }

    if out.verdict != Verdict::Crashed {
        finish(&mut out, method, angle_error_rad);
    }
    out
}

/// Inference on one mesh: measured angles against the truth, every method.
fn evaluate_mesh(mesh: &MultiMaterialMesh, truth: &CaseTruth, estimator: AngleEstimator, run: &mut SourceRun) {
    run.mesh = Some(MeshSummary { counts: MeshCounts::of(mesh), valid: mesh.validate().is_valid() });
    let geometry = MeshGeometry::new(mesh);
    let (data, w) = adapter::junction_data(&geometry, estimator);
    run.warnings.extend(w.iter().map(ToString::to_string));
    let line = data
        .triple_junctions
        .iter()
        .filter(|j| {
            let mut m = j.materials;
            m.sort_unstable();
            m == [0, 1, 2]
        })
        .max_by(|a, b| a.length.total_cmp(&b.length));
    if let Some(j) = line {
        let mut angles = [0.0; 3];
        for (m, a) in j.materials.iter().zip(j.angles) {
            angles[*m as usize] = a.to_degrees();
        }
        run.angle_error_deg = Some((0..3).map(|k| (angles[k] - truth.angles_deg[k]).abs()).fold(0.0, f64::max));
        run.measured_angles_deg = Some(angles);
        run.junction_length_ratio = Some(j.length / truth.junction_length);
    }
    let angle_error_rad = run.angle_error_deg.map(f64::to_radians);
    let k_norm = std::cell::OnceCell::new();
    let k_norm_fn = || *k_norm.get_or_init(|| variational_operator_norm(&geometry));
    for method in TensionMethod::ALL {
        run.methods.push(run_method(&geometry, method, truth, estimator, angle_error_rad, &k_norm_fn));
    }
}

/// The five angle methods on the truth's exact junction angles (unit length): what each method
/// does with perfect input — exact values, or a refusal where its coefficients are unbounded —
/// separating its own behaviour from the meshes' angle errors. No mesh, hence no pressures and
/// no variational method.
fn exact_angles_run(truth: &CaseTruth) -> SourceRun {
    let clock = std::time::Instant::now();
    let mut run = new_run("exact junction angles (no mesh)".into());
    let data = JunctionData {
        interfaces: vec![[0, 1], [0, 2], [1, 2]],
        triple_junctions: vec![TripleJunction {
            materials: [0, 1, 2],
            angles: truth.angles_deg.map(f64::to_radians),
            length: 1.0,
        }],
        higher_order_junctions: vec![],
    };
    run.measured_angles_deg = Some(truth.angles_deg);
    run.angle_error_deg = Some(0.0);
    let keys: Vec<&str> = truth.tensions.iter().map(|(k, _)| k).collect();
    let truth_t: Vec<f64> = truth.tensions.iter().map(|(_, v)| v).collect();
    for method in TensionMethod::ANGLE_BASED {
        let mut m = empty_outcome(method);
        match catch_unwind(AssertUnwindSafe(|| infer_tensions(method, &data, &TensionOptions::default()))) {
            Err(e) => {
                m.refusal = Some(format!("panic: {}", panic_message(e)));
                m.verdict = Verdict::Crashed;
            }
            Ok(Err(e)) => {
                m.refusal = Some(e.to_string());
                m.verdict = Verdict::Refused;
            }
            Ok(Ok(t)) => {
                fill_tensions(&mut m, &t, None);
                m.warnings = t.warnings.iter().map(|w| format!("tensions/{}: {w}", method.name())).collect();
                let estimate = normalised_on(&t.values, &keys);
                m.error = estimate.map(|e| e.iter().zip(&truth_t).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max));
                finish(&mut m, method, Some(0.0));
            }
        }
        run.methods.push(m);
    }
    run.seconds = clock.elapsed().as_secs_f64();
    run
}

fn new_run(source: String) -> SourceRun {
    SourceRun {
        source,
        mesh: None,
        failure: None,
        warnings: Vec::new(),
        measured_angles_deg: None,
        angle_error_deg: None,
        junction_length_ratio: None,
        methods: Vec::new(),
        seconds: 0.0,
    }
}

/// Meshes `image` with `mesher` and evaluates the mesh; every failure lands in the run.
fn image_run(image: &LabelImage, mesher: &Mesher, truth: &CaseTruth) -> SourceRun {
    let clock = std::time::Instant::now();
    let [nz, ny, nx] = image.shape;
    let [sz, sy, sx] = image.spacing;
    let mut run = new_run(format!(
        "{} on {nx}×{ny}×{nz} voxels (x×y×z), spacing (z,y,x) [{sz}, {sy}, {sx}], first-ring angles",
        mesher.name()
    ));
    match catch_unwind(AssertUnwindSafe(|| mesh_image(image, mesher))) {
        Err(e) => run.failure = Some(format!("mesher panicked: {}", panic_message(e))),
        Ok(Err(e)) => run.failure = Some(format!("mesher refused: {e}")),
        Ok(Ok(meshed)) => {
            run.warnings.extend(meshed.warnings.iter().map(|w| format!("mesher: {w}")));
            if let Err(e) = catch_unwind(AssertUnwindSafe(|| {
                evaluate_mesh(&meshed.mesh, truth, AngleEstimator::default(), &mut run)
            })) {
                run.failure = Some(format!("evaluation panicked: {}", panic_message(e)));
            }
        }
    }
    run.seconds = clock.elapsed().as_secs_f64();
    run
}

fn run_case(spec: &Spec, options: &ExtremeOptions) -> CaseReport {
    let Some(unit) = Doublet::from_tensions(1.0, spec.gammas, spec.direction) else {
        let truth = CaseTruth {
            tensions: LabelledValues::default(),
            pressures: LabelledValues::default(),
            angles_deg: [0.0; 3],
            volumes: [0.0; 2],
            junction_length: 0.0,
            relation: "no equilibrium doublet for these tensions".into(),
        };
        return CaseReport {
            name: spec.name.into(),
            description: spec.description.clone(),
            truth,
            runs: vec![],
            sound: false,
            verdict: "FAIL: the scene could not be built".into(),
        };
    };
    // Scale: the larger outer cap's radius of curvature is `radius_voxels` (x spacing 1), so
    // every scene has cells of the same size in voxels.
    let (r1, r2, _) = unit.radii();
    let doublet = unit.scaled(options.radius_voxels / r1.max(r2));
    let truth = truth_of(&doublet, spec.gammas);
    let mut runs = vec![exact_angles_run(&truth)];
    if spec.analytic {
        let clock = std::time::Instant::now();
        let mut run =
            new_run(format!("analytic mesh ({} junction segments, extrapolated angles)", options.analytic_segments));
        match catch_unwind(AssertUnwindSafe(|| doublet.mesh(options.analytic_segments))) {
            Err(e) => run.failure = Some(format!("builder panicked: {}", panic_message(e))),
            Ok(mesh) => {
                if let Err(e) = catch_unwind(AssertUnwindSafe(|| {
                    evaluate_mesh(&mesh, &truth, AngleEstimator::Extrapolated, &mut run)
                })) {
                    run.failure = Some(format!("evaluation panicked: {}", panic_message(e)));
                }
            }
        }
        run.seconds = clock.elapsed().as_secs_f64();
        runs.push(run);
    }
    if let Some(variant) = spec.variant {
        let z = if let Variant::Anisotropic(f) = variant { f } else { 1.0 };
        match scene_image(&doublet, [z, 1.0, 1.0], variant, options.seed) {
            Err(e) => {
                let mut run = new_run("label image".into());
                run.failure = Some(format!("rasterisation failed: {e}"));
                runs.push(run);
            }
            Ok(image) => {
                runs.push(image_run(&image, &Mesher::Dw(options.dw), &truth));
                #[cfg(feature = "cgal")]
                if let Some(params) = &options.cgal {
                    runs.push(image_run(&image, &Mesher::Cgal(params.clone()), &truth));
                }
            }
        }
    }
    let (sound, verdict) = case_verdict(&runs);
    CaseReport { name: spec.name.into(), description: spec.description.clone(), truth, runs, sound, verdict }
}

/// One line per case: sound or not, then per verdict the methods (`source:method`).
fn case_verdict(runs: &[SourceRun]) -> (bool, String) {
    let mut sound = true;
    let mut groups: Vec<(Verdict, Vec<String>)> = Vec::new();
    let mut failures = Vec::new();
    for (r, run) in runs.iter().enumerate() {
        let tag = if run.source.starts_with("analytic") {
            "mesh".to_string()
        } else {
            run.source.split(' ').next().unwrap_or("image").to_string()
        };
        let tag =
            if runs.iter().filter(|x| x.source.starts_with(&tag)).count() > 1 { format!("{tag}{r}") } else { tag };
        if let Some(f) = &run.failure {
            // A mesher's explicit refusal is sound; a panic is not.
            if f.contains("panicked") {
                sound = false;
            }
            failures.push(format!("{tag}: {f}"));
        }
        for m in &run.methods {
            sound &= m.verdict.is_sound();
            match groups.iter_mut().find(|g| g.0 == m.verdict) {
                Some(g) => g.1.push(format!("{tag}:{}", m.method)),
                None => groups.push((m.verdict, vec![format!("{tag}:{}", m.method)])),
            }
        }
    }
    groups.sort_by_key(|g| g.0 as u8);
    let mut parts: Vec<String> = groups.iter().map(|(v, ms)| format!("{} {}", v.name(), ms.join(", "))).collect();
    parts.extend(failures);
    let head = if sound { "SOUND (no crash, no NaN, no silent garbage)" } else { "NOT SOUND" };
    (sound, format!("{head} — {}", parts.join("; ")))
}

/// Runs the suite (the quick CI subset when `options.quick`). Errors of single cases — a mesher
/// refusing an image, a method refusing a junction, even a panic — are recorded in the report,
/// never propagated.
pub fn run_extreme_suite(options: &ExtremeOptions) -> ExtremeReport {
    let clock = std::time::Instant::now();
    let cases: Vec<CaseReport> =
        specs().iter().filter(|s| !options.quick || s.quick).map(|s| run_case(s, options)).collect();
    #[allow(unused_mut)]
    let mut meshers = vec![MesherKind::Dw.to_string()];
    #[cfg(feature = "cgal")]
    if options.cgal.is_some() {
        meshers.push(MesherKind::Cgal.to_string());
    }
    ExtremeReport {
        quick: options.quick,
        radius_voxels: options.radius_voxels,
        analytic_segments: options.analytic_segments,
        meshers,
        tension_tolerance: TENSION_TOLERANCE,
        sound: cases.iter().all(|c| c.sound),
        cases,
        seconds: clock.elapsed().as_secs_f64(),
    }
}

fn fmt_opt(v: Option<f64>) -> String {
    match v {
        Some(x) if x != 0.0 && (x.abs() >= 1e4 || x.abs() < 1e-3) => format!("{x:.2e}"),
        Some(x) => format!("{x:.4}"),
        None => "—".into(),
    }
}

fn escape(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

impl ExtremeReport {
    /// Markdown: per case its truth, one table per mesh source (method → values or refusal,
    /// error, pressure errors, relative residual, condition number, rank, warnings, verdict) and
    /// a one-line verdict.
    pub fn to_markdown(&self) -> String {
        let mut s = String::new();
        s.push_str(&format!(
            "# Stiff and extreme cases{}\n\nCells of radius {} voxels; analytic meshes with {} junction segments; meshers: {}. \
             Tension error = max |γ̂ − γ| with both at mean 1 (relative to the mean tension); accurate ≤ {}. \
             Pressure error = max |p̂ − k p| / max |k p| (k = the estimate's mean tension). \
             Suite {} in {:.1} s.\n\n",
            if self.quick { " (quick subset)" } else { "" },
            self.radius_voxels,
            self.analytic_segments,
            self.meshers.join(", "),
            self.tension_tolerance,
            if self.sound { "SOUND" } else { "NOT SOUND" },
            self.seconds
        ));
        for c in &self.cases {
            s.push_str(&format!("## {}\n\n{}\n\n", c.name, c.description));
            let t: Vec<String> = c.truth.tensions.iter().map(|(k, v)| format!("γ_{k} = {v:.4}")).collect();
            let p: Vec<String> =
                c.truth.pressures.iter().map(|(k, v)| format!("p_{k} = {}", fmt_opt(Some(v)))).collect();
            s.push_str(&format!(
                "Truth: {}; {}; angles (θ_0, θ_1, θ_2) = ({:.2}°, {:.2}°, {:.2}°). {}\n\n",
                t.join(", "),
                p.join(", "),
                c.truth.angles_deg[0],
                c.truth.angles_deg[1],
                c.truth.angles_deg[2],
                c.truth.relation
            ));
            for run in &c.runs {
                s.push_str(&format!("**{}** ({:.2} s)", run.source, run.seconds));
                if let Some(m) = &run.mesh {
                    s.push_str(&format!(
                        ": {} vertices, {} triangles, {} interfaces, {} triple lines, {} higher-order lines, valid {}",
                        m.counts.vertices, m.counts.triangles, m.counts.interfaces, m.counts.triple_lines, m.counts.higher_order_lines, m.valid
                    ));
                }
                if let (Some(a), Some(e)) = (run.measured_angles_deg, run.angle_error_deg) {
                    s.push_str(&format!(
                        "; measured angles ({:.2}°, {:.2}°, {:.2}°), max error {:.2}°",
                        a[0], a[1], a[2], e
                    ));
                }
                if let Some(l) = run.junction_length_ratio {
                    s.push_str(&format!("; junction length / 2πr = {l:.3}"));
                }
                s.push_str("\n\n");
                if let Some(f) = &run.failure {
                    s.push_str(&format!("Failure: {}\n\n", escape(f)));
                }
                if !run.warnings.is_empty() {
                    s.push_str(&format!("Warnings: {}\n\n", escape(&run.warnings.join("; "))));
                }
                if run.methods.is_empty() {
                    continue;
                }
                s.push_str("| method | tensions (values or refusal) | error γ | error p Laplace | error p variational | rel. residual | condition | rank | verdict | why | warnings |\n");
                s.push_str("|---|---|---|---|---|---|---|---|---|---|---|\n");
                for m in &run.methods {
                    let values = match &m.refusal {
                        Some(r) => format!("refused: {}", escape(r)),
                        None => m.values.iter().map(|(k, v)| format!("{k}: {v:.4}")).collect::<Vec<_>>().join(", "),
                    };
                    let perr = |name: &str| {
                        m.pressures.iter().find(|p| p.method == name).map_or("—".to_string(), |p| match &p.refusal {
                            Some(r) => format!("refused: {}", escape(r)),
                            None => fmt_opt(p.error),
                        })
                    };
                    s.push_str(&format!(
                        "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                        m.method,
                        values,
                        fmt_opt(m.error),
                        perr("laplace"),
                        perr("variational"),
                        fmt_opt(m.relative_residual),
                        fmt_opt(m.condition_number),
                        m.rank.map_or("—".into(), |r| format!("{r}/{}", m.unknowns.unwrap_or(0))),
                        m.verdict.name(),
                        escape(m.explanation.as_deref().unwrap_or("")),
                        escape(&m.warnings.join("; "))
                    ));
                }
                s.push('\n');
            }
            s.push_str(&format!("Verdict: {}\n\n", c.verdict));
        }
        s
    }

    /// The report as JSON (non-finite numbers, which a sound report has none of, become `null`).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }
}
