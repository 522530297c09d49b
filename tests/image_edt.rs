//! Boundaries, EDT and control points against brute force on small random images.

use mechatlas::image::control_points::resolution_sizes;
use mechatlas::image::{
    ControlPointKind, LabelImage, boundaries, control_points, control_points_and_maxima, distance_to_boundaries,
    label_maxima,
};
use mechatlas::image::edt::interpolate;

/// Deterministic pseudo-random generator (xorshift64*), independent of the code under test.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545F4914F6CDD1D)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

/// Random blobby image: a few random centres, each voxel takes the label of the nearest (so the
/// regions are connected blobs) with a little salt noise.
fn random_image(rng: &mut Rng, shape: [usize; 3], spacing: [f64; 3], labels: u32) -> LabelImage {
    let centres: Vec<[f64; 3]> = (0..labels)
        .map(|_| {
            [rng.below(shape[0] as u64) as f64, rng.below(shape[1] as u64) as f64, rng.below(shape[2] as u64) as f64]
        })
        .collect();
    let mut data = Vec::new();
    for i in 0..shape[0] {
        for j in 0..shape[1] {
            for k in 0..shape[2] {
                let p = [i as f64, j as f64, k as f64];
                let mut best = (f64::INFINITY, 0u32);
                for (l, c) in centres.iter().enumerate() {
                    let d = (0..3).map(|a| (p[a] - c[a]).powi(2)).sum::<f64>();
                    if d < best.0 {
                        best = (d, l as u32);
                    }
                }
                let noise = rng.below(20) == 0;
                data.push(if noise { rng.below(labels as u64) as u32 } else { best.1 });
            }
        }
    }
    if data.iter().all(|&l| l == data[0]) {
        data[0] = data[0] + 1;
    }
    LabelImage::new(data, shape, spacing).unwrap()
}

fn brute_boundaries(image: &LabelImage) -> Vec<bool> {
    let [nz, ny, nx] = image.shape();
    let mut out = vec![false; image.len()];
    for i in 0..nz as isize {
        for j in 0..ny as isize {
            for k in 0..nx as isize {
                let l = image.label(image.index(i as usize, j as usize, k as usize));
                for (di, dj, dk) in [(0, 0, 1), (0, 0, -1), (0, 1, 0), (0, -1, 0), (1, 0, 0), (-1, 0, 0)] {
                    let (a, b, c) = (i + di, j + dj, k + dk);
                    if a < 0 || b < 0 || c < 0 || a >= nz as isize || b >= ny as isize || c >= nx as isize {
                        continue;
                    }
                    if image.label(image.index(a as usize, b as usize, c as usize)) != l {
                        out[image.index(i as usize, j as usize, k as usize)] = true;
                    }
                }
            }
        }
    }
    out
}

fn brute_edt(image: &LabelImage, sites: &[bool]) -> Vec<f64> {
    let site_voxels: Vec<[usize; 3]> = (0..image.len()).filter(|&v| sites[v]).map(|v| image.voxel(v)).collect();
    (0..image.len())
        .map(|v| {
            let p = image.voxel(v);
            site_voxels
                .iter()
                .map(|s| (0..3).map(|a| ((p[a] as f64 - s[a] as f64) * image.spacing()[a]).powi(2)).sum::<f64>())
                .fold(f64::INFINITY, f64::min)
                .sqrt()
        })
        .collect()
}

#[test]
fn boundaries_and_edt_match_brute_force() {
    let mut rng = Rng(0x9E3779B97F4A7C15);
    let cases = [
        ([6, 9, 11], [1.0, 1.0, 1.0], 3),
        ([7, 8, 10], [2.0, 0.5, 0.7], 4),
        ([5, 12, 9], [4.0, 1.0, 1.0], 2),
        ([1, 17, 13], [1.0, 0.3, 1.1], 3),
        ([1, 25, 4], [1.0, 1.0, 1.0], 5),
        ([9, 1, 14], [0.6, 1.0, 1.3], 3),
        // Rows longer than the 16-flag chunks of the x pass and of the control-point scans (partial
        // column blocks of the y and z passes are pinned by the unit tests of `edt`).
        ([6, 9, 37], [1.0, 1.0, 1.0], 3),
        ([19, 3, 21], [0.8, 1.7, 1.0], 4),
        ([1, 20, 35], [1.0, 0.9, 1.2], 3),
    ];
    for (shape, spacing, labels) in cases {
        for _ in 0..3 {
            let image = random_image(&mut rng, shape, spacing, labels);
            let mask = boundaries(&image);
            assert_eq!(mask, brute_boundaries(&image), "boundaries of {shape:?}");
            let edt = distance_to_boundaries(&image);
            let truth = brute_edt(&image, &mask);
            for v in 0..image.len() {
                let err = (edt[v] as f64 - truth[v]).abs();
                // exact up to f32 rounding (relative 2⁻²⁴ per stored value, a few roundings).
                assert!(
                    err <= 4e-7 * truth[v].max(1e-30),
                    "voxel {v} of {shape:?} {spacing:?}: {} vs {}",
                    edt[v],
                    truth[v]
                );
                assert_eq!(edt[v] == 0.0, mask[v]);
            }
        }
    }
}

/// Multilinear interpolation reproduces an affine field exactly between the voxel centres and
/// clamps outside the box (3D and 2D, anisotropic spacing).
#[test]
fn interpolation_reproduces_affine_fields() {
    let affine = |x: f64, y: f64, z: f64| 0.5 + 0.25 * x - 0.75 * y + 0.125 * z;
    for (shape, spacing) in [([5, 6, 7], [2.0, 0.5, 1.5]), ([1, 6, 7], [1.0, 0.5, 1.5])] {
        let [nz, ny, nx] = shape;
        let mut field = Vec::new();
        for i in 0..nz {
            for j in 0..ny {
                for k in 0..nx {
                    field.push(affine(k as f64 * spacing[2], j as f64 * spacing[1], i as f64 * spacing[0]) as f32);
                }
            }
        }
        let image = LabelImage::new((0..field.len() as u32).map(|v| v % 2).collect(), shape, spacing).unwrap();
        let box_max = [(nx - 1) as f64 * spacing[2], (ny - 1) as f64 * spacing[1], (nz - 1) as f64 * spacing[0]];
        for p in [[0.3, 0.2, 1.1], [8.99, 2.5, 7.9], [0.0, 0.0, 0.0], [box_max[0], box_max[1], box_max[2]], [-3.0, 9.0, 50.0]] {
            let q: Vec<f64> = (0..3).map(|a| p[a].clamp(0.0, box_max[a])).collect();
            let z = if image.dims() == 2 { 0.0 } else { q[2] };
            let want = affine(q[0], q[1], z);
            let got = interpolate(&field, &image, p);
            assert!((got - want).abs() < 1e-6, "{shape:?} at {p:?}: {got} vs {want}");
        }
    }
}

#[test]
fn edt_of_a_plane_is_the_distance_to_it() {
    // Sites on a single z plane: distance = |i − i0|·sz exactly, whatever the x/y spacing.
    let shape = [20, 3, 4];
    let mut sites = vec![false; 240];
    for j in 0..3 {
        for k in 0..4 {
            sites[(7 * 3 + j) * 4 + k] = true;
        }
    }
    let d = mechatlas::image::edt::distance_transform(shape, [2.5, 0.1, 0.2], 3, &sites);
    for i in 0..20 {
        assert_eq!(d[i * 12 + 5], ((i as f64 - 7.0).abs() * 2.5) as f32);
    }
}

fn check_control_points(image: &LabelImage, d: usize) {
    let mask = boundaries(image);
    let edt = distance_to_boundaries(image);
    let cp = control_points(image, &edt, d);
    let (block, half) = resolution_sizes(image, d);
    let [nz, ny, nx] = image.shape();
    // sorted, unique, positions are the voxel centres
    assert!(cp.voxels.windows(2).all(|w| w[0] < w[1]));
    for (n, &v) in cp.voxels.iter().enumerate() {
        assert_eq!(cp.points[n], image.position(image.voxel(v)));
    }
    // exactly one boundary point per block that holds boundary voxels
    let block_of = |v: usize| {
        let p = image.voxel(v);
        (p[0] / block[0], p[1] / block[1], p[2] / block[2])
    };
    let mut blocks_with_boundary: Vec<_> = (0..image.len()).filter(|&v| mask[v]).map(block_of).collect();
    blocks_with_boundary.sort();
    blocks_with_boundary.dedup();
    let mut chosen_blocks: Vec<_> = cp
        .voxels
        .iter()
        .zip(&cp.kinds)
        .filter(|(_, k)| **k == ControlPointKind::Boundary)
        .map(|(&v, _)| {
            assert!(mask[v]);
            block_of(v)
        })
        .collect();
    let n_boundary = chosen_blocks.len();
    chosen_blocks.sort();
    chosen_blocks.dedup();
    assert_eq!(chosen_blocks.len(), n_boundary, "two boundary points in one block");
    if image.dims() == 2 {
        assert_eq!(chosen_blocks, blocks_with_boundary);
    } else {
        check_junction_thinning(image, &cp, block, &blocks_with_boundary, &chosen_blocks);
    }
    // interior points are exactly the same-label window maxima (brute force, ties by index)
    let mut expected_interior = Vec::new();
    for p in 0..image.len() {
        if edt[p] <= 0.0 {
            continue;
        }
        let [i, j, k] = image.voxel(p);
        let mut is_max = true;
        for qi in i.saturating_sub(if image.dims() == 3 { half[0] } else { 0 })..=(i + if image.dims() == 3 {
            half[0]
        } else {
            0
        })
        .min(nz - 1)
        {
            for qj in j.saturating_sub(half[1])..=(j + half[1]).min(ny - 1) {
                for qk in k.saturating_sub(half[2])..=(k + half[2]).min(nx - 1) {
                    let q = image.index(qi, qj, qk);
                    if q != p && image.label(q) == image.label(p) && (edt[q] > edt[p] || (edt[q] == edt[p] && q < p)) {
                        is_max = false;
                    }
                }
            }
        }
        if is_max {
            expected_interior.push(p);
        }
    }
    let interior: Vec<usize> =
        cp.voxels.iter().zip(&cp.kinds).filter(|(_, k)| **k == ControlPointKind::Interior).map(|(&v, _)| v).collect();
    assert_eq!(interior, expected_interior);
    // every box corner is a control point
    let zs: Vec<usize> = if image.dims() == 3 { vec![0, nz - 1] } else { vec![0] };
    for &i in &zs {
        for j in [0, ny - 1] {
            for k in [0, nx - 1] {
                assert!(cp.voxels.binary_search(&image.index(i, j, k)).is_ok());
            }
        }
    }
    // deterministic, whatever the thread count
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let again = pool.install(|| {
            let e = distance_to_boundaries(image);
            (e.clone(), control_points(image, &e, d))
        });
        assert_eq!(again.0, edt);
        assert_eq!(again.1, cp);
    }
}

/// Labels among voxel `p` and its face neighbours (brute force) and whether `p` is on the border.
fn face_labels(image: &LabelImage, p: [usize; 3]) -> (usize, bool) {
    let [nz, ny, nx] = image.shape();
    let mut labels = vec![image.label(image.index(p[0], p[1], p[2]))];
    for a in 0..3 {
        for step in [-1i64, 1] {
            let mut q = p.map(|c| c as i64);
            q[a] += step;
            if q.iter().zip(image.shape()).all(|(&c, n)| c >= 0 && c < n as i64) {
                labels.push(image.label(image.index(q[0] as usize, q[1] as usize, q[2] as usize)));
            }
        }
    }
    labels.sort();
    labels.dedup();
    let border = p[0] == 0 || p[0] + 1 == nz || p[1] == 0 || p[1] + 1 == ny || p[2] == 0 || p[2] + 1 == nx;
    (labels.len(), border)
}

/// The 3D junction thinning of `control_points` (module documentation of
/// `image::control_points`): boundary points are the per-block choices less some junction points;
/// no chosen junction point lies in the claim (26 neighbours for 3 labels, one block for 4 or
/// more) of a chosen junction point of another label visited before it (by −score, index, the
/// score counting the border); each block that lost its point has a chosen junction point of
/// another label within one block of it.
fn check_junction_thinning(
    image: &LabelImage,
    cp: &mechatlas::image::ControlPoints,
    block: [usize; 3],
    blocks_with_boundary: &[(usize, usize, usize)],
    chosen_blocks: &[(usize, usize, usize)],
) {
    assert!(chosen_blocks.iter().all(|b| blocks_with_boundary.binary_search(b).is_ok()));
    let junctions: Vec<(usize, usize, usize, [usize; 3])> = cp
        .voxels
        .iter()
        .zip(&cp.kinds)
        .filter(|(_, k)| **k == ControlPointKind::Boundary)
        .filter_map(|(&v, _)| {
            let p = image.voxel(v);
            let (n, border) = face_labels(image, p);
            (n >= 3).then_some((n + border as usize, n, v, p))
        })
        .collect();
    for &(score_q, n_q, q, pq) in &junctions {
        let claim = if n_q >= 4 { block } else { [1; 3] };
        for &(score_p, _, p, pp) in &junctions {
            let later = (std::cmp::Reverse(score_p), p) > (std::cmp::Reverse(score_q), q);
            if later && image.label(p) != image.label(q) {
                let inside = (0..3).all(|a| pp[a].abs_diff(pq[a]) <= claim[a]);
                assert!(!inside, "junction points {pq:?} and {pp:?} of different labels kept within a claim");
            }
        }
    }
    for b in blocks_with_boundary.iter().filter(|b| chosen_blocks.binary_search(b).is_err()) {
        let lo = [b.0 * block[0], b.1 * block[1], b.2 * block[2]];
        let near = junctions.iter().any(|&(_, _, _, p)| {
            (0..3).all(|a| p[a] + block[a] >= lo[a] && p[a] <= lo[a] + 2 * block[a] - 1)
        });
        assert!(near, "block {b:?} lost its boundary point with no junction point near it");
    }
}

#[test]
fn control_points_follow_their_definition() {
    let mut rng = Rng(12345);
    for (shape, spacing, d) in [
        ([10, 14, 12], [1.0, 1.0, 1.0], 3),
        ([8, 16, 16], [3.0, 1.0, 1.0], 4),
        ([1, 40, 33], [1.0, 0.5, 0.5], 5),
        ([12, 12, 12], [1.0, 1.0, 1.0], 1),
    ] {
        let image = random_image(&mut rng, shape, spacing, 4);
        check_control_points(&image, d);
    }
}

/// The first voxel (in index order) of `label` with the largest EDT value, by a full scan.
fn brute_force_maximum(image: &LabelImage, edt: &[f32], label: u32) -> usize {
    (0..image.len())
        .filter(|&v| image.label(v) == label)
        .fold(None::<usize>, |b, v| match b {
            Some(b) if edt[b] >= edt[v] => Some(b),
            _ => Some(v),
        })
        .expect("the label has voxels")
}

#[test]
fn junctions_and_interface_box_crossings_are_preferred() {
    // Three vertical stripes in 2D: x < 10 → 1, 10 ≤ x < 20 → 2, else 3, and a horizontal cut
    // at y = 15 turning the bottom of stripe 2 into label 4: junctions at (10..11, 15), (19..20, 15).
    let (ny, nx) = (30, 30);
    let mut data = vec![0; ny * nx];
    for j in 0..ny {
        for k in 0..nx {
            data[j * nx + k] = if k < 10 {
                1
            } else if k < 20 {
                if j < 15 { 2 } else { 4 }
            } else {
                3
            };
        }
    }
    let image = LabelImage::new(data, [1, ny, nx], [1.0; 3]).unwrap();
    let edt = distance_to_boundaries(&image);
    let cp = control_points(&image, &edt, 5);
    // The block (j 15..20, k 10..15) contains the 3-label voxels (15, 10) and (14, 10) etc.:
    // the chosen point must touch three labels.
    let in_block: Vec<usize> = cp
        .voxels
        .iter()
        .copied()
        .zip(cp.kinds.iter())
        .filter(|&(_, kind)| *kind == ControlPointKind::Boundary)
        .map(|(v, _)| v)
        .filter(|&v| {
            let [_, j, k] = image.voxel(v);
            (15..20).contains(&j) && (10..15).contains(&k)
        })
        .collect();
    assert_eq!(in_block.len(), 1);
    let [_, j, k] = image.voxel(in_block[0]);
    let mut labels: Vec<u32> = [(j, k), (j - 1, k), (j + 1, k), (j, k - 1), (j, k + 1)]
        .iter()
        .map(|&(a, b)| image.label(image.index(0, a, b)))
        .collect();
    labels.sort();
    labels.dedup();
    assert_eq!(labels.len(), 3, "chosen voxel ({j}, {k}) is not a junction voxel");
    // On the box the only boundary points are where an interface meets it: at the top and
    // bottom rows (j = 0, ny−1) of the two vertical interfaces; columns 9 and 10 (19 and 20) lie
    // in different 5-wide blocks, so each crossing gives two points, one per side.
    let on_box: Vec<(usize, usize)> = cp
        .voxels
        .iter()
        .zip(&cp.kinds)
        .filter(|(_, kind)| **kind == ControlPointKind::Boundary)
        .map(|(&v, _)| image.voxel(v))
        .filter(|p| p[1] == 0 || p[1] == ny - 1 || p[2] == 0 || p[2] == nx - 1)
        .map(|p| (p[1], p[2]))
        .collect();
    assert_eq!(on_box.len(), 8, "{on_box:?}");
    assert!(on_box.iter().all(|&(j, k)| (j == 0 || j == ny - 1) && [9, 10, 19, 20].contains(&k)), "{on_box:?}");
}

#[test]
fn label_maxima_match_brute_force() {
    let mut rng = Rng(777);
    let image = random_image(&mut rng, [9, 11, 13], [1.5, 1.0, 0.8], 5);
    let edt = distance_to_boundaries(&image);
    let maxima = label_maxima(&image, &edt);
    let labels: Vec<u32> = image.label_counts().into_iter().map(|(l, _)| l).collect();
    assert_eq!(maxima.iter().map(|m| m.label).collect::<Vec<_>>(), labels);
    for m in &maxima {
        let best = brute_force_maximum(&image, &edt, m.label);
        assert_eq!(m.voxel, best);
        assert_eq!(m.distance, edt[best]);
    }
}

/// The one-sweep `control_points_and_maxima` gives the control points of `control_points` and
/// the brute-force label maxima, for 16- and 32-bit label storage, in 3D and 2D (whose label
/// runs, x-neighbour rejections and block layers it shares with nothing else).
#[test]
fn fused_sweep_gives_the_control_points_and_brute_force_maxima() {
    let mut rng = Rng(4242);
    for (shape, spacing, wide) in [
        ([9, 11, 40], [1.5, 1.0, 0.8], false),
        ([9, 11, 40], [1.0, 1.0, 1.0], true),
        ([1, 23, 37], [1.0, 0.7, 1.0], false),
        ([6, 1, 19], [1.0, 1.0, 1.0], true),
    ] {
        let base = random_image(&mut rng, shape, spacing, 5);
        let image = if wide {
            let data: Vec<u32> = (0..base.len()).map(|v| base.label(v) + 70_000).collect();
            LabelImage::new(data, shape, spacing).unwrap()
        } else {
            base
        };
        assert_eq!(image.labels().bytes_per_voxel(), if wide { 4 } else { 2 });
        let edt = distance_to_boundaries(&image);
        for d in [2, 3] {
            let (cp, maxima) = control_points_and_maxima(&image, &edt, d);
            assert_eq!(cp, control_points(&image, &edt, d));
            let labels: Vec<u32> = image.label_counts().into_iter().map(|(l, _)| l).collect();
            assert_eq!(maxima.iter().map(|m| m.label).collect::<Vec<_>>(), labels);
            for m in &maxima {
                let best = brute_force_maximum(&image, &edt, m.label);
                assert_eq!((m.voxel, m.distance), (best, edt[best]), "{shape:?} label {}", m.label);
                assert_eq!(m.position, image.position(image.voxel(best)));
            }
        }
    }
}

/// Timing of the image stages at 256³ (run with `--ignored --nocapture`; not part of the suite).
#[test]
#[ignore]
fn timing_256_cubed() {
    use std::time::Instant;
    let t = Instant::now();
    let ph = mechatlas::image::phantoms::four_sectors([256, 256, 256], [1.0; 3], 110.0, 0.3).unwrap();
    eprintln!("phantom {:.3} s", t.elapsed().as_secs_f64());
    let t = Instant::now();
    let mask = boundaries(&ph.image);
    eprintln!(
        "boundaries (mask, for reference; not used by the meshers) {:.3} s, {} boundary voxels",
        t.elapsed().as_secs_f64(),
        mask.iter().filter(|&&b| b).count()
    );
    let t = Instant::now();
    let edt = distance_to_boundaries(&ph.image);
    eprintln!("edt {:.3} s", t.elapsed().as_secs_f64());
    for d in [3, 5] {
        let t = Instant::now();
        let cp = control_points(&ph.image, &edt, d);
        eprintln!("control points d={d}: {} points in {:.3} s", cp.len(), t.elapsed().as_secs_f64());
    }
    let t = Instant::now();
    let m = label_maxima(&ph.image, &edt);
    eprintln!("label maxima {:.3} s ({} labels)", t.elapsed().as_secs_f64(), m.len());
}
