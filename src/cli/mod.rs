//! One module per subcommand of the binary.

pub mod convert;
pub mod demo;
pub mod info;
