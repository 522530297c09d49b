//! Serialisable results of force inference in the JSON shape of docs/design.md (and
//! docs/schema/infer.schema.json): `"tensions"` keyed by method name (always, even for one
//! method, so scripts read `tensions.yd.values` whatever was asked), `"pressures"`, `"stress"`
//! keyed by cell label, and one top-level `"warnings"` object aggregating every stage's warnings.

use serde::ser::SerializeMap;
use serde::{Serialize, Serializer};

use super::pressures::PressureResult;
use super::stress::CellStress;
use super::tensions::TensionResult;
use crate::core::{Label, Warning, WarningsReport};

/// `"tensions"`: every method's result in the order requested, serialised as an object keyed by
/// method name (`{"yd": {...}, "lami": {...}}`); the first is the one pressures and stress use.
#[derive(Debug, Clone, Default)]
pub struct TensionsReport(pub Vec<TensionResult>);

impl TensionsReport {
    /// The first method's result (the one pressures and stress were computed from).
    pub fn first(&self) -> Option<&TensionResult> {
        self.0.first()
    }
    /// The result of `method`, if it was requested and ran.
    pub fn get(&self, method: super::TensionMethod) -> Option<&TensionResult> {
        self.0.iter().find(|t| t.method == method)
    }
    /// The results in the order requested.
    pub fn iter(&self) -> impl Iterator<Item = &TensionResult> {
        self.0.iter()
    }
}

impl Serialize for TensionsReport {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(Some(self.0.len()))?;
        for r in &self.0 {
            map.serialize_entry(r.method.name(), r)?;
        }
        map.end()
    }
}

/// `"cells"` of the stress object: each cell's [`CellStress`] keyed by its label, in label order.
struct StressCells<'a>(&'a [(Label, CellStress)]);

impl Serialize for StressCells<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(Some(self.0.len()))?;
        for (k, r) in self.0 {
            map.serialize_entry(&k.to_string(), r)?;
        }
        map.end()
    }
}

/// The conventions written beside the stress tensors, so a reader needs no documentation.
pub const STRESS_EIGENVALUE_ORDER: &str = "descending: sigma_1 >= sigma_2 >= sigma_3";
/// See [`STRESS_EIGENVALUE_ORDER`].
pub const STRESS_AXES_LAYOUT: &str = "rows: eigenvectors[i] is the unit principal axis (x, y, z) of eigenvalues[i]";

/// The inference part of the `infer` JSON (the CLI adds input, mesh and timings around it):
/// `"tensions"` ([`TensionsReport`]), `"pressures"`, `"stress"` as `{"unit", "eigenvalue_order",
/// "eigenvectors", "cells": {label: CellStress}}` (the unit is the pressures'), `"warnings"`
/// aggregated ([`WarningsReport`]).
#[derive(Debug, Clone)]
pub struct InferenceReport {
    /// The tensions, when requested: every method's result in request order.
    pub tensions: Option<TensionsReport>,
    /// The pressures, when requested (solved from the first tension method that succeeded).
    pub pressures: Option<PressureResult>,
    /// The stress tensor of each cell whose pressure and tensions are all determined, when
    /// requested, in label order.
    pub stress: Option<Vec<(Label, CellStress)>>,
    /// Every stage's warnings, each with its stage set (`"tensions/yd"`, `"pressures/laplace"`,
    /// `"stress"`, `"geometry"`); aggregate with [`crate::core::WarningsReport::of`] for output.
    pub warnings: Vec<Warning>,
}

impl Serialize for InferenceReport {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(None)?;
        if let Some(t) = &self.tensions {
            map.serialize_entry("tensions", t)?;
        }
        if let Some(p) = &self.pressures {
            map.serialize_entry("pressures", p)?;
        }
        if let Some(cells) = &self.stress {
            let unit = self.pressures.as_ref().map_or("", |p| p.unit.as_str());
            map.serialize_entry(
                "stress",
                &serde_json::json!({
                    "unit": unit,
                    "eigenvalue_order": STRESS_EIGENVALUE_ORDER,
                    "eigenvectors": STRESS_AXES_LAYOUT,
                    "cells": serde_json::to_value(StressCells(cells)).map_err(serde::ser::Error::custom)?,
                }),
            )?;
        }
        map.serialize_entry("warnings", &WarningsReport::of(&self.warnings))?;
        map.end()
    }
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
        let tensions = (!tensions.is_empty()).then_some(TensionsReport(tensions));
        Self { tensions, pressures, stress, warnings }
    }
}
