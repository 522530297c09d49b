//! Tables over the frames of a time series. [`stack`] puts the per-frame tables of
//! [`super::tables`] one under the other in frame order, each row led by the frame's position
//! and name, then the columns of the frame's table: `frame,name,method,label_1,label_2,tension,…`,
//! `frame,name,method,label,pressure,…` and `frame,name,label,s_xx,…` (long format, one row per
//! frame and interface or cell). Every other field is the frame's own text, so a value
//! in the stacked table is byte for byte the value of that frame's own `infer` table.
//! [`series_in_every_frame`] reads a stacked table back as one series per interface or cell,
//! keeping those present in every frame (label identity across frames is the segmentation's:
//! label 3 of one frame is taken to be label 3 of the next).

use crate::core::natural_order::natural_cmp;
use std::collections::{BTreeMap, BTreeSet};

/// One frame's table: its position in the series (from 0), its name and its CSV bytes as
/// written by [`super::tables`].
#[derive(Debug, Clone, Copy)]
pub struct FrameTable<'a> {
    /// Position of the frame in the series, from 0.
    pub frame: usize,
    /// The frame's name (its file name without the extension).
    pub name: &'a str,
    /// The frame's table, header first.
    pub csv: &'a [u8],
}

/// Errors of stacking tables or reading a stacked table back.
#[derive(Debug, thiserror::Error)]
pub enum FrameTableError {
    /// A frame's table is not readable CSV.
    #[error("frame {name}: its table is not readable CSV ({source})")]
    Read {
        /// The frame's name.
        name: String,
        /// The CSV reader's error.
        source: csv::Error,
    },
    /// A frame's columns differ from the first frame's.
    #[error("frame {name}: its table has the columns `{found}` but the first frame's has `{expected}`; every frame of a series must be inferred with the same options")]
    Columns {
        /// The frame's name.
        name: String,
        /// Its header.
        found: String,
        /// The first frame's header.
        expected: String,
    },
    /// The stacked table could not be written.
    #[error("cannot build the stacked table: {0}")]
    Write(String),
    /// A stacked table lacks a column the reader needs.
    #[error("the stacked table has no column `{0}`")]
    MissingColumn(String),
    /// A field that should hold a number or a frame position does not.
    #[error("row {row} of the stacked table: `{text}` in column `{column}` is not a number")]
    NotANumber {
        /// Row number, from 1 after the header.
        row: usize,
        /// The column.
        column: String,
        /// The field's text.
        text: String,
    },
}

/// The stacked table of `frames` (in the order given, which should be frame order): the header
/// `frame,name,` followed by the frames' common header, then every frame's rows, each led by
/// its `frame` and `name`. `None` when no frame is given. Every frame's header must equal the
/// first frame's ([`FrameTableError::Columns`] otherwise).
pub fn stack(frames: &[FrameTable]) -> Result<Option<Vec<u8>>, FrameTableError> {
    let Some(first) = frames.first() else { return Ok(None) };
    fn read_err(name: &str) -> impl FnOnce(csv::Error) -> FrameTableError + '_ {
        move |source| FrameTableError::Read { name: name.to_string(), source }
    }
    let header_of = |t: &FrameTable| -> Result<csv::StringRecord, FrameTableError> {
        csv::Reader::from_reader(t.csv).headers().cloned().map_err(read_err(t.name))
    };
    let expected = header_of(first)?;
    let write_err = |e: csv::Error| FrameTableError::Write(e.to_string());
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(["frame", "name"].into_iter().chain(expected.iter())).map_err(write_err)?;
    for t in frames {
        let mut reader = csv::Reader::from_reader(t.csv);
        let header = reader.headers().cloned().map_err(read_err(t.name))?;
        if header != expected {
            let join = |r: &csv::StringRecord| r.iter().collect::<Vec<_>>().join(",");
            return Err(FrameTableError::Columns { name: t.name.to_string(), found: join(&header), expected: join(&expected) });
        }
        let frame = t.frame.to_string();
        for record in reader.records() {
            let record = record.map_err(read_err(t.name))?;
            w.write_record([frame.as_str(), t.name].into_iter().chain(record.iter())).map_err(write_err)?;
        }
    }
    w.into_inner().map(Some).map_err(|e| FrameTableError::Write(e.to_string()))
}

/// One quantity of one interface or cell over the frames.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// The interface (`"1-2"`) or cell (`"3"`): the key columns joined by `-`.
    pub key: String,
    /// `(frame, value)` in frame order, one point per frame of the table.
    pub points: Vec<(usize, f64)>,
}

/// The series of `value_column` in a stacked table, one per key (the `key_columns` joined by
/// `-`), keeping only the keys that have a value in every frame of the table, in natural order
/// of the key (`1-2` before `1-10`). With a `method` column, only the rows of `method` are read,
/// or of the first row's method when `method` is `None` (the method pressures and stress use).
pub fn series_in_every_frame(
    stacked: &[u8],
    key_columns: &[&str],
    value_column: &str,
    method: Option<&str>,
) -> Result<Vec<Series>, FrameTableError> {
    let mut reader = csv::Reader::from_reader(stacked);
    let read_err = |source| FrameTableError::Read { name: "(stacked)".into(), source };
    let header = reader.headers().cloned().map_err(read_err)?;
    let column = |name: &str| header.iter().position(|h| h == name).ok_or_else(|| FrameTableError::MissingColumn(name.into()));
    let frame_col = column("frame")?;
    let value_col = column(value_column)?;
    let key_cols = key_columns.iter().map(|k| column(k)).collect::<Result<Vec<_>, _>>()?;
    let method_col = header.iter().position(|h| h == "method");
    let mut chosen: Option<String> = method.map(String::from);
    let mut frames: BTreeSet<usize> = BTreeSet::new();
    let mut by_key: BTreeMap<String, Vec<(usize, f64)>> = BTreeMap::new();
    for (row, record) in reader.records().enumerate() {
        let record = record.map_err(read_err)?;
        let field = |c: usize| record.get(c).unwrap_or("");
        if let Some(m) = method_col {
            let wanted = chosen.get_or_insert_with(|| field(m).to_string());
            if field(m) != wanted.as_str() {
                continue;
            }
        }
        let number_err = |c: usize| FrameTableError::NotANumber { row: row + 1, column: header.get(c).unwrap_or("").into(), text: field(c).into() };
        let frame: usize = field(frame_col).parse().map_err(|_| number_err(frame_col))?;
        let value: f64 = field(value_col).parse().map_err(|_| number_err(value_col))?;
        frames.insert(frame);
        let key = key_cols.iter().map(|&c| field(c)).collect::<Vec<_>>().join("-");
        by_key.entry(key).or_default().push((frame, value));
    }
    let mut series: Vec<Series> = by_key
        .into_iter()
        .filter(|(_, points)| points.iter().map(|&(f, _)| f).collect::<BTreeSet<_>>() == frames)
        .map(|(key, mut points)| {
            points.sort_by_key(|&(f, _)| f);
            Series { key, points }
        })
        .collect();
    series.sort_by(|a, b| natural_cmp(&a.key, &b.key));
    Ok(series)
}

#[cfg(test)]
mod tests {
    use super::*;

    const A: &str = "method,label_1,label_2,tension,std_error\nyd,0,1,0.9,0.01\nyd,1,2,1.1,\nlami,0,1,0.8,\n";
    const B: &str = "method,label_1,label_2,tension,std_error\nyd,0,1,0.95,0.02\nyd,1,10,1.05,\nlami,0,1,0.7,\n";

    #[test]
    fn stacking_keeps_every_field_and_leads_with_the_frame() {
        let t = stack(&[FrameTable { frame: 0, name: "f_2", csv: A.as_bytes() }, FrameTable { frame: 1, name: "f_10", csv: B.as_bytes() }]).unwrap().unwrap();
        let text = String::from_utf8(t).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "frame,name,method,label_1,label_2,tension,std_error");
        assert_eq!(lines[1], "0,f_2,yd,0,1,0.9,0.01");
        assert_eq!(lines[3], "0,f_2,lami,0,1,0.8,");
        assert_eq!(lines[4], "1,f_10,yd,0,1,0.95,0.02");
        assert_eq!(lines.len(), 7);
        assert!(stack(&[]).unwrap().is_none());
    }

    #[test]
    fn frames_with_other_columns_are_refused() {
        let other = "method,label,pressure,std_error,unit\nyd,1,0.1,,µm\n";
        let e = stack(&[FrameTable { frame: 0, name: "a", csv: A.as_bytes() }, FrameTable { frame: 1, name: "b", csv: other.as_bytes() }]).unwrap_err();
        assert!(e.to_string().contains("frame b") && e.to_string().contains("same options"), "{e}");
    }

    #[test]
    fn series_keep_the_keys_of_every_frame_and_the_first_method() {
        let t = stack(&[FrameTable { frame: 0, name: "a", csv: A.as_bytes() }, FrameTable { frame: 3, name: "b", csv: B.as_bytes() }]).unwrap().unwrap();
        let s = series_in_every_frame(&t, &["label_1", "label_2"], "tension", None).unwrap();
        // 1-2 is only in frame 0 and 1-10 only in frame 3: only 0-1 is in both.
        assert_eq!(s, vec![Series { key: "0-1".into(), points: vec![(0, 0.9), (3, 0.95)] }]);
        let l = series_in_every_frame(&t, &["label_1", "label_2"], "tension", Some("lami")).unwrap();
        assert_eq!(l[0].points, vec![(0, 0.8), (3, 0.7)]);
        assert!(matches!(series_in_every_frame(&t, &["label"], "tension", None), Err(FrameTableError::MissingColumn(_))));
    }
}
