//! Segmentation of synthetic microscopy back to labels, against the exact rasterisation of the
//! same analytic mesh (the independent truth): every cell found, Dice ≥ 0.95 per cell, the
//! exterior kept 0, identical labels for the same seed.

use mechatlas::image::LabelImage;
use mechatlas::mesh::builders::{Cap, Doublet};
use mechatlas::core::Label;
use mechatlas::mesh::MultiMaterialMesh;
use mechatlas::synth::*;
use std::collections::BTreeMap;

/// Two doublets side by side along y (labels 1, 2 and 3, 4), `gap` apart at their junction
/// circles' closest points.
fn two_doublets(first: Doublet, second: Doublet, gap: f64) -> MultiMaterialMesh {
    let (mut v, mut t, mut m) = first.mesh(64).into_parts();
    let (v2, t2, m2) = second.mesh(64).into_parts();
    let shift = first.r.max(first.outer_1.sagitta.abs()).max(first.outer_2.sagitta)
        + second.r.max(second.outer_1.sagitta.abs()).max(second.outer_2.sagitta)
        + gap;
    let base = v.len() as u32;
    v.extend(v2.iter().map(|p| [p[0], p[1] + shift, p[2]]));
    t.extend(t2.iter().map(|tri| tri.map(|i| i + base)));
    m.extend(m2.iter().map(|pair| pair.map(|l| if l == 0 { 0 } else { l + 2 })));
    MultiMaterialMesh::new(v, t, m).unwrap()
}

/// Dice of every true cell against its best-overlapping predicted label; also checks that the
/// matching is one to one and that the exterior of the truth stays 0 in the prediction.
fn dice_per_cell(truth: &LabelImage, predicted: &LabelImage) -> BTreeMap<Label, f64> {
    assert_eq!(truth.shape(), predicted.shape());
    let mut overlap: BTreeMap<(Label, Label), usize> = BTreeMap::new();
    let mut size_t: BTreeMap<Label, usize> = BTreeMap::new();
    let mut size_p: BTreeMap<Label, usize> = BTreeMap::new();
    for (&a, &b) in truth.labels().to_vec().iter().zip(&predicted.labels().to_vec()) {
        *overlap.entry((a, b)).or_default() += 1;
        *size_t.entry(a).or_default() += 1;
        *size_p.entry(b).or_default() += 1;
    }
    let mut out = BTreeMap::new();
    let mut used = Vec::new();
    for (&cell, &n) in &size_t {
        let best = overlap
            .iter()
            .filter(|((a, _), _)| *a == cell)
            .max_by_key(|(_, c)| **c)
            .map(|((_, b), c)| (*b, *c))
            .unwrap();
        if cell == 0 {
            assert_eq!(best.0, 0, "the exterior must stay label 0");
        } else {
            assert_ne!(best.0, 0, "cell {cell} was lost to the exterior");
        }
        assert!(!used.contains(&best.0), "two cells map to predicted label {}", best.0);
        used.push(best.0);
        out.insert(cell, 2.0 * best.1 as f64 / (n + size_p[&best.0]) as f64);
    }
    assert_eq!(size_p.len(), size_t.len(), "predicted labels {:?} vs true {:?}", size_p.keys(), size_t.keys());
    out
}

/// Mesh → exact labels, membrane image → default optics → 16-bit → default segmentation.
fn synth_and_segment(mesh: &MultiMaterialMesh, spacing: [f64; 3], seed: u64) -> (LabelImage, LabelImage) {
    let grid = Grid::fit(mesh, &GridSpec { spacing, ..Default::default() }).unwrap();
    let truth = rasterise_labels(mesh, &grid).unwrap();
    let mut image = membrane_image(mesh, &grid, &MembraneSpec::for_spacing(spacing)).unwrap();
    apply_optics(&mut image, &OpticsSpec { seed, ..Default::default() }).unwrap();
    let stack = to_u16(&image);
    let labels = segment(&stack, &SegmentSpec::default()).unwrap();
    (truth, labels)
}

#[test]
fn doublet_is_recovered() {
    let doublet = Doublet::symmetric(20.0, 9.0);
    let mesh = doublet.mesh(96);
    let (truth, labels) = synth_and_segment(&mesh, [1.0; 3], 1);
    let dice = dice_per_cell(&truth, &labels);
    eprintln!("doublet Dice: {dice:?}");
    assert_eq!(dice.len(), 3);
    for (cell, d) in &dice {
        assert!(*d >= 0.95, "cell {cell}: Dice {d}");
    }
    // Same seed, same labels; the labelling does not depend on the noise realisation's order.
    let (_, again) = synth_and_segment(&mesh, [1.0; 3], 1);
    assert_eq!(labels, again);
}

#[test]
fn four_cells_anisotropic_are_recovered() {
    let a = Doublet {
        r: 16.0,
        outer_1: Cap { sagitta: -22.0 },
        outer_2: Cap { sagitta: 26.0 },
        interface: Cap { sagitta: 5.0 },
    };
    let b = Doublet::symmetric(18.0, 6.0);
    let mesh = two_doublets(a, b, 8.0);
    let (truth, labels) = synth_and_segment(&mesh, [1.5, 1.0, 1.0], 7);
    let dice = dice_per_cell(&truth, &labels);
    eprintln!("four cells Dice: {dice:?}");
    assert_eq!(dice.len(), 5);
    for (cell, d) in &dice {
        assert!(*d >= 0.95, "cell {cell}: Dice {d}");
    }
}

#[test]
fn known_centre_seeds_keep_the_given_labels() {
    let doublet = Doublet::symmetric(15.0, 5.0);
    let mesh = doublet.mesh(64);
    let grid = Grid::fit(&mesh, &GridSpec::default()).unwrap();
    let truth = rasterise_labels(&mesh, &grid).unwrap();
    let mut image = membrane_image(&mesh, &grid, &MembraneSpec::default()).unwrap();
    apply_optics(&mut image, &OpticsSpec::default()).unwrap();
    // Cell centres in the image frame: mesh point − grid origin.
    let centre = |x: f64| [x - grid.origin[0], -grid.origin[1], -grid.origin[2]];
    let spec =
        SegmentSpec { seeds: SeedRule::Points(vec![(1, centre(-10.0)), (2, centre(10.0))]), ..Default::default() };
    let labels = segment(&image, &spec).unwrap();
    let dice = dice_per_cell(&truth, &labels);
    for cell in [1, 2] {
        let same = truth.labels().to_vec().iter().zip(&labels.labels().to_vec()).filter(|(a, b)| **a == cell && **b == cell).count();
        let n = truth.labels().to_vec().iter().filter(|&&a| a == cell).count();
        assert!(same as f64 > 0.93 * n as f64, "cell {cell} keeps its label");
        assert!(dice[&cell] >= 0.95, "cell {cell}: Dice {}", dice[&cell]);
    }
}

#[test]
fn stacks_round_trip_through_files() {
    let mesh = Doublet::symmetric(8.0, 3.0).mesh(32);
    let grid = Grid::fit(&mesh, &GridSpec { spacing: [1.5, 1.0, 0.75], margin: 6.0, ..Default::default() }).unwrap();
    let truth = rasterise_labels(&mesh, &grid).unwrap();
    let mut image = membrane_image(&mesh, &grid, &MembraneSpec::for_spacing(grid.spacing)).unwrap();
    apply_optics(&mut image, &OpticsSpec::default()).unwrap();
    let stack = to_u16(&image);
    let dir = std::env::temp_dir().join(format!("mechatlas_synth_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (image_path, labels_path) = (dir.join("image.tif"), dir.join("labels.tif"));
    write_u16_stack(&image_path, &stack).unwrap();
    write_label_image(&labels_path, &truth).unwrap();
    let back = read_membrane_stack(&image_path, None).unwrap();
    assert_eq!(back.shape, stack.shape);
    assert!(back.data.iter().zip(&stack.data).all(|(&a, &b)| a == b as u32));
    for a in 0..3 {
        assert!(
            (back.spacing[a] - stack.spacing[a]).abs() < 1e-6 * stack.spacing[a],
            "{:?} vs {:?}",
            back.spacing,
            stack.spacing
        );
    }
    let labels_back = mechatlas::image::read_labels(&labels_path, None).unwrap();
    assert_eq!(labels_back.labels().to_vec(), truth.labels().to_vec());
    // Segmenting the file gives the same labels as segmenting the stack in memory.
    assert_eq!(
        segment(&back, &SegmentSpec::default()).unwrap().labels().to_vec(),
        segment(&stack, &SegmentSpec::default()).unwrap().labels().to_vec()
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The whole road — labels, membrane, blur, noise, segmentation — gives bit-identical results on
/// one thread and on several.
#[test]
fn results_do_not_depend_on_thread_count() {
    let mesh = Doublet {
        r: 9.0,
        outer_1: Cap { sagitta: -12.0 },
        outer_2: Cap { sagitta: 13.0 },
        interface: Cap { sagitta: 2.0 },
    }
    .mesh(40);
    let run = || {
        let grid = Grid::fit(&mesh, &GridSpec { spacing: [1.2, 1.0, 0.9], ..Default::default() }).unwrap();
        let truth = rasterise_labels(&mesh, &grid).unwrap();
        let mut image = membrane_image(&mesh, &grid, &MembraneSpec::for_spacing(grid.spacing)).unwrap();
        apply_optics(&mut image, &OpticsSpec { seed: 3, ..Default::default() }).unwrap();
        let labels = segment(&image, &SegmentSpec::default()).unwrap();
        (truth, image, labels)
    };
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap().install(run);
    let four = rayon::ThreadPoolBuilder::new().num_threads(4).build().unwrap().install(run);
    assert_eq!(one.0, four.0);
    assert!(one.1.data.iter().zip(&four.1.data).all(|(a, b)| a.to_bits() == b.to_bits()));
    assert_eq!(one.2, four.2);
}
