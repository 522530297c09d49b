//! The atlas: the mesh of an inference with its results attached as data fields — per triangle
//! the tension of its interface and the pressures of its two sides, per cell (at its centroid)
//! the stress tensor with its principal stresses and axes — built from an
//! [`InferenceReport`], written and read as a mesh file plus a companion point file
//! `<stem>_stress.vtp`, and drawn by [`crate::render`].
//!
//! An undetermined value is stored as NaN (VTK's "no data", drawn in the viewer's NaN colour),
//! with a `<field>_determined` flag of 0 beside it; the flags are `UInt8` 0/1 arrays. The
//! atlas's metadata records ([`MeshData::metadata`]) say where its values came from and their
//! units: [`META_TENSION_METHOD`], [`META_TENSION_UNIT`], [`META_PRESSURE_METHOD`],
//! [`META_PRESSURE_UNIT`], [`META_LENGTH_UNIT`] and [`META_UNDETERMINED`]; the stress file
//! carries the same records and [`META_STRESS_UNIT`].

use std::path::{Path, PathBuf};

use crate::geometry::cell_centroid;
use crate::inference::{InferenceReport, TensionResult};
use crate::io::{Field, FieldType, IoError, MeshData, read_mesh, write_mesh, write_points_vtp};
use crate::core::Label;
use crate::mesh::MultiMaterialMesh;

/// Per-triangle tension of the triangle's interface (first tension method of the report).
pub const TENSION: &str = "tension";
/// Per-triangle pressure of the triangle's first material `a` (0 for the exterior).
pub const PRESSURE_A: &str = "pressure_a";
/// Per-triangle pressure of the triangle's second material `b`.
pub const PRESSURE_B: &str = "pressure_b";
/// Suffix of the 0/1 flag that says whether a field's value is determined.
pub const DETERMINED_SUFFIX: &str = "_determined";
/// Per-point cell label of the stress file.
pub const STRESS_LABEL: &str = "label";
/// Per-point 3×3 stress tensor (row-major) of the stress file (SN eq. 53).
pub const STRESS_TENSOR: &str = "stress";
/// Per-point principal stresses, descending (σ₁ ≥ σ₂ ≥ σ₃), of the stress file.
pub const PRINCIPAL_STRESSES: &str = "principal_stresses";
/// Per-point unit principal axis `k` (1-based) of the stress file: `principal_axis_k`.
pub const PRINCIPAL_AXIS_PREFIX: &str = "principal_axis_";

/// Metadata key: the tension method of [`TENSION`] (its JSON name, e.g. `yd`).
pub const META_TENSION_METHOD: &str = "tension_method";
/// Metadata key: the tensions' unit, relative to the gauge (e.g. `relative: arithmetic mean = 1`).
pub const META_TENSION_UNIT: &str = "tension_unit";
/// Metadata key: the pressure method of [`PRESSURE_A`]/[`PRESSURE_B`] (e.g. `laplace`).
pub const META_PRESSURE_METHOD: &str = "pressure_method";
/// Metadata key: the pressures' unit (e.g. `tension / µm`).
pub const META_PRESSURE_UNIT: &str = "pressure_unit";
/// Metadata key: the stress tensors' unit (the pressures').
pub const META_STRESS_UNIT: &str = "stress_unit";
/// Metadata key: the length unit of the coordinates (e.g. `µm`, `voxel`).
pub const META_LENGTH_UNIT: &str = "length_unit";
/// Metadata key: how undetermined values are stored (the value of [`UNDETERMINED_AS`]).
pub const META_UNDETERMINED: &str = "undetermined";
/// The record of [`META_UNDETERMINED`]: undetermined values are NaN (their `_determined` flag is 0).
pub const UNDETERMINED_AS: &str = "NaN";

/// The cells' stress tensors as a point cloud: one point per cell, at its centroid, with the
/// fields [`STRESS_LABEL`], [`STRESS_TENSOR`], [`PRINCIPAL_STRESSES`] and three principal axes.
#[derive(Debug, Clone, PartialEq)]
pub struct StressPoints {
    /// Centroid `(x, y, z)` of each cell, one point per cell.
    pub points: Vec<[f64; 3]>,
    /// Per-point fields: label, tensor, principal stresses and axes.
    pub fields: Vec<Field>,
}

/// An atlas: the mesh with its per-triangle fields, and the per-cell stress when inferred.
#[derive(Debug, Clone, PartialEq)]
pub struct Atlas {
    /// The mesh with its per-triangle fields.
    pub mesh: MeshData,
    /// The per-cell stress point cloud, when stress was inferred.
    pub stress: Option<StressPoints>,
}

/// The first tension method's result (the one pressures and stress were computed from).
pub(crate) fn first_tensions(report: &InferenceReport) -> Option<&TensionResult> {
    report.tensions.as_ref()?.first()
}

/// Where the companion stress file of the atlas `path` lives: `<stem>_stress.vtp` beside it.
pub fn stress_path(path: &Path) -> PathBuf {
    let stem = path.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_else(|| "atlas".into());
    path.with_file_name(format!("{stem}_stress.vtp"))
}

/// The field `name` (NaN where undetermined) and its `UInt8` `_determined` flag.
fn flagged(name: &str, values: Vec<Option<f64>>) -> [Field; 2] {
    let known = Field::flags(format!("{name}{DETERMINED_SUFFIX}"), values.iter().map(Option::is_some));
    let values = values.into_iter().map(|v| v.unwrap_or(f64::NAN)).collect();
    [Field::new(name, 1, values), known]
}

/// The tensions' unit from a gauge text: the gauge up to " per connected component" (tensions
/// are relative to it), e.g. `relative: arithmetic mean = 1`.
fn tension_unit(gauge: &str) -> String {
    let rule = gauge.split(" per ").next().unwrap_or(gauge).trim();
    format!("relative: {rule}")
}

/// Replaces or appends the record `key`.
fn set_record(metadata: &mut Vec<(String, String)>, key: &str, value: &str) {
    match metadata.iter_mut().find(|(k, _)| k == key) {
        Some(record) => record.1 = value.to_string(),
        None => metadata.push((key.to_string(), value.to_string())),
    }
}

impl Atlas {
    /// The atlas of `report` on `mesh`: [`TENSION`] (first method), [`PRESSURE_A`] and
    /// [`PRESSURE_B`] per triangle, each NaN where undetermined and with its `_determined` flag,
    /// the stress points of the cells whose stress was inferred, and the metadata records of
    /// the methods and units (the length unit is the pressures' when they were inferred; set it
    /// with [`Atlas::with_length_unit`] otherwise).
    pub fn from_report(mesh: &MultiMaterialMesh, report: &InferenceReport) -> Self {
        let mats = mesh.materials();
        let mut fields = Vec::new();
        let mut metadata = Vec::new();
        if let Some(t) = first_tensions(report) {
            fields.extend(flagged(TENSION, mats.iter().map(|&pair| t.get(pair)).collect()));
            metadata.push((META_TENSION_METHOD.to_string(), t.method.name().to_string()));
            metadata.push((META_TENSION_UNIT.to_string(), tension_unit(&t.gauge)));
        }
        if let Some(p) = &report.pressures {
            for (side, name) in [(0usize, PRESSURE_A), (1, PRESSURE_B)] {
                fields.extend(flagged(name, mats.iter().map(|pair| p.estimate.get(pair[side])).collect()));
            }
            let method = serde_json::to_value(p.method).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default();
            metadata.push((META_PRESSURE_METHOD.to_string(), method));
            metadata.push((META_PRESSURE_UNIT.to_string(), p.unit.clone()));
            if !p.length_unit.is_empty() {
                metadata.push((META_LENGTH_UNIT.to_string(), p.length_unit.clone()));
            }
        }
        if !fields.is_empty() {
            metadata.push((META_UNDETERMINED.to_string(), UNDETERMINED_AS.to_string()));
        }
        let stress = report.stress.as_ref().map(|stress| {
            let topo = mesh.topology();
            let mut points = Vec::new();
            let (mut labels, mut tensor, mut principal) = (Vec::new(), Vec::new(), Vec::new());
            let mut axes = [Vec::new(), Vec::new(), Vec::new()];
            for (cell, c) in stress {
                let Some(k) = topo.cell_index(*cell) else { continue };
                points.push(cell_centroid(mesh, &topo.cells[k]));
                labels.push(f64::from(*cell));
                tensor.extend(c.tensor.iter().flatten());
                principal.extend(c.eigenvalues);
                for (a, v) in axes.iter_mut().zip(c.eigenvectors) {
                    a.extend(v);
                }
            }
            // labels beyond Int32 (never produced by the meshers) stay exact as Float64
            let label_type = if labels.iter().all(|&l| l <= f64::from(i32::MAX)) { FieldType::Int32 } else { FieldType::Float64 };
            let mut fields = vec![
                Field::new(STRESS_LABEL, 1, labels).stored_as(label_type),
                Field::new(STRESS_TENSOR, 9, tensor),
                Field::new(PRINCIPAL_STRESSES, 3, principal),
            ];
            for (i, a) in axes.into_iter().enumerate() {
                fields.push(Field::new(format!("{PRINCIPAL_AXIS_PREFIX}{}", i + 1), 3, a));
            }
            StressPoints { points, fields }
        });
        Self { mesh: MeshData { mesh: mesh.clone(), point_fields: Vec::new(), triangle_fields: fields, metadata }, stress }
    }

    /// The same atlas with its [`META_LENGTH_UNIT`] record set to `unit` (the unit of the
    /// coordinates, which the report alone does not know without pressures).
    pub fn with_length_unit(mut self, unit: &str) -> Self {
        set_record(&mut self.mesh.metadata, META_LENGTH_UNIT, unit);
        self
    }

    /// The value of metadata record `key` (e.g. [`META_TENSION_METHOD`]), if present.
    pub fn record(&self, key: &str) -> Option<&str> {
        self.mesh.metadata_value(key)
    }

    /// Writes the mesh to `path` (format by extension) and the stress points, when present, to
    /// [`stress_path`]`(path)`, with the atlas's records and [`META_STRESS_UNIT`].
    pub fn write(&self, path: &Path) -> Result<(), IoError> {
        write_mesh(path, &self.mesh)?;
        if let Some(s) = &self.stress {
            let mut metadata = self.mesh.metadata.clone();
            if let Some(unit) = self.record(META_PRESSURE_UNIT) {
                let unit = unit.to_string();
                set_record(&mut metadata, META_STRESS_UNIT, &unit);
            }
            write_points_vtp(&stress_path(path), &s.points, &s.fields, &metadata)?;
        }
        Ok(())
    }

    /// Reads an atlas mesh and, when [`stress_path`]`(path)` exists, its stress points.
    pub fn read(path: &Path) -> Result<Self, IoError> {
        let mesh = read_mesh(path)?;
        let companion = stress_path(path);
        let stress = if companion.is_file() {
            let points = read_mesh(&companion)?;
            let (vertices, _, _) = points.mesh.into_parts();
            Some(StressPoints { points: vertices, fields: points.point_fields })
        } else {
            None
        };
        Ok(Self { mesh, stress })
    }

    /// The per-triangle field `name`, if the atlas has it with one component.
    pub fn triangle_field(&self, name: &str) -> Option<&[f64]> {
        self.mesh.triangle_fields.iter().find(|f| f.name == name && f.components == 1).map(|f| f.values.as_slice())
    }

    /// The per-triangle values of `name` with undetermined ones (flag 0, or non-finite) as
    /// `None`; a missing flag means every finite value is determined.
    pub fn determined_values(&self, name: &str) -> Option<Vec<Option<f64>>> {
        let values = self.triangle_field(name)?;
        let flags = self.triangle_field(&format!("{name}{DETERMINED_SUFFIX}"));
        Some(
            values
                .iter()
                .enumerate()
                .map(|(i, &v)| {
                    let known = flags.is_none_or(|f| f[i] != 0.0);
                    (known && v.is_finite()).then_some(v)
                })
                .collect(),
        )
    }

    /// Pressure of each cell from the per-triangle pressure fields (the exterior, label 0, is
    /// left out; a cell whose pressure is undetermined is absent).
    pub fn cell_pressures(&self) -> Option<Vec<(Label, f64)>> {
        let a = self.determined_values(PRESSURE_A)?;
        let b = self.determined_values(PRESSURE_B)?;
        let mut out: Vec<(Label, f64)> = Vec::new();
        for (t, pair) in self.mesh.mesh.materials().iter().enumerate() {
            for (label, value) in [(pair[0], a[t]), (pair[1], b[t])] {
                if let (true, Some(v)) = (label != 0, value)
                    && !out.iter().any(|(l, _)| *l == label)
                {
                    out.push((label, v));
                }
            }
        }
        out.sort_by_key(|x| x.0);
        Some(out)
    }
}
