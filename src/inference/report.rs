//! Serialisable results of force inference in the JSON shape of docs/design.md: `"tensions"` (one
//! method, or an object keyed by method for `--tension all`), `"pressures"`, `"stress"` keyed by
//! cell label, and one top-level `"warnings"` list gathering every stage's warnings.

use serde::ser::SerializeMap;
use serde::{Serialize, Serializer};

use super::pressures::PressureResult;
use super::stress::CellStress;
use super::tensions::TensionResult;
use crate::core::{Label, Warning, WarningsReport};

/// `"tensions"`: a single method's result, or all requested methods keyed by name.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum TensionsReport {
    /// One tension method was requested: its result (the JSON `"tensions"` object itself).
    Single(Box<TensionResult>),
    /// Several methods: `(CLI name, result)` in request order (the JSON `"tensions"` keyed by
    /// method name).
    ByMethod(#[serde(serialize_with = "ordered_results")] Vec<(String, TensionResult)>),
}

fn ordered_results<S: Serializer>(v: &[(String, TensionResult)], s: S) -> Result<S::Ok, S::Error> {
    let mut map = s.serialize_map(Some(v.len()))?;
    for (k, r) in v {
        map.serialize_entry(k, r)?;
    }
    map.end()
}

fn ordered_stress<S: Serializer>(v: &Option<Vec<(Label, CellStress)>>, s: S) -> Result<S::Ok, S::Error> {
    let v = v.as_deref().unwrap_or_default();
    let mut map = s.serialize_map(Some(v.len()))?;
    for (k, r) in v {
        map.serialize_entry(&k.to_string(), r)?;
    }
    map.end()
}

/// The inference part of the `infer` JSON (the CLI adds input, mesh and timings around it).
#[derive(Debug, Clone, Serialize)]
pub struct InferenceReport {
    /// The tensions, when requested.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tensions: Option<TensionsReport>,
    /// The pressures, when requested (solved from the first tension method that succeeded).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pressures: Option<PressureResult>,
    /// The stress tensor of each cell whose pressure and tensions are all determined, when
    /// requested; serialised as a map keyed by label.
    #[serde(skip_serializing_if = "Option::is_none", serialize_with = "ordered_stress")]
    pub stress: Option<Vec<(Label, CellStress)>>,
    /// Every stage's warnings, each with its stage set (`"tensions/yd"`, `"pressures/laplace"`,
    /// `"stress"`, `"geometry"`); aggregate with [`crate::core::WarningsReport::of`] for output.
    #[serde(serialize_with = "aggregated")]
    pub warnings: Vec<Warning>,
}

/// `"warnings"` as the aggregated [`WarningsReport`] (groups by stage and kind; the full list
/// only when short).
fn aggregated<S: Serializer>(w: &[Warning], s: S) -> Result<S::Ok, S::Error> {
    WarningsReport::of(w).serialize(s)
}

impl InferenceReport {
    /// Gathers results and their warnings (each prefixed by its stage) into one report.
    /// `stress_warnings` are those returned by [`super::cell_stresses`].
    pub fn new(
        tensions: Vec<TensionResult>,
        pressures: Option<PressureResult>,
        stress: Option<(Vec<(Label, CellStress)>, Vec<Warning>)>,
    ) -> Self {
        let mut warnings = Vec::new();
        for t in &tensions {
            let stage = format!("tensions/{}", t.method.name());
            warnings.extend(t.warnings.iter().map(|w| w.clone().in_stage(&stage)));
        }
        if let Some(p) = &pressures {
            let name = serde_json::to_value(p.method).ok().and_then(|v| v.as_str().map(String::from));
            let name = name.unwrap_or_default();
            let stage = format!("pressures/{name}");
            warnings.extend(p.warnings.iter().map(|w| w.clone().in_stage(&stage)));
        }
        let stress = stress.map(|(s, w)| {
            warnings.extend(w.into_iter().map(|w| w.in_stage("stress")));
            s
        });
        let tensions = match tensions.len() {
            0 => None,
            1 => tensions.into_iter().next().map(|t| TensionsReport::Single(Box::new(t))),
            _ => Some(TensionsReport::ByMethod(
                tensions.into_iter().map(|t| (t.method.name().to_string(), t)).collect(),
            )),
        };
        Self { tensions, pressures, stress, warnings }
    }
}
