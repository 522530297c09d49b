//! Coverage of the tension standard errors on simulated foams (issue 21, item 4): the fraction of
//! interfaces whose interval `γ̂ ± 1.96·SE` contains the true tension, for the `model` and the
//! `jackknife` estimates, on three inputs of each foam — the simulated mesh itself (`mesh`), its
//! exact label image (`exact`) and the segmentation of its synthetic microscopy image
//! (`segmented`; PSF σ = (2, 1, 1) voxels, Poisson + read noise, as in `segmented_accuracy`).
//! The inference is `mechatlas infer`'s default for each input (Young–Dupré, length-weighted;
//! first-ring angles on the mesh, annulus angles on the images); `mesh-extrapolated` is the
//! simulated mesh with the second-order angles (`--angles extrapolated`), whose discretisation
//! bias is far smaller than the first ring's. The truth is brought to the
//! estimate's gauge (the same mean over the interfaces present in both) before the comparison.
//!
//! ```text
//! cargo run --release --example std_error_coverage -- [--foams 12] [--cells 8] [--box 96]
//!     [--inputs mesh,mesh-extrapolated,exact,segmented] [--jsonl FILE]
//! ```
//! Prints one line per foam, input and estimate, then the pooled coverage and the median
//! `|γ̂ − γ| / SE` per input and estimate (≈ 0.67 when the errors are calibrated).

use mechatlas::core::vector::bounding_box;
use mechatlas::geometry::{AngleEstimator, MeshGeometry};
use mechatlas::inference::{InferenceRequest, StdErrorMethod, TensionResult, infer};
use mechatlas::mesh::MultiMaterialMesh;
use mechatlas::mesher::{Mesher, dw::DwOptions, mesh_image};
use mechatlas::study::set::match_labels;
use mechatlas::synth::{
    Grid, GridSpec, MembraneSpec, OpticsSpec, SegmentSpec, apply_optics, membrane_image, rasterise_labels, segment, to_u16,
};
use std::collections::BTreeMap;
use std::io::Write;

/// Per (input, estimate): interfaces seen, interfaces covered, not-estimable count, and the
/// standardised errors `|γ̂ − γ| / SE`.
type Tally = BTreeMap<(String, &'static str), (usize, usize, usize, Vec<f64>)>;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let get = |flag: &str, default: &str| -> String {
        args.iter().position(|a| a == flag).and_then(|i| args.get(i + 1)).cloned().unwrap_or_else(|| default.to_string())
    };
    let foams: u64 = get("--foams", "12").parse()?;
    let cells: usize = get("--cells", "8").parse()?;
    let box_size: usize = get("--box", "96").parse()?;
    let inputs: Vec<String> = get("--inputs", "mesh,exact,segmented").split(',').map(String::from).collect();
    let mut jsonl = match args.iter().position(|a| a == "--jsonl").and_then(|i| args.get(i + 1)) {
        Some(p) => Some(std::fs::OpenOptions::new().create(true).append(true).open(p)?),
        None => None,
    };
    let mut tally: Tally = BTreeMap::new();
    for seed in 0..foams {
        let spec = mechatlas::sim::SceneSpec { cells, seed, triangles: 1500 * cells, attempts: 3, ..Default::default() };
        let sim = match mechatlas::sim::simulate(&spec) {
            Ok(s) if s.truth.residuals.converged => s,
            Ok(_) => {
                eprintln!("foam {seed}: not converged, skipped");
                continue;
            }
            Err(e) => {
                eprintln!("foam {seed}: {e}, skipped");
                continue;
            }
        };
        let truth = sim.truth.tensions.clone();
        let mesh = sim.relaxed.mesh;
        let (lo, hi) = bounding_box(mesh.vertices());
        let extent = (0..3).map(|a| hi[a] - lo[a]).fold(0.0, f64::max);
        let margin = 10usize;
        let h = extent / (box_size - 1 - 2 * margin) as f64;
        let spacing = [h; 3];
        let grid = Grid::fit(&mesh, &GridSpec { spacing, margin: margin as f64 * h, ..GridSpec::default() })?;
        let exact = inputs.iter().any(|i| i == "exact" || i == "segmented").then(|| rasterise_labels(&mesh, &grid)).transpose()?;
        for input in &inputs {
            let (meshed, request): (MultiMaterialMesh, InferenceRequest) = match input.as_str() {
                "mesh" => (mesh.clone(), InferenceRequest::default()),
                "mesh-extrapolated" => {
                    (mesh.clone(), InferenceRequest { angle_estimator: AngleEstimator::Extrapolated, ..InferenceRequest::default() })
                }
                "exact" | "segmented" => {
                    let exact = exact.as_ref().expect("rasterised for the image inputs");
                    let labels = if input == "exact" {
                        exact.clone()
                    } else {
                        let mut image = membrane_image(&mesh, &grid, &MembraneSpec::for_spacing(spacing))?;
                        apply_optics(&mut image, &OpticsSpec { psf_sigma: [2.0 * h, h, h], seed: 1, ..OpticsSpec::default() })?;
                        let segmented = segment(&to_u16(&image), &SegmentSpec::default())?;
                        match_labels(exact, &segmented).0
                    };
                    (mesh_image(&labels, &Mesher::Dw(DwOptions::default()))?.mesh, InferenceRequest::for_label_image(spacing))
                }
                other => anyhow::bail!("input `{other}`: accepted mesh, mesh-extrapolated, exact, segmented"),
            };
            let geometry = MeshGeometry::new(&meshed);
            for std_errors in [StdErrorMethod::Model, StdErrorMethod::Jackknife] {
                let request = InferenceRequest { pressure: None, std_errors, ..request.clone() };
                let report = match infer(&geometry, &request) {
                    Ok((r, _)) => r,
                    Err(e) => {
                        eprintln!("foam {seed} {input}: {e}");
                        continue;
                    }
                };
                let Some(t) = report.tensions.as_ref().and_then(|t| t.first()) else { continue };
                let (seen, covered, missing, z) = coverage(t, &truth);
                let entry = tally.entry((input.clone(), std_errors.name())).or_default();
                entry.0 += seen;
                entry.1 += covered;
                entry.2 += missing;
                entry.3.extend(&z);
                println!(
                    "foam {seed:>3} {input:>9} {:>9}: {covered:>3}/{seen:<3} covered, {missing:>3} not estimable, ν = {}",
                    std_errors.name(),
                    t.degrees_of_freedom
                );
                if let Some(f) = jsonl.as_mut() {
                    let row = serde_json::json!({"foam": seed, "cells": cells, "box": box_size, "input": input,
                        "estimate": std_errors.name(), "seen": seen, "covered": covered, "not_estimable": missing,
                        "dof": t.degrees_of_freedom, "z": z});
                    writeln!(f, "{row}")?;
                }
            }
        }
    }
    println!("\npooled over the foams ({cells} cells, box {box_size}):");
    for ((input, estimate), (seen, covered, missing, mut z)) in tally {
        z.sort_by(f64::total_cmp);
        let median = if z.is_empty() { f64::NAN } else { z[z.len() / 2] };
        println!(
            "{input:>9} {estimate:>9}: coverage {:.1} % ({covered}/{seen}), not estimable {missing}, median |error|/SE {median:.2}",
            100.0 * covered as f64 / seen.max(1) as f64
        );
    }
    Ok(())
}

/// `(interfaces with an estimable SE and a truth, those covered by ±1.96·SE, determined
/// interfaces with a null SE, |γ̂ − s·γ| / SE of each)`; `s` brings the truth to the estimate's
/// gauge over the interfaces present in both.
fn coverage(t: &TensionResult, truth: &BTreeMap<String, f64>) -> (usize, usize, usize, Vec<f64>) {
    let common: Vec<(&str, f64, f64)> =
        t.values.iter().filter_map(|(k, g)| truth.get(k).map(|&tr| (k, g, tr))).collect();
    let (sum_g, sum_t) = common.iter().fold((0.0, 0.0), |a, c| (a.0 + c.1, a.1 + c.2));
    let s = sum_g / sum_t;
    let mut z = Vec::new();
    let mut missing = 0;
    for &(k, g, tr) in &common {
        match t.std_errors.get(k) {
            Some(se) if se > 0.0 => z.push((g - s * tr).abs() / se),
            _ => missing += 1,
        }
    }
    let covered = z.iter().filter(|&&z| z <= 1.96).count();
    (z.len(), covered, missing, z)
}
