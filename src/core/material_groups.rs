//! The grouping both multimaterial complexes share — the triangles of a surface mesh and the
//! edges of 2D curves: every element carries the material pair `[a, b]` (`a < b`) it separates,
//! and is grouped by that pair into interfaces and by each of its labels into cells; its
//! vertices give the vertex → element incidence. Indices and labels only: no coordinates, no
//! element shape beyond its vertex count.

use rayon::prelude::*;

use super::label::{Label, is_cell};

/// The elements of one material pair.
#[derive(Debug, Clone, PartialEq)]
pub struct PairGroup {
    /// The two materials, `a < b`.
    pub labels: [Label; 2],
    /// Element indices, ascending.
    pub elements: Vec<u32>,
}

/// The elements of one cell (a label other than the medium `0` and the outside of the image).
#[derive(Debug, Clone, PartialEq)]
pub struct CellGroup {
    pub label: Label,
    /// Element indices, ascending.
    pub elements: Vec<u32>,
    /// `reversed[i]` is true when the cell is the `b` side of `elements[i]` (the element must be
    /// flipped to face out of the cell).
    pub reversed: Vec<bool>,
}

/// Elements grouped by their material pair, groups sorted by pair, with the group index of
/// every element. `materials` normalised (`a < b`).
pub fn group_by_pair(materials: &[[Label; 2]]) -> (Vec<PairGroup>, Vec<u32>) {
    let n = materials.len();
    let mut order: Vec<u32> = (0..n as u32).collect();
    order.par_sort_unstable_by_key(|&t| (materials[t as usize], t));
    let mut groups: Vec<PairGroup> = Vec::new();
    let mut group_of = vec![0u32; n];
    for &t in &order {
        let pair = materials[t as usize];
        if groups.last().map(|g| g.labels) != Some(pair) {
            groups.push(PairGroup { labels: pair, elements: Vec::new() });
        }
        let id = groups.len() - 1;
        groups[id].elements.push(t);
        group_of[t as usize] = id as u32;
    }
    (groups, group_of)
}

/// Every label of the pair groups (the exterior included when present), ascending.
pub fn labels_of(groups: &[PairGroup]) -> Vec<Label> {
    let mut labels: Vec<Label> = groups.iter().flat_map(|g| g.labels).collect();
    labels.sort_unstable();
    labels.dedup();
    labels
}

/// The cells of `labels` (ascending; the medium `0` and the outside of the image skipped, see
/// [`is_cell`]): every element with the cell's label
/// on either side, in element order, and on which side.
pub fn cell_groups(labels: &[Label], materials: &[[Label; 2]]) -> Vec<CellGroup> {
    let mut cells: Vec<CellGroup> = labels
        .iter()
        .filter(|&&l| is_cell(l))
        .map(|&label| CellGroup { label, elements: Vec::new(), reversed: Vec::new() })
        .collect();
    for (t, pair) in materials.iter().enumerate() {
        for (side, &label) in pair.iter().enumerate() {
            if let Ok(c) = cells.binary_search_by_key(&label, |c| c.label) {
                cells[c].elements.push(t as u32);
                cells[c].reversed.push(side == 1);
            }
        }
    }
    cells
}

/// Vertex → element incidence in compressed form (counting sort): the elements at vertex `v`
/// are `incidence[offsets[v]..offsets[v + 1]]`, ascending. Every index below `num_vertices`.
pub fn vertex_incidence<const K: usize>(num_vertices: usize, elements: &[[u32; K]]) -> (Vec<u32>, Vec<u32>) {
    let mut offsets = vec![0u32; num_vertices + 1];
    for element in elements {
        for &v in element {
            offsets[v as usize + 1] += 1;
        }
    }
    for i in 0..num_vertices {
        offsets[i + 1] += offsets[i];
    }
    let mut fill = offsets.clone();
    let mut incidence = vec![0u32; K * elements.len()];
    for (t, element) in elements.iter().enumerate() {
        for &v in element {
            incidence[fill[v as usize] as usize] = t as u32;
            fill[v as usize] += 1;
        }
    }
    (offsets, incidence)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A cycle of four edges between the labels 0, 1 and 2.
    #[test]
    fn groups_interfaces_cells_and_incidence() {
        let materials = [[1, 2], [0, 1], [1, 2], [0, 2]];
        let (groups, group_of) = group_by_pair(&materials);
        assert_eq!(
            groups,
            vec![
                PairGroup { labels: [0, 1], elements: vec![1] },
                PairGroup { labels: [0, 2], elements: vec![3] },
                PairGroup { labels: [1, 2], elements: vec![0, 2] },
            ]
        );
        assert_eq!(group_of, vec![2, 0, 2, 1]);
        assert_eq!(labels_of(&groups), vec![0, 1, 2]);
        let cells = cell_groups(&[0, 1, 2], &materials);
        assert_eq!(
            cells,
            vec![
                CellGroup { label: 1, elements: vec![0, 1, 2], reversed: vec![false, true, false] },
                CellGroup { label: 2, elements: vec![0, 2, 3], reversed: vec![true, true, true] },
            ]
        );
        let edges = [[0u32, 1], [1, 2], [2, 3], [3, 0]];
        let (offsets, incidence) = vertex_incidence(4, &edges);
        assert_eq!(offsets, vec![0, 2, 4, 6, 8]);
        assert_eq!(incidence, vec![0, 3, 0, 1, 1, 2, 2, 3]);
    }
}
