//! Region labels and the label pairs that name interfaces.
//!
//! A label image, a mesh and every inference result speak of regions by their label (`0` the
//! exterior medium, every other label a cell) and of interfaces by the unordered pair of the two
//! regions they separate, written `"a-b"` with `a < b` in every JSON, CSV and log line.

use std::fmt;
use std::str::FromStr;

/// A region label. `0` is the exterior medium ([`EXTERIOR`]).
pub type Label = u32;

/// The label of the exterior medium.
pub const EXTERIOR: Label = 0;

/// The reserved material on the far side of a **crop face**: a face made by the image border,
/// where a cut cell goes on beyond the image (docs/design.md, "Crop faces"). It is neither the
/// medium nor a cell: a mesh carries it as the pair `[cell, OUTSIDE_IMAGE]` (normal out of the
/// cell), files store such a face as `(0, cell)` with a `crop_face` flag (see `crate::io`), and
/// inference leaves it out of every equation. No input image may use this label.
pub const OUTSIDE_IMAGE: Label = Label::MAX;

/// True for a label that names a cell: neither the medium [`EXTERIOR`] nor [`OUTSIDE_IMAGE`].
#[inline]
pub fn is_cell(label: Label) -> bool {
    label != EXTERIOR && label != OUTSIDE_IMAGE
}

/// The two distinct regions an interface separates, held in increasing order: `a < b`.
///
/// Its text form, the key of every interface in the outputs, is `"a-b"` ([`fmt::Display`]);
/// [`FromStr`] reads it back (either order, spaces around the numbers allowed).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct LabelPair {
    a: Label,
    b: Label,
}

/// Why a text or a pair of labels is not a [`LabelPair`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LabelPairError {
    /// The text is not two non-negative integers joined by `-` (the text).
    #[error("label pair {0:?} is not of the form \"a-b\" with a and b non-negative integer labels")]
    Malformed(String),
    /// Both labels are equal (the label).
    #[error("label pair {0}-{0} names one region twice; an interface separates two different labels")]
    SameLabel(Label),
}

impl LabelPair {
    /// The pair `{a, b}` stored as `(min, max)`; `None` when `a == b`.
    pub fn new(a: Label, b: Label) -> Option<Self> {
        match a.cmp(&b) {
            std::cmp::Ordering::Less => Some(Self { a, b }),
            std::cmp::Ordering::Greater => Some(Self { a: b, b: a }),
            std::cmp::Ordering::Equal => None,
        }
    }

    /// The smaller label.
    pub fn low(self) -> Label {
        self.a
    }

    /// The larger label.
    pub fn high(self) -> Label {
        self.b
    }

    /// `[low, high]`, the array form meshes and inference inputs carry.
    pub fn labels(self) -> [Label; 2] {
        [self.a, self.b]
    }

    /// The `"a-b"` key of `[a, b]` written in the given order, without checking it: the name of
    /// an interface already held as an ordered pair, and the text of an error about one that is
    /// not.
    pub fn key_of(pair: [Label; 2]) -> String {
        format!("{}-{}", pair[0], pair[1])
    }

    /// The `"min-max"` key of the unordered pair `{a, b}` (also for `a == b`, which no interface
    /// has but a caller may still ask to look up).
    pub fn key_unordered(a: Label, b: Label) -> String {
        Self::key_of([a.min(b), a.max(b)])
    }
}

impl fmt::Display for LabelPair {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}-{}", self.a, self.b)
    }
}

impl FromStr for LabelPair {
    type Err = LabelPairError;

    /// `"a-b"` → the pair `{a, b}`: two labels around the first `-`, each trimmed.
    fn from_str(key: &str) -> Result<Self, Self::Err> {
        let malformed = || LabelPairError::Malformed(key.to_string());
        let (a, b) = key.split_once('-').ok_or_else(malformed)?;
        let a: Label = a.trim().parse().map_err(|_| malformed())?;
        let b: Label = b.trim().parse().map_err(|_| malformed())?;
        Self::new(a, b).ok_or(LabelPairError::SameLabel(a))
    }
}

impl TryFrom<[Label; 2]> for LabelPair {
    type Error = LabelPairError;

    /// The pair of the two labels in either order; an error when they are equal.
    fn try_from([a, b]: [Label; 2]) -> Result<Self, Self::Error> {
        Self::new(a, b).ok_or(LabelPairError::SameLabel(a))
    }
}

impl From<LabelPair> for [Label; 2] {
    fn from(pair: LabelPair) -> Self {
        pair.labels()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairs_are_ordered_and_keyed_a_dash_b() {
        let p = LabelPair::new(7, 2).expect("distinct");
        assert_eq!((p.low(), p.high(), p.labels()), (2, 7, [2, 7]));
        assert_eq!(p.to_string(), "2-7");
        assert_eq!(LabelPair::new(2, 7), Some(p));
        assert_eq!(LabelPair::new(3, 3), None);
        assert_eq!(LabelPair::key_of([0, 12]), "0-12");
        assert_eq!(LabelPair::key_unordered(12, 0), "0-12");
        assert_eq!(LabelPair::key_unordered(4, 4), "4-4");
    }

    #[test]
    fn keys_parse_back() {
        assert_eq!("0-12".parse::<LabelPair>(), Ok(LabelPair::new(0, 12).expect("distinct")));
        assert_eq!(" 5 - 3 ".parse::<LabelPair>(), Ok(LabelPair::new(3, 5).expect("distinct")));
        assert_eq!("4-4".parse::<LabelPair>(), Err(LabelPairError::SameLabel(4)));
        for bad in ["", "3", "3-", "-3", "a-b", "1-2-3", "1--2"] {
            assert_eq!(bad.parse::<LabelPair>(), Err(LabelPairError::Malformed(bad.to_string())), "{bad:?}");
        }
        assert_eq!(LabelPair::try_from([9, 1]).map(<[Label; 2]>::from), Ok([1, 9]));
    }
}
