//! The scene generator's random numbers: the crate's shared SplitMix64 ([`crate::rng`]),
//! re-exported under `sim::rng` for the simulator's users.

pub use crate::rng::SplitMix64;
