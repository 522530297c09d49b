//! Synthetic microscopy of a simulated foam (issue 8's acceptance test): a relaxed 4-cell
//! cluster from the simulator is imaged at default optics and segmented back; every cell is
//! found with Dice ≥ 0.95 against the exact rasterisation of the same mesh, and the same seed
//! gives the same labels.

use mechatlas::image::LabelImage;
use mechatlas::core::Label;
use mechatlas::sim::{SceneSpec, simulate};
use mechatlas::synth::*;
use std::collections::BTreeMap;

/// Dice of every true label against its best-overlapping predicted label (one to one).
fn dice_per_cell(truth: &LabelImage, predicted: &LabelImage) -> BTreeMap<Label, f64> {
    let mut overlap: BTreeMap<(Label, Label), usize> = BTreeMap::new();
    let mut size_t: BTreeMap<Label, usize> = BTreeMap::new();
    let mut size_p: BTreeMap<Label, usize> = BTreeMap::new();
    for (&a, &b) in truth.labels().to_vec().iter().zip(&predicted.labels().to_vec()) {
        *overlap.entry((a, b)).or_default() += 1;
        *size_t.entry(a).or_default() += 1;
        *size_p.entry(b).or_default() += 1;
    }
    assert_eq!(size_p.len(), size_t.len(), "predicted labels {:?} vs true {:?}", size_p, size_t);
    let mut used = Vec::new();
    let mut out = BTreeMap::new();
    for (&cell, &n) in &size_t {
        let (best, common) = overlap
            .iter()
            .filter(|((a, _), _)| *a == cell)
            .max_by_key(|(_, c)| **c)
            .map(|((_, b), c)| (*b, *c))
            .unwrap();
        assert_eq!(best == 0, cell == 0, "cell {cell} maps to predicted {best}");
        assert!(!used.contains(&best));
        used.push(best);
        out.insert(cell, 2.0 * common as f64 / (n + size_p[&best]) as f64);
    }
    out
}

#[test]
fn simulated_four_cell_cluster_is_recovered() {
    let result =
        simulate(&SceneSpec { cells: 4, seed: 1, triangles: 4000, ..SceneSpec::default() }).expect("simulates");
    let mesh = &result.relaxed.mesh;
    // Cell radius 1 in the simulator's units: 18 voxels per unit, z twice as coarse.
    let h = 1.0 / 18.0;
    let spacing = [2.0 * h, h, h];
    let run = |seed: u64| {
        let grid = Grid::fit(mesh, &GridSpec { spacing, margin: 10.0 * h, ..Default::default() }).unwrap();
        let truth = rasterise_labels(mesh, &grid).unwrap();
        let mut image = membrane_image(mesh, &grid, &MembraneSpec::for_spacing(spacing)).unwrap();
        // The default PSF (2, 1, 1) is in voxels of a unit grid; here in the mesh's units.
        let optics = OpticsSpec { psf_sigma: [2.0 * h, h, h], seed, ..Default::default() };
        apply_optics(&mut image, &optics).unwrap();
        let labels = segment(&to_u16(&image), &SegmentSpec::default()).unwrap();
        (truth, labels)
    };
    // The exact rasterisation itself: consistent rows, voxel volumes near the mesh volumes.
    let grid = Grid::fit(mesh, &GridSpec { spacing, margin: 10.0 * h, ..Default::default() }).unwrap();
    let (raster, report) = rasterise_labels_with_report(mesh, &grid).unwrap();
    assert_eq!(report.inconsistent_rows, 0);
    let voxel = spacing.iter().product::<f64>();
    for (&label, &volume) in &result.relaxed.volumes {
        let counted = raster.labels().to_vec().iter().filter(|&&l| l == label).count() as f64 * voxel;
        assert!((counted / volume - 1.0).abs() < 0.02, "cell {label}: voxel volume {counted}, mesh volume {volume}");
    }
    let (truth, labels) = run(5);
    let dice = dice_per_cell(&truth, &labels);
    eprintln!("simulated 4-cell Dice: {dice:?}");
    assert_eq!(dice.len(), 5);
    for (cell, d) in &dice {
        assert!(*d >= 0.95, "cell {cell}: Dice {d}");
    }
    assert_eq!(run(5).1, labels, "same seed, same labels");
}
