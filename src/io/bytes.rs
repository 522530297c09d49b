//! A bounds-checked cursor over a file's bytes, shared by the readers: binary scalars of either
//! endianness, whitespace-separated text tokens and lines. Every read that would run past the
//! end is an error, so readers can check counts against [`Cursor::remaining`] before allocating.

use super::IoError;

/// Byte order of binary data.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Endian {
    Little,
    Big,
}

/// Scalar types that appear in the supported formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
}

impl Scalar {
    pub(crate) fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::I64 | Scalar::U64 | Scalar::F64 => 8,
        }
    }
    pub(crate) fn is_float(self) -> bool {
        matches!(self, Scalar::F32 | Scalar::F64)
    }

    /// Decodes one value from exactly `self.size()` bytes. Integers are converted to f64, exact
    /// below 2^53 (every index and label this crate accepts).
    pub(crate) fn decode_f64(self, b: &[u8], endian: Endian) -> f64 {
        match self {
            Scalar::F32 => f32::from_bits(self.decode_u64(b, endian) as u32) as f64,
            Scalar::F64 => f64::from_bits(self.decode_u64(b, endian)),
            _ => self.decode_i64(b, endian) as f64,
        }
    }

    /// Decodes one integer (u64 above i64::MAX saturates, floats are truncated toward zero;
    /// callers reject non-integral floats separately).
    pub(crate) fn decode_i64(self, b: &[u8], endian: Endian) -> i64 {
        let u = self.decode_u64(b, endian);
        match self {
            Scalar::I8 => u as u8 as i8 as i64,
            Scalar::U8 => u as u8 as i64,
            Scalar::I16 => u as u16 as i16 as i64,
            Scalar::U16 => u as u16 as i64,
            Scalar::I32 => u as u32 as i32 as i64,
            Scalar::U32 => u as u32 as i64,
            Scalar::I64 => u as i64,
            Scalar::U64 => i64::try_from(u).unwrap_or(i64::MAX),
            Scalar::F32 => float_to_i64(f32::from_bits(u as u32) as f64),
            Scalar::F64 => float_to_i64(f64::from_bits(u)),
        }
    }

    /// The raw bits, zero-extended.
    fn decode_u64(self, b: &[u8], endian: Endian) -> u64 {
        let mut v = 0u64;
        match endian {
            Endian::Big => {
                for &x in b {
                    v = (v << 8) | x as u64;
                }
            }
            Endian::Little => {
                for &x in b.iter().rev() {
                    v = (v << 8) | x as u64;
                }
            }
        }
        v
    }
}

/// A float index or label as an integer; non-integral or out-of-range values map to `i64::MIN`,
/// which every caller rejects as negative.
pub(crate) fn float_to_i64(x: f64) -> i64 {
    if x.is_finite() && x.fract() == 0.0 && x.abs() < 9.0e18 { x as i64 } else { i64::MIN }
}

fn is_space(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | b'\r' | b'\n' | b'\x0b' | b'\x0c')
}

/// A read position in a byte buffer.
pub(crate) struct Cursor<'a> {
    data: &'a [u8],
    pos: usize,
    format: &'static str,
}

impl<'a> Cursor<'a> {
    pub(crate) fn new(data: &'a [u8], format: &'static str) -> Self {
        Self { data, pos: 0, format }
    }
    /// A cursor over `data[..end]` starting at `start` (positions and line numbers stay those
    /// of the whole file).
    pub(crate) fn span(data: &'a [u8], start: usize, end: usize, format: &'static str) -> Self {
        let end = end.min(data.len());
        Self { data: &data[..end], pos: start.min(end), format }
    }
    pub(crate) fn pos(&self) -> usize {
        self.pos
    }
    pub(crate) fn remaining(&self) -> usize {
        self.data.len() - self.pos
    }
    pub(crate) fn rest(&self) -> &'a [u8] {
        &self.data[self.pos..]
    }
    pub(crate) fn error(&self, message: impl Into<String>) -> IoError {
        IoError::malformed(self.format, message)
    }

    /// The next `n` bytes, or a "truncated" error naming `what`.
    pub(crate) fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], IoError> {
        if n > self.remaining() {
            return Err(self.error(format!(
                "truncated: {what} needs {n} bytes at offset {}, only {} remain",
                self.pos,
                self.remaining()
            )));
        }
        let s = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    /// Checks that `count` items of at least `min_bytes` each can still fit in the file, before
    /// anything is allocated for them.
    pub(crate) fn check_count(&self, count: u64, min_bytes: usize, what: &str) -> Result<usize, IoError> {
        let need = (count as u128) * (min_bytes.max(1) as u128);
        if need > self.remaining() as u128 {
            return Err(self.error(format!(
                "{what}: a count of {count} needs at least {need} bytes but only {} remain (truncated file or wrong count)",
                self.remaining()
            )));
        }
        Ok(count as usize)
    }

    pub(crate) fn scalar_f64(&mut self, ty: Scalar, endian: Endian, what: &str) -> Result<f64, IoError> {
        Ok(ty.decode_f64(self.take(ty.size(), what)?, endian))
    }
    pub(crate) fn scalar_i64(&mut self, ty: Scalar, endian: Endian, what: &str) -> Result<i64, IoError> {
        Ok(ty.decode_i64(self.take(ty.size(), what)?, endian))
    }

    pub(crate) fn skip_space(&mut self) {
        while self.pos < self.data.len() && is_space(self.data[self.pos]) {
            self.pos += 1;
        }
    }

    /// The next whitespace-separated token as text, or `None` at the end of the data.
    pub(crate) fn token(&mut self) -> Result<Option<&'a str>, IoError> {
        self.skip_space();
        let start = self.pos;
        while self.pos < self.data.len() && !is_space(self.data[self.pos]) {
            self.pos += 1;
        }
        if start == self.pos {
            return Ok(None);
        }
        std::str::from_utf8(&self.data[start..self.pos])
            .map(Some)
            .map_err(|_| self.error(format!("expected text at offset {start}, found binary bytes")))
    }

    /// The 1-based line of the current position (for messages about text files).
    pub(crate) fn line_number(&self) -> usize {
        1 + self.data[..self.pos].iter().filter(|&&b| b == b'\n').count()
    }

    /// The next token, which must exist.
    pub(crate) fn expect_token(&mut self, what: &str) -> Result<&'a str, IoError> {
        self.token()?.ok_or_else(|| self.error(format!("truncated: expected {what}, found the end of the data")))
    }

    /// The next token without consuming it.
    pub(crate) fn peek_token(&mut self) -> Option<&'a str> {
        let save = self.pos;
        let t = self.token().ok().flatten();
        self.pos = save;
        t
    }

    /// The next token parsed as a number of type `T`.
    pub(crate) fn parse_token<T: std::str::FromStr>(&mut self, what: &str) -> Result<T, IoError> {
        let t = self.expect_token(what)?;
        t.parse::<T>().map_err(|_| self.error(format!("expected {what} on line {}, found `{}`", self.line_number(), truncate(t))))
    }

    /// The next integer token; accepts a float spelling of an integer (`3.0`), as some writers
    /// print integers through a float format.
    pub(crate) fn int_token(&mut self, what: &str) -> Result<i64, IoError> {
        let t = self.expect_token(what)?;
        if let Ok(v) = t.parse::<i64>() {
            return Ok(v);
        }
        match t.parse::<f64>() {
            Ok(x) if float_to_i64(x) != i64::MIN => Ok(float_to_i64(x)),
            _ => Err(self.error(format!("expected {what} (an integer) on line {}, found `{}`", self.line_number(), truncate(t)))),
        }
    }

    /// The rest of the current line (without its end-of-line), consuming the end-of-line.
    pub(crate) fn line(&mut self) -> Result<&'a str, IoError> {
        if self.pos >= self.data.len() {
            return Err(self.error("truncated: expected a line, found the end of the data"));
        }
        let start = self.pos;
        while self.pos < self.data.len() && self.data[self.pos] != b'\n' {
            self.pos += 1;
        }
        let mut end = self.pos;
        if self.pos < self.data.len() {
            self.pos += 1;
        }
        if end > start && self.data[end - 1] == b'\r' {
            end -= 1;
        }
        std::str::from_utf8(&self.data[start..end])
            .map_err(|_| self.error(format!("expected a text line at offset {start}, found binary bytes")))
    }
}

/// A token shortened for an error message.
pub(crate) fn truncate(s: &str) -> String {
    if s.chars().count() > 40 { format!("{}…", s.chars().take(40).collect::<String>()) } else { s.to_string() }
}
