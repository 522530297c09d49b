//! The sweep of the comparison study: every scene of a set × input (exact labels, segmented
//! labels) × mesher setting, each mesh scored against its truth with every tension method
//! (length-weighted and not, both angle estimators and the annulus fits of `mechatlas infer`'s
//! default), the variational method and both pressure
//! methods; plus the Python peers' results (dw3d 0.7.0 + foambryo 0.7.0) when
//! `comparisons/study/run_peers.py` has left them in the set folder.
//!
//! One case = one JSON file `cases/<scene>__<input>__<setting>.json` ([`CaseRecord`]); existing
//! files are reused (delete them, or pass `force`, to recompute). Cases run one after the other
//! so that their timings are not disturbed by each other (each mesher and method is parallel
//! inside where it pays).
//!
//! **Pressures** are computed from the length-weighted Young–Dupré tensions with the same
//! angle estimator, the SN's default pipeline; their gauge factor is that of those tensions
//! ([`super::metrics::pressure_errors`]).

use super::StudyError;
use super::metrics::{
    ValueErrors, contact_angle_errors, hausdorff, junction_position_errors, mean, min_triangle_angle_deg,
    pressure_errors, tension_errors,
};
use super::scene::SceneTruth;
use super::set::{SceneRecord, SetRecord, read_json, read_truth, write_json};
use crate::geometry::{AngleEstimator, MeshGeometry};
use crate::image::{LabelImage, read_labels};
use crate::geometry::annulus_angles::AnnulusSpec;
use crate::inference::adapter::{gram_blocks, junction_data, junction_data_annulus, laplace_input};
use crate::inference::{
    TensionMethod, TensionOptions, TensionResult, laplace_pressures, variational_pressures, variational_tensions,
};
use crate::inference::{InferenceRequest, PressureResult, infer_tensions};
use crate::io::{MeshData, write_mesh};
use crate::core::{Label, LabelPair};
use crate::mesh::MultiMaterialMesh;
use crate::mesher::{Mesher, MesherKind, dw::DwOptions, mesh_image};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

/// One mesher configuration of the sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "mesher", rename_all = "kebab-case")]
pub enum MesherSetting {
    /// The native Delaunay-watershed mesher with resolution knob `d`, sub-voxel placement on/off.
    Dw {
        /// The DW mesher's resolution knob `d`
        /// ([`DwOptions::min_distance`](crate::DwOptions::min_distance)), voxels.
        min_distance: usize,
        /// Whether sub-voxel vertex placement is on (off: vertices on the voxel lattice).
        subvoxel: bool,
    },
    /// CGAL Mesh_3 with facet size (and facet distance = size / 4) in voxels, junction features on/off.
    Cgal {
        /// CGAL facet size in voxels (facet distance is a quarter of it).
        facet_size_voxels: f64,
        /// Whether junction lines are protected as features.
        features: bool,
    },
}

impl MesherSetting {
    /// Short stable label, also used in file names: `dw-d3`, `dw-d3-lattice`, `cgal-fs2`,
    /// `cgal-fs2-nofeatures`.
    pub fn label(&self) -> String {
        match self {
            MesherSetting::Dw { min_distance, subvoxel } => {
                format!("dw-d{min_distance}{}", if *subvoxel { "" } else { "-lattice" })
            }
            MesherSetting::Cgal { facet_size_voxels, features } => {
                format!("cgal-fs{facet_size_voxels}{}", if *features { "" } else { "-nofeatures" })
            }
        }
    }

    fn mesher_kind(&self) -> MesherKind {
        match self {
            MesherSetting::Dw { .. } => MesherKind::Dw,
            MesherSetting::Cgal { .. } => MesherKind::Cgal,
        }
    }

    /// The mesher, or `None` when this build lacks it (CGAL without the `cgal` feature).
    fn mesher(&self, spacing: [f64; 3]) -> Option<Mesher> {
        match self {
            MesherSetting::Dw { min_distance, subvoxel } => {
                Some(Mesher::Dw(DwOptions::with_min_distance(*min_distance, *subvoxel)))
            }
            #[cfg(feature = "cgal")]
            MesherSetting::Cgal { facet_size_voxels, features } => {
                let p = crate::mesher::cgal::CgalParams { features: *features, ..Default::default() }.with_voxel_lengths(
                    spacing,
                    Some(*facet_size_voxels),
                    Some(facet_size_voxels / 4.0),
                    None,
                );
                Some(Mesher::Cgal(p))
            }
            #[cfg(not(feature = "cgal"))]
            MesherSetting::Cgal { .. } => {
                let _ = spacing;
                None
            }
        }
    }
}

/// What to sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepSpec {
    /// Settings run on the simulated clusters.
    pub cluster_settings: Vec<MesherSetting>,
    /// Settings run on the reference scenes (all resolutions).
    pub reference_settings: Vec<MesherSetting>,
    /// Angle estimators of the angle-based methods.
    pub estimators: Vec<AngleEstimator>,
    /// Also read the junction angles from annulus fits at the voxel scale, as `mechatlas infer`
    /// does by default on label images ([`crate::inference::InferenceRequest::for_label_image`];
    /// first-ring angles where a line cannot be fitted), under the estimator key `annulus`.
    #[serde(default)]
    pub annulus: bool,
    /// Write every mesh as `meshes/<case>.vtp` with its `meshes/<case>.info.json` (for the
    /// pyvista read-back).
    pub export_meshes: bool,
    /// Recompute cases whose files exist.
    pub force: bool,
}

impl SweepSpec {
    /// The full study: DW at d = 2, 3, 4 with and without sub-voxel placement; CGAL at facet
    /// sizes 2, 3, 4 voxels with and without junction features.
    pub fn full() -> Self {
        let mut cluster_settings = Vec::new();
        for d in [2, 3, 4] {
            for subvoxel in [true, false] {
                cluster_settings.push(MesherSetting::Dw { min_distance: d, subvoxel });
            }
        }
        for fs in [2.0, 3.0, 4.0] {
            for features in [true, false] {
                cluster_settings.push(MesherSetting::Cgal { facet_size_voxels: fs, features });
            }
        }
        let reference_settings = vec![
            MesherSetting::Dw { min_distance: 3, subvoxel: true },
            MesherSetting::Dw { min_distance: 3, subvoxel: false },
            MesherSetting::Cgal { facet_size_voxels: 2.0, features: true },
            MesherSetting::Cgal { facet_size_voxels: 2.0, features: false },
        ];
        Self {
            cluster_settings,
            reference_settings,
            estimators: vec![AngleEstimator::FirstRing, AngleEstimator::Extrapolated],
            annulus: true,
            export_meshes: true,
            force: false,
        }
    }

    /// The test command's version: one DW setting, first-ring and annulus angles.
    pub fn quick() -> Self {
        let s = vec![MesherSetting::Dw { min_distance: 3, subvoxel: true }];
        Self {
            cluster_settings: s.clone(),
            reference_settings: s,
            estimators: vec![AngleEstimator::FirstRing],
            annulus: true,
            export_meshes: true,
            force: false,
        }
    }
}

/// Size and validity of a case's mesh.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeshStats {
    /// Number of mesh vertices.
    pub vertices: usize,
    /// Number of triangles.
    pub triangles: usize,
    /// Number of cells (labels ≠ 0).
    pub cells: usize,
    /// Number of interfaces (distinct material pairs).
    pub interfaces: usize,
    /// Junction lines where exactly three materials meet.
    pub triple_lines: usize,
    /// Whether `MultiMaterialMesh::validate` reports no error.
    pub valid: bool,
    /// Number of validation errors (warnings not counted).
    pub violations: usize,
}

/// Geometric quality of a case's mesh against the truth mesh (lengths in voxels).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Quality {
    /// Smallest triangle angle of the mesh, degrees.
    pub min_angle_deg: f64,
    /// Mean / max distance of the mesh's triple-line vertices to the truth's lines of the same
    /// materials, voxels.
    pub junction_position_mean: Option<f64>,
    /// See `junction_position_mean`: the largest distance, voxels.
    pub junction_position_max: Option<f64>,
    /// Junction lines of the mesh whose materials the truth has no line for.
    pub unmatched_lines: usize,
    /// Symmetric vertex-to-surface Hausdorff distance, and the mean distance, voxels.
    pub hausdorff: f64,
    /// See `hausdorff`: the mean vertex-to-surface distance, voxels.
    pub mean_distance: f64,
    /// Mean |θ − θ*| over the triple lines' regions, degrees, per angle estimator; θ* from the
    /// true tensions.
    pub contact_angle_error_deg: BTreeMap<String, Option<f64>>,
}

/// One method's outcome in one case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodOutcome {
    /// Errors against the truth, or `None` when the method failed (see `failure`).
    pub errors: Option<ValueErrors>,
    /// The method's error when it refused or failed.
    pub failure: Option<String>,
    /// Condition number of the method's system, when known.
    pub condition_number: Option<f64>,
    /// Numerical rank of the method's system, when known.
    pub rank: Option<usize>,
    /// Norm of the minimised residual, when known.
    pub residual: Option<f64>,
    /// The method's warnings.
    pub warnings: Vec<String>,
    /// Wall time of the method, seconds.
    pub seconds: f64,
}

impl MethodOutcome {
    /// A method that returned values: their errors, and the solve's diagnostics when known.
    fn solved(errors: ValueErrors, warnings: Vec<String>, seconds: f64) -> Self {
        Self { errors: Some(errors), failure: None, condition_number: None, rank: None, residual: None, warnings, seconds }
    }

    /// A method that refused or failed.
    fn failed(failure: String, warnings: Vec<String>, seconds: f64) -> Self {
        Self { errors: None, failure: Some(failure), condition_number: None, rank: None, residual: None, warnings, seconds }
    }
}

/// One case of the sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseRecord {
    /// Name of the scene ([`SceneRecord::name`](super::set::SceneRecord::name)).
    pub scene: String,
    /// What kind of scene it is.
    pub kind: super::scene::SceneKind,
    /// Number of cells of the scene.
    pub cells: usize,
    /// Voxels along the longest axis of the scene's image.
    pub box_voxels: usize,
    /// `exact` or `segmented`.
    pub input: String,
    /// `dw`, `cgal` or `dw3d+foambryo`.
    pub mesher: String,
    /// The mesher setting's label ([`MesherSetting::label`]).
    pub setting: String,
    /// The mesher's failure, if it failed (then no mesh, quality or methods).
    pub failure: Option<String>,
    /// Wall seconds: `mesh` (the whole mesher call), `mesh:<stage>`, `geometry:<what>`,
    /// `tension:<key>`, `pressure:<key>`.
    pub seconds: BTreeMap<String, f64>,
    /// Counts and validity of the mesh, when meshing succeeded.
    pub mesh: Option<MeshStats>,
    /// Geometric quality against the truth mesh, when meshing succeeded.
    pub quality: Option<Quality>,
    /// Keyed `<method>/<weighted|unweighted>/<estimator>` (`variational` alone).
    pub tensions: BTreeMap<String, MethodOutcome>,
    /// Keyed `<laplace|laplace-area|variational>/<estimator>`.
    pub pressures: BTreeMap<String, MethodOutcome>,
    /// The exported mesh, relative to the set folder, when meshes are exported.
    pub mesh_file: Option<String>,
    /// The mesher's and the geometry's warnings.
    pub warnings: Vec<String>,
}

impl CaseRecord {
    /// A case of `scene` and `input` meshed by `mesher` with `setting`, before anything ran.
    fn new(scene: &SceneRecord, input: &str, mesher: &str, setting: String) -> Self {
        Self {
            scene: scene.name.clone(),
            kind: scene.kind,
            cells: scene.cells,
            box_voxels: scene.box_voxels,
            input: input.into(),
            mesher: mesher.into(),
            setting,
            failure: None,
            seconds: BTreeMap::new(),
            mesh: None,
            quality: None,
            tensions: BTreeMap::new(),
            pressures: BTreeMap::new(),
            mesh_file: None,
            warnings: Vec::new(),
        }
    }
}

/// Name of an angle estimator in keys.
pub(crate) fn estimator_name(e: AngleEstimator) -> &'static str {
    match e {
        AngleEstimator::FirstRing => "first-ring",
        AngleEstimator::Extrapolated => "extrapolated",
    }
}

fn case_file(scene: &str, input: &str, setting: &str) -> String {
    format!("cases/{scene}__{input}__{setting}.json")
}

/// Runs (or completes) the sweep over `set` in `dir`; returns every case record, in a stable
/// order (scene, input, setting), the peers' included.
pub fn run_sweep(dir: &Path, set: &SetRecord, spec: &SweepSpec, log: &mut dyn FnMut(&str)) -> Result<Vec<CaseRecord>, StudyError> {
    let mut out = Vec::new();
    for name in &set.scenes {
        let scene: SceneRecord = read_json(&dir.join("scenes").join(name).join("scene.json"))?;
        let truth_source = read_truth(dir, &scene.source)?;
        let settings = match scene.kind {
            super::scene::SceneKind::Simulated => &spec.cluster_settings,
            super::scene::SceneKind::Analytic => &spec.reference_settings,
        };
        let mut inputs = vec![("exact", scene.labels_exact.clone())];
        if let Some(s) = &scene.labels_segmented {
            inputs.push(("segmented", s.clone()));
        }
        for (input, labels_file) in &inputs {
            let mut image: Option<LabelImage> = None;
            for setting in settings {
                let file = dir.join(case_file(name, input, &setting.label()));
                if !spec.force {
                    if let Ok(record) = read_json::<CaseRecord>(&file) {
                        out.push(record);
                        continue;
                    }
                }
                if image.is_none() {
                    let mut img = read_labels(&dir.join(labels_file), Some(scene.grid.spacing))?;
                    img.spacing = scene.grid.spacing;
                    image = Some(img);
                }
                let Some(mesher) = setting.mesher(scene.grid.spacing) else {
                    log(&format!("{name} {input} {}: mesher not in this build, skipped", setting.label()));
                    continue;
                };
                let t = Instant::now();
                let record = run_case(
                    dir,
                    &scene,
                    input,
                    setting,
                    &mesher,
                    image.as_ref().expect("read above"),
                    &truth_source.mesh,
                    &truth_source.truth,
                    spec,
                )?;
                log(&format!(
                    "{name} {input} {}: {:.2} s{}",
                    setting.label(),
                    t.elapsed().as_secs_f64(),
                    record.failure.as_ref().map(|f| format!(" — failed: {f}")).unwrap_or_default()
                ));
                write_json(&file, &record)?;
                out.push(record);
            }
            // The peers, when their results are present.
            if let Some(record) = peer_case(dir, &scene, input, &truth_source.mesh, &truth_source.truth, spec)? {
                out.push(record);
            }
        }
    }
    Ok(out)
}

/// Translates mesher output (voxel (0,0,0) at the origin) into the truth's frame.
fn to_truth_frame(mesh: &MultiMaterialMesh, origin: [f64; 3]) -> Result<MultiMaterialMesh, String> {
    let vertices = mesh.vertices().iter().map(|p| [p[0] + origin[0], p[1] + origin[1], p[2] + origin[2]]).collect();
    MultiMaterialMesh::new(vertices, mesh.triangles().to_vec(), mesh.materials().to_vec()).map_err(|e| e.to_string())
}

#[allow(clippy::too_many_arguments)]
fn run_case(
    dir: &Path,
    scene: &SceneRecord,
    input: &str,
    setting: &MesherSetting,
    mesher: &Mesher,
    image: &LabelImage,
    truth_mesh: &MultiMaterialMesh,
    truth: &SceneTruth,
    spec: &SweepSpec,
) -> Result<CaseRecord, StudyError> {
    let mut record = CaseRecord::new(scene, input, setting.mesher_kind().as_str(), setting.label());
    let t = Instant::now();
    let meshed = match mesh_image(image, mesher) {
        Ok(m) => m,
        Err(e) => {
            record.seconds.insert("mesh".into(), t.elapsed().as_secs_f64());
            record.failure = Some(e.to_string());
            return Ok(record);
        }
    };
    record.seconds.insert("mesh".into(), t.elapsed().as_secs_f64());
    for (stage, s) in meshed.timings.iter() {
        record.seconds.insert(format!("mesh:{stage}"), s);
    }
    record.warnings.extend(meshed.warnings.iter().map(ToString::to_string));
    let mesh = match to_truth_frame(&meshed.mesh, scene.grid.origin) {
        Ok(m) => m,
        Err(e) => {
            record.failure = Some(format!("mesh in the truth frame: {e}"));
            return Ok(record);
        }
    };
    score_mesh(dir, &mut record, &mesh, truth_mesh, truth, scene.grid.spacing, spec, None)?;
    Ok(record)
}

/// Fills a case's mesh statistics, quality and methods from its mesh (in the truth frame).
/// `peer` carries the peers' own tensions and pressures (then our methods are not run).
#[allow(clippy::too_many_arguments)]
fn score_mesh(
    dir: &Path,
    record: &mut CaseRecord,
    mesh: &MultiMaterialMesh,
    truth_mesh: &MultiMaterialMesh,
    truth: &SceneTruth,
    spacing: [f64; 3],
    spec: &SweepSpec,
    peer: Option<&PeerResults>,
) -> Result<(), StudyError> {
    let h = spacing.iter().copied().fold(f64::INFINITY, f64::min);
    let topo = mesh.topology();
    let validation = mesh.validate();
    record.mesh = Some(MeshStats {
        vertices: mesh.vertices().len(),
        triangles: mesh.num_triangles(),
        cells: topo.cells.len(),
        interfaces: topo.interfaces.len(),
        triple_lines: topo.lines.iter().filter(|l| l.is_triple()).count(),
        valid: validation.is_valid(),
        violations: validation.violations.iter().filter(|v| !v.is_warning()).count(),
    });
    let geometry = MeshGeometry::new(mesh);
    let t = Instant::now();
    let (hd, md) = hausdorff(mesh, truth_mesh);
    let (jp, unmatched) = junction_position_errors(mesh, truth_mesh);
    let mut contact = BTreeMap::new();
    for &e in &spec.estimators {
        contact.insert(estimator_name(e).to_string(), mean(&contact_angle_errors(&geometry, e, truth)));
    }
    record.quality = Some(Quality {
        min_angle_deg: min_triangle_angle_deg(mesh),
        junction_position_mean: mean(&jp).map(|d| d / h),
        junction_position_max: jp.iter().copied().reduce(f64::max).map(|d| d / h),
        unmatched_lines: unmatched,
        hausdorff: hd / h,
        mean_distance: md / h,
        contact_angle_error_deg: contact,
    });
    record.seconds.insert("score:quality".into(), t.elapsed().as_secs_f64());

    if let Some(peer) = peer {
        record.tensions = peer.tensions.clone();
        record.pressures = peer.pressures.clone();
    } else {
        infer_all(record, &geometry, truth, spec, spacing);
    }

    if spec.export_meshes {
        let stem = format!("meshes/{}__{}__{}", record.scene, record.input, record.setting);
        let path = dir.join(format!("{stem}.vtp"));
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(|e| StudyError::File { path: parent.to_path_buf(), reason: e.to_string() })?;
        }
        write_mesh(&path, &MeshData::from_mesh(mesh.clone()))?;
        let summary = crate::summary::summarise(mesh);
        let text = serde_json::to_string(&summary).map_err(|e| StudyError::File { path: path.clone(), reason: e.to_string() })?;
        super::set::write_file(&dir.join(format!("{stem}.info.json")), text.as_bytes())?;
        record.mesh_file = Some(format!("{stem}.vtp"));
    }
    Ok(())
}

fn tension_pairs(r: &TensionResult) -> Vec<([Label; 2], f64)> {
    r.estimate.interfaces.iter().zip(&r.estimate.values).filter_map(|(p, v)| v.map(|v| (*p, v))).collect()
}

fn pressure_pairs(r: &PressureResult) -> Vec<(Label, f64)> {
    r.estimate.cells.iter().zip(&r.estimate.values).filter_map(|(c, v)| v.map(|v| (*c, v))).collect()
}

fn tension_outcome(result: Result<TensionResult, crate::inference::InferenceError>, truth: &SceneTruth, seconds: f64) -> (MethodOutcome, Option<TensionResult>) {
    match result {
        Ok(r) => {
            let o = MethodOutcome {
                errors: Some(tension_errors(&tension_pairs(&r), truth)),
                failure: None,
                condition_number: r.condition_number,
                rank: Some(r.rank),
                residual: Some(r.residual),
                warnings: r.warnings.iter().map(ToString::to_string).collect(),
                seconds,
            };
            (o, Some(r))
        }
        Err(e) => (
            MethodOutcome::failed(e.to_string(), Vec::new(), seconds),
            None,
        ),
    }
}

fn pressure_outcome(result: Result<PressureResult, crate::inference::InferenceError>, truth: &SceneTruth, scale: f64, seconds: f64) -> MethodOutcome {
    match result {
        Ok(r) => MethodOutcome {
            errors: Some(pressure_errors(&pressure_pairs(&r), truth, scale)),
            failure: None,
            condition_number: r.condition_number,
            rank: Some(r.rank),
            residual: Some(r.residual),
            warnings: r.warnings.iter().map(ToString::to_string).collect(),
            seconds,
        },
        Err(e) => MethodOutcome::failed(e.to_string(), Vec::new(), seconds),
    }
}

/// Every tension and pressure method on one mesh.
/// Name of the annulus angles in keys (next to [`estimator_name`]'s).
pub const ANNULUS_KEY: &str = "annulus";

fn infer_all(record: &mut CaseRecord, geometry: &MeshGeometry<'_>, truth: &SceneTruth, spec: &SweepSpec, spacing: [f64; 3]) {
    let t = Instant::now();
    let gram = gram_blocks(geometry);
    record.seconds.insert("geometry:gram".into(), t.elapsed().as_secs_f64());
    let t = Instant::now();
    let (outcome, _) = tension_outcome(variational_tensions(&gram), truth, 0.0);
    record.tensions.insert("variational".into(), MethodOutcome { seconds: t.elapsed().as_secs_f64(), ..outcome });
    let t = Instant::now();
    let (curvature_input, curvature_unweighted) = {
        let (weighted, _) = laplace_input(geometry, "truth", true);
        let mut unweighted = weighted.clone();
        unweighted.area_weighting = false;
        (weighted, unweighted)
    };
    record.seconds.insert("geometry:curvature".into(), t.elapsed().as_secs_f64());
    // Each source of junction angles: the estimators asked for, then the annulus fits.
    let mut sources: Vec<(&str, Option<AnnulusSpec>, AngleEstimator)> = spec.estimators.iter().map(|&e| (estimator_name(e), None, e)).collect();
    if spec.annulus {
        sources.push((ANNULUS_KEY, InferenceRequest::for_label_image(spacing).annulus, AngleEstimator::FirstRing));
    }
    for (en, annulus, estimator) in sources {
        let t = Instant::now();
        let junctions = match &annulus {
            Some(a) => junction_data_annulus(geometry, a, estimator).0,
            None => junction_data(geometry, estimator).0,
        };
        record.seconds.insert(format!("geometry:junctions/{en}"), t.elapsed().as_secs_f64());
        let mut yd: Option<(TensionResult, f64)> = None;
        for method in TensionMethod::ANGLE_BASED {
            for weighted in [true, false] {
                let t = Instant::now();
                let result = infer_tensions(method, &junctions, &TensionOptions { length_weighting: weighted, ..TensionOptions::default() });
                let (outcome, r) = tension_outcome(result, truth, t.elapsed().as_secs_f64());
                let key = format!("{}/{}/{en}", method.name(), if weighted { "weighted" } else { "unweighted" });
                if method == TensionMethod::YoungDupre && weighted {
                    if let (Some(r), Some(e)) = (r, &outcome.errors) {
                        yd = Some((r, e.scale));
                    }
                }
                record.tensions.insert(key, outcome);
            }
        }
        let Some((yd, scale)) = yd else { continue };
        for (name, input) in [("laplace-area", &curvature_input), ("laplace", &curvature_unweighted)] {
            let t = Instant::now();
            let result = laplace_pressures(input, &yd.estimate);
            record.pressures.insert(format!("{name}/{en}"), pressure_outcome(result, truth, scale, t.elapsed().as_secs_f64()));
        }
        let t = Instant::now();
        let result = variational_pressures(&gram, &yd.estimate, "truth");
        record.pressures.insert(format!("variational/{en}"), pressure_outcome(result, truth, scale, t.elapsed().as_secs_f64()));
    }
}

/// The peers' results of one scene and input, as left by `comparisons/study/run_peers.py` in
/// `peers/<scene>__<input>/`: `mesh.rec` (dw3d's mesh, points (z, y, x) in voxels),
/// `dw3d.json` (its timings), `foambryo.json` (tensions per method, pressures per method in
/// voxel units).
struct PeerResults {
    tensions: BTreeMap<String, MethodOutcome>,
    pressures: BTreeMap<String, MethodOutcome>,
}

/// One foambryo method's result in `foambryo.json`: its values (`tensions` per interface or
/// `pressures` per cell), time, warnings and error.
#[derive(Deserialize)]
struct FoambryoMethod {
    #[serde(alias = "tensions", alias = "pressures")]
    values: Option<BTreeMap<String, Option<f64>>>,
    #[serde(default)]
    seconds: f64,
    #[serde(default)]
    warnings: Vec<String>,
    #[serde(default)]
    error: Option<String>,
}

#[derive(Deserialize)]
struct FoambryoJson {
    methods: BTreeMap<String, FoambryoMethod>,
    #[serde(default)]
    pressure_methods: BTreeMap<String, FoambryoMethod>,
    #[serde(default)]
    timings_s: BTreeMap<String, f64>,
}

#[derive(Deserialize, Default)]
struct Dw3dTimings {
    #[serde(default)]
    stages: BTreeMap<String, f64>,
    #[serde(default)]
    mesh_total: Option<f64>,
    #[serde(default)]
    mesh_total_cpu: Option<f64>,
}

#[derive(Deserialize)]
struct Dw3dJson {
    #[serde(default)]
    timings_s: Dw3dTimings,
    #[serde(default)]
    peak_rss_mib: Option<f64>,
}

/// foambryo's method names → ours.
const PEER_TENSIONS: [(&str, &str); 6] = [
    ("YoungDupre", "yd"),
    ("ProjectionYoungDupre", "pyd"),
    ("Lami", "lami"),
    ("InvLami", "ilami"),
    ("LogLami", "loglami"),
    ("Variational", "variational"),
];
const PEER_PRESSURES: [(&str, &str); 3] = [("Laplace", "laplace"), ("WeightedLaplace", "laplace-area"), ("Variational", "variational")];

fn peer_case(
    dir: &Path,
    scene: &SceneRecord,
    input: &str,
    truth_mesh: &MultiMaterialMesh,
    truth: &SceneTruth,
    spec: &SweepSpec,
) -> Result<Option<CaseRecord>, StudyError> {
    let folder = dir.join("peers").join(format!("{}__{}", scene.name, input));
    let (rec, fb, dj) = (folder.join("mesh.rec"), folder.join("foambryo.json"), folder.join("dw3d.json"));
    if !(rec.exists() && fb.exists() && dj.exists()) {
        return Ok(None);
    }
    let dw3d: Dw3dJson = read_json(&dj)?;
    let foambryo: FoambryoJson = read_json(&fb)?;
    let mut record = CaseRecord::new(scene, input, "dw3d+foambryo", "dw3d-0.7.0".into());
    if let Some(w) = dw3d.timings_s.mesh_total {
        record.seconds.insert("mesh".into(), w);
    }
    if let Some(w) = dw3d.timings_s.mesh_total_cpu {
        record.seconds.insert("mesh_cpu".into(), w);
    }
    for (k, v) in &dw3d.timings_s.stages {
        record.seconds.insert(format!("mesh:{k}"), *v);
    }
    if let Some(m) = dw3d.peak_rss_mib {
        record.seconds.insert("peak_rss_mib".into(), m);
    }
    for (k, v) in &foambryo.timings_s {
        record.seconds.insert(format!("foambryo:{k}"), *v);
    }
    let raw = crate::io::read_mesh(&rec)?.mesh;
    // (z, y, x) voxel coordinates → (x, y, z) in the truth frame; swapping two axes mirrors the
    // mesh, so every triangle is rewound to keep its normal from a into b.
    let [sz, sy, sx] = scene.grid.spacing;
    let o = scene.grid.origin;
    let vertices: Vec<[f64; 3]> = raw.vertices().iter().map(|p| [o[0] + p[2] * sx, o[1] + p[1] * sy, o[2] + p[0] * sz]).collect();
    let triangles: Vec<[u32; 3]> = raw.triangles().iter().map(|t| [t[0], t[2], t[1]]).collect();
    let mesh = match MultiMaterialMesh::new(vertices, triangles, raw.materials().to_vec()) {
        Ok(m) => m,
        Err(e) => {
            record.failure = Some(format!("dw3d mesh: {e}"));
            return Ok(Some(record));
        }
    };
    let h = sx.min(sy).min(sz);
    let mut tensions = BTreeMap::new();
    let mut yd_scale = None;
    for (theirs, ours) in PEER_TENSIONS {
        let Some(m) = foambryo.methods.get(theirs) else { continue };
        let outcome = match &m.values {
            Some(map) => {
                let pairs: Vec<([Label; 2], f64)> =
                    map.iter().filter_map(|(k, v)| Some((k.parse::<LabelPair>().ok()?.labels(), (*v)?))).collect();
                let errors = tension_errors(&pairs, truth);
                if ours == "yd" {
                    yd_scale = Some(errors.scale);
                }
                MethodOutcome::solved(errors, m.warnings.clone(), m.seconds)
            }
            None => MethodOutcome::failed(m.error.clone().unwrap_or_else(|| "no tensions".into()), m.warnings.clone(), m.seconds),
        };
        let key = if ours == "variational" { ours.to_string() } else { format!("{ours}/weighted/foambryo") };
        tensions.insert(key, outcome);
    }
    let mut pressures = BTreeMap::new();
    for (theirs, ours) in PEER_PRESSURES {
        let Some(p) = foambryo.pressure_methods.get(theirs) else { continue };
        let outcome = match (&p.values, yd_scale) {
            (Some(map), Some(scale)) => {
                // foambryo's pressures are per voxel length; the truth's per truth length.
                let pairs: Vec<(Label, f64)> =
                    map.iter().filter_map(|(k, v)| Some((k.parse().ok()?, (*v)? / h))).collect();
                MethodOutcome::solved(pressure_errors(&pairs, truth, scale), p.warnings.clone(), p.seconds)
            }
            _ => MethodOutcome::failed(p.error.clone().unwrap_or_else(|| "no pressures".into()), p.warnings.clone(), p.seconds),
        };
        pressures.insert(format!("{ours}/foambryo"), outcome);
    }
    let peer = PeerResults { tensions, pressures };
    let mut spec = spec.clone();
    spec.estimators = vec![AngleEstimator::FirstRing];
    score_mesh(dir, &mut record, &mesh, truth_mesh, truth, scene.grid.spacing, &spec, Some(&peer))?;
    Ok(Some(record))
}

/// Writes all case records as JSON lines (`cases.jsonl`), the report's input.
pub fn write_cases(dir: &Path, cases: &[CaseRecord]) -> Result<(), StudyError> {
    let mut text = String::new();
    for c in cases {
        let line = serde_json::to_string(c).map_err(|e| StudyError::File { path: dir.join("cases.jsonl"), reason: e.to_string() })?;
        text.push_str(&line);
        text.push('\n');
    }
    super::set::write_file(&dir.join("cases.jsonl"), text.as_bytes())
}
