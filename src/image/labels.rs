//! Label storage of a [`super::LabelImage`]: 16 bits per voxel when every label fits (the usual
//! case — a segmentation rarely has 65 535 cells), else 32 bits. Halving the labels is what keeps
//! the Delaunay-watershed mesher's peak at labels + f32 EDT + tessellation ≤ 8 bytes per voxel
//! (the mesher's memory budget). Values are always handed out as [`Label`] (`u32`); the width is invisible to callers
//! except through [`LabelData::bytes_per_voxel`].

use crate::core::Label;

/// Labels in C order (x fastest), narrowed to `u16` when the largest fits.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LabelData {
    /// Every label ≤ 65 535.
    Narrow(Vec<u16>),
    /// Some label > 65 535.
    Wide(Vec<u32>),
}

/// A row (or any contiguous run) of labels, borrowed in its storage width.
#[derive(Debug, Clone, Copy)]
pub enum LabelRun<'a> {
    /// Labels stored as `u16`.
    Narrow(&'a [u16]),
    /// Labels stored as `u32`.
    Wide(&'a [u32]),
}

impl LabelData {
    /// Stores `labels`, narrowed to 16 bits when the largest is ≤ 65 535 (the conversion holds
    /// both vectors briefly: 6 bytes per voxel).
    pub fn new(labels: Vec<Label>) -> Self {
        // The largest label by a fold (vectorised; no early exit needed on label images).
        if labels.iter().fold(0, |m, &l| m.max(l)) <= u16::MAX as Label {
            Self::Narrow(labels.iter().map(|&l| l as u16).collect())
        } else {
            Self::Wide(labels)
        }
    }

    /// All labels as one run (the accessors below read through it).
    #[inline]
    pub fn all(&self) -> LabelRun<'_> {
        match self {
            Self::Narrow(v) => LabelRun::Narrow(v),
            Self::Wide(v) => LabelRun::Wide(v),
        }
    }

    /// Number of labels.
    pub fn len(&self) -> usize {
        self.all().len()
    }

    /// Whether there is no label.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Label of voxel `index` (C order). Panics when out of range, like slice indexing.
    #[inline]
    pub fn get(&self, index: usize) -> Label {
        self.all().get(index)
    }

    /// Labels `start..start + len`, in their storage width.
    #[inline]
    pub fn run(&self, start: usize, len: usize) -> LabelRun<'_> {
        match self.all() {
            LabelRun::Narrow(v) => LabelRun::Narrow(&v[start..start + len]),
            LabelRun::Wide(v) => LabelRun::Wide(&v[start..start + len]),
        }
    }

    /// All labels in order, as `u32`.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = Label> + Clone + '_ {
        (0..self.len()).map(move |i| self.get(i))
    }

    /// The labels widened to `u32` (a copy).
    pub fn to_vec(&self) -> Vec<Label> {
        match self {
            Self::Narrow(v) => v.iter().map(|&l| l as Label).collect(),
            Self::Wide(v) => v.clone(),
        }
    }

    /// Largest label (0 for an empty image).
    pub fn max(&self) -> Label {
        self.iter().max().unwrap_or(0)
    }

    /// Storage width: 2 or 4.
    pub fn bytes_per_voxel(&self) -> usize {
        match self {
            Self::Narrow(_) => 2,
            Self::Wide(_) => 4,
        }
    }
}

impl LabelRun<'_> {
    /// Number of labels in the run.
    pub fn len(&self) -> usize {
        match self {
            Self::Narrow(v) => v.len(),
            Self::Wide(v) => v.len(),
        }
    }

    /// Whether the run is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Label `k` of the run, widened to [`Label`]; panics if `k ≥ len()`.
    #[inline]
    pub fn get(&self, k: usize) -> Label {
        match self {
            Self::Narrow(v) => v[k] as Label,
            Self::Wide(v) => v[k],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn narrow_when_every_label_fits_in_16_bits() {
        let small = LabelData::new(vec![0, 7, 65_535, 3]);
        assert_eq!(small.bytes_per_voxel(), 2);
        assert_eq!(small.to_vec(), vec![0, 7, 65_535, 3]);
        assert_eq!((small.get(2), small.max(), small.len()), (65_535, 65_535, 4));
        let big = LabelData::new(vec![0, 65_536, u32::MAX]);
        assert_eq!(big.bytes_per_voxel(), 4);
        assert_eq!(big.iter().collect::<Vec<_>>(), vec![0, 65_536, u32::MAX]);
        assert_eq!(big.iter().len(), 3);
        assert_eq!(small.run(1, 2).get(1), 65_535);
    }
}
