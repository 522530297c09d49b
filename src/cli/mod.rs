//! One module per subcommand of the binary, plus the options and progress display they share.

pub mod args;
pub mod batch;
pub mod convert;
pub mod demo;
pub mod infer;
pub mod info;
pub mod memory;
pub mod mesh;
pub mod mesh_files;
pub mod outputs;
pub mod progress;
pub mod render;
pub mod simulate;
pub mod study;
pub mod synth;
pub mod warnings;
