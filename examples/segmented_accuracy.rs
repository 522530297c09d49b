//! Accuracy of the junction-angle estimators on segmented images (issue 19's measurement
//! harness): a truth mesh with known tensions and pressures is rasterised (exact labels) and
//! imaged (membrane signal, Gaussian PSF σ = (2, 1, 1) lateral voxels, Poisson + read noise),
//! segmented by `synth::segment` with fixed seeds, meshed by the default DW mesher, and its
//! tensions (Young–Dupré, length-weighted) and variational pressures are inferred with each
//! angle estimator; the errors are the study's gauge-matched ones (`study::metrics`).
//!
//! ```text
//! cargo run --release --example segmented_accuracy -- [--scene benchmark|cluster:CELLS:SEED]...
//!     [--box 128,192,256] [--zfactor 1,2] [--bands] [--jsonl FILE] [--save-labels DIR]
//! ```
//! `benchmark` is the peers' 6-cell equilibrium (`../shared/fixtures/foambryo/`; its tensions
//! are foambryo's inference on that mesh, the truth to ~1e-4). `--bands` adds narrow annuli
//! (linear fits) to measure how far from the junction the segmentation distorts the tangents.

use mechatlas::core::vector::bounding_box;
use mechatlas::geometry::annulus_angles::{AnnulusSpec, annulus_line_angles};
use mechatlas::geometry::{AngleEstimator, MeshGeometry};
use mechatlas::image::LabelImage;
use mechatlas::inference::adapter::{gram_blocks, junction_data, laplace_input};
use mechatlas::inference::{JunctionData, TensionMethod, TensionOptions, TripleJunction, infer_tensions, laplace_pressures, variational_pressures};
use mechatlas::mesh::MultiMaterialMesh;
use mechatlas::mesher::{Mesher, dw::DwOptions, mesh_image};
use mechatlas::study::metrics::{pressure_errors, tension_errors};
use mechatlas::study::scene::{SceneKind, SceneTruth, equilibrium_angles};
use mechatlas::study::set::match_labels;
use mechatlas::synth::{
    Grid, GridSpec, MembraneSpec, OpticsSpec, SegmentSpec, apply_optics, membrane_image, rasterise_labels, segment, to_u16,
};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;
use std::time::Instant;

type Approach = (String, Box<dyn Fn(&MeshGeometry<'_>, [f64; 2]) -> JunctionData>);

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let get = |flag: &str| args.iter().position(|a| a == flag).and_then(|i| args.get(i + 1)).cloned();
    let list = |flag: &str, default: &str| -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for (i, a) in args.iter().enumerate() {
            if a == flag {
                out.extend(args[i + 1].split(',').map(String::from));
            }
        }
        if out.is_empty() { default.split(',').map(String::from).collect() } else { out }
    };
    let scenes = list("--scene", "benchmark");
    let boxes: Vec<usize> = list("--box", "128").iter().map(|s| s.parse()).collect::<Result<_, _>>()?;
    let zfactors: Vec<f64> = list("--zfactor", "1").iter().map(|s| s.parse()).collect::<Result<_, _>>()?;
    let bands = args.iter().any(|a| a == "--bands");
    let inputs = list("--inputs", "exact,segmented");
    let mut jsonl = match get("--jsonl") {
        Some(p) => Some(std::fs::OpenOptions::new().create(true).append(true).open(p)?),
        None => None,
    };
    let save = get("--save-labels");

    for scene in &scenes {
        let (mesh, truth) = load_scene(scene)?;
        for &b in &boxes {
            for &zf in &zfactors {
                let (lo, hi) = bounding_box(mesh.vertices());
                let extent = (0..3).map(|a| hi[a] - lo[a]).fold(0.0, f64::max);
                let margin = 10usize;
                let h = extent / (b - 1 - 2 * margin) as f64;
                let spacing = [h * zf, h, h];
                let grid = Grid::fit(&mesh, &GridSpec { spacing, margin: margin as f64 * h, ..GridSpec::default() })?;
                let t = Instant::now();
                let exact = rasterise_labels(&mesh, &grid)?;
                let mut image = membrane_image(&mesh, &grid, &MembraneSpec::for_spacing(spacing))?;
                apply_optics(&mut image, &OpticsSpec { psf_sigma: [2.0 * h, h, h], seed: 1, ..OpticsSpec::default() })?;
                let stack = to_u16(&image);
                drop(image);
                let segmented = segment(&stack, &SegmentSpec::default())?;
                let (segmented, record) = match_labels(&exact, &segmented);
                let min_dice = record.dice.values().copied().fold(1.0, f64::min);
                eprintln!(
                    "{scene} box {b} z×{zf}: shape {:?}, imaged in {:.1} s, min Dice {min_dice:.4}, missing {:?}, extra {}",
                    grid.shape,
                    t.elapsed().as_secs_f64(),
                    record.missing,
                    record.extra
                );
                if let Some(dir) = &save {
                    let d = Path::new(dir);
                    std::fs::create_dir_all(d)?;
                    let tag = format!("{}_{b}_z{zf}", scene.replace(':', "-"));
                    std::fs::write(
                        d.join(format!("{tag}_truth.json")),
                        serde_json::to_string_pretty(&serde_json::json!({"truth": &truth, "spacing": spacing}))?,
                    )?;
                    if d.join(format!("{tag}_image.tif")).is_file() && args.iter().any(|a| a == "--keep-images") {
                        eprintln!("{tag}: images kept");
                    } else {
                    mechatlas::synth::write_label_image(&d.join(format!("{tag}_exact.tif")), &exact)?;
                    mechatlas::synth::write_label_image(&d.join(format!("{tag}_segmented.tif")), &segmented)?;
                    mechatlas::synth::write_u16_stack(&d.join(format!("{tag}_image.tif")), &stack)?;
                    }
                }
                let tag = format!("{}_{b}_z{zf}", scene.replace(':', "-"));
                for input in &inputs {
                    // `skimage`: the independent segmentation of the saved image
                    // (comparisons/independent_segmentation/segment_skimage.py), relabelled
                    // to the truth's labels like ours.
                    let external;
                    let labels: &LabelImage = match input.as_str() {
                        "exact" => &exact,
                        "segmented" => &segmented,
                        other => {
                            let dir = save.as_deref().ok_or_else(|| anyhow::anyhow!("input {other} needs --save-labels DIR"))?;
                            let path = Path::new(dir).join(format!("{tag}_{other}.tif"));
                            let Ok(read) = mechatlas::image::read_labels(&path, Some(spacing)) else {
                                eprintln!("{}: absent, skipped", path.display());
                                continue;
                            };
                            let (matched, rec) = match_labels(&exact, &read);
                            eprintln!("{other}: min Dice {:.4}, missing {:?}, extra {}", rec.dice.values().copied().fold(1.0, f64::min), rec.missing, rec.extra);
                            // Relabelled to the truth's labels, for the peers to run on the same labels.
                            mechatlas::synth::write_label_image(&Path::new(dir).join(format!("{tag}_{other}_matched.tif")), &matched)?;
                            external = matched;
                            &external
                        }
                    };
                    let t = Instant::now();
                    let meshed = mesh_image(labels, &Mesher::Dw(DwOptions::default()))?;
                    let mesh_s = t.elapsed().as_secs_f64();
                    let m = &meshed.mesh;
                    let only = std::env::var("ACC_ONLY").ok();
                    for (name, approach) in approaches(bands) {
                        if only.as_ref().is_some_and(|o| !o.split(';').any(|o| name == o)) {
                            continue;
                        }
                        let geometry = MeshGeometry::new(m);
                        let t = Instant::now();
                        let junctions = approach(&geometry, [h, h * zf.max(1.0)]);
                        let (te, pe, pl) = match infer_tensions(TensionMethod::YoungDupre, &junctions, &TensionOptions::default()) {
                            Ok(r) => {
                                let pairs: Vec<([u32; 2], f64)> = r.estimate.interfaces.iter().zip(&r.estimate.values).filter_map(|(p, v)| v.map(|v| (*p, v))).collect();
                                let te = tension_errors(&pairs, &truth);
                                let p = variational_pressures(&gram_blocks(&geometry), &r.estimate, "truth")?;
                                let pp: Vec<(u32, f64)> = p.estimate.cells.iter().zip(&p.estimate.values).filter_map(|(c, v)| v.map(|v| (*c, v))).collect();
                                let pe = pressure_errors(&pp, &truth, te.scale);
                                let (input, _) = laplace_input(&geometry, "truth", true);
                                let pl = laplace_pressures(&input, &r.estimate).ok().and_then(|p| {
                                    let pp: Vec<(u32, f64)> = p.estimate.cells.iter().zip(&p.estimate.values).filter_map(|(c, v)| v.map(|v| (*c, v))).collect();
                                    pressure_errors(&pp, &truth, te.scale).median
                                });
                                (te.median, pe.median, pl)
                            }
                            Err(e) => {
                                eprintln!("{name}: {e}");
                                (None, None, None)
                            }
                        };
                        let infer_s = t.elapsed().as_secs_f64();
                        let angle_err = angle_errors(&junctions, &truth);
                        let pct = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{:.2}", 100.0 * v));
                        println!(
                            "{scene:>12} {b:>4} z{zf:<3} {input:>9} {name:>22}  tension {:>6} %  pressure {:>6} %  laplace {:>6} %  angle {:>5.2}°  lines {:>3}  mesh {mesh_s:.2} s  infer {infer_s:.3} s",
                            pct(te),
                            pct(pe),
                            pct(pl),
                            angle_err,
                            junctions.triple_junctions.len()
                        );
                        if let Some(f) = jsonl.as_mut() {
                            let row = serde_json::json!({
                                "scene": scene, "box": b, "zfactor": zf, "input": input, "approach": name,
                                "tension_median": te, "pressure_median": pe, "laplace_median": pl, "angle_median_deg": angle_err,
                                "mesh_s": mesh_s, "infer_s": infer_s, "min_dice": min_dice,
                            });
                            writeln!(f, "{row}")?;
                        }
                    }
                }
            }
        }
    }
    Ok(())
}

/// Median |θ − θ*| (degrees) over every region of every triple line, θ* the equilibrium angle of
/// the true tensions.
fn angle_errors(j: &JunctionData, truth: &SceneTruth) -> f64 {
    let mut e = Vec::new();
    for tj in &j.triple_junctions {
        let [a, b, c] = tj.materials;
        let (Some(gab), Some(gac), Some(gbc)) = (truth.tension(a, b), truth.tension(a, c), truth.tension(b, c)) else { continue };
        let Some(th) = equilibrium_angles(gab, gac, gbc) else { continue };
        for r in 0..3 {
            e.push((tj.angles[r] - th[r]).abs().to_degrees());
        }
    }
    if std::env::var_os("ACC_DEBUG").is_some() {
        for (i, tj) in j.triple_junctions.iter().enumerate() {
            eprintln!("  {:?} len {:.3} err {:?}", tj.materials, tj.length, &e[3 * i.min(e.len() / 3 - 1)..3 * i.min(e.len() / 3 - 1) + 3]);
        }
    }
    e.sort_by(f64::total_cmp);
    if e.is_empty() { f64::NAN } else { e[e.len() / 2] }
}

fn approaches(bands: bool) -> Vec<Approach> {
    let mut v: Vec<Approach> = vec![
        ("first-ring".into(), Box::new(|g: &MeshGeometry<'_>, _h: [f64; 2]| junction_data(g, AngleEstimator::FirstRing).0)),
    ];
    let annuli: &[(f64, f64, f64, bool)] = &[(2.0, 8.0, 4.0, false), (3.0, 8.0, 4.0, false), (2.0, 10.0, 5.0, false), (3.0, 10.0, 5.0, false), (2.0, 12.0, 6.0, false), (3.0, 12.0, 6.0, false), (3.0, 14.0, 7.0, false), (3.0, 16.0, 6.0, false), (3.0, 18.0, 8.0, false), (4.0, 18.0, 6.0, false), (3.0, 16.0, 6.0, true), (3.0, 18.0, 8.0, true), (4.0, 18.0, 6.0, true)];
    for &(r1, r2, slab, by_max) in annuli {
        v.push((
            format!("annulus[{r1},{r2}]s{slab}{}", if by_max { "@max" } else { "" }),
            Box::new(move |g: &MeshGeometry<'_>, h: [f64; 2]| {
                let spec = AnnulusSpec::scaled(if by_max { h[1] } else { h[0] }, r1, r2, slab);
                annulus_junctions(g, &spec)
            }),
        ));
    }
    if bands {
        for r in [0.5f64, 1.5, 2.5, 3.5, 5.0, 7.0, 9.0] {
            v.push((
                format!("band[{r},{}]", r + 2.0),
                Box::new(move |g: &MeshGeometry<'_>, h: [f64; 2]| {
                    let spec = AnnulusSpec { quadratic: false, ..AnnulusSpec::scaled(h[0], r, r + 2.0, 3.0) };
                    annulus_junctions(g, &spec)
                }),
            ));
        }
    }
    v
}

fn annulus_junctions(g: &MeshGeometry<'_>, spec: &AnnulusSpec) -> JunctionData {
    // Lines the annulus cannot fit keep their first-ring angles.
    let (mut data, _) = junction_data(g, AngleEstimator::FirstRing);
    let topo = g.mesh().topology();
    let angles = annulus_line_angles(g.mesh(), spec);
    for tj in data.triple_junctions.iter_mut() {
        let l = topo.lines.iter().position(|l| l.materials == tj.materials).expect("a junction of the topology");
        if let Some(a) = angles[l] {
            *tj = TripleJunction { angles: a, ..*tj };
        }
    }
    data
}

fn load_scene(scene: &str) -> anyhow::Result<(MultiMaterialMesh, SceneTruth)> {
    if scene == "benchmark" {
        let dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/fixtures/foambryo"));
        let mesh = mechatlas::io::read_mesh(&dir.join("Benchmark_original_mesh.rec"))?.mesh;
        let read = |name: &str| -> anyhow::Result<Vec<(Vec<u32>, f64)>> {
            Ok(std::fs::read_to_string(dir.join(name))?
                .lines()
                .filter(|l| !l.trim().is_empty())
                .map(|l| {
                    let f: Vec<&str> = l.split_whitespace().collect();
                    let (k, v) = f.split_at(f.len() - 1);
                    (k.iter().map(|k| k.parse().unwrap()).collect(), v[0].parse().unwrap())
                })
                .collect())
        };
        let tensions: BTreeMap<String, f64> = read("reference_tensions.txt")?.into_iter().map(|(k, v)| (format!("{}-{}", k[0], k[1]), v)).collect();
        let pressures: BTreeMap<String, f64> = read("reference_pressures.txt")?.into_iter().map(|(k, v)| (k[0].to_string(), v)).collect();
        return Ok((mesh, SceneTruth { name: scene.into(), kind: SceneKind::Simulated, cells: 6, tensions, pressures }));
    }
    let parts: Vec<&str> = scene.split(':').collect();
    anyhow::ensure!(parts.len() == 3 && parts[0] == "cluster", "scene `{scene}`: accepted benchmark or cluster:CELLS:SEED");
    let (cells, seed): (usize, u64) = (parts[1].parse()?, parts[2].parse()?);
    let spec = mechatlas::sim::SceneSpec { cells, seed, triangles: 1500 * cells, attempts: 3, ..Default::default() };
    let r = mechatlas::sim::simulate(&spec)?;
    anyhow::ensure!(r.truth.residuals.converged, "{scene}: not converged");
    let truth = SceneTruth { name: scene.into(), kind: SceneKind::Simulated, cells, tensions: r.truth.tensions.clone(), pressures: r.truth.pressures.clone() };
    Ok((r.relaxed.mesh, truth))
}

