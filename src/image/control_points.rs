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

use super::LabelImage;
use super::boundary::for_each_face_neighbour;
use crate::mesh::Label;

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
    pub kinds: Vec<ControlPointKind>,
}

impl ControlPoints {
    pub fn len(&self) -> usize {
        self.points.len()
    }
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

/// Number of distinct labels among voxel `v` and its face neighbours, plus one on the border.
fn junction_score(image: &LabelImage, v: [usize; 3]) -> usize {
    distinct_face_labels(image, v) + on_image_border(image, v) as usize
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

/// Boundary points: one per block (see the module documentation).
fn boundary_points(image: &LabelImage, edt: &[f32], block: [usize; 3]) -> Vec<usize> {
    let [nz, ny, nx] = image.shape;
    let [sz, sy, sx] = image.spacing;
    let slabs = nz.div_ceil(block[0]);
    let per_slab: Vec<Vec<usize>> = (0..slabs)
        .into_par_iter()
        .map(|bi| {
            let mut out = Vec::new();
            let (i0, i1) = (bi * block[0], ((bi + 1) * block[0]).min(nz));
            for j0 in (0..ny).step_by(block[1]) {
                let j1 = (j0 + block[1]).min(ny);
                for k0 in (0..nx).step_by(block[2]) {
                    let k1 = (k0 + block[2]).min(nx);
                    let centre = [(i0 + i1 - 1) as f64 / 2.0, (j0 + j1 - 1) as f64 / 2.0, (k0 + k1 - 1) as f64 / 2.0];
                    let mut best: Option<(std::cmp::Reverse<usize>, f64, usize)> = None;
                    for i in i0..i1 {
                        for j in j0..j1 {
                            for k in k0..k1 {
                                let idx = image.index(i, j, k);
                                if edt[idx] != 0.0 {
                                    continue;
                                }
                                let score = junction_score(image, [i, j, k]);
                                let d2 = ((i as f64 - centre[0]) * sz).powi(2)
                                    + ((j as f64 - centre[1]) * sy).powi(2)
                                    + ((k as f64 - centre[2]) * sx).powi(2);
                                let key = (std::cmp::Reverse(score), d2, idx);
                                if best.is_none_or(|b| key.partial_cmp(&b) == Some(std::cmp::Ordering::Less)) {
                                    best = Some(key);
                                }
                            }
                        }
                    }
                    if let Some((_, _, idx)) = best {
                        out.push(idx);
                    }
                }
            }
            out
        })
        .collect();
    per_slab.concat()
}

/// Junction thinning (3D). The boundary points that are junction voxels — 3 or more distinct
/// labels among the voxel and its face neighbours, the image-border bonus of [`junction_score`]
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

/// Interior points: same-label local EDT maxima over the half-width window `half`.
fn interior_points(image: &LabelImage, edt: &[f32], half: [usize; 3]) -> Vec<usize> {
    let [nz, ny, nx] = image.shape;
    let beats = |q: usize, p: usize| edt[q] > edt[p] || (edt[q] == edt[p] && q < p);
    let per_slice: Vec<Vec<usize>> = (0..nz)
        .into_par_iter()
        .map(|i| {
            let mut out = Vec::new();
            for j in 0..ny {
                for k in 0..nx {
                    let p = image.index(i, j, k);
                    if edt[p] <= 0.0 {
                        continue;
                    }
                    let label = image.label(p);
                    // Cheap rejection by the x neighbours (contiguous), then all face neighbours.
                    let x_beaten = (k > 0 && image.label(p - 1) == label && beats(p - 1, p))
                        || (k + 1 < nx && image.label(p + 1) == label && beats(p + 1, p));
                    if x_beaten {
                        continue;
                    }
                    let mut beaten = false;
                    for_each_face_neighbour(image, [i, j, k], |q| beaten |= image.label(q) == label && beats(q, p));
                    if beaten {
                        continue;
                    }
                    let range = |c: usize, h: usize, n: usize| c.saturating_sub(h)..(c + h + 1).min(n);
                    let zr = if image.dims == 3 { range(i, half[0], nz) } else { i..i + 1 };
                    'window: for qi in zr {
                        for qj in range(j, half[1], ny) {
                            for qk in range(k, half[2], nx) {
                                let q = image.index(qi, qj, qk);
                                if q != p && image.label(q) == label && beats(q, p) {
                                    beaten = true;
                                    break 'window;
                                }
                            }
                        }
                    }
                    if !beaten {
                        out.push(p);
                    }
                }
            }
            out
        })
        .collect();
    per_slice.concat()
}

/// Control points of `image` for resolution `min_distance` (see the module documentation), from
/// its EDT ([`super::distance_to_boundaries`]), whose zero set is the boundary.
pub fn control_points(image: &LabelImage, edt: &[f32], min_distance: usize) -> ControlPoints {
    let (block, half) = resolution_sizes(image, min_distance);
    let mut boundary = boundary_points(image, edt, block);
    if image.dims == 3 {
        boundary = thin_junction_points(image, boundary, block);
    }
    let mut chosen: Vec<(usize, ControlPointKind)> = boundary
        .into_iter()
        .map(|v| (v, ControlPointKind::Boundary))
        .chain(interior_points(image, edt, half).into_iter().map(|v| (v, ControlPointKind::Interior)))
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
    out
}

/// The EDT maximum of one label region: the seed target of the watershed (SN §A.3.5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LabelMaximum {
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
    let mut out: Vec<LabelMaximum> = merged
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
