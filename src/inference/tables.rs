//! The CSV tables of an [`InferenceReport`] (written through the `csv` crate, so quoting and
//! line endings follow RFC 4180): `tensions.csv` with integer `label_1,label_2` columns
//! (`label_1 < label_2`, `0` the exterior), `pressures.csv` and `stress.csv` with an integer
//! `label` column. Numbers are the shortest text that parses back to the same f64 (`ryu`, as in
//! the JSON: `0.696024934363872`, `3.5321509518806606e-17` — an exponent instead of a run of
//! zeros); an empty `std_error` means "not estimable" (the reason is the JSON's
//! `std_error_note`), and `std_error_method` says how the others were estimated.

use super::report::InferenceReport;
use crate::core::LabelPair;

/// Errors of building a table.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    /// The CSV writer failed.
    #[error("cannot build the CSV table: {0}")]
    Csv(#[from] csv::Error),
    /// A tension key of the report is not an interface `a-b`.
    #[error("interface key `{0}` is not of the form `a-b`")]
    BadInterfaceKey(String),
    /// The table's buffer could not be taken back from the writer.
    #[error("cannot build the CSV table: {0}")]
    Buffer(String),
}

fn finish(w: csv::Writer<Vec<u8>>) -> Result<Vec<u8>, TableError> {
    w.into_inner().map_err(|e| TableError::Buffer(e.to_string()))
}

/// The shortest round-trip text of `x` (see the module docs).
pub fn shortest(x: f64) -> String {
    ryu::Buffer::new().format(x).to_string()
}

fn number(x: Option<f64>) -> String {
    x.map_or(String::new(), shortest)
}

/// `method,label_1,label_2,tension,std_error,std_error_method`: one row per method and determined
/// interface, in the order of the report (methods as requested, interfaces in label order);
/// `std_error_method` is `model`, `jackknife` or `none`.
pub fn tensions_csv(report: &InferenceReport) -> Result<Vec<u8>, TableError> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(["method", "label_1", "label_2", "tension", "std_error", "std_error_method"])?;
    for r in report.tensions.iter().flat_map(|t| t.iter()) {
        for (name, v) in r.values.iter() {
            let pair: LabelPair = name.parse().map_err(|_| TableError::BadInterfaceKey(name.to_string()))?;
            let [a, b] = pair.labels();
            w.write_record([
                r.method.name().to_string(),
                a.to_string(),
                b.to_string(),
                shortest(v),
                number(r.std_errors.get(name)),
                r.std_error_method.name().to_string(),
            ])?;
        }
    }
    finish(w)
}

/// `method,label,pressure,std_error,unit,std_error_method`: one row per cell with a determined
/// pressure (the exterior, label 0, is the reference 0 and not listed); `std_error_method` is
/// `model` (Laplace), `propagated` (variational) or `none`; `None` without pressures.
pub fn pressures_csv(report: &InferenceReport) -> Result<Option<Vec<u8>>, TableError> {
    let Some(p) = &report.pressures else { return Ok(None) };
    let method = serde_json::to_value(p.method).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default();
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(["method", "label", "pressure", "std_error", "unit", "std_error_method"])?;
    for (cell, v) in p.values.iter() {
        w.write_record([
            method.clone(),
            cell.to_string(),
            shortest(v),
            number(p.std_errors.get(cell)),
            p.unit.clone(),
            p.std_error_method.clone(),
        ])?;
    }
    Ok(Some(finish(w)?))
}

/// `label,s_xx,s_xy,s_xz,s_yy,s_yz,s_zz,sigma_1,sigma_2,sigma_3,axis1_x,…,axis3_z,unit`: the
/// symmetric tensor's upper triangle, the principal stresses descending (σ₁ the largest) and
/// `axisK` the unit principal axis of `sigma_K` (SN eq. 53); `None` without stress.
pub fn stress_csv(report: &InferenceReport) -> Result<Option<Vec<u8>>, TableError> {
    let Some(stress) = &report.stress else { return Ok(None) };
    let unit = report.pressures.as_ref().map_or(String::new(), |p| p.unit.clone());
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut header = vec!["label", "s_xx", "s_xy", "s_xz", "s_yy", "s_yz", "s_zz", "sigma_1", "sigma_2", "sigma_3"];
    header.extend(["axis1_x", "axis1_y", "axis1_z", "axis2_x", "axis2_y", "axis2_z", "axis3_x", "axis3_y", "axis3_z", "unit"]);
    w.write_record(&header)?;
    for (cell, c) in stress {
        let m = c.tensor;
        let mut row = vec![cell.to_string()];
        row.extend([m[0][0], m[0][1], m[0][2], m[1][1], m[1][2], m[2][2]].map(shortest));
        row.extend(c.eigenvalues.map(shortest));
        row.extend(c.eigenvectors.iter().flatten().copied().map(shortest));
        row.push(unit.clone());
        w.write_record(&row)?;
    }
    Ok(Some(finish(w)?))
}
