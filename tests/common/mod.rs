//! Shared test data.
pub mod vtk_written;
