//! The benchmark set of the comparison study, generated deterministically and cached on disk:
//! simulated clusters of 2–11 cells with random tensions (SN §C.2) — each with its truth mesh,
//! truth file, synthetic membrane image, segmentation and exact label image — and analytic or
//! finely simulated reference scenes (symmetric doublet, double bubble, triplet, 4-cell) whose
//! exact label images come at several resolutions.
//!
//! Layout of `DIR`:
//! * `truth/<source>/mesh.vtp`, `truth/<source>/truth.json` ([`SceneTruth`]) — one per truth;
//! * `scenes/<scene>/labels_exact.tif` — the exact rasterisation (voxel centre in cell);
//!   simulated clusters add `image.tif` (16-bit membrane image after optics) and
//!   `labels_segmented.tif` (its segmentation, relabelled to the truth's labels, see
//!   [`match_labels`]); `scenes/<scene>/scene.json` ([`SceneRecord`]) is written last, so a scene
//!   whose record exists and carries the same [`SetSpec`] is complete and is skipped on reruns.
//! * `set.json` — the list of scenes and of the clusters that could not be simulated.
//!
//! **Grid.** Isotropic voxels of size `h = extent / (box − 1 − 2·margin)` where `extent` is
//! the largest side of the truth mesh's bounding box, `box` the requested voxels along the
//! longest axis and `margin` the empty voxels kept on each side: every scene of size N fits an
//! N-voxel box along its longest side. Coordinates stay in the truth's units (voxel (i, j, k)
//! at `origin + (k, j, i)·h`; `origin` is stored in the record).
//!
//! **Optics** (simulated clusters): membrane of 1.5 h full width at half maximum, Gaussian PSF
//! σ = (2h, h, h) (z coarser, as in a confocal stack), the default photon count and read noise,
//! seeded by the scene seed; segmentation by [`crate::synth::segment`] with its defaults.

use crate::core::vector::bounding_box;
use super::StudyError;
use super::scene::{SceneKind, SceneTruth, double_bubble, symmetric_doublet};
use crate::image::LabelImage;
use crate::io::{MeshData, read_mesh, write_mesh};
use crate::core::Label;
use crate::mesh::MultiMaterialMesh;
use crate::sim::{SceneSpec, simulate};
use crate::synth::{
    Grid, GridSpec, MembraneSpec, OpticsSpec, SegmentSpec, apply_optics, membrane_image, rasterise_labels, segment,
    to_u16, write_label_image, write_u16_stack,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What to generate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SetSpec {
    /// Number of simulated clusters (the SN used 47).
    pub clusters: usize,
    /// Cell counts, inclusive; clusters are spread evenly over them (the smaller counts get the
    /// remainder).
    pub cells: [usize; 2],
    /// Base seed; cluster `k` of `n` cells uses seed `base + 1000·n + k'` (k' the try index).
    pub seed: u64,
    /// Voxels along the longest axis of each cluster's image (margins included).
    pub cluster_box: usize,
    /// Empty voxels on each side.
    pub margin_voxels: usize,
    /// Triangles of the simulated mesh per cell.
    pub triangles_per_cell: usize,
    /// Box sizes of the reference scenes (empty: none).
    pub reference_boxes: Vec<usize>,
    /// Which reference scenes: any of `doublet`, `double-bubble`, `triplet`, `quad`.
    pub reference_sources: Vec<String>,
    /// Triangles of the simulated triplet and 4-cell reference meshes.
    pub reference_triangles: usize,
    /// Simulation tries per requested cluster before a cell count is given up.
    pub tries_per_cluster: usize,
    /// Attempts of the simulator itself per try (see [`SceneSpec::attempts`]).
    #[serde(default = "default_attempts")]
    pub attempts: usize,
}

fn default_attempts() -> usize {
    3
}

impl Default for SetSpec {
    fn default() -> Self {
        Self {
            clusters: 47,
            cells: [2, 11],
            seed: 0,
            cluster_box: 128,
            margin_voxels: 10,
            triangles_per_cell: 1500,
            reference_boxes: vec![64, 128, 256],
            reference_sources: ["doublet", "double-bubble", "triplet", "quad"].map(String::from).to_vec(),
            reference_triangles: 20_000,
            tries_per_cluster: 3,
            attempts: 3,
        }
    }
}

impl SetSpec {
    /// The small set of the test command: three scenes at 64³ (a 3- and a 4-cell cluster, the
    /// double bubble).
    pub fn quick() -> Self {
        Self {
            clusters: 2,
            cells: [3, 4],
            seed: 0,
            cluster_box: 64,
            margin_voxels: 8,
            triangles_per_cell: 1000,
            reference_boxes: vec![64],
            reference_sources: vec!["double-bubble".to_string()],
            reference_triangles: 4000,
            tries_per_cluster: 3,
            attempts: 3,
        }
    }

    fn check(&self) -> Result<(), StudyError> {
        let [lo, hi] = self.cells;
        if lo < 2 || hi < lo {
            return Err(StudyError::Spec(format!("cell counts {lo}–{hi}: need 2 ≤ lo ≤ hi")));
        }
        for &b in std::iter::once(&self.cluster_box).chain(&self.reference_boxes) {
            if b < 2 * self.margin_voxels + 16 || b > 1024 {
                return Err(StudyError::Spec(format!(
                    "box of {b} voxels with margins of {}: accepted {}..=1024",
                    self.margin_voxels,
                    2 * self.margin_voxels + 16
                )));
            }
        }
        if self.triangles_per_cell < 200 || self.tries_per_cluster == 0 {
            return Err(StudyError::Spec("triangles per cell ≥ 200 and tries per cluster ≥ 1 are needed".into()));
        }
        Ok(())
    }

    /// How many clusters of each cell count.
    pub fn cluster_counts(&self) -> Vec<(usize, usize)> {
        let sizes: Vec<usize> = (self.cells[0]..=self.cells[1]).collect();
        let base = self.clusters / sizes.len();
        let extra = self.clusters % sizes.len();
        sizes.iter().enumerate().map(|(i, &n)| (n, base + usize::from(i < extra))).filter(|(_, c)| *c > 0).collect()
    }
}

/// The voxel grid of a scene (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridRecord {
    /// `(nz, ny, nx)`.
    pub shape: [usize; 3],
    /// Voxel size `(sz, sy, sx)` in the truth's units.
    pub spacing: [f64; 3],
    /// Truth-frame (x, y, z) position of voxel (0, 0, 0)'s centre.
    pub origin: [f64; 3],
}

/// How well the segmentation recovered the cells.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegmentationRecord {
    /// Dice against the exact labels per truth cell (after matching).
    pub dice: BTreeMap<String, f64>,
    /// Truth cells without a segmented match.
    pub missing: Vec<Label>,
    /// Segmented regions matching no truth cell (relabelled above the truth's labels).
    pub extra: usize,
}

/// One scene of the set: what it is, where its files are (relative to the set folder), how
/// it was made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneRecord {
    /// The scene's name, also its folder `scenes/<name>`, e.g. `cluster-04-s4001`.
    pub name: String,
    /// What kind of scene it is.
    pub kind: SceneKind,
    /// The truth source (`truth/<source>`).
    pub source: String,
    /// Number of cells.
    pub cells: usize,
    /// Voxels along the longest axis.
    pub box_voxels: usize,
    /// The simulation and noise seed of a simulated cluster; `None` for an analytic scene.
    pub seed: Option<u64>,
    /// The voxel grid the images were rasterised on.
    pub grid: GridRecord,
    /// The exact label image (rasterised truth mesh), relative to the set folder.
    pub labels_exact: String,
    /// The synthetic membrane stack, relative to the set folder, when optics were simulated.
    pub image: Option<String>,
    /// The segmentation of that stack, relabelled to match the truth, relative to the set folder.
    pub labels_segmented: Option<String>,
    /// How well the segmentation's regions match the truth cells.
    pub segmentation: Option<SegmentationRecord>,
    /// Wall seconds per generation stage.
    pub seconds: BTreeMap<String, f64>,
    /// The set specification the scene was made with (to tell a cached scene from a stale one).
    pub spec: SetSpec,
}

/// The whole set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SetRecord {
    /// The specification the set was made with.
    pub spec: SetSpec,
    /// Names of the scenes, in generation order.
    pub scenes: Vec<String>,
    /// `(cells, seed, reason)` of every simulation that did not converge.
    pub failed_simulations: Vec<(usize, u64, String)>,
    /// Cell counts with fewer clusters than requested.
    pub short: Vec<(usize, usize, usize)>,
}

/// A truth mesh and its truth, as stored under `truth/<source>`.
#[derive(Debug, Clone)]
pub(crate) struct TruthSource {
    pub mesh: MultiMaterialMesh,
    pub truth: SceneTruth,
}

/// Reads `truth/<source>` of a set folder.
pub(crate) fn read_truth(dir: &Path, source: &str) -> Result<TruthSource, StudyError> {
    let folder = dir.join("truth").join(source);
    let mesh = read_mesh(&folder.join("mesh.vtp"))?.mesh;
    let truth: SceneTruth = read_json(&folder.join("truth.json"))?;
    Ok(TruthSource { mesh, truth })
}

pub(crate) fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, StudyError> {
    let text = std::fs::read_to_string(path).map_err(|e| StudyError::File { path: path.to_path_buf(), reason: e.to_string() })?;
    serde_json::from_str(&text).map_err(|e| StudyError::File { path: path.to_path_buf(), reason: format!("not a valid record: {e}") })
}

pub(crate) fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), StudyError> {
    let text = serde_json::to_string_pretty(value).map_err(|e| StudyError::File { path: path.to_path_buf(), reason: e.to_string() })?;
    write_file(path, text.as_bytes())
}

pub(crate) fn write_file(path: &Path, bytes: &[u8]) -> Result<(), StudyError> {
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).map_err(|e| StudyError::File { path: parent.to_path_buf(), reason: e.to_string() })?;
    }
    crate::core::atomic_file::write_bytes_atomically(path, bytes).map_err(|e| StudyError::File { path: path.to_path_buf(), reason: e.to_string() })
}

fn write_truth(dir: &Path, source: &str, mesh: &MultiMaterialMesh, truth: &SceneTruth) -> Result<(), StudyError> {
    let folder = dir.join("truth").join(source);
    std::fs::create_dir_all(&folder).map_err(|e| StudyError::File { path: folder.clone(), reason: e.to_string() })?;
    write_mesh(&folder.join("mesh.vtp"), &MeshData::from_mesh(mesh.clone()))?;
    write_json(&folder.join("truth.json"), truth)
}

/// Reads a scene's record if the scene is complete and was made with the parameters of `spec`
/// that shape it (box, margin and mesh size; the number of clusters or the cell range do not).
fn cached_scene(dir: &Path, name: &str, spec: &SetSpec) -> Option<SceneRecord> {
    let record: SceneRecord = read_json(&dir.join("scenes").join(name).join("scene.json")).ok()?;
    let old = &record.spec;
    let same = old.margin_voxels == spec.margin_voxels
        && match record.kind {
            SceneKind::Simulated => old.cluster_box == spec.cluster_box && old.triangles_per_cell == spec.triangles_per_cell,
            SceneKind::Analytic => old.reference_triangles == spec.reference_triangles,
        };
    same.then_some(record)
}

/// Generates (or completes) the set in `dir`, reporting progress through `log`. Returns the
/// set record (also written to `dir/set.json`).
pub fn generate_set(spec: &SetSpec, dir: &Path, log: &mut dyn FnMut(&str)) -> Result<SetRecord, StudyError> {
    spec.check()?;
    std::fs::create_dir_all(dir).map_err(|e| StudyError::File { path: dir.to_path_buf(), reason: e.to_string() })?;
    let mut scenes = Vec::new();
    let mut failed = Vec::new();
    let mut short = Vec::new();

    for (cells, wanted) in spec.cluster_counts() {
        let mut made = 0;
        for k in 0..wanted * spec.tries_per_cluster {
            if made == wanted {
                break;
            }
            let seed = spec.seed + 1000 * cells as u64 + k as u64;
            let name = format!("cluster-{cells:02}-s{seed}");
            if cached_scene(dir, &name, spec).is_some() {
                log(&format!("{name}: cached"));
                scenes.push(name);
                made += 1;
                continue;
            }
            let failure_mark = dir.join("truth").join(&name).join("failed.txt");
            if let Ok(reason) = std::fs::read_to_string(&failure_mark) {
                log(&format!("{name}: failed before ({})", reason.trim()));
                failed.push((cells, seed, reason.trim().to_string()));
                continue;
            }
            let t = Instant::now();
            let scene = SceneSpec {
                cells,
                seed,
                triangles: spec.triangles_per_cell * cells,
                attempts: spec.attempts,
                ..SceneSpec::default()
            };
            let result = match simulate(&scene) {
                Ok(r) if r.truth.residuals.converged => r,
                Ok(_) => {
                    let reason = "did not converge".to_string();
                    write_file(&failure_mark, reason.as_bytes())?;
                    failed.push((cells, seed, reason));
                    continue;
                }
                Err(e) => {
                    let reason = e.to_string();
                    log(&format!("{name}: simulation failed: {reason}"));
                    write_file(&failure_mark, reason.as_bytes())?;
                    failed.push((cells, seed, reason));
                    continue;
                }
            };
            let sim_seconds = t.elapsed().as_secs_f64();
            let truth = SceneTruth {
                name: name.clone(),
                kind: SceneKind::Simulated,
                cells,
                tensions: result.truth.tensions.clone(),
                pressures: result.truth.pressures.clone(),
            };
            write_truth(dir, &name, &result.relaxed.mesh, &truth)?;
            let mut seconds = BTreeMap::new();
            seconds.insert("simulate".to_string(), sim_seconds);
            image_scene(dir, spec, &name, &name, SceneKind::Simulated, cells, Some(seed), spec.cluster_box, true, seconds)?;
            log(&format!("{name}: simulated in {sim_seconds:.1} s"));
            scenes.push(name);
            made += 1;
            // The record so far, so that a sweep can start on the finished scenes.
            write_json(&dir.join("set.json"), &SetRecord { spec: spec.clone(), scenes: scenes.clone(), failed_simulations: failed.clone(), short: short.clone() })?;
        }
        if made < wanted {
            short.push((cells, wanted, made));
        }
    }

    if !spec.reference_boxes.is_empty() {
        for source in spec.reference_sources.iter().map(String::as_str) {
            let needed: Vec<usize> = spec
                .reference_boxes
                .iter()
                .copied()
                .filter(|b| cached_scene(dir, &format!("{source}-{b}"), spec).is_none())
                .collect();
            if !needed.is_empty() && read_truth(dir, source).is_err() {
                let t = Instant::now();
                let (mesh, truth) = reference_truth(source, spec)?;
                write_truth(dir, source, &mesh, &truth)?;
                log(&format!("{source}: truth built in {:.1} s", t.elapsed().as_secs_f64()));
            }
            for &b in &spec.reference_boxes {
                let name = format!("{source}-{b}");
                if needed.contains(&b) {
                    let cells = read_truth(dir, source)?.truth.cells;
                    image_scene(dir, spec, &name, source, SceneKind::Analytic, cells, None, b, false, BTreeMap::new())?;
                    log(&format!("{name}: rasterised"));
                } else {
                    log(&format!("{name}: cached"));
                }
                scenes.push(name);
            }
        }
    }
    let record = SetRecord { spec: spec.clone(), scenes, failed_simulations: failed, short };
    write_json(&dir.join("set.json"), &record)?;
    Ok(record)
}

/// The truth of a reference scene: analytic doublets meshed with 400 segments around the
/// junction, or a triplet / 4-cell cluster simulated finely (fixed seeds).
fn reference_truth(source: &str, spec: &SetSpec) -> Result<(MultiMaterialMesh, SceneTruth), StudyError> {
    let simulated = |cells: usize, seed: u64| -> Result<(MultiMaterialMesh, SceneTruth), StudyError> {
        let scene = SceneSpec { cells, seed, triangles: spec.reference_triangles, ..SceneSpec::default() };
        let r = simulate(&scene).map_err(|e| StudyError::Simulation(format!("{source}: {e}")))?;
        if !r.truth.residuals.converged {
            return Err(StudyError::Simulation(format!("{source}: the relaxation did not converge")));
        }
        let truth = SceneTruth {
            name: source.into(),
            kind: SceneKind::Analytic,
            cells,
            tensions: r.truth.tensions.clone(),
            pressures: r.truth.pressures.clone(),
        };
        Ok((r.relaxed.mesh, truth))
    };
    match source {
        // Contact angle 2·acos(−0.6) ≈ 106° per cell, γ₁₂ / γ₀₁ = 1.2.
        "doublet" => {
            let s = symmetric_doublet(source, 1.0, 1.2, 400);
            Ok((s.mesh, s.truth))
        }
        "double-bubble" => {
            let s = double_bubble(source, 1.0, 0.7, 400);
            Ok((s.mesh, s.truth))
        }
        "triplet" => simulated(3, 7),
        "quad" => simulated(4, 11),
        other => Err(StudyError::Spec(format!("unknown reference scene {other}"))),
    }
}

/// Rasterises (and for simulated clusters images and segments) one scene, writing its files
/// and finally its record.
#[allow(clippy::too_many_arguments)]
fn image_scene(
    dir: &Path,
    spec: &SetSpec,
    name: &str,
    source: &str,
    kind: SceneKind,
    cells: usize,
    seed: Option<u64>,
    box_voxels: usize,
    with_optics: bool,
    mut seconds: BTreeMap<String, f64>,
) -> Result<SceneRecord, StudyError> {
    let TruthSource { mesh, .. } = read_truth(dir, source)?;
    let folder = dir.join("scenes").join(name);
    std::fs::create_dir_all(&folder).map_err(|e| StudyError::File { path: folder.clone(), reason: e.to_string() })?;
    let (lo, hi) = bounding_box(mesh.vertices());
    let extent = (0..3).map(|a| hi[a] - lo[a]).fold(0.0, f64::max);
    let h = extent / (box_voxels - 1 - 2 * spec.margin_voxels) as f64;
    let spacing = [h; 3];
    let grid = Grid::fit(&mesh, &GridSpec { spacing, margin: spec.margin_voxels as f64 * h, ..GridSpec::default() })?;
    let t = Instant::now();
    let exact = rasterise_labels(&mesh, &grid)?;
    seconds.insert("rasterise".into(), t.elapsed().as_secs_f64());
    let labels_exact = format!("scenes/{name}/labels_exact.tif");
    write_label_image(&dir.join(&labels_exact), &exact)?;
    let (mut image_file, mut seg_file, mut seg_record) = (None, None, None);
    if with_optics {
        let t = Instant::now();
        let mut image = membrane_image(&mesh, &grid, &MembraneSpec::for_spacing(spacing))?;
        let optics = OpticsSpec { psf_sigma: [2.0 * h, h, h], seed: seed.unwrap_or(0), ..OpticsSpec::default() };
        apply_optics(&mut image, &optics)?;
        let stack = to_u16(&image);
        drop(image);
        seconds.insert("synth".into(), t.elapsed().as_secs_f64());
        let t = Instant::now();
        let segmented = segment(&stack, &SegmentSpec::default())?;
        seconds.insert("segment".into(), t.elapsed().as_secs_f64());
        let (matched, record) = match_labels(&exact, &segmented);
        let image_path = format!("scenes/{name}/image.tif");
        write_u16_stack(&dir.join(&image_path), &stack)?;
        let seg_path = format!("scenes/{name}/labels_segmented.tif");
        write_label_image(&dir.join(&seg_path), &matched)?;
        image_file = Some(image_path);
        seg_file = Some(seg_path);
        seg_record = Some(record);
    }
    let record = SceneRecord {
        name: name.into(),
        kind,
        source: source.into(),
        cells,
        box_voxels,
        seed,
        grid: GridRecord { shape: grid.shape, spacing: grid.spacing, origin: grid.origin },
        labels_exact,
        image: image_file,
        labels_segmented: seg_file,
        segmentation: seg_record,
        seconds,
        spec: spec.clone(),
    };
    write_json(&folder.join("scene.json"), &record)?;
    Ok(record)
}

/// Relabels a segmentation to the truth's labels: the pairs (truth label, segmented label) are
/// taken greedily by decreasing voxel overlap, one to one; the exterior 0 of the segmentation
/// maps only to 0. Segmented regions left unmatched get fresh labels above the truth's largest.
/// Returns the relabelled image and the per-cell Dice `2|T ∩ S| / (|T| + |S|)`.
pub fn match_labels(truth: &LabelImage, segmented: &LabelImage) -> (LabelImage, SegmentationRecord) {
    let mut overlap: BTreeMap<(Label, Label), usize> = BTreeMap::new();
    let mut size_t: BTreeMap<Label, usize> = BTreeMap::new();
    let mut size_s: BTreeMap<Label, usize> = BTreeMap::new();
    for (t, s) in truth.labels.iter().zip(segmented.labels.iter()) {
        *overlap.entry((t, s)).or_default() += 1;
        *size_t.entry(t).or_default() += 1;
        *size_s.entry(s).or_default() += 1;
    }
    let mut pairs: Vec<((Label, Label), usize)> = overlap.into_iter().filter(|((t, s), _)| (*t == 0) == (*s == 0)).collect();
    pairs.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    let mut map: BTreeMap<Label, Label> = BTreeMap::new();
    let mut taken: BTreeMap<Label, ()> = BTreeMap::new();
    let mut dice = BTreeMap::new();
    for ((t, s), n) in pairs {
        if map.contains_key(&s) || taken.contains_key(&t) {
            continue;
        }
        map.insert(s, t);
        taken.insert(t, ());
        if t != 0 {
            dice.insert(t.to_string(), 2.0 * n as f64 / (size_t[&t] + size_s[&s]) as f64);
        }
    }
    let mut next = size_t.keys().max().copied().unwrap_or(0) + 1;
    let mut extra = 0;
    for &s in size_s.keys() {
        if !map.contains_key(&s) {
            map.insert(s, next);
            next += 1;
            extra += 1;
        }
    }
    let missing: Vec<Label> = size_t.keys().copied().filter(|t| *t != 0 && !taken.contains_key(t)).collect();
    let data = segmented.labels.iter().map(|s| map[&s]).collect();
    let image = LabelImage { labels: crate::image::LabelData::new(data), shape: segmented.shape, spacing: segmented.spacing, dims: segmented.dims };
    (image, SegmentationRecord { dice, missing, extra })
}

/// Absolute path of a file of the set.
pub fn set_path(dir: &Path, relative: &str) -> PathBuf {
    dir.join(relative)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::LabelData;

    #[test]
    fn matching_relabels_by_overlap() {
        // Truth: 0 0 1 1 2 2; segmentation numbered differently with one extra region.
        let truth = LabelImage { labels: LabelData::new(vec![0, 0, 1, 1, 2, 2]), shape: [1, 1, 6], spacing: [1.0; 3], dims: 2 };
        let seg = LabelImage { labels: LabelData::new(vec![0, 0, 7, 7, 3, 5]), shape: [1, 1, 6], spacing: [1.0; 3], dims: 2 };
        let (m, r) = match_labels(&truth, &seg);
        assert_eq!(m.labels.to_vec(), vec![0, 0, 1, 1, 2, 3]);
        assert_eq!(r.extra, 1);
        assert!(r.missing.is_empty());
        assert!((r.dice["1"] - 1.0).abs() < 1e-12);
        assert!((r.dice["2"] - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(crate::core::LabelPair::key_unordered(2, 1), "1-2");
    }

    #[test]
    fn clusters_spread_over_cell_counts() {
        let spec = SetSpec::default();
        let counts = spec.cluster_counts();
        assert_eq!(counts.len(), 10);
        assert_eq!(counts.iter().map(|c| c.1).sum::<usize>(), 47);
        assert_eq!(counts[0], (2, 5));
        assert_eq!(counts[9], (11, 4));
    }
}
