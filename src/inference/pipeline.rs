//! One inference request on one mesh: the requested tension methods, then pressures from the
//! first requested tension method, then stress — computing through [`MeshGeometry`] only the
//! quantities the request needs (angles and lengths for angle methods; Gram blocks for the
//! variational methods; curvature only for Laplace pressures; membrane tensors only for stress),
//! and timing each stage so that this is visible.

use std::time::Instant;

use rayon::prelude::*;

use crate::geometry::annulus_angles::AnnulusSpec;
use crate::geometry::{AngleEstimator, MeshGeometry};

use super::adapter;
use super::pressures::{PressureMethod, laplace_pressures, variational_pressures};
use super::report::InferenceReport;
use crate::core::{StageTimings, Warning};
use super::stress::cell_stresses;
use super::tensions::{GramBlocks, TensionMethod, TensionOptions, TensionResult, infer_tensions, variational_tensions};
use super::uncertainty::StdErrorMethod;
use super::{InferenceError, JunctionData};

/// What to infer. [`Default`] is the `mechatlas infer` command's default on a mesh input:
/// Young–Dupré tensions (SN eq. 10) with junction-length weighting, first-ring angles,
/// variational pressures (SN §B.3), no stress, lengths in µm. On a label image the command's
/// default is [`InferenceRequest::for_label_image`] (annulus angles at the voxel scale).
#[derive(Debug, Clone, PartialEq)]
pub struct InferenceRequest {
    /// Tension methods, in output order; pressures and stress use the first one that succeeds.
    pub tensions: Vec<TensionMethod>,
    /// Junction-length weighting of the angle methods (SN eq. 42).
    pub length_weighting: bool,
    /// How junction angles are measured (see [`AngleEstimator`]); with `annulus`, only on the
    /// lines the annulus cannot fit.
    pub angle_estimator: AngleEstimator,
    /// Read the junction angles of the angle methods from fits over this annulus around each
    /// line ([`crate::geometry::annulus_angles`]: beyond the distortion a segmentation leaves
    /// near junctions). `None`: the angles of `angle_estimator` everywhere.
    pub annulus: Option<AnnulusSpec>,
    /// Pressure method (exterior pressure 0), solved from the first successful tension method;
    /// `None` skips pressures (and so stress).
    pub pressure: Option<PressureMethod>,
    /// Area weighting of Laplace's law (SN eq. 46).
    pub area_weighting: bool,
    /// Per-cell stress tensors (SN eq. 53); needs pressures.
    pub stress: bool,
    /// How tension standard errors are estimated ([`super::uncertainty`]); variational pressures
    /// propagate them, Laplace pressures use their own residuals (`None` withholds both).
    pub std_errors: StdErrorMethod,
    /// Length unit of the mesh coordinates (e.g. "µm"), carried into pressure units.
    pub length_unit: String,
}

impl Default for InferenceRequest {
    fn default() -> Self {
        Self {
            tensions: vec![TensionMethod::YoungDupre],
            length_weighting: true,
            angle_estimator: AngleEstimator::default(),
            annulus: None,
            pressure: Some(PressureMethod::Variational),
            area_weighting: true,
            stress: false,
            std_errors: StdErrorMethod::Model,
            length_unit: "µm".into(),
        }
    }
}

impl InferenceRequest {
    /// The `mechatlas infer` default for a mesh made from a label image with voxel spacing
    /// `spacing` `(sz, sy, sx)`: [`Default`] with the junction angles of the angle methods read
    /// from annulus fits ([`AnnulusSpec::default_for_voxel`]) scaled by the finest voxel side, and
    /// first-ring angles on the lines the annulus cannot fit. The finest side, because on
    /// z-anisotropic images an annulus scaled by the coarse z side reaches across the cells (and
    /// the cell-size guard then leaves most lines to the first ring): on six segmented
    /// equilibria at 128³ with z×2 voxels the median error is 8.1 % scaled by the finest side
    /// against 13.0 % by the coarsest (docs/benchmarks.md); both are the same on isotropic voxels.
    pub fn for_label_image(spacing: [f64; 3]) -> Self {
        let finest = spacing.into_iter().fold(f64::INFINITY, f64::min);
        Self { annulus: Some(AnnulusSpec::default_for_voxel(finest)), ..Self::default() }
    }
}

/// Runs `request` on `geometry`. When several tension methods are requested, a method that
/// refuses is left out and named in the warnings (pressures and stress then use the first method
/// that succeeded); the error is returned only when every requested method refuses. Returns the report and the per-stage wall times in seconds,
/// keyed `geometry_junctions`, `geometry_gram`, `geometry_curvature`, `geometry_stress`,
/// `tension_<method>` (each method's own time; they run in parallel), `tensions_wall`,
/// `pressure`, `stress` (only the stages that ran).
///
/// Crop faces (faces on the image border, docs/design.md "Crop faces") enter no equation; the
/// cells they cut get no pressure and no stress (absent from the report) and are named in a
/// warning. Errors when the mesh has no cell, or when every cell is cut.
pub fn infer(geometry: &MeshGeometry<'_>, request: &InferenceRequest) -> Result<(InferenceReport, StageTimings), InferenceError> {
    let mesh = geometry.mesh();
    let cells = mesh.topology().cells.len();
    if cells == 0 {
        let crop = if mesh.has_crop_faces() { " and crop faces" } else { "" };
        return Err(InferenceError::NoCell { crop });
    }
    let cut = mesh.cut_cells();
    if cut.len() == cells {
        let shown: Vec<String> = cut.iter().take(10).map(|c| c.to_string()).collect();
        let more = if cut.len() > 10 { ", …" } else { "" };
        return Err(InferenceError::AllCellsCut { cells, examples: format!("{}{more}", shown.join(", ")) });
    }
    let mut timings = StageTimings::default();
    let mut lap = Instant::now();
    let mut mark = |name: &'static str, timings: &mut StageTimings| {
        timings.push(name, lap.elapsed().as_secs_f64());
        lap = Instant::now();
    };
    let mut extra_warnings = Vec::new();
    if let Some(finding) = mesh.cut_cells_finding() {
        extra_warnings.push(finding.in_stage("border"));
    }

    let needs_angles = request.tensions.iter().any(|m| *m != TensionMethod::Variational);
    let needs_gram = request.tensions.contains(&TensionMethod::Variational)
        || request.pressure == Some(PressureMethod::Variational);
    let junctions: Option<JunctionData> = needs_angles.then(|| {
        let (data, w) = match &request.annulus {
            Some(spec) => {
                let (data, w, _) = adapter::junction_data_annulus(geometry, spec, request.angle_estimator);
                (data, w)
            }
            None => adapter::junction_data(geometry, request.angle_estimator),
        };
        extra_warnings.extend(w.into_iter().map(|w| w.in_stage("geometry")));
        data
    });
    if needs_angles {
        mark("geometry_junctions", &mut timings);
    }
    let gram: Option<GramBlocks> = needs_gram.then(|| adapter::gram_blocks(geometry));
    if needs_gram {
        mark("geometry_gram", &mut timings);
    }

    let options = TensionOptions { length_weighting: request.length_weighting, std_errors: request.std_errors };
    // The methods are independent: solved in parallel (each solve is sequential inside, so the
    // results do not depend on the thread count); each keeps its own wall time, and
    // `tensions_wall` is the time of the whole stage.
    let solved: Vec<(f64, Result<TensionResult, InferenceError>)> = request
        .tensions
        .par_iter()
        .map(|&method| {
            let t = Instant::now();
            let result = match (method, &junctions, &gram) {
                (TensionMethod::Variational, _, Some(g)) => variational_tensions(g).map(|t| match request.std_errors {
                    StdErrorMethod::Model => t,
                    StdErrorMethod::Jackknife => t.without_std_errors(
                        StdErrorMethod::Jackknife,
                        "not estimable by the jackknife: the variational method uses no junction lines to resample",
                    ),
                    StdErrorMethod::None => t.without_std_errors(StdErrorMethod::None, "not requested (--std-errors none)"),
                }),
                (_, Some(j), _) => infer_tensions(method, j, &options),
                _ => unreachable!("inputs are built for every requested method"),
            };
            (t.elapsed().as_secs_f64(), result)
        })
        .collect();
    // With several methods, one method's refusal (e.g. Lami at a 180° junction) must not hide
    // the others' results: it becomes a warning naming the method and why, and the method is
    // absent from the report. A single requested method, or every method refusing, is an error.
    let mut tensions = Vec::with_capacity(solved.len());
    let mut first_error = None;
    let several = request.tensions.len() > 1;
    for (&method, (dt, result)) in request.tensions.iter().zip(solved) {
        timings.push(format!("tension_{}", method.name()), dt);
        match result {
            Ok(t) => tensions.push(t),
            Err(e) if several => {
                extra_warnings.push(
                    Warning::unreliable("method_refused", format!("refused: {e}")).in_stage(&format!("tensions/{}", method.name())),
                );
                first_error.get_or_insert(e);
            }
            Err(e) => return Err(e),
        }
    }
    if let (true, Some(e)) = (tensions.is_empty(), first_error) {
        return Err(e);
    }
    if !request.tensions.is_empty() {
        mark("tensions_wall", &mut timings);
    }

    let pressures = match (request.pressure, tensions.first()) {
        (None, _) => None,
        (Some(_), None) => {
            extra_warnings
                .push(Warning::warning("stage_skipped", "no tension method requested, pressures skipped").in_stage("pressures"));
            None
        }
        (Some(PressureMethod::Laplace), Some(t)) => {
            let (input, w) = adapter::laplace_input(geometry, &request.length_unit, request.area_weighting);
            extra_warnings.extend(w.into_iter().map(|w| w.in_stage("geometry")));
            mark("geometry_curvature", &mut timings);
            let p = laplace_pressures(&input, &t.estimate)?.without_cells(&cut);
            mark("pressure", &mut timings);
            Some(p)
        }
        (Some(PressureMethod::Variational), Some(t)) => {
            let g = gram.as_ref().expect("Gram blocks are built for variational pressures");
            let p = variational_pressures(g, &t.estimate, &request.length_unit)?.without_cells(&cut);
            mark("pressure", &mut timings);
            Some(p)
        }
    };

    let stress = match (request.stress, &pressures, tensions.first()) {
        (false, _, _) => None,
        (true, Some(p), Some(t)) => {
            let inputs = adapter::stress_inputs(geometry);
            mark("geometry_stress", &mut timings);
            let s = cell_stresses(&inputs, &t.estimate, &p.estimate)?;
            mark("stress", &mut timings);
            Some(s)
        }
        (true, _, _) => {
            extra_warnings.push(Warning::warning("stage_skipped", "needs tensions and pressures; skipped").in_stage("stress"));
            None
        }
    };
    let pressures = match request.std_errors {
        StdErrorMethod::None => pressures.map(|p| p.without_std_errors("not requested (--std-errors none)")),
        _ => pressures,
    };
    let mut report = InferenceReport::new(tensions, pressures, stress);
    report.warnings.extend(extra_warnings);
    Ok((report, timings))
}
