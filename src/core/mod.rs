//! The ground floor: the vocabulary every other module shares — region labels and the label
//! pairs naming interfaces, the grouping of elements by material pair, small `[f64; 3]` vector
//! arithmetic, sparse-matrix assembly, a union–find, the crate's deterministic random numbers,
//! the stage timings every computation reports, the structured warnings every stage reports, the
//! report of a validation, the reading of input files (regular files only), the atomic writing
//! of output files with the provenance recorded beside them, and the natural order of file names.
//! It imports nothing else of the crate.

pub mod atomic_file;
pub mod input_file;
pub mod label;
pub(crate) mod material_groups;
pub mod natural_order;
pub mod provenance;
pub mod rng;
pub mod sparse;
pub mod timings;
pub(crate) mod union_find;
pub mod validation;
pub mod vector;
pub mod warning;

pub use label::{EXTERIOR, Label, LabelPair, LabelPairError, OUTSIDE_IMAGE, is_cell};
pub use rng::SplitMix64;
pub use timings::StageTimings;
pub use union_find::UnionFind;
pub use warning::{Severity, Warning, WarningGroup, WarningsReport};
