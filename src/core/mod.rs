//! The ground floor: the vocabulary every other module shares — region labels and the label
//! pairs naming interfaces, the grouping of elements by material pair, small `[f64; 3]` vector
//! arithmetic, sparse-matrix assembly, a union–find, the crate's deterministic random numbers, and the stage timings
//! every computation reports. It imports nothing else of the crate.

pub mod label;
pub mod material_groups;
pub mod rng;
pub mod sparse;
pub mod timings;
pub mod union_find;
pub mod vector;

pub use label::{EXTERIOR, Label, LabelPair, LabelPairError};
pub use rng::SplitMix64;
pub use timings::StageTimings;
pub use union_find::UnionFind;
