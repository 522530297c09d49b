//! Hand-written NumPy `.npy` reader and writer for label arrays (no dependency).
//!
//! Read: format versions 1.0, 2.0 and 3.0; `descr` one of `u1 u2 u4 u8 i1 i2 i4 i8` in little
//! (`<`), big (`>`) or not-applicable (`|`) byte order; C or Fortran order; 2D `(y, x)` or 3D
//! `(z, y, x)` shapes. Values are range-checked into `u32` labels ≥ 0. Floats, booleans and other
//! types are rejected with a clear error. The header's shape is checked against the file size
//! before anything is allocated, so a corrupt count cannot trigger a huge allocation.
//! Write: version 1.0, C order, `<u2` or `<u4`.

use std::io::{BufReader, Read, Write};
use std::path::Path;

use super::{ImageError, LabelImage, RawHeader, RawLabels, SpacingMetadata};
use crate::core::Label;

const MAGIC: &[u8; 6] = b"\x93NUMPY";

/// Element type accepted in a `.npy` file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Dtype {
    signed: bool,
    width: Width,
    big_endian: bool,
}

/// Bytes per element: the four integer widths accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Width {
    One,
    Two,
    Four,
    Eight,
}

impl Width {
    fn bytes(self) -> usize {
        match self {
            Width::One => 1,
            Width::Two => 2,
            Width::Four => 4,
            Width::Eight => 8,
        }
    }
}

/// Parsed `.npy` header.
#[derive(Debug, Clone, PartialEq)]
struct Header {
    dtype: Dtype,
    fortran_order: bool,
    shape: Vec<usize>,
}

fn npy_err(path: &Path, message: impl Into<String>) -> ImageError {
    ImageError::Npy { path: path.to_path_buf(), message: message.into() }
}

/// Value of `key` in the header dictionary text, up to the next top-level `,` or `}`
/// (parentheses are kept together so tuples survive).
fn dict_value<'a>(text: &'a str, key: &str) -> Option<&'a str> {
    let pattern_single = format!("'{key}'");
    let pattern_double = format!("\"{key}\"");
    let start = text
        .find(&pattern_single)
        .map(|p| p + pattern_single.len())
        .or_else(|| text.find(&pattern_double).map(|p| p + pattern_double.len()))?;
    let rest = text[start..].trim_start();
    let rest = rest.strip_prefix(':')?.trim_start();
    let mut depth = 0usize;
    for (i, c) in rest.char_indices() {
        match c {
            '(' | '[' => depth += 1,
            ')' | ']' => {
                if depth == 0 {
                    return Some(rest[..i].trim());
                }
                depth -= 1;
                if depth == 0 {
                    return Some(rest[..=i].trim());
                }
            }
            ',' | '}' if depth == 0 => return Some(rest[..i].trim()),
            _ => {}
        }
    }
    None
}

fn parse_header(path: &Path, text: &str) -> Result<Header, ImageError> {
    let descr = dict_value(text, "descr").ok_or_else(|| npy_err(path, "header has no 'descr'"))?;
    let descr = descr.trim_matches(|c| c == '\'' || c == '"');
    let (order, code) = match descr.chars().next() {
        Some(c @ ('<' | '>' | '|' | '=')) => (c, &descr[1..]),
        _ => ('|', descr),
    };
    let kind = code.chars().next().unwrap_or('?');
    let bytes: usize = code.get(1..).and_then(|s| s.parse().ok()).unwrap_or(0);
    let width = match (kind, bytes) {
        ('f' | 'c', _) => {
            return Err(ImageError::FloatPixels { path: path.to_path_buf(), found: descr.to_string() });
        }
        ('u' | 'i', 1) => Width::One,
        ('u' | 'i', 2) => Width::Two,
        ('u' | 'i', 4) => Width::Four,
        ('u' | 'i', 8) => Width::Eight,
        _ => {
            return Err(ImageError::UnsupportedPixelType {
                path: path.to_path_buf(),
                found: format!("numpy dtype '{descr}'"),
            });
        }
    };
    let big_endian = order == '>' || (order == '=' && cfg!(target_endian = "big"));
    let dtype = Dtype { signed: kind == 'i', width, big_endian };
    let fortran = dict_value(text, "fortran_order").ok_or_else(|| npy_err(path, "header has no 'fortran_order'"))?;
    let fortran_order = match fortran {
        "True" => true,
        "False" => false,
        other => return Err(npy_err(path, format!("fortran_order is '{other}', expected True or False"))),
    };
    let shape_text = dict_value(text, "shape").ok_or_else(|| npy_err(path, "header has no 'shape'"))?;
    let inner = shape_text
        .strip_prefix('(')
        .and_then(|s| s.strip_suffix(')'))
        .ok_or_else(|| npy_err(path, format!("shape '{shape_text}' is not a tuple")))?;
    let mut shape = Vec::new();
    for part in inner.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let n = part
            .trim_end_matches('L')
            .parse::<usize>()
            .map_err(|_| npy_err(path, format!("shape entry '{part}' is not a non-negative integer")))?;
        shape.push(n);
    }
    Ok(Header { dtype, fortran_order, shape })
}

/// Appends the labels encoded in `bytes` (whole elements of `dtype`) to `values`. The first
/// value outside `0..=Label::MAX` is returned as the error, `values` then holding the ones before
/// it. One loop per element type and byte order, which the compiler vectorises.
fn decode_chunk(dtype: Dtype, bytes: &[u8], values: &mut Vec<Label>) -> Result<(), i128> {
    macro_rules! decode_as {
        ($t:ty) => {{
            const N: usize = std::mem::size_of::<$t>();
            let element = |b: &[u8]| -> [u8; N] { b.try_into().expect("chunks of N bytes") };
            let elements: Vec<$t> = if dtype.big_endian {
                bytes.chunks_exact(N).map(|b| <$t>::from_be_bytes(element(b))).collect()
            } else {
                bytes.chunks_exact(N).map(|b| <$t>::from_le_bytes(element(b))).collect()
            };
            match elements.iter().position(|&v| Label::try_from(v).is_err()) {
                None => {
                    values.extend(elements.iter().map(|&v| v as Label));
                    Ok(())
                }
                Some(bad) => {
                    values.extend(elements[..bad].iter().map(|&v| v as Label));
                    Err(elements[bad] as i128)
                }
            }
        }};
    }
    match (dtype.signed, dtype.width) {
        (false, Width::One) => decode_as!(u8),
        (false, Width::Two) => decode_as!(u16),
        (false, Width::Four) => decode_as!(u32),
        (false, Width::Eight) => decode_as!(u64),
        (true, Width::One) => decode_as!(i8),
        (true, Width::Two) => decode_as!(i16),
        (true, Width::Four) => decode_as!(i32),
        (true, Width::Eight) => decode_as!(i64),
    }
}

/// Reads a `.npy` label array (see the module documentation for what is accepted). Spacing is
/// `(1, 1, 1)`: the format carries none.
pub(crate) fn read_npy(path: &Path) -> Result<RawLabels, ImageError> {
    let io_err = |source| ImageError::Io { path: path.to_path_buf(), source };
    let Opened { mut r, header, shape, count } = open_npy(path)?;
    let ndim = header.shape.len();
    let limit = super::max_voxels();
    let voxels = count.unwrap_or(u64::MAX);
    if voxels > limit {
        return Err(ImageError::TooLarge { path: path.to_path_buf(), voxels, limit });
    }
    let count = voxels as usize;
    let mut values: Vec<Label> = Vec::new();
    values.try_reserve_exact(count).map_err(|_| ImageError::OutOfMemory { path: path.to_path_buf(), voxels })?;
    let item = header.dtype.width.bytes();
    let mut chunk = vec![0u8; item * 65536];
    let mut remaining = count;
    while remaining > 0 {
        let n = remaining.min(65536);
        let bytes = &mut chunk[..n * item];
        r.read_exact(bytes).map_err(io_err)?;
        if let Err(v) = decode_chunk(header.dtype, bytes, &mut values) {
            // A Fortran-ordered file reports the file position; convert to the C index.
            let index = values.len();
            let index = if header.fortran_order { fortran_to_c(index, shape) } else { index };
            return Err(if v < 0 {
                ImageError::NegativeLabel { path: path.to_path_buf(), value: v as i64, index }
            } else {
                ImageError::LabelTooLarge { path: path.to_path_buf(), value: v as u64, index }
            });
        }
        remaining -= n;
    }
    let data = if header.fortran_order && ndim >= 2 { transpose_fortran(&values, shape, ndim) } else { values };
    Ok(RawLabels { data, shape, spacing: [1.0; 3], metadata: SpacingMetadata::default() })
}

/// An opened `.npy` file: the reader at the first data byte, the parsed header, the shape as
/// `(z, y, x)` (`z = 1` for 2D) and the element count (`None` on overflow).
struct Opened {
    r: BufReader<std::fs::File>,
    header: Header,
    shape: [usize; 3],
    count: Option<u64>,
}

/// Opens a `.npy` file and checks its preamble, header, dimensionality and that the file holds
/// the pixel data the header declares, reading no pixel.
fn open_npy(path: &Path) -> Result<Opened, ImageError> {
    let io_err = |source| ImageError::Io { path: path.to_path_buf(), source };
    let (file, file_len) = crate::core::input_file::open_regular(path).map_err(io_err)?;
    let mut r = BufReader::with_capacity(1 << 20, file);
    let mut preamble = [0u8; 8];
    r.read_exact(&mut preamble).map_err(|_| npy_err(path, "file shorter than the .npy preamble"))?;
    if &preamble[..6] != MAGIC {
        return Err(npy_err(path, "missing the \\x93NUMPY magic string"));
    }
    let major = preamble[6];
    let header_len = match major {
        1 => {
            let mut b = [0u8; 2];
            r.read_exact(&mut b).map_err(|_| npy_err(path, "truncated header length"))?;
            u16::from_le_bytes(b) as u64
        }
        2 | 3 => {
            let mut b = [0u8; 4];
            r.read_exact(&mut b).map_err(|_| npy_err(path, "truncated header length"))?;
            u32::from_le_bytes(b) as u64
        }
        v => return Err(npy_err(path, format!("format version {v} is unknown"))),
    };
    let data_start = 8 + if major == 1 { 2 } else { 4 } + header_len;
    if data_start > file_len {
        return Err(npy_err(path, "header length runs past the end of the file"));
    }
    let mut header_bytes = vec![0u8; header_len as usize];
    r.read_exact(&mut header_bytes).map_err(|_| npy_err(path, "truncated header"))?;
    let text = String::from_utf8_lossy(&header_bytes);
    let header = parse_header(path, &text)?;
    let ndim = header.shape.len();
    if ndim != 2 && ndim != 3 {
        return Err(ImageError::WrongDimensionality { path: path.to_path_buf(), dims: ndim, shape: header.shape });
    }
    let shape = if ndim == 2 {
        [1, header.shape[0], header.shape[1]]
    } else {
        [header.shape[0], header.shape[1], header.shape[2]]
    };
    if shape.contains(&0) {
        return Err(ImageError::Empty { shape });
    }
    let count = shape.iter().try_fold(1u64, |acc, &n| acc.checked_mul(n as u64));
    let expected = count.and_then(|c| c.checked_mul(header.dtype.width.bytes() as u64));
    let found = file_len - data_start;
    match expected {
        Some(e) if e <= found => {}
        _ => {
            return Err(ImageError::Truncated {
                path: path.to_path_buf(),
                expected: expected.unwrap_or(u64::MAX),
                found,
            });
        }
    }
    Ok(Opened { r, header, shape, count })
}

/// The shape of a `.npy` file from its header (the data size checked against the file size, no
/// pixel read); the spacing is `(1, 1, 1)` as in [`read_npy`].
pub(crate) fn read_npy_header(path: &Path) -> Result<RawHeader, ImageError> {
    let Opened { shape, .. } = open_npy(path)?;
    Ok(RawHeader { shape, spacing: [1.0; 3], metadata: SpacingMetadata::default() })
}

/// The C-order index of the element stored at Fortran position `pos` of a `shape` array.
fn fortran_to_c(pos: usize, shape: [usize; 3]) -> usize {
    // Fortran order: first axis fastest.
    let [nz, ny, _] = shape;
    let i = pos % nz;
    let j = (pos / nz) % ny;
    let k = pos / (nz * ny);
    (i * ny + j) * shape[2] + k
}

/// Reorders Fortran-order values (first axis fastest) into C order.
fn transpose_fortran(values: &[Label], shape: [usize; 3], ndim: usize) -> Vec<Label> {
    let [nz, ny, nx] = shape;
    let mut out = vec![0; values.len()];
    if ndim == 2 {
        // 2D array (ny, nx) in Fortran order: y fastest.
        for k in 0..nx {
            for j in 0..ny {
                out[j * nx + k] = values[k * ny + j];
            }
        }
    } else {
        for k in 0..nx {
            for j in 0..ny {
                for i in 0..nz {
                    out[(i * ny + j) * nx + k] = values[(k * ny + j) * nz + i];
                }
            }
        }
    }
    out
}

/// Element type written by [`write_npy`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum NpyWriteType {
    /// `<u2`: every label must be ≤ 65535.
    U2,
    /// `<u4`.
    U4,
}

/// Writes `image` as a version-1.0, C-order `.npy` array of shape `(ny, nx)` (2D) or
/// `(nz, ny, nx)` (3D).
pub(crate) fn write_npy(path: &Path, image: &LabelImage, dtype: NpyWriteType) -> Result<(), ImageError> {
    let max = image.labels.max();
    if dtype == NpyWriteType::U2 && max > u16::MAX as Label {
        return Err(ImageError::LabelsTooWideForFormat { max, format: "npy <u2" });
    }
    let [nz, ny, nx] = image.shape;
    let shape = if image.dims == 2 { format!("({ny}, {nx})") } else { format!("({nz}, {ny}, {nx})") };
    let descr = match dtype {
        NpyWriteType::U2 => "<u2",
        NpyWriteType::U4 => "<u4",
    };
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
    // Pad so that magic + version + length + header (+ newline) is a multiple of 64 bytes.
    let unpadded = 10 + header.len() + 1;
    header.push_str(&" ".repeat((64 - unpadded % 64) % 64));
    header.push('\n');
    let werr = |source| ImageError::Write { path: path.to_path_buf(), source };
    crate::core::atomic_file::write_atomically(path, |w| {
        w.write_all(MAGIC)?;
        w.write_all(&[1, 0])?;
        w.write_all(&(header.len() as u16).to_le_bytes())?;
        w.write_all(header.as_bytes())?;
        for l in image.labels.iter() {
            match dtype {
                NpyWriteType::U2 => w.write_all(&(l as u16).to_le_bytes()),
                NpyWriteType::U4 => w.write_all(&l.to_le_bytes()),
            }?;
        }
        Ok(())
    })
    .map_err(werr)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dict_values_are_extracted() {
        let h = "{'descr': '<u2', 'fortran_order': False, 'shape': (3, 4, 5), }";
        assert_eq!(dict_value(h, "descr"), Some("'<u2'"));
        assert_eq!(dict_value(h, "fortran_order"), Some("False"));
        assert_eq!(dict_value(h, "shape"), Some("(3, 4, 5)"));
    }

    #[test]
    fn decode_signed_and_big_endian() {
        let mut values = Vec::new();
        let d = Dtype { signed: true, width: Width::Two, big_endian: true };
        assert_eq!(decode_chunk(d, &[0x00, 0x07, 0xff, 0xfe], &mut values), Err(-2));
        assert_eq!(values, [7]);
        let d = Dtype { signed: false, width: Width::Four, big_endian: false };
        assert_eq!(decode_chunk(d, &[1, 0, 0, 0x80], &mut values), Ok(()));
        assert_eq!(values, [7, 0x8000_0001]);
        let d = Dtype { signed: true, width: Width::Eight, big_endian: false };
        assert_eq!(decode_chunk(d, &(-5i64).to_le_bytes(), &mut values), Err(-5));
        assert_eq!(decode_chunk(d, &(1i64 << 33).to_le_bytes(), &mut values), Err(1 << 33));
        assert_eq!(values, [7, 0x8000_0001]);
    }
}
