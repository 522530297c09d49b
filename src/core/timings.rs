//! Wall time per stage of a computation, in the order the stages ran: what the meshers, the
//! inference pipeline and the command line report. A stage is named once, where it is measured;
//! a caller that nests another computation's stages adds a prefix, never a new name.

/// Stages and their wall seconds, in the order they ran. A stage name may repeat (each entry is
/// one measurement).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StageTimings(Vec<(String, f64)>);

impl StageTimings {
    /// Records `seconds` for `stage`, after the stages recorded so far.
    pub fn push(&mut self, stage: impl Into<String>, seconds: f64) {
        self.0.push((stage.into(), seconds));
    }

    /// Appends every stage of `other`, its name prefixed by `prefix` (e.g. `mesh_` for the
    /// mesher's stages inside a command).
    pub fn extend_prefixed(&mut self, prefix: &str, other: &StageTimings) {
        self.0.extend(other.0.iter().map(|(k, v)| (format!("{prefix}{k}"), *v)));
    }

    /// Sum of the stages' seconds, in order.
    pub fn total(&self) -> f64 {
        self.0.iter().map(|s| s.1).sum()
    }

    /// Sum of the seconds of the stages whose name starts with `prefix`, in order.
    pub fn total_of(&self, prefix: &str) -> f64 {
        self.0.iter().filter(|(k, _)| k.starts_with(prefix)).map(|s| s.1).sum()
    }

    /// The seconds of the first stage named `stage`.
    pub fn get(&self, stage: &str) -> Option<f64> {
        self.0.iter().find(|(k, _)| k == stage).map(|&(_, v)| v)
    }

    /// The stages in order, as `(name, seconds)`.
    pub fn iter(&self) -> impl Iterator<Item = (&str, f64)> {
        self.0.iter().map(|(k, v)| (k.as_str(), *v))
    }

    /// Number of stages recorded.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// No stage recorded.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

/// A JSON object `{stage: seconds}` in stage order (a repeated stage: the last value wins in
/// readers that keep one value per key).
impl serde::Serialize for StageTimings {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = serializer.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            map.serialize_entry(k, v)?;
        }
        map.end()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stages_keep_their_order_names_and_sums() {
        let mut inner = StageTimings::default();
        inner.push("edt", 0.5);
        inner.push("watershed", 0.25);
        let mut outer = StageTimings::default();
        outer.push("read", 1.0);
        outer.extend_prefixed("mesh_", &inner);
        outer.push("write", 2.0);
        let names: Vec<&str> = outer.iter().map(|(k, _)| k).collect();
        assert_eq!(names, ["read", "mesh_edt", "mesh_watershed", "write"]);
        assert_eq!(inner.total(), 0.75);
        assert_eq!(outer.total(), 3.75);
        assert_eq!(outer.total_of("mesh_"), 0.75);
        assert_eq!(outer.get("write"), Some(2.0));
        assert_eq!(outer.get("edt"), None);
        assert_eq!((outer.len(), StageTimings::default().is_empty()), (4, true));
    }
}
