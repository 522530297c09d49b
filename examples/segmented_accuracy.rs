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
use mechatlas::geometry::annulus_angles::{AnnulusSpec, EdgeFit, annulus_edge_fits, annulus_line_angles, mean_angles};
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
                    if std::env::var_os("ACC_DEBUG").is_some() {
                        debug_lines(&MeshGeometry::new(m), &truth, h, &format!("{tag} {input}"));
                    }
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
                                if std::env::var_os("ACC_DEBUG").is_some() {
                                    let errs: Vec<String> = pairs.iter().filter_map(|([a, b], g)| truth.tension(*a, *b).map(|t| format!("{a}-{b} {:+.1}", 100.0 * (te.scale * g - t) / t))).collect();
                                    eprintln!("  {tag} {input} {name}: tension errors % {}", errs.join(", "));
                                }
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
    // Ways of combining the edge fits of an annulus into line angles and weights: the default
    // annulus with each, and any `ACC_EXTRA="r1,r2,slab,combine;..."` (voxels).
    let mut combos: Vec<(f64, f64, f64, String)> =
        ["median", "no-ends", "median-no-ends", "trim", "w-residual", "w-fitted", "irls", "median-irls"].iter().map(|c| (3.0, 18.0, 8.0, c.to_string())).collect();
    if let Ok(extra) = std::env::var("ACC_EXTRA") {
        for item in extra.split(';').filter(|s| !s.is_empty()) {
            let f: Vec<&str> = item.split(',').collect();
            let num = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or_else(|| panic!("ACC_EXTRA item `{item}`: expected r1,r2,slab,combine"));
            combos.push((num(0), num(1), num(2), f.get(3).unwrap_or(&"mean").to_string()));
        }
    }
    for (r1, r2, slab, label) in combos {
        let combine = Combine::from_name(&label).unwrap_or_else(|| panic!("unknown combine `{label}`"));
        v.push((
            format!("annulus[{r1},{r2}]s{slab}:{label}"),
            Box::new(move |g: &MeshGeometry<'_>, h: [f64; 2]| combined_junctions(g, &AnnulusSpec::scaled(h[0], r1, r2, slab), combine, h[0])),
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

/// How the edge fits of a line become its angles and its weight in the YD solve.
#[derive(Clone, Copy, PartialEq)]
enum Combine {
    /// Plain mean over the edges (the library's).
    Mean,
    /// Median over the edges farther than r₂ from the line's ends (all edges if none is).
    MedianNoEnds,
    /// Mean over the half of the edges nearest the per-region median (in angle distance).
    Trim,
    /// Mean over the edges whose distance to the per-region median is at most the median
    /// distance (the library's trimmed mean).
    Mad,
    /// Per-region median over the edges, renormalised to sum 2π.
    Median,
    /// Mean over the edges farther than r₂ from the line's ends (all edges if none is).
    NoEnds,
    /// Mean angles; weight = length / (1 + (residual / h)²), residual the line's median.
    ResidualWeight,
    /// Mean angles; weight = fitted edges × 2·slab (the span the fits cover), ≤ length.
    FittedLength,
    /// Mean angles; weights by Tukey's biweight on the YD residuals, iterated.
    Irls,
    /// Median angles and IRLS weights.
    MedianIrls,
}

impl Combine {
    fn from_name(name: &str) -> Option<Self> {
        Some(match name {
            "mean" => Self::Mean,
            "median" => Self::Median,
            "no-ends" => Self::NoEnds,
            "median-no-ends" => Self::MedianNoEnds,
            "trim" => Self::Trim,
            "mad" => Self::Mad,
            "w-residual" => Self::ResidualWeight,
            "w-fitted" => Self::FittedLength,
            "irls" => Self::Irls,
            "median-irls" => Self::MedianIrls,
            _ => return None,
        })
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

fn median_angles(fits: &[EdgeFit]) -> Option<[f64; 3]> {
    if fits.is_empty() {
        return None;
    }
    let m: [f64; 3] = std::array::from_fn(|r| median(fits.iter().map(|f| f.angles[r]).collect()));
    let s: f64 = m.iter().sum();
    Some(m.map(|v| v * std::f64::consts::TAU / s))
}

/// Vertices at the ends of a line (degree 1 in the line's edge graph).
fn line_ends(mesh: &MultiMaterialMesh, line: &mechatlas::mesh::topology::JunctionLine) -> Vec<[f64; 3]> {
    let topo = mesh.topology();
    let mut degree: BTreeMap<u32, usize> = BTreeMap::new();
    for &e in &line.edges {
        for v in topo.edges[e as usize] {
            *degree.entry(v).or_default() += 1;
        }
    }
    degree.into_iter().filter(|&(_, d)| d == 1).map(|(v, _)| mesh.vertices()[v as usize]).collect()
}

fn combined_junctions(g: &MeshGeometry<'_>, spec: &AnnulusSpec, combine: Combine, h: f64) -> JunctionData {
    let (mut data, _) = junction_data(g, AngleEstimator::FirstRing);
    let mesh = g.mesh();
    let topo = mesh.topology();
    let fits = annulus_edge_fits(mesh, spec);
    for tj in data.triple_junctions.iter_mut() {
        let l = topo.lines.iter().position(|l| l.materials == tj.materials).expect("a junction of the topology");
        let f = &fits[l];
        let angles = match combine {
            Combine::Median | Combine::MedianIrls => median_angles(f),
            Combine::NoEnds | Combine::MedianNoEnds => {
                let ends = line_ends(mesh, &topo.lines[l]);
                let kept: Vec<EdgeFit> = f.iter().copied().filter(|e| ends.iter().all(|p| mechatlas::core::vector::norm(mechatlas::core::vector::sub(*p, e.midpoint)) > spec.outer)).collect();
                let kept = if kept.is_empty() { f.clone() } else { kept };
                if combine == Combine::NoEnds { mean_angles(&kept) } else { median_angles(&kept) }
            }
            Combine::Mad => mechatlas::geometry::annulus_angles::trimmed_mean_angles(f),
            Combine::Trim => median_angles(f).and_then(|m| {
                let mut by: Vec<(f64, EdgeFit)> = f.iter().map(|e| ((0..3).map(|r| (e.angles[r] - m[r]).abs()).fold(0.0, f64::max), *e)).collect();
                by.sort_by(|a, b| a.0.total_cmp(&b.0));
                let keep: Vec<EdgeFit> = by.iter().take(by.len().div_ceil(2)).map(|x| x.1).collect();
                mean_angles(&keep)
            }),
            _ => mean_angles(f),
        };
        if let Some(a) = angles {
            tj.angles = a;
            match combine {
                Combine::ResidualWeight => {
                    let r = median(f.iter().map(|e| e.residual).collect());
                    tj.length /= 1.0 + (r / h).powi(2);
                }
                Combine::FittedLength => tj.length = tj.length.min(f.len() as f64 * 2.0 * spec.slab),
                _ => {}
            }
        }
    }
    if matches!(combine, Combine::Irls | Combine::MedianIrls) {
        let base: Vec<f64> = data.triple_junctions.iter().map(|t| t.length).collect();
        for _ in 0..5 {
            let Ok(r) = infer_tensions(TensionMethod::YoungDupre, &data, &TensionOptions::default()) else { break };
            let res: BTreeMap<&str, f64> = r.junction_residuals.iter().map(|j| (j.junction.as_str(), j.residual)).collect();
            let names: Vec<String> = data.triple_junctions.iter().map(|t| t.name()).collect();
            let rs: Vec<f64> = names.iter().filter_map(|n| res.get(n.as_str()).copied()).collect();
            if rs.len() < 3 {
                break;
            }
            let scale = 1.4826 * median(rs.clone()).max(1e-12);
            for (k, tj) in data.triple_junctions.iter_mut().enumerate() {
                let Some(&r) = res.get(names[k].as_str()) else { continue };
                let u = r / (4.685 * scale);
                let w = if u < 1.0 { (1.0 - u * u).powi(2) } else { 0.0 };
                tj.length = base[k] * w.max(1e-3);
            }
        }
    }
    data
}

/// ACC_DEBUG: per line, the annulus and first-ring angle errors, length, fitted edges, fit
/// residual and the smallest neighbouring cell's equivalent radius (voxels).
fn debug_lines(g: &MeshGeometry<'_>, truth: &SceneTruth, h: f64, tag: &str) {
    let mesh = g.mesh();
    let topo = mesh.topology();
    let spec = AnnulusSpec::default_for_voxel(h);
    let fits = annulus_edge_fits(mesh, &spec);
    let (first, _) = junction_data(g, AngleEstimator::FirstRing);
    let radius: BTreeMap<u32, f64> = topo
        .cells
        .iter()
        .map(|c| (c.label, (3.0 * mechatlas::mesh::volume::cell_volume_at(mesh.vertices(), mesh.triangles(), c).abs() / (4.0 * std::f64::consts::PI)).cbrt() / h))
        .collect();
    for tj in &first.triple_junctions {
        let [a, b, c] = tj.materials;
        let (Some(gab), Some(gac), Some(gbc)) = (truth.tension(a, b), truth.tension(a, c), truth.tension(b, c)) else { continue };
        let Some(th) = equilibrium_angles(gab, gac, gbc) else { continue };
        let l = topo.lines.iter().position(|l| l.materials == tj.materials).unwrap();
        let f = &fits[l];
        let ann = mean_angles(f);
        let err = |x: [f64; 3]| -> String { (0..3).map(|r| format!("{:+6.2}", (x[r] - th[r]).to_degrees())).collect::<Vec<_>>().join(" ") };
        let rmin = tj.materials.iter().filter_map(|m| radius.get(m)).copied().fold(f64::INFINITY, f64::min);
        let spread = if f.len() > 1 {
            (0..3).map(|r| { let m = f.iter().map(|e| e.angles[r]).sum::<f64>() / f.len() as f64; (f.iter().map(|e| (e.angles[r] - m).powi(2)).sum::<f64>() / (f.len() - 1) as f64).sqrt().to_degrees() }).fold(0.0, f64::max)
        } else { 0.0 };
        eprintln!(
            "  {tag} line {:>12} len {:6.1} vox  fits {:>3}  res {:.2} vox  spread {:5.2}°  Rmin {:5.1}  truth {:6.1} {:6.1} {:6.1}  first-ring {}  annulus {}",
            tj.name(), tj.length / h, f.len(), median(f.iter().map(|e| e.residual / h).chain([0.0]).collect()), spread, rmin,
            th[0].to_degrees(), th[1].to_degrees(), th[2].to_degrees(), err(tj.angles), ann.map_or("-".into(), err)
        );
    }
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

