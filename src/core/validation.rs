//! The outcome of a validation that reports every violated invariant, not just the first:
//! shared by the multimaterial mesh (`mesh::validate`) and its 2D twin (`curves::validate`),
//! which differ in their invariants, not in how violations are kept and read.

use serde::Serialize;

/// A violated invariant that is either an error (the structure is unusable) or a warning (it
/// is usable; the warning says where it departs from the ideal).
pub trait Finding {
    /// Warnings do not make the structure invalid.
    fn is_warning(&self) -> bool;
}

/// Every violation a validation found, in the order found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ValidationReport<V> {
    /// The violations, errors and warnings together.
    pub violations: Vec<V>,
}

impl<V> Default for ValidationReport<V> {
    fn default() -> Self {
        Self { violations: Vec::new() }
    }
}

impl<V: Finding> ValidationReport<V> {
    /// True when no violation other than a warning was found.
    pub fn is_valid(&self) -> bool {
        self.violations.iter().all(Finding::is_warning)
    }
    /// The violations that make the structure invalid.
    pub fn errors(&self) -> impl Iterator<Item = &V> {
        self.violations.iter().filter(|v| !v.is_warning())
    }
    /// The violations that leave it valid.
    pub fn warnings(&self) -> impl Iterator<Item = &V> {
        self.violations.iter().filter(|v| v.is_warning())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Flag(bool);
    impl Finding for Flag {
        fn is_warning(&self) -> bool {
            self.0
        }
    }

    #[test]
    fn only_errors_make_a_report_invalid() {
        let warnings = ValidationReport { violations: vec![Flag(true), Flag(true)] };
        assert!(warnings.is_valid());
        assert_eq!((warnings.errors().count(), warnings.warnings().count()), (0, 2));
        let mixed = ValidationReport { violations: vec![Flag(true), Flag(false)] };
        assert!(!mixed.is_valid());
        assert_eq!((mixed.errors().count(), mixed.warnings().count()), (1, 1));
        assert!(ValidationReport::<Flag>::default().is_valid());
    }
}
