//! Control points of the Delaunay-watershed tessellation (SN §A.3.2), deterministic.
//!
//! The resolution knob is `min_distance = d` (voxels along the finest axis). Per axis a it gives
//! a physical-isotropic size `b_a = max(1, round(d·s_min/s_a))` voxels (s = spacing, s_min the
//! finest spacing of the image's axes; the z axis of a 2D image has size 1), so that a coarse
//! z axis is not over-sampled in physical terms.
//!
//! Points, all at voxel centres, returned in physical `(x, y, z)` (see [`super`]):
//! 1. **Boundary points** — the EDT minima. Every boundary voxel has EDT 0, so the minima form
//!    plateaus and the local-minimum test of a min-pool (the peer's `maxpool3d`) keeps all of
//!    them; the peer then thins them with a random dither. Here the plateau is thinned
//!    deterministically: the grid is cut into blocks of `b_z × b_y × b_x` voxels aligned at the
//!    origin, and each block that holds boundary voxels contributes exactly one, the smallest by
//!    the key (−score, squared physical distance to the block centre, linear index), where
//!    score = number of distinct labels among the voxel and its face neighbours, plus one when
//!    the voxel lies on the image border. Junction voxels (3+ labels) and the points where an
//!    interface meets the image box are therefore preferred, and points spread evenly over the
//!    interfaces. In 3D the junction voxels chosen are then thinned: none of another label within
//!    the 26 neighbours of a kept triple-junction voxel or within one block of a kept voxel where
//!    4+ labels meet (`thin_junction_points`: such clusters around a multi-fold line make
//!    cospherical layers of zero dual-graph weight that the watershed splits between opposite
//!    cells).
//! 2. **Interior points** — local maxima of the EDT over the window of half-widths
//!    `h_a = max(1, round(((d−1)/2)·s_min/s_a))` (a `d³` window for odd d and isotropic
//!    spacing), comparing only voxels of the same label: voxel p (EDT > 0) is kept when every
//!    other same-label voxel q in its window has `EDT(q) < EDT(p)`, or `EDT(q) = EDT(p)` and
//!    `index(q) > index(p)` (ties broken by index). They regularise the tessellation inside cells.
//! 3. **Box corners** — the 4 (2D) or 8 (3D) corner voxels, so the tessellation covers the whole
//!    image box. Nothing is sampled on the box faces for its own sake (the peer spends most of
//!    its points there): the box holds its corners plus the boundary points where an interface
//!    meets it and any interior maximum that happens to lie on it.
//!
//! No randomness; the result is independent of the thread count (per-slab results are
//! concatenated in slab order, then sorted by voxel index).

use std::cmp::Reverse;
use std::collections::HashMap;

use rayon::prelude::*;

use super::{LabelData, LabelImage};
use super::boundary::for_each_face_neighbour;
use crate::core::Label;

/// Why a control point was chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ControlPointKind {
    /// A boundary voxel (EDT minimum).
    Boundary,
    /// A local EDT maximum inside a label region.
    Interior,
    /// A corner of the image box (that is neither of the above).
    Corner,
}

/// Control points sorted by voxel index; the three vectors run in parallel.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ControlPoints {
    /// Physical `(x, y, z)` of the voxel centre (`z = 0` in 2D).
    pub points: Vec<[f64; 3]>,
    /// Linear voxel index (C order).
    pub voxels: Vec<usize>,
    /// Why each point was chosen.
    pub kinds: Vec<ControlPointKind>,
}

impl ControlPoints {
    /// Number of control points.
    pub fn len(&self) -> usize {
        self.points.len()
    }
    /// Whether there is no control point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

/// Block sizes `b` and window half-widths `h` (z, y, x) for `min_distance` (see module docs).
pub fn resolution_sizes(image: &LabelImage, min_distance: usize) -> ([usize; 3], [usize; 3]) {
    let d = min_distance.max(1) as f64;
    let active = |a: usize| image.dims == 3 || a > 0;
    let s_min = (0..3).filter(|&a| active(a)).map(|a| image.spacing[a]).fold(f64::INFINITY, f64::min);
    let mut block = [1; 3];
    let mut half = [0; 3];
    for a in (0..3).filter(|&a| active(a)) {
        let ratio = s_min / image.spacing[a];
        block[a] = ((d * ratio).round() as usize).max(1);
        half[a] = ((((d - 1.0) / 2.0) * ratio).round() as usize).max(1);
    }
    (block, half)
}

/// Distinct labels among voxel `v` and its face neighbours.
fn distinct_face_labels(image: &LabelImage, v: [usize; 3]) -> usize {
    let mut labels: [Label; 7] = [0; 7];
    labels[0] = image.label(image.index(v[0], v[1], v[2]));
    let mut n = 1;
    for_each_face_neighbour(image, v, |q| {
        let l = image.label(q);
        if !labels[..n].contains(&l) {
            labels[n] = l;
            n += 1;
        }
    });
    n
}

/// Whether voxel `v` lies on the image border (z only in 3D).
fn on_image_border(image: &LabelImage, v: [usize; 3]) -> bool {
    let [nz, ny, nx] = image.shape;
    v[1] == 0 || v[1] + 1 == ny || v[2] == 0 || v[2] + 1 == nx || (image.dims == 3 && (v[0] == 0 || v[0] + 1 == nz))
}

/// Junction thinning (3D). The boundary points that are junction voxels — 3 or more distinct
/// labels among the voxel and its face neighbours, the image-border bonus of the junction score
/// not counted — are visited by (−score, linear index). Each one kept claims a neighbourhood: its
/// 26 neighbours for a triple-junction voxel (3 labels), one block along every axis
/// (`|Δ_a| ≤ b_a`) for a multi-fold one (4 or more labels). A junction point is dropped when it
/// lies in the neighbourhood of a kept junction point **of another label**; points of one label
/// next to each other (a junction run inside one cell) are all kept.
///
/// Why: a junction line of 4 or more cells (a 4-fold axis) that runs along voxel corners where
/// 2–4 blocks meet gets one point from each block, the voxels next to the line, at the corners of
/// a one-voxel square in one plane and at the same height in every layer of blocks: the layers
/// are cospherical, every tetrahedron face between them samples EDT 0 (dual-graph weight 0), and
/// the flood splits each square between opposite cells, leaving small interfaces between cells
/// that only touch along the line and a tangle of 0–5-edge lines in place of the junction (the
/// 26-neighbourhood drops all but one). Where more cells meet than the voxels resolve (an 8-fold
/// axis of 45° sectors: the 2×2 voxels at the axis carry only every other sector), the blocks
/// around the one holding the axis add junction points 2–3 voxels from it, at the same kind of
/// zero-weight faces; the block-sized claim of the multi-fold voxel keeps the axis to one column
/// of points. (Measured on the 3/4/8-sector benchmark phantoms, 64–256³: the 26-neighbourhood
/// alone left the 8-fold axis at 128³ and 256³ tangled; a claim of 2 voxels was worse at 64³.)
fn thin_junction_points(image: &LabelImage, points: Vec<usize>, block: [usize; 3]) -> Vec<usize> {
    // (the order key is the full junction score, border bonus included; the tests use the labels)
    let mut junction: Vec<(Reverse<usize>, usize, usize)> = Vec::new();
    let mut out = Vec::with_capacity(points.len());
    for v in points {
        let p = image.voxel(v);
        let labels = distinct_face_labels(image, p);
        if labels >= 3 {
            junction.push((Reverse(labels + on_image_border(image, p) as usize), v, labels));
        } else {
            out.push(v);
        }
    }
    junction.sort_unstable();
    // Kept junction points with their claim (half-widths along z, y, x), by block: a claim is at
    // most one block wide, so a claimant of p lies in p's block or an adjacent one.
    let widest = [block[0].max(1), block[1].max(1), block[2].max(1)];
    let block_of = |p: [usize; 3]| [p[0] / widest[0], p[1] / widest[1], p[2] / widest[2]];
    let mut kept: HashMap<[usize; 3], Vec<([usize; 3], Label, [usize; 3])>> = HashMap::new();
    for (_, v, labels) in junction {
        let p = image.voxel(v);
        let label = image.label(v);
        let b = block_of(p);
        let near = |a: usize| b[a].saturating_sub(1)..=b[a] + 1;
        let crowded = near(0).any(|bi| {
            near(1).any(|bj| {
                near(2).any(|bk| {
                    kept.get(&[bi, bj, bk]).is_some_and(|list| {
                        list.iter().any(|&(q, l, claim)| l != label && (0..3).all(|a| p[a].abs_diff(q[a]) <= claim[a]))
                    })
                })
            })
        });
        if !crowded {
            let multi_fold = labels >= 4;
            kept.entry(b).or_default().push((p, label, if multi_fold { widest } else { [1; 3] }));
            out.push(v);
        }
    }
    out.sort_unstable();
    out
}

/// Key of a boundary voxel within its block: the smallest wins (see the module documentation).
type BoundaryKey = (Reverse<usize>, f64, usize);

/// What one sweep over a slab of `b_z` slices finds: the boundary point of each block (blocks in
/// (y, x) order), the interior points (ascending) and each label's best `(EDT, voxel)`.
struct SlabScan {
    boundary: Vec<usize>,
    interior: Vec<usize>,
    maxima: HashMap<Label, (f32, usize)>,
}

/// The label-maximum order: larger EDT, then smaller index.
fn better(a: (f32, usize), b: (f32, usize)) -> bool {
    a.0 > b.0 || (a.0 == b.0 && a.1 < b.1)
}

fn merge_maximum(best: &mut HashMap<Label, (f32, usize)>, label: Label, cand: (f32, usize)) {
    best.entry(label)
        .and_modify(|b| {
            if better(cand, *b) {
                *b = cand
            }
        })
        .or_insert(cand);
}

/// [`distinct_face_labels`] on the labels in their storage width.
fn distinct_face_labels_in<T: Copy + Eq>(labels: &[T], image: &LabelImage, v: [usize; 3]) -> usize {
    let mut seen = [labels[image.index(v[0], v[1], v[2])]; 7];
    let mut n = 1;
    for_each_face_neighbour(image, v, |q| {
        let l = labels[q];
        if !seen[..n].contains(&l) {
            seen[n] = l;
            n += 1;
        }
    });
    n
}

/// Whether interior candidate `p` (EDT > 0) is beaten by a same-label voxel of its window (the
/// definition in the module documentation; the y and z face neighbours, which are in the window,
/// first).
fn beaten_in_window<T: Copy + Eq>(labels: &[T], image: &LabelImage, edt: &[f32], p: [usize; 3], half: [usize; 3]) -> bool {
    let [nz, ny, nx] = image.shape;
    let pi = image.index(p[0], p[1], p[2]);
    let label = labels[pi];
    let beats = |q: usize| edt[q] > edt[pi] || (edt[q] == edt[pi] && q < pi);
    // The y and z face neighbours first (the x ones were tested by `x_candidates`), with an
    // early exit: most candidates are beaten by one of them.
    let same_and_beats = |q: usize| labels[q] == label && beats(q);
    let (row, slice) = (nx, ny * nx);
    if (p[1] > 0 && same_and_beats(pi - row)) || (p[1] + 1 < ny && same_and_beats(pi + row)) {
        return true;
    }
    if image.dims == 3 && ((p[0] > 0 && same_and_beats(pi - slice)) || (p[0] + 1 < nz && same_and_beats(pi + slice))) {
        return true;
    }
    let range = |c: usize, h: usize, n: usize| c.saturating_sub(h)..(c + h + 1).min(n);
    let zr = if image.dims == 3 { range(p[0], half[0], nz) } else { p[0]..p[0] + 1 };
    for qi in zr {
        for qj in range(p[1], half[1], ny) {
            for qk in range(p[2], half[2], nx) {
                let q = image.index(qi, qj, qk);
                if q != pi && labels[q] == label && beats(q) {
                    return true;
                }
            }
        }
    }
    false
}

/// `out[k]`: voxel k of a row (labels, EDT) has EDT > 0 and is not beaten by a same-label x
/// neighbour (the left one with EDT ≥: smaller index; the right one with EDT >). Branch-free over
/// shifted slices, so it vectorises.
fn x_candidates<T: Copy + Eq>(labels: &[T], edt: &[f32], out: &mut [bool]) {
    let n = labels.len();
    let beaten_left = |k: usize| k > 0 && labels[k - 1] == labels[k] && edt[k - 1] >= edt[k];
    let beaten_right = |k: usize| k + 1 < n && labels[k + 1] == labels[k] && edt[k + 1] > edt[k];
    for k in [0, n - 1] {
        out[k] = edt[k] > 0.0 && !beaten_left(k) && !beaten_right(k);
    }
    if n >= 3 {
        let m = n - 2;
        let (l0, l1, l2) = (&labels[..m], &labels[1..m + 1], &labels[2..]);
        let (e0, e1, e2) = (&edt[..m], &edt[1..m + 1], &edt[2..]);
        for (t, o) in out[1..m + 1].iter_mut().enumerate() {
            let left = (l0[t] == l1[t]) & (e0[t] >= e1[t]);
            let right = (l2[t] == l1[t]) & (e2[t] > e1[t]);
            *o = (e1[t] > 0.0) & !left & !right;
        }
    }
}

/// End of the run of equal labels of a row that starts at `start`, 16 labels at a time.
fn run_end<T: Copy + Eq>(labels: &[T], start: usize) -> usize {
    let label = labels[start];
    let mut k = start + 1;
    while k + 16 <= labels.len() && !labels[k..k + 16].iter().fold(false, |any, &l| any | (l != label)) {
        k += 16;
    }
    while k < labels.len() && labels[k] == label {
        k += 1;
    }
    k
}

/// One sweep over the slices `i0..i1` (one block layer): boundary points per block, interior
/// points and per-label maxima, row by row, so each row of labels and EDT is read once. The
/// interior test first rejects most voxels by their x neighbours within the row
/// ([`x_candidates`]), then checks the window.
fn scan_slab<T: Copy + Eq + Into<Label>>(
    image: &LabelImage,
    labels: &[T],
    edt: &[f32],
    [i0, i1]: [usize; 2],
    block: [usize; 3],
    half: [usize; 3],
) -> SlabScan {
    let [_, ny, nx] = image.shape;
    let [sz, sy, sx] = image.spacing;
    let mut scan = SlabScan { boundary: Vec::new(), interior: Vec::new(), maxima: HashMap::new() };
    let blocks_x = nx.div_ceil(block[2]);
    let mut best: Vec<Option<BoundaryKey>> = vec![None; blocks_x];
    let mut candidates = vec![false; nx];
    let ci = (i0 + i1 - 1) as f64 / 2.0;
    for j0 in (0..ny).step_by(block[1]) {
        let j1 = (j0 + block[1]).min(ny);
        let cj = (j0 + j1 - 1) as f64 / 2.0;
        for i in i0..i1 {
            for j in j0..j1 {
                let start = (i * ny + j) * nx;
                let (row_edt, row_labels) = (&edt[start..start + nx], &labels[start..start + nx]);
                // Boundary voxels (EDT 0), skipped 16 at a time where there are none.
                for (c, chunk) in row_edt.chunks(16).enumerate() {
                    if !chunk.iter().fold(false, |any, &e| any | (e == 0.0)) {
                        continue;
                    }
                    for (dk, _) in chunk.iter().enumerate().filter(|&(_, &e)| e == 0.0) {
                        let k = c * 16 + dk;
                        let kb = k / block[2];
                        let (k0, k1) = (kb * block[2], ((kb + 1) * block[2]).min(nx));
                        let ck = (k0 + k1 - 1) as f64 / 2.0;
                        let v = [i, j, k];
                        let score = distinct_face_labels_in(labels, image, v) + on_image_border(image, v) as usize;
                        let d2 = ((i as f64 - ci) * sz).powi(2) + ((j as f64 - cj) * sy).powi(2) + ((k as f64 - ck) * sx).powi(2);
                        let key = (Reverse(score), d2, start + k);
                        if best[kb].is_none_or(|b| key.partial_cmp(&b) == Some(std::cmp::Ordering::Less)) {
                            best[kb] = Some(key);
                        }
                    }
                }
                // Interior points and label maxima, by runs of equal labels. The first maximum
                // of a run is its first voxel or an x candidate (it beats its left neighbour and
                // is not beaten by its right one), so only x candidates are visited.
                x_candidates(row_labels, row_edt, &mut candidates);
                let mut run = 0;
                while run < nx {
                    let end = run_end(row_labels, run);
                    let mut top = (row_edt[run], run);
                    let mut k = run;
                    while k < end {
                        if k + 16 <= end && !candidates[k..k + 16].iter().fold(false, |any, &c| any | c) {
                            k += 16;
                            continue;
                        }
                        if candidates[k] {
                            if row_edt[k] > top.0 {
                                top = (row_edt[k], k);
                            }
                            if !beaten_in_window(labels, image, edt, [i, j, k], half) {
                                scan.interior.push(start + k);
                            }
                        }
                        k += 1;
                    }
                    merge_maximum(&mut scan.maxima, row_labels[run].into(), (top.0, start + top.1));
                    run = end;
                }
            }
        }
        scan.boundary.extend(best.iter_mut().filter_map(|b| b.take().map(|(_, _, v)| v)));
    }
    scan
}

/// The sweep of [`scan_slab`] over the whole image, slabs in parallel, results in slab order.
fn scan_image<T: Copy + Eq + Into<Label> + Sync>(
    image: &LabelImage,
    labels: &[T],
    edt: &[f32],
    block: [usize; 3],
    half: [usize; 3],
) -> (Vec<usize>, Vec<usize>, HashMap<Label, (f32, usize)>) {
    let nz = image.shape[0];
    let slabs: Vec<SlabScan> = (0..nz.div_ceil(block[0]))
        .into_par_iter()
        .map(|b| scan_slab(image, labels, edt, [b * block[0], ((b + 1) * block[0]).min(nz)], block, half))
        .collect();
    let (mut boundary, mut interior, mut maxima) = (Vec::new(), Vec::new(), HashMap::new());
    for slab in slabs {
        boundary.extend(slab.boundary);
        interior.extend(slab.interior);
        for (label, cand) in slab.maxima {
            merge_maximum(&mut maxima, label, cand);
        }
    }
    (boundary, interior, maxima)
}

/// Control points of `image` for resolution `min_distance` (see the module documentation), from
/// its EDT ([`super::distance_to_boundaries`]), whose zero set is the boundary.
pub fn control_points(image: &LabelImage, edt: &[f32], min_distance: usize) -> ControlPoints {
    control_points_and_maxima(image, edt, min_distance).0
}

/// [`control_points`] and [`label_maxima`] from one sweep over the labels and the EDT (what the
/// meshers need; the same results as the two functions).
pub fn control_points_and_maxima(image: &LabelImage, edt: &[f32], min_distance: usize) -> (ControlPoints, Vec<LabelMaximum>) {
    assert_eq!(edt.len(), image.len(), "one EDT value per voxel");
    let (block, half) = resolution_sizes(image, min_distance);
    let (mut boundary, interior, maxima) = match &image.labels {
        LabelData::Narrow(v) => scan_image(image, v, edt, block, half),
        LabelData::Wide(v) => scan_image(image, v, edt, block, half),
    };
    if image.dims == 3 {
        boundary = thin_junction_points(image, boundary, block);
    }
    let mut chosen: Vec<(usize, ControlPointKind)> = boundary
        .into_iter()
        .map(|v| (v, ControlPointKind::Boundary))
        .chain(interior.into_iter().map(|v| (v, ControlPointKind::Interior)))
        .collect();
    let [nz, ny, nx] = image.shape;
    let zs: &[usize] = if image.dims == 3 { &[0, nz - 1] } else { &[0] };
    for &i in zs {
        for j in [0, ny - 1] {
            for k in [0, nx - 1] {
                chosen.push((image.index(i, j, k), ControlPointKind::Corner));
            }
        }
    }
    // Sort by voxel, keeping the first kind (boundary before interior before corner).
    chosen.sort_by_key(|&(v, kind)| (v, kind as u8));
    chosen.dedup_by_key(|&mut (v, _)| v);
    let mut out = ControlPoints::default();
    for (v, kind) in chosen {
        out.points.push(image.position(image.voxel(v)));
        out.voxels.push(v);
        out.kinds.push(kind);
    }
    (out, sorted_maxima(image, maxima))
}

/// The per-label best `(EDT, voxel)` as [`LabelMaximum`]s by ascending label.
fn sorted_maxima(image: &LabelImage, best: HashMap<Label, (f32, usize)>) -> Vec<LabelMaximum> {
    let mut out: Vec<LabelMaximum> = best
        .into_iter()
        .map(|(label, (distance, voxel))| LabelMaximum {
            label,
            voxel,
            distance,
            position: image.position(image.voxel(voxel)),
        })
        .collect();
    out.sort_by_key(|m| m.label);
    out
}

/// The EDT maximum of one label region: the seed target of the watershed (SN §A.3.5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LabelMaximum {
    /// The label of the region.
    pub label: Label,
    /// Linear index of the voxel (largest EDT of the label; ties → smallest index).
    pub voxel: usize,
    /// Its EDT value.
    pub distance: f32,
    /// Physical `(x, y, z)` of the voxel centre.
    pub position: [f64; 3],
}

/// For each label present (ascending), the voxel of largest EDT, ties broken by smallest index.
pub fn label_maxima(image: &LabelImage, edt: &[f32]) -> Vec<LabelMaximum> {
    let better = |a: (f32, usize), b: (f32, usize)| a.0 > b.0 || (a.0 == b.0 && a.1 < b.1);
    let chunk = 1 << 16;
    let partial: Vec<HashMap<Label, (f32, usize)>> = (0..image.len().div_ceil(chunk))
        .into_par_iter()
        .map(|c| {
            let labels = image.labels.run(c * chunk, chunk.min(image.len() - c * chunk));
            let mut best: HashMap<Label, (f32, usize)> = HashMap::new();
            // One map update per run of equal labels (runs are long in a label image).
            let mut start = 0;
            while start < labels.len() {
                let l = labels.get(start);
                let mut end = start;
                let mut cand = (edt[c * chunk + start], c * chunk + start);
                while end < labels.len() && labels.get(end) == l {
                    let here = (edt[c * chunk + end], c * chunk + end);
                    if better(here, cand) {
                        cand = here;
                    }
                    end += 1;
                }
                best.entry(l)
                    .and_modify(|b| {
                        if better(cand, *b) {
                            *b = cand
                        }
                    })
                    .or_insert(cand);
                start = end;
            }
            best
        })
        .collect();
    let mut merged: HashMap<Label, (f32, usize)> = HashMap::new();
    for map in partial {
        for (l, cand) in map {
            merged
                .entry(l)
                .and_modify(|b| {
                    if better(cand, *b) {
                        *b = cand
                    }
                })
                .or_insert(cand);
        }
    }
    sorted_maxima(image, merged)
}
