//! Warnings on stderr: one line per stage and kind, with its count and a few examples
//! ([`mechatlas::core::warning::aggregate`]), so a run over thousands of cells prints a handful
//! of lines; the JSON outputs carry the same groups (and the full list when it is short).

use mechatlas::core::Warning;
use mechatlas::core::warning::aggregate;

/// Prints the aggregated `warnings` to stderr, unless `quiet`.
pub fn print(warnings: &[Warning], quiet: bool) {
    if quiet {
        return;
    }
    for group in aggregate(warnings) {
        eprintln!("{}", group.line());
    }
}
