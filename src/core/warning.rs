//! Structured warnings: every stage (meshing, geometry, each tension method, pressures, stress)
//! reports its non-fatal findings as [`Warning`]s — a stable `kind`, a [`Severity`], the subject
//! it is about and a human-readable message — and outputs aggregate them with [`aggregate`] into
//! one [`WarningGroup`] per stage and kind (a count and a few examples), so that a tissue of
//! thousands of cells gives a handful of lines, never thousands.

use serde::{Deserialize, Serialize};

/// How much a warning matters to a reader of the results.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Severity {
    /// A fact about the run that changes nothing measured (e.g. a weighting skipped, a junction
    /// of four materials left out of the angle methods).
    Info,
    /// Something was left out or approximated; the remaining values stand.
    Warning,
    /// The values it names (or the whole result) should not be trusted.
    Unreliable,
}

impl Severity {
    /// `"info"`, `"warning"` or `"unreliable"`, as in the JSON.
    pub fn name(self) -> &'static str {
        match self {
            Severity::Info => "info",
            Severity::Warning => "warning",
            Severity::Unreliable => "unreliable",
        }
    }
}

/// One non-fatal finding.
///
/// Invariant: `kind` is a stable snake_case identifier (scripts may match on it); `message` is
/// the complete sentence for a human and names the subject itself.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Warning {
    /// The stage that found it, e.g. `"mesh"`, `"geometry"`, `"tensions/yd"`, `"pressures/laplace"`,
    /// `"stress"`; empty until the stage's results are gathered ([`Warning::in_stage`]).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub stage: String,
    /// What kind of finding, e.g. `"negative_tension"`, `"rank_deficient"`.
    pub kind: String,
    /// How much it matters.
    pub severity: Severity,
    /// What it is about, e.g. `"interface 1-2"`, `"junction 0-1-2"`, `"cell 3"`; `None` for the
    /// whole system.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub subject: Option<String>,
    /// The complete sentence for a human; names the subject itself.
    pub message: String,
}

impl Warning {
    /// A warning of `kind` and `severity` about the whole system (see [`Warning::about`]).
    pub fn new(severity: Severity, kind: &str, message: impl Into<String>) -> Self {
        Warning { stage: String::new(), kind: kind.into(), severity, subject: None, message: message.into() }
    }
    /// [`Severity::Info`].
    pub fn info(kind: &str, message: impl Into<String>) -> Self {
        Self::new(Severity::Info, kind, message)
    }
    /// [`Severity::Warning`].
    pub fn warning(kind: &str, message: impl Into<String>) -> Self {
        Self::new(Severity::Warning, kind, message)
    }
    /// [`Severity::Unreliable`].
    pub fn unreliable(kind: &str, message: impl Into<String>) -> Self {
        Self::new(Severity::Unreliable, kind, message)
    }
    /// The same warning about `subject` (e.g. `"interface 1-2"`).
    pub fn about(mut self, subject: impl Into<String>) -> Self {
        self.subject = Some(subject.into());
        self
    }
    /// The same warning attributed to `stage`; a stage already set becomes a sub-stage of it
    /// (the outer stage is prefixed: `in_stage("mesh")` on stage `"cgal"` gives `"mesh/cgal"`).
    pub fn in_stage(mut self, stage: &str) -> Self {
        self.stage = if self.stage.is_empty() { stage.into() } else { format!("{stage}/{}", self.stage) };
        self
    }
}

impl std::fmt::Display for Warning {
    /// `"{stage}: {message}"` (just the message when no stage is set).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.stage.is_empty() { write!(f, "{}", self.message) } else { write!(f, "{}: {}", self.stage, self.message) }
    }
}

/// Examples kept per [`WarningGroup`].
pub const EXAMPLES_PER_KIND: usize = 3;

/// The full list of warnings is written alongside the groups only up to this many warnings;
/// above it, the groups (counts and examples) stand for them.
pub const FULL_LIST_LIMIT: usize = 50;

/// All warnings of one stage and kind.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct WarningGroup {
    /// The stage of every warning in the group (may be empty).
    pub stage: String,
    /// The kind of every warning in the group.
    pub kind: String,
    /// The highest severity in the group.
    pub severity: Severity,
    /// Number of warnings of this stage and kind.
    pub count: usize,
    /// The messages of the first [`EXAMPLES_PER_KIND`] warnings, in the order found.
    pub examples: Vec<String>,
}

impl WarningGroup {
    /// One line for a terminal: `"warning: tensions/yd negative_tension (12): interface 1-2: …; …
    /// (and 10 more)"`, with the severity's name first.
    pub fn line(&self) -> String {
        let stage = if self.stage.is_empty() { String::new() } else { format!("{} ", self.stage) };
        let mut s = format!("{}: {stage}{} ({}): {}", self.severity.name(), self.kind, self.count, self.examples.join("; "));
        if self.count > self.examples.len() {
            s.push_str(&format!(" (and {} more)", self.count - self.examples.len()));
        }
        s
    }
}

/// Groups `warnings` by (stage, kind) in the order each group is first seen (so the output is
/// deterministic and follows the pipeline); each group keeps its count, highest severity and
/// first [`EXAMPLES_PER_KIND`] messages.
pub fn aggregate(warnings: &[Warning]) -> Vec<WarningGroup> {
    let mut groups: Vec<WarningGroup> = Vec::new();
    let mut index: std::collections::HashMap<(&str, &str), usize> = std::collections::HashMap::new();
    for w in warnings {
        let g = *index.entry((w.stage.as_str(), w.kind.as_str())).or_insert_with(|| {
            groups.push(WarningGroup {
                stage: w.stage.clone(),
                kind: w.kind.clone(),
                severity: w.severity,
                count: 0,
                examples: Vec::new(),
            });
            groups.len() - 1
        });
        let group = &mut groups[g];
        group.count += 1;
        group.severity = group.severity.max(w.severity);
        if group.examples.len() < EXAMPLES_PER_KIND {
            group.examples.push(w.message.clone());
        }
    }
    groups
}

/// The `"warnings"` object of the JSON outputs: the total, one group per stage and kind, and the
/// full list only when `total ≤` [`FULL_LIST_LIMIT`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct WarningsReport {
    /// Number of warnings, all groups together.
    pub total: usize,
    /// One group per (stage, kind), in the order first seen.
    pub by_kind: Vec<WarningGroup>,
    /// Every warning, present only when `total ≤` [`FULL_LIST_LIMIT`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub all: Option<Vec<Warning>>,
}

impl WarningsReport {
    /// Aggregates `warnings` (see [`aggregate`]).
    pub fn of(warnings: &[Warning]) -> Self {
        WarningsReport {
            total: warnings.len(),
            by_kind: aggregate(warnings),
            all: (warnings.len() <= FULL_LIST_LIMIT).then(|| warnings.to_vec()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thousands_of_warnings_give_one_group_per_kind() {
        let mut ws = Vec::new();
        for i in 0..5000 {
            ws.push(Warning::warning("negative_tension", format!("interface {i}-{}: negative", i + 1)).in_stage("tensions/yd"));
            if i % 1000 == 0 {
                ws.push(Warning::unreliable("ill_conditioned", "cond").in_stage("tensions/yd"));
            }
        }
        ws.push(Warning::info("negative_tension", "x").in_stage("tensions/lami"));
        let groups = aggregate(&ws);
        assert_eq!(groups.len(), 3);
        assert_eq!((groups[0].kind.as_str(), groups[0].count, groups[0].examples.len()), ("negative_tension", 5000, 3));
        assert_eq!(groups[0].examples[1], "interface 1-2: negative");
        assert_eq!((groups[1].kind.as_str(), groups[1].count, groups[1].severity), ("ill_conditioned", 5, Severity::Unreliable));
        assert_eq!((groups[2].stage.as_str(), groups[2].count), ("tensions/lami", 1));
        assert!(groups[0].line().ends_with("(and 4997 more)"), "{}", groups[0].line());
        let report = WarningsReport::of(&ws);
        assert_eq!(report.total, 5006);
        assert!(report.all.is_none());
        let short = WarningsReport::of(&ws[..FULL_LIST_LIMIT]);
        assert_eq!(short.all.as_ref().map(Vec::len), Some(FULL_LIST_LIMIT));
    }

    #[test]
    fn a_group_takes_its_highest_severity_and_stages_nest() {
        let ws = [Warning::info("k", "a"), Warning::unreliable("k", "b"), Warning::warning("k", "c")];
        assert_eq!(aggregate(&ws)[0].severity, Severity::Unreliable);
        let w = Warning::info("k", "m").about("cell 3").in_stage("cgal").in_stage("mesh");
        assert_eq!((w.stage.as_str(), w.to_string()), ("mesh/cgal", "mesh/cgal: m".to_string()));
        assert_eq!(w.subject.as_deref(), Some("cell 3"));
    }
}
