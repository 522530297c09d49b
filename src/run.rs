//! One run of `infer`, as the command line and the Python bindings both make it: the options in
//! force with the command line's defaults ([`MeshOptions`], [`InferOptions`]), the steps from a
//! label image or a mesh to the inference report ([`read_label_file`], [`mesh_labels`],
//! [`infer_meshed`]), and the stable JSON document [`SCHEMA_ID`] that records them
//! (docs/schema/infer.schema.json). One place builds the document, so both front ends give the
//! same document for the same input and options (all but the provenance's command line and the
//! timings).

use crate::core::provenance::{InputRecord, Provenance};
use crate::core::{StageTimings, Warning, WarningsReport};
use crate::geometry::annulus_angles::AnnulusSpec;
use crate::geometry::{AngleEstimator, MeshGeometry};
use crate::image::{ImageError, LabelFile, read_labels_with_unit};
use crate::inference::{InferenceError, InferenceReport, InferenceRequest, PressureMethod, StdErrorMethod, TensionMethod, infer};
use crate::mesh::{MeshCounts, MultiMaterialMesh};
use crate::mesher::dw::DwOptions;
use crate::mesher::report::MeshReport;
use crate::mesher::{BorderMode, MeshedImage, Mesher, MesherError, MesherKind, mesh_image_with_border};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The schema of the `infer` document (docs/schema/infer.schema.json), written as its `"schema"`.
pub const SCHEMA_ID: &str = "mechatlas/infer/1";

/// Errors of a run, each naming the input and, through its source, the cause.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// An option is out of range or names nothing known; the message says what is accepted.
    #[error("{0}")]
    Options(String),
    /// The label image could not be read.
    #[error("cannot read label image {}", path.display())]
    ReadLabels {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: ImageError,
    },
    /// The mesher failed on the label image.
    #[error("cannot mesh {input}")]
    Mesh {
        /// The input as the document names it.
        input: String,
        /// Why.
        #[source]
        source: MesherError,
    },
    /// The mesh is not a valid multimaterial mesh, so no force can be inferred on it.
    #[error("{input}: the mesh is not a valid multimaterial mesh ({first}); inference needs closed, consistently oriented cells")]
    InvalidMesh {
        /// The input as the document names it.
        input: String,
        /// The first violated invariant.
        first: String,
    },
    /// The inference refused the mesh.
    #[error("cannot infer forces on {input}")]
    Infer {
        /// The input as the document names it.
        input: String,
        /// Why.
        #[source]
        source: InferenceError,
    },
}

/// How a label image is read and meshed: the options of `mechatlas mesh` and of `infer` on a
/// label image. [`Default`] is the command line's default. Lengths of the CGAL options are in
/// voxels.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshOptions {
    /// Which mesher.
    pub mesher: MesherKind,
    /// What lies beyond the image border.
    pub border: BorderMode,
    /// Voxel spacing `(z, y, x)` overriding the file's metadata.
    pub spacing: Option<[f64; 3]>,
    /// Length unit of the spacing, overriding the metadata's.
    pub unit: Option<String>,
    /// DW: resolution knob `d` in voxels (≥ 1).
    pub min_distance: usize,
    /// DW: sub-voxel vertex placement.
    pub subvoxel: bool,
    /// CGAL: facet size in voxels (`None`: CGAL's default of 2).
    pub facet_size: Option<f64>,
    /// CGAL: facet distance in voxels (`None`: 0.5).
    pub facet_distance: Option<f64>,
    /// CGAL: lower bound of the facet angles, degrees.
    pub facet_angle: f64,
    /// CGAL: detect and protect junction lines.
    pub features: bool,
    /// CGAL: random seed.
    pub seed: u32,
    /// CGAL: largest number of triangles, estimated from the image before CGAL runs
    /// (`mesher::cgal::CgalParams::max_triangles`).
    pub max_triangles: u64,
}

impl Default for MeshOptions {
    fn default() -> Self {
        MeshOptions {
            mesher: MesherKind::Dw,
            border: BorderMode::Crop,
            spacing: None,
            unit: None,
            min_distance: DwOptions::default().min_distance,
            subvoxel: true,
            facet_size: None,
            facet_distance: None,
            facet_angle: 30.0,
            features: true,
            seed: 0,
            // = mesher::cgal::budget::DEFAULT_MAX_TRIANGLES (absent from builds without `cgal`)
            max_triangles: 1_000_000,
        }
    }
}

impl MeshOptions {
    /// The mesher with its options, CGAL's lengths scaled from voxels by `spacing`.
    #[cfg_attr(not(feature = "cgal"), allow(unused_variables))]
    pub fn mesher(&self, spacing: [f64; 3]) -> Result<Mesher, RunError> {
        match self.mesher {
            MesherKind::Dw => {
                if self.min_distance == 0 {
                    return Err(RunError::Options("--min-distance must be at least 1 voxel".into()));
                }
                Ok(Mesher::Dw(DwOptions::with_min_distance(self.min_distance, self.subvoxel)))
            }
            #[cfg(feature = "cgal")]
            MesherKind::Cgal => {
                use crate::mesher::cgal::CgalParams;
                let p = CgalParams {
                    facet_angle: self.facet_angle,
                    features: self.features,
                    seed: self.seed,
                    max_triangles: self.max_triangles,
                    ..CgalParams::default()
                };
                Ok(Mesher::Cgal(p.with_voxel_lengths(spacing, self.facet_size, self.facet_distance, None)))
            }
            #[cfg(not(feature = "cgal"))]
            MesherKind::Cgal => Err(RunError::Options("this build has no CGAL mesher (feature `cgal`); use the mesher dw".into())),
        }
    }

    /// The provenance's `"mesh"` object: every mesher option, defaults included.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "mesher": self.mesher.as_str(), "border": self.border.as_str(), "spacing": self.spacing, "min_distance": self.min_distance,
            "subvoxel": self.subvoxel, "facet_size": self.facet_size, "facet_distance": self.facet_distance,
            "facet_angle": self.facet_angle, "features": self.features, "seed": self.seed, "max_triangles": self.max_triangles,
        })
    }
}

/// How junction angles are measured (`infer --angles`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AngleChoice {
    /// Annulus fits on meshes of label images (the voxel size is known, or given as
    /// [`InferOptions::voxel_size`]), first-ring on mesh inputs.
    #[default]
    Auto,
    /// Annulus fits around each junction line ([`AnnulusSpec`]).
    Annulus,
    /// Second-order: first- and second-ring vertices extrapolated to the junction.
    Extrapolated,
    /// SN eq. 10 as printed: the first ring of triangles.
    FirstRing,
}

impl AngleChoice {
    /// Every choice, in the command line's order.
    pub const ALL: [AngleChoice; 4] = [AngleChoice::Auto, AngleChoice::Annulus, AngleChoice::Extrapolated, AngleChoice::FirstRing];

    /// `auto`, `annulus`, `extrapolated` or `first-ring`.
    pub fn as_str(self) -> &'static str {
        match self {
            AngleChoice::Auto => "auto",
            AngleChoice::Annulus => "annulus",
            AngleChoice::Extrapolated => "extrapolated",
            AngleChoice::FirstRing => "first-ring",
        }
    }

    /// The choice named `name` ([`Self::as_str`]).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.as_str() == name)
    }
}

/// What to infer and how: the options of `mechatlas infer`. [`Default`] is the command line's
/// default.
#[derive(Debug, Clone, PartialEq)]
pub struct InferOptions {
    /// Tension method names as given (`yd`, `pyd`, `lami`, `ilami`, `loglami`, `variational`,
    /// `all`); pressures and stress use the first that succeeds.
    pub tension: Vec<String>,
    /// Junction-length weighting of the angle methods (SN eq. 42).
    pub length_weighting: bool,
    /// Pressure method; `None`: no pressures.
    pub pressure: Option<PressureMethod>,
    /// Area weighting of Laplace's law (SN eq. 46).
    pub area_weighting: bool,
    /// Per-cell stress tensors (SN eq. 53); needs pressures.
    pub stress: bool,
    /// How standard errors are estimated ([`crate::inference::uncertainty`]).
    pub std_errors: StdErrorMethod,
    /// How junction angles are measured.
    pub angles: AngleChoice,
    /// The annulus `(inner, outer, slab)` in voxels.
    pub annulus: Vec<f64>,
    /// Voxel size in mesh units, for annulus angles on a mesh input.
    pub voxel_size: Option<f64>,
    /// Length unit of the mesh coordinates (`None`: a label image's unit, µm for a mesh).
    pub length_unit: Option<String>,
}

impl Default for InferOptions {
    fn default() -> Self {
        let request = InferenceRequest::default();
        InferOptions {
            tension: request.tensions.iter().map(|m| m.name().to_string()).collect(),
            length_weighting: request.length_weighting,
            pressure: request.pressure,
            area_weighting: request.area_weighting,
            stress: request.stress,
            std_errors: request.std_errors,
            angles: AngleChoice::Auto,
            annulus: AnnulusSpec::DEFAULT_VOXELS.to_vec(),
            voxel_size: None,
            length_unit: None,
        }
    }
}

/// The name of a pressure choice as the command line and the provenance spell it.
pub fn pressure_name(method: Option<PressureMethod>) -> &'static str {
    match method {
        Some(PressureMethod::Laplace) => "laplace",
        Some(PressureMethod::Variational) => "variational",
        None => "none",
    }
}

impl InferOptions {
    /// The inference request of these options, before the annulus (which needs the input's
    /// voxel size: [`Self::angles_for`]) and the label image's unit are known.
    pub fn request(&self) -> Result<InferenceRequest, RunError> {
        let mut tensions = Vec::new();
        for name in &self.tension {
            if name == "all" {
                tensions.extend(TensionMethod::ALL);
            } else {
                match TensionMethod::from_name(name) {
                    Some(m) => tensions.push(m),
                    None => {
                        return Err(RunError::Options(format!(
                            "unknown tension method `{name}`; accepted: yd, pyd, lami, ilami, loglami, variational, all"
                        )));
                    }
                }
            }
        }
        let mut seen = Vec::new();
        tensions.retain(|m| if seen.contains(m) { false } else { seen.push(*m); true });
        if self.stress && self.pressure.is_none() {
            return Err(RunError::Options("--stress needs pressures: choose --pressure laplace or variational".into()));
        }
        Ok(InferenceRequest {
            tensions,
            length_weighting: self.length_weighting,
            angle_estimator: match self.angles {
                AngleChoice::Extrapolated => AngleEstimator::Extrapolated,
                AngleChoice::FirstRing | AngleChoice::Auto | AngleChoice::Annulus => AngleEstimator::FirstRing,
            },
            annulus: None,
            pressure: self.pressure,
            area_weighting: self.area_weighting,
            stress: self.stress,
            std_errors: self.std_errors,
            length_unit: self.length_unit.clone().unwrap_or(InferenceRequest::default().length_unit),
        })
    }

    /// The annulus for an input whose voxel size is `voxel` (`None` for a mesh), and the
    /// document's `"angles"` object that reports the choice.
    pub fn angles_for(&self, voxel: Option<f64>) -> Result<(Option<AnnulusSpec>, serde_json::Value), RunError> {
        let [inner, outer, slab] = match self.annulus[..] {
            [a, b, c] if a > 0.0 && b > a && c > 0.0 && b.is_finite() && c.is_finite() => [a, b, c],
            _ => {
                return Err(RunError::Options(format!(
                    "--annulus {:?}: expected three numbers INNER,OUTER,SLAB with 0 < INNER < OUTER and SLAB > 0 (voxels)",
                    self.annulus
                )));
            }
        };
        if let Some(h) = self.voxel_size
            && !(h.is_finite() && h > 0.0)
        {
            return Err(RunError::Options(format!("--voxel-size {h}: expected a finite voxel size > 0 in mesh units")));
        }
        let voxel = self.voxel_size.or(voxel);
        let annulus_json = |h: f64, why: &str| {
            serde_json::json!({"estimator": "annulus", "annulus_voxels": [inner, outer, slab], "voxel_size": h, "min_cell_radius": AnnulusSpec::scaled(h, inner, outer, slab).min_cell_radius, "line_average": "trimmed mean (the fits within the median distance of the line's median)", "fallback": "first-ring", "chosen_because": why})
        };
        Ok(match (self.angles, voxel) {
            (AngleChoice::Annulus, None) => {
                return Err(RunError::Options(
                    "--angles annulus on a mesh input needs --voxel-size (the voxel size in mesh units) to scale the annulus".into(),
                ));
            }
            (AngleChoice::Annulus, Some(h)) => (Some(AnnulusSpec::scaled(h, inner, outer, slab)), annulus_json(h, "requested")),
            (AngleChoice::Auto, Some(h)) => (
                Some(AnnulusSpec::scaled(h, inner, outer, slab)),
                annulus_json(h, "auto: a label image (or --voxel-size) gives the voxel scale; annulus fits read the angles beyond the junction's segmentation distortion"),
            ),
            (AngleChoice::Auto, None) => (
                None,
                serde_json::json!({"estimator": "first-ring", "chosen_because": "auto: a mesh input has no voxel size to scale an annulus (give --voxel-size to use one)"}),
            ),
            (AngleChoice::FirstRing, _) => (None, serde_json::json!({"estimator": "first-ring", "chosen_because": "requested"})),
            (AngleChoice::Extrapolated, _) => (None, serde_json::json!({"estimator": "extrapolated", "chosen_because": "requested"})),
        })
    }
}

/// The provenance's `"options"`: every option in force, defaults included; the mesher's only
/// for a label image (`mesh` is `None` for a mesh input).
pub fn options_json(mesh: Option<&MeshOptions>, options: &InferOptions) -> serde_json::Value {
    serde_json::json!({
        "tension": options.tension, "length_weighting": options.length_weighting, "pressure": pressure_name(options.pressure),
        "area_weighting": options.area_weighting, "stress": options.stress, "std_errors": options.std_errors.name(),
        "angles": options.angles.as_str(),
        "annulus": options.annulus, "voxel_size": options.voxel_size, "length_unit": options.length_unit, "mesh": mesh.map(MeshOptions::to_json),
    })
}

/// Reads a label image with `options`' spacing and unit overrides; the file and the seconds it
/// took.
pub fn read_label_file(path: &Path, options: &MeshOptions) -> Result<(LabelFile, f64), RunError> {
    let clock = Instant::now();
    let file = read_labels_with_unit(path, options.spacing, options.unit.as_deref())
        .map_err(|source| RunError::ReadLabels { path: path.to_path_buf(), source })?;
    Ok((file, clock.elapsed().as_secs_f64()))
}

/// A meshed label image: its spacing and the spacing's unit, the mesh (its warnings: the
/// reader's in stage `read`, the mesher's, the mesh report's in stage `report`), the mesh
/// report, and the seconds to read and to report.
#[derive(Debug, Clone)]
pub struct MeshedLabels {
    /// Voxel spacing `(z, y, x)`.
    pub spacing: [f64; 3],
    /// Length unit of the spacing.
    pub unit: String,
    /// The mesh, its stage timings and warnings.
    pub meshed: MeshedImage,
    /// The mesh checked against the image.
    pub report: MeshReport,
    /// Seconds to read the image.
    pub t_read: f64,
    /// Seconds to compute the mesh report (not part of the meshing time).
    pub t_report: f64,
}

/// Meshes a label image read in `t_read` seconds (`input` names it in errors) as `options` say,
/// and checks the mesh against the image.
pub fn mesh_labels(file: LabelFile, t_read: f64, input: &str, options: &MeshOptions) -> Result<MeshedLabels, RunError> {
    let LabelFile { image, unit, warnings } = file;
    let mesher = options.mesher(image.spacing())?;
    let mut meshed =
        mesh_image_with_border(&image, &mesher, options.border).map_err(|source| RunError::Mesh { input: input.to_string(), source })?;
    meshed.warnings.splice(0..0, warnings.into_iter().map(|w| w.in_stage("read")));
    let clock = Instant::now();
    let report = MeshReport::of(&meshed.mesh, Some(&image));
    let t_report = clock.elapsed().as_secs_f64();
    meshed.warnings.extend(report.warnings.iter().map(|w| w.clone().in_stage("report")));
    Ok(MeshedLabels { spacing: image.spacing(), unit, meshed, report, t_read, t_report })
}

/// What forces are inferred on: a meshed label image, or a mesh (read from a file in `t_read`
/// seconds, or made earlier), which carries its own crop faces.
#[derive(Debug, Clone)]
pub enum Meshed {
    /// A label image meshed by [`mesh_labels`].
    Labels(MeshedLabels),
    /// A mesh.
    Mesh {
        /// The mesh.
        mesh: MultiMaterialMesh,
        /// Seconds to read it (0 for a mesh in memory).
        t_read: f64,
    },
}

/// Everything an `infer` run produces.
#[derive(Debug, Clone)]
pub struct InferOutcome {
    /// The mesh inferred on.
    pub mesh: MultiMaterialMesh,
    /// The inference.
    pub report: InferenceReport,
    /// Every warning: the reader's, mesher's and mesh report's (stage `mesh`, or `mesh_report`
    /// for a mesh input) followed by the inference's.
    pub warnings: Vec<Warning>,
    /// The document [`SCHEMA_ID`].
    pub json: serde_json::Value,
}

impl InferOutcome {
    /// The atlas of this run ([`crate::atlas::Atlas::from_report`]) with the document's length
    /// unit (`"unit"`) recorded, as `infer -o` writes it.
    pub fn atlas(&self) -> crate::atlas::Atlas {
        let atlas = crate::atlas::Atlas::from_report(&self.mesh, &self.report);
        match self.json.get("unit").and_then(|u| u.as_str()) {
            Some(unit) => atlas.with_length_unit(unit),
            None => atlas,
        }
    }
}

/// Infers the forces on `meshed` as `options` say and builds the document: `input` names the
/// input (the path as given), `records` are the files read (the provenance's `inputs`),
/// `mesh_options` the options the label image was meshed with (unused for a mesh).
///
/// The annulus of [`AngleChoice::Auto`] scales with the finest voxel side, as
/// [`InferenceRequest::for_label_image`] explains.
pub fn infer_meshed(
    input: &str,
    records: Vec<InputRecord>,
    meshed: Meshed,
    mesh_options: &MeshOptions,
    options: &InferOptions,
) -> Result<InferOutcome, RunError> {
    let mut request = options.request()?;
    let mut timings = StageTimings::default();
    let mut warnings: Vec<Warning> = Vec::new();
    let is_labels = matches!(meshed, Meshed::Labels(_));
    let (mesh, mesher, spacing, border, mesh_report) = match meshed {
        Meshed::Mesh { mesh, t_read } => {
            timings.push("read", t_read);
            let report = MeshReport::of(&mesh, None);
            warnings.extend(report.warnings.iter().map(|w| w.clone().in_stage("mesh_report")));
            (mesh, serde_json::Value::Null, serde_json::Value::Null, serde_json::json!("from the mesh file"), report)
        }
        Meshed::Labels(MeshedLabels { spacing, unit, meshed, report, t_read, t_report }) => {
            if options.length_unit.is_none() {
                request.length_unit = unit;
            }
            timings.push("read", t_read);
            timings.push("report", t_report);
            timings.push("mesh", meshed.timings.total());
            timings.extend_prefixed("mesh_", &meshed.timings);
            // The inference names the cut cells itself (stage `border`, with what it leaves out
            // for them), so the mesher's copy of that warning is not repeated.
            warnings.extend(meshed.warnings.iter().filter(|w| w.kind != "cut_cells").map(|w| w.clone().in_stage("mesh")));
            let mesher = serde_json::json!(mesh_options.mesher.as_str());
            (meshed.mesh, mesher, serde_json::json!(spacing), serde_json::json!(mesh_options.border.as_str()), report)
        }
    };
    let voxel = spacing.as_array().and_then(|s| s.iter().filter_map(|v| v.as_f64()).reduce(f64::min));
    let (annulus, angles_json) = options.angles_for(voxel)?;
    request.annulus = annulus;
    let validation = mesh.validate();
    if !validation.is_valid() {
        let first = validation.errors().next().map(|v| v.to_string()).unwrap_or_default();
        return Err(RunError::InvalidMesh { input: input.to_string(), first });
    }
    let clock = Instant::now();
    let geometry = MeshGeometry::new(&mesh);
    let (inference, stages) = infer(&geometry, &request).map_err(|source| RunError::Infer { input: input.to_string(), source })?;
    let t_infer = clock.elapsed().as_secs_f64();
    // The inference's stages under their own names, then two totals: all geometry stages, and
    // the whole inference.
    timings.extend_prefixed("", &stages);
    timings.push("geometry", stages.total_of("geometry"));
    timings.push("inference_total", t_infer);
    let provenance = Provenance::of_run(options_json(is_labels.then_some(mesh_options), options), records);
    let mut value = serde_json::json!({
        "schema": SCHEMA_ID,
        "provenance": provenance,
        "input": input,
        "mesher": mesher,
        "border": border,
        "spacing": spacing,
        "unit": request.length_unit,
        "mesh": serde_json::to_value(MeshCounts::of(&mesh)).unwrap_or_default(),
        "timings_s": timings,
        "angles": angles_json,
        "mesh_report": mesh_report,
    });
    warnings.extend(inference.warnings.iter().cloned());
    if let (Some(obj), Ok(serde_json::Value::Object(inf))) = (value.as_object_mut(), serde_json::to_value(&inference)) {
        for (k, v) in inf {
            obj.insert(k, v);
        }
        obj.insert("warnings".into(), serde_json::to_value(WarningsReport::of(&warnings)).unwrap_or_default());
    }
    Ok(InferOutcome { mesh, report: inference, warnings, json: value })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_the_librarys() {
        let options = InferOptions::default();
        let request = options.request().unwrap();
        assert_eq!(request, InferenceRequest::default());
        assert_eq!(MeshOptions::default().min_distance, 3);
    }

    #[test]
    fn bad_options_are_refused_with_what_is_accepted() {
        let unknown = InferOptions { tension: vec!["nope".into()], ..InferOptions::default() };
        assert!(unknown.request().unwrap_err().to_string().contains("accepted: yd, pyd"));
        let stress = InferOptions { stress: true, pressure: None, ..InferOptions::default() };
        assert!(stress.request().unwrap_err().to_string().contains("needs pressures"));
        let annulus = InferOptions { annulus: vec![5.0, 2.0, 1.0], ..InferOptions::default() };
        assert!(annulus.angles_for(Some(1.0)).is_err());
        let on_mesh = InferOptions { angles: AngleChoice::Annulus, ..InferOptions::default() };
        assert!(on_mesh.angles_for(None).unwrap_err().to_string().contains("--voxel-size"));
        for name in ["auto", "annulus", "extrapolated", "first-ring"] {
            assert_eq!(AngleChoice::from_name(name).map(AngleChoice::as_str), Some(name));
        }
    }

    #[test]
    fn auto_angles_scale_the_annulus_by_the_voxel() {
        let (annulus, json) = InferOptions::default().angles_for(Some(0.5)).unwrap();
        let a = annulus.expect("an annulus on a label image");
        let [inner, outer, slab] = AnnulusSpec::DEFAULT_VOXELS;
        assert_eq!((a.inner, a.outer, a.slab), (0.5 * inner, 0.5 * outer, 0.5 * slab));
        assert_eq!(json["voxel_size"], 0.5);
        let (none, json) = InferOptions::default().angles_for(None).unwrap();
        assert!(none.is_none());
        assert_eq!(json["estimator"], "first-ring");
    }
}
