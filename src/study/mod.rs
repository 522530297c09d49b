//! The comparison study (issue 9): deterministic benchmark sets of simulated and analytic scenes,
//! sweeps of meshers × settings × inference methods against their ground truth, the per-case
//! metrics, and the named suite of stiff and extreme cases.

pub mod extreme;
