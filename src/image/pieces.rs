//! Connected pieces of the labels: the face-connected regions (6-connectivity in 3D,
//! 4-connectivity in 2D) of one label each. A label drawn in several disconnected parts has
//! several pieces, and the medium 0 has one piece per cavity besides the outside. The
//! Delaunay-watershed mesher seeds every piece (one watershed seed per piece, SN §A.3.5 applied
//! per region rather than per label), so that no piece and no cavity is lost.
//!
//! Found on runs of equal labels along x rather than on voxels: a union-find over the runs, two
//! runs of one label joined when they overlap in the row below (y − 1) or the slice below
//! (z − 1). Memory O(runs), a few per row in a label image.

use super::{LabelImage, LabelMaximum};
use crate::core::{Label, UnionFind, Warning};

/// One piece: its label, voxel count and the voxel of largest EDT in it (the seed target).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Piece {
    /// The label of every voxel of the piece.
    pub label: Label,
    /// Number of voxels of the piece.
    pub voxels: usize,
    /// The piece's EDT maximum (largest EDT, ties → smallest index), as [`LabelMaximum`].
    pub maximum: LabelMaximum,
}

/// A run of equal labels along x: voxels `start..end` (linear indices) of one row.
#[derive(Debug, Clone, Copy)]
struct Run {
    start: usize,
    end: usize,
    label: Label,
}

/// The pieces of every label, ordered by label, then by their first voxel (C order).
/// `edt` is the distance to the label boundaries ([`super::distance_to_boundaries`]); it only
/// chooses each piece's maximum.
pub fn label_pieces(image: &LabelImage, edt: &[f32]) -> Vec<Piece> {
    assert_eq!(edt.len(), image.len(), "one EDT value per voxel");
    let [nz, ny, nx] = image.shape;
    let rows = nz * ny;
    let mut runs: Vec<Run> = Vec::new();
    let mut row_start = Vec::with_capacity(rows + 1);
    for row in 0..rows {
        row_start.push(runs.len());
        let base = row * nx;
        let labels = image.labels.run(base, nx);
        let mut k = 0;
        while k < nx {
            let label = labels.get(k);
            let mut end = k + 1;
            while end < nx && labels.get(end) == label {
                end += 1;
            }
            runs.push(Run { start: base + k, end: base + end, label });
            k = end;
        }
    }
    row_start.push(runs.len());
    let mut forest = UnionFind::new(runs.len());
    // Joins the runs of `row` with the overlapping runs of the same label in `other` (a row one
    // step below along y or z), by a merge of the two sorted run lists.
    let mut join = |row: usize, other: usize| {
        let (mut a, a_end) = (row_start[row], row_start[row + 1]);
        let (mut b, b_end) = (row_start[other], row_start[other + 1]);
        while a < a_end && b < b_end {
            let (ra, rb) = (runs[a], runs[b]);
            let (a0, a1) = (ra.start - row * nx, ra.end - row * nx);
            let (b0, b1) = (rb.start - other * nx, rb.end - other * nx);
            if a0 < b1 && b0 < a1 && ra.label == rb.label {
                forest.union_keep_smaller(a as u32, b as u32);
            }
            if a1 <= b1 {
                a += 1;
            } else {
                b += 1;
            }
        }
    };
    for row in 0..rows {
        let (i, j) = (row / ny, row % ny);
        if j > 0 {
            join(row, row - 1);
        }
        if i > 0 {
            join(row, row - ny);
        }
    }
    // Components are numbered by their smallest run, i.e. their first voxel in C order.
    let (component, count) = forest.components();
    let mut best: Vec<Option<(f32, usize)>> = vec![None; count];
    let mut voxels = vec![0usize; count];
    let mut label = vec![0 as Label; count];
    for (run, &c) in runs.iter().zip(&component) {
        label[c] = run.label;
        voxels[c] += run.end - run.start;
        for v in run.start..run.end {
            let here = (edt[v], v);
            if best[c].is_none_or(|b| here.0 > b.0 || (here.0 == b.0 && here.1 < b.1)) {
                best[c] = Some(here);
            }
        }
    }
    let mut pieces: Vec<Piece> = (0..count)
        .map(|c| {
            let (distance, voxel) = best[c].expect("every component has a run");
            let maximum =
                LabelMaximum { label: label[c], voxel, distance, position: image.position(image.voxel(voxel)) };
            Piece { label: label[c], voxels: voxels[c], maximum }
        })
        .collect();
    // Stable: pieces of one label stay in order of their first voxel.
    pieces.sort_by_key(|p| p.label);
    pieces
}

/// One warning per label with more than one piece, naming the voxel count of each piece
/// (largest first): the medium's extra pieces are cavities, a cell's are disconnected parts;
/// all are meshed.
pub fn piece_warnings(pieces: &[Piece]) -> Vec<Warning> {
    let mut out = Vec::new();
    let mut start = 0;
    while start < pieces.len() {
        let label = pieces[start].label;
        let end = start + pieces[start..].iter().take_while(|p| p.label == label).count();
        if end - start > 1 {
            let mut sizes: Vec<usize> = pieces[start..end].iter().map(|p| p.voxels).collect();
            sizes.sort_unstable_by(|a, b| b.cmp(a));
            let sizes = sizes.iter().map(|n| n.to_string()).collect::<Vec<_>>().join(", ");
            out.push(if label == 0 {
                Warning::info(
                    "medium_cavities",
                    format!(
                        "the medium (label 0) is in {} disconnected pieces ({sizes} voxels): the enclosed ones are cavities, each meshed as medium",
                        end - start
                    ),
                )
                .about("label 0")
            } else {
                Warning::warning(
                    "label_in_pieces",
                    format!("label {label} is in {} disconnected pieces ({sizes} voxels): every piece is meshed", end - start),
                )
                .about(format!("cell {label}"))
            });
        }
        start = end;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pieces against a brute-force flood fill on voxels, on random label images of few labels
    /// (many pieces, touching in every direction).
    #[test]
    fn pieces_match_a_voxel_flood_fill() {
        let mut state = 0x2545_F491_4F6C_DD1Du64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        for trial in 0..20 {
            let shape = if trial % 4 == 0 { [1, 9, 11] } else { [5, 6, 7] };
            let n: usize = shape.iter().product();
            let data: Vec<Label> = (0..n).map(|_| (next() % 3) as Label).collect();
            let Ok(image) = LabelImage::new(data, shape, [1.0; 3]) else { continue };
            let edt: Vec<f32> = (0..n).map(|_| (next() % 4) as f32).collect();
            let pieces = label_pieces(&image, &edt);
            // Flood fill: component of every voxel, numbered by first voxel.
            let mut comp = vec![usize::MAX; n];
            let mut want: Vec<(Label, usize, (f32, usize))> = Vec::new();
            for s in 0..n {
                if comp[s] != usize::MAX {
                    continue;
                }
                let id = want.len();
                let l = image.label(s);
                let mut stack = vec![s];
                comp[s] = id;
                let (mut count, mut best) = (0, (edt[s], s));
                while let Some(v) = stack.pop() {
                    count += 1;
                    if edt[v] > best.0 || (edt[v] == best.0 && v < best.1) {
                        best = (edt[v], v);
                    }
                    super::super::boundary::for_each_face_neighbour(&image, image.voxel(v), |q| {
                        if comp[q] == usize::MAX && image.label(q) == l {
                            comp[q] = id;
                            stack.push(q);
                        }
                    });
                }
                want.push((l, count, best));
            }
            want.sort_by_key(|w| w.0);
            let got: Vec<(Label, usize, (f32, usize))> =
                pieces.iter().map(|p| (p.label, p.voxels, (p.maximum.distance, p.maximum.voxel))).collect();
            assert_eq!(got, want, "trial {trial}");
        }
    }
}
