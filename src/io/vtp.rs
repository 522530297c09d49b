//! VTK XML PolyData `.vtp` files.
//!
//! **Writing**: `<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian"
//! header_type="UInt64">`, one `Piece` with `PointData` (point fields, Float64), `CellData`
//! (`label_a`, `label_b` as Int32 — UInt32 if a label exceeds 2^31 − 1 — then the triangle
//! fields with `NumberOfComponents`, each as its [`FieldType`]: Float64, Int32 or UInt8),
//! `Points` (Float64 × 3) and `Polys` (`connectivity`, `offsets`, Int64). Every array is
//! `format="binary"`: inline base64 of a UInt64 byte count followed by the raw little-endian
//! values, encoded as one stream — the uncompressed layout VTK's own writer produces, which
//! pyvista/VTK read. The metadata records are a `FieldData` block of the `PolyData` element, one
//! `String` array per record (ascii, the bytes of the value then 0), which VTK reads as field
//! data (`mesh.field_data[key]` in pyvista). The whole file is text; the round trip is exact.
//!
//! **Reading**: one `Piece` of PolyData with `Polys` that are all triangles (a file with only
//! `Verts`, such as [`write_points_vtp_to`]'s point clouds, reads as a mesh without triangles);
//! arrays `format="ascii"`, inline `"binary"` (UInt32 or UInt64 header; the header may be
//! base64-encoded jointly with the data or separately) or `"appended"` (raw or base64
//! `AppendedData`); either byte order; every VTK scalar type, kept as the [`FieldType`] that
//! holds it ([`FieldType::of_scalar`]). Binary arrays of a file with
//! `compressor="vtkZLibDataCompressor"` (pyvista's and ParaView's default) are inflated block by
//! block (VTK's header: block count, block size, last block size, compressed sizes); the
//! announced size must equal the array's and fit the file's compressed bytes before anything is
//! allocated. Other compressors (LZ4, LZMA) are refused by name. `String` arrays of a
//! `FieldData` block (of `PolyData` or of the `Piece`) become metadata records (several strings
//! of one array are joined by ", "); numeric field-data arrays are ignored.
//! Labels: cell arrays `label_a`/`label_b`, else `label1`/`label2` (meshio), else one
//! 2-component array; all other arrays become fields. `InformationKey` children of arrays
//! (VTK's range metadata) are ignored.

use std::io::{Read, Write};

use super::base64;
use super::bytes::{Cursor, Endian, Scalar, truncate};
use super::fields::{LABEL_A, LABEL_B, assemble, check_fields, check_metadata, index_from_i64, labels_fit_i32, split_labels};
use super::xml::{self, Element};
use super::{Field, FieldType, IoError, MeshData};

const FORMAT: &str = "VTK XML";

/// Reads a `.vtp` mesh from a stream (see the module documentation).
pub fn read_vtp(mut reader: impl Read) -> Result<MeshData, IoError> {
    let mut bytes = Vec::new();
    reader.read_to_end(&mut bytes)?;
    parse(&bytes)
}

fn err(message: impl Into<String>) -> IoError {
    IoError::malformed(FORMAT, message)
}

fn scalar_type(name: &str) -> Result<Scalar, IoError> {
    Ok(match name {
        "Int8" | "Char" => Scalar::I8,
        "UInt8" | "UnsignedChar" => Scalar::U8,
        "Int16" | "Short" => Scalar::I16,
        "UInt16" | "UnsignedShort" => Scalar::U16,
        "Int32" | "Int" => Scalar::I32,
        "UInt32" | "UnsignedInt" => Scalar::U32,
        "Int64" | "Long" | "IdType" => Scalar::I64,
        "UInt64" | "UnsignedLong" => Scalar::U64,
        "Float32" | "Float" => Scalar::F32,
        "Float64" | "Double" => Scalar::F64,
        other => {
            return Err(IoError::unsupported(FORMAT, format!("DataArray type `{}` (accepted: (U)Int8/16/32/64, Float32, Float64)", truncate(other))));
        }
    })
}

/// File-level decoding context.
struct Ctx<'a> {
    bytes: &'a [u8],
    endian: Endian,
    header: Scalar,
    /// `(encoding is base64, start of the data after '_')` of the AppendedData section.
    appended: Option<(bool, usize)>,
    /// The file's `compressor` attribute, if any (checked: only zlib is accepted).
    compressor: Option<String>,
}

/// The zlib compressor's name in VTK files.
const ZLIB: &str = "vtkZLibDataCompressor";

/// Largest expansion of zlib data (deflate's best ratio is 1032:1; the margin covers block
/// headers): an array announcing more bytes than this times its compressed size is corrupt.
const MAX_INFLATE_RATIO: usize = 1100;

/// Largest string field-data array read, in bytes (metadata records are short lines).
const MAX_STRING_BYTES: usize = 1 << 20;

/// A decoded array: either binary values or ascii tokens.
enum Payload<'a> {
    Binary(Scalar, Vec<u8>),
    Text(Scalar, Cursor<'a>),
}

impl<'a> Ctx<'a> {
    fn header_len(&self, bytes: &[u8], name: &str) -> Result<usize, IoError> {
        let h = self.header.size();
        if bytes.len() < h {
            return Err(err(format!("array `{name}`: truncated binary data (no byte-count header)")));
        }
        let n = self.header.decode_i64(&bytes[..h], self.endian);
        usize::try_from(n).map_err(|_| err(format!("array `{name}`: invalid byte count {n}")))
    }

    /// The bytes or tokens of array `el`. `expected` is the byte count the caller needs (an upper
    /// bound for string arrays): a compressed array must announce exactly that many, checked
    /// before inflating.
    fn payload(&self, el: &Element, name: &str, ty: Scalar, expected: usize) -> Result<Payload<'a>, IoError> {
        let content = &self.bytes[el.content.0..el.content.1];
        let format = el.attr("format").unwrap_or("ascii");
        let compressed = self.compressor.is_some() && format != "ascii";
        match format {
            "ascii" => Ok(Payload::Text(ty, Cursor::span(self.bytes, el.content.0, el.content.1, FORMAT))),
            "binary" if compressed => {
                // Inline: the header and the blocks, base64-encoded separately or jointly; the
                // decoder reads padding inside the text, so both decode to header + blocks.
                let raw = base64::decode(content).map_err(|e| err(format!("array `{name}`: {e}")))?;
                let hsize = self.compressed_header_len(&raw, name)?;
                Ok(Payload::Binary(ty, self.inflate(&raw[..hsize], &raw[hsize..], name, expected)?))
            }
            "binary" => {
                let raw = base64::decode(content).map_err(|e| err(format!("array `{name}`: {e}")))?;
                let h = self.header.size();
                let n = self.header_len(&raw, name)?;
                if n > raw.len() - h {
                    return Err(err(format!("array `{name}`: header announces {n} bytes, {} present (truncated)", raw.len() - h)));
                }
                Ok(Payload::Binary(ty, raw[h..h + n].to_vec()))
            }
            "appended" => {
                let (base64_encoded, start) = self.appended.ok_or_else(|| err(format!("array `{name}` is appended but the file has no AppendedData")))?;
                let offset: usize = el
                    .attr("offset")
                    .and_then(|o| o.trim().parse().ok())
                    .ok_or_else(|| err(format!("appended array `{name}` has no valid offset")))?;
                let at = start.checked_add(offset).filter(|&a| a <= self.bytes.len()).ok_or_else(|| err(format!("appended array `{name}`: offset {offset} is past the end of the file")))?;
                let data = &self.bytes[at..];
                let h = self.header.size();
                if compressed {
                    return Ok(Payload::Binary(ty, self.appended_compressed(data, base64_encoded, name, expected)?));
                }
                if base64_encoded {
                    // VTK encodes header and data as one base64 stream; some writers encode the
                    // header separately (then its chunk ends in `=` padding). Both are read.
                    let b64 = |chars: &[u8]| base64::decode(chars).map_err(|e| err(format!("array `{name}`: {e}")));
                    let hchars = h.div_ceil(3) * 4;
                    let first = data.get(..hchars).ok_or_else(|| err(format!("appended array `{name}`: truncated")))?;
                    let head = b64(first)?;
                    let n = self.header_len(&head, name)?;
                    let truncated = || err(format!("appended array `{name}`: {n} bytes announced, file truncated"));
                    let raw = if head.len() >= h.saturating_add(n) {
                        head[h..h + n].to_vec()
                    } else if first.contains(&b'=') {
                        let dchars = n.div_ceil(3).checked_mul(4).ok_or_else(|| err("byte count overflows"))?;
                        let end = hchars.checked_add(dchars).ok_or_else(|| err("byte count overflows"))?;
                        b64(data.get(hchars..end).ok_or_else(truncated)?)?
                    } else {
                        let total = n.checked_add(h).and_then(|t| t.div_ceil(3).checked_mul(4)).ok_or_else(|| err("byte count overflows"))?;
                        let all = b64(data.get(..total).ok_or_else(truncated)?)?;
                        all.get(h..h + n).ok_or_else(truncated)?.to_vec()
                    };
                    if raw.len() < n {
                        return Err(truncated());
                    }
                    Ok(Payload::Binary(ty, raw[..n].to_vec()))
                } else {
                    let n = self.header_len(data, name)?;
                    let body = data.get(h..).and_then(|d| d.get(..n)).ok_or_else(|| err(format!("appended array `{name}`: {n} bytes announced, {} present (truncated)", data.len().saturating_sub(h))))?;
                    Ok(Payload::Binary(ty, body.to_vec()))
                }
            }
            other => Err(IoError::unsupported(FORMAT, format!("array `{name}` has format `{}` (accepted: ascii, binary, appended)", truncate(other)))),
        }
    }

    /// Header integer `k` of a compressed array's header `bytes`.
    fn header_int(&self, bytes: &[u8], k: usize, name: &str) -> Result<usize, IoError> {
        let h = self.header.size();
        let b = bytes.get(k * h..(k + 1) * h).ok_or_else(|| err(format!("array `{name}`: truncated compression header")))?;
        let v = self.header.decode_i64(b, self.endian);
        usize::try_from(v).map_err(|_| err(format!("array `{name}`: invalid compression header value {v}")))
    }

    /// Length of the compression header `[blocks, block size, last block size, compressed
    /// size × blocks]` that starts `bytes`, checked against the bytes present.
    fn compressed_header_len(&self, bytes: &[u8], name: &str) -> Result<usize, IoError> {
        let blocks = self.header_int(bytes, 0, name)?;
        let len = blocks.checked_add(3).and_then(|k| k.checked_mul(self.header.size())).filter(|&l| l <= bytes.len());
        len.ok_or_else(|| err(format!("array `{name}`: the compression header announces {blocks} blocks, more than the data holds")))
    }

    /// Inflates the zlib blocks `data` described by `header` into exactly `expected` bytes.
    fn inflate(&self, header: &[u8], data: &[u8], name: &str, expected: usize) -> Result<Vec<u8>, IoError> {
        use std::io::Read as _;
        let blocks = self.header_int(header, 0, name)?;
        let block = self.header_int(header, 1, name)?;
        let last = match self.header_int(header, 2, name)? {
            0 => block,
            l => l,
        };
        let total = if blocks == 0 { Some(0) } else { (blocks - 1).checked_mul(block).and_then(|t| t.checked_add(last)) };
        let total = total.ok_or_else(|| err(format!("array `{name}`: the compression header's sizes overflow")))?;
        if total > expected {
            return Err(err(format!("array `{name}` announces {total} uncompressed bytes, more than the {expected} it should hold")));
        }
        let mut sizes = Vec::new();
        let mut compressed = 0usize;
        for k in 0..blocks {
            let c = self.header_int(header, 3 + k, name)?;
            compressed = compressed.checked_add(c).filter(|&c| c <= data.len()).ok_or_else(|| {
                err(format!("array `{name}`: compressed blocks announce more bytes than the file holds ({} present)", data.len()))
            })?;
            sizes.push(c);
        }
        if total / MAX_INFLATE_RATIO > compressed {
            return Err(err(format!("array `{name}`: {total} bytes cannot come from {compressed} compressed bytes (zlib expands at most ~1032:1)")));
        }
        let mut out = Vec::new();
        out.try_reserve_exact(total).map_err(|_| err(format!("array `{name}`: not enough memory for {total} bytes")))?;
        let mut at = 0usize;
        for (k, &c) in sizes.iter().enumerate() {
            let want = if k + 1 == blocks { last } else { block };
            let before = out.len();
            let mut decoder = flate2::read::ZlibDecoder::new(&data[at..at + c]).take(want as u64 + 1);
            decoder.read_to_end(&mut out).map_err(|e| err(format!("array `{name}`: zlib block {k} does not inflate ({e})")))?;
            if out.len() - before != want {
                return Err(err(format!("array `{name}`: zlib block {k} inflates to {} bytes, its header says {want}", out.len() - before)));
            }
            at += c;
        }
        Ok(out)
    }

    /// A compressed appended array at the start of `data`: raw, or base64 with the header and
    /// the blocks encoded separately (VTK's way) or as one stream.
    fn appended_compressed(&self, data: &[u8], base64_encoded: bool, name: &str, expected: usize) -> Result<Vec<u8>, IoError> {
        let h = self.header.size();
        if !base64_encoded {
            let hsize = self.compressed_header_len(data, name)?;
            return self.inflate(&data[..hsize], &data[hsize..], name, expected);
        }
        let b64 = |chars: &[u8]| base64::decode(chars).map_err(|e| err(format!("array `{name}`: {e}")));
        let truncated = || err(format!("appended array `{name}`: file truncated"));
        let first = b64(data.get(..h.div_ceil(3) * 4).ok_or_else(truncated)?)?;
        let blocks = self.header_int(&first, 0, name)?;
        let hsize = blocks.checked_add(3).and_then(|k| k.checked_mul(h)).filter(|&l| l <= data.len()).ok_or_else(truncated)?;
        let hchars = hsize.div_ceil(3) * 4;
        let head_chars = data.get(..hchars).ok_or_else(truncated)?;
        let head = b64(head_chars)?;
        let mut compressed = 0usize;
        for k in 0..blocks {
            compressed = compressed.checked_add(self.header_int(&head, 3 + k, name)?).filter(|&c| c <= data.len()).ok_or_else(truncated)?;
        }
        if hsize % 3 == 0 || head_chars.contains(&b'=') {
            let end = hchars.checked_add(compressed.div_ceil(3) * 4).ok_or_else(truncated)?;
            let body = b64(data.get(hchars..end).ok_or_else(truncated)?)?;
            self.inflate(&head[..hsize], &body, name, expected)
        } else {
            let end = (hsize + compressed).div_ceil(3) * 4;
            let all = b64(data.get(..end).ok_or_else(truncated)?)?;
            let body = all.get(hsize..).ok_or_else(truncated)?;
            self.inflate(&all[..hsize], body, name, expected)
        }
    }

    /// The strings of a `String` array (each ends with a 0 byte; ascii arrays list the byte
    /// values), at most [`MAX_STRING_BYTES`] in all.
    fn strings(&self, el: &Element, name: &str) -> Result<Vec<String>, IoError> {
        let bytes = match self.payload(el, name, Scalar::U8, MAX_STRING_BYTES)? {
            Payload::Binary(_, raw) => raw,
            Payload::Text(_, mut c) => {
                let mut v = Vec::new();
                while let Some(tok) = c.token()? {
                    let b: u8 = tok.parse().map_err(|_| err(format!("string array `{name}`: `{}` is not a byte value", truncate(tok))))?;
                    if v.len() >= MAX_STRING_BYTES {
                        return Err(err(format!("string array `{name}` is longer than {MAX_STRING_BYTES} bytes")));
                    }
                    v.push(b);
                }
                v
            }
        };
        let mut parts: Vec<&[u8]> = bytes.split(|&b| b == 0).collect();
        if bytes.last() == Some(&0) {
            parts.pop();
        }
        Ok(parts.into_iter().map(|p| String::from_utf8_lossy(p).into_owned()).collect())
    }

    /// The metadata records of a `FieldData` element: its `String` arrays.
    fn metadata(&self, section: Option<&Element>) -> Result<Vec<(String, String)>, IoError> {
        let mut out = Vec::new();
        for el in section.into_iter().flat_map(|s| s.children_named("DataArray")) {
            if el.attr("type") != Some("String") {
                continue;
            }
            let name = el.attr("Name").ok_or_else(|| err("a field-data array has no Name"))?.to_string();
            let value = self.strings(el, &name)?.join(", ");
            out.push((name, value));
        }
        Ok(out)
    }

    /// Decodes `el` as `count` values of `components` each, converting with `bin`/`text`.
    fn array<T>(
        &self,
        el: &Element,
        count: usize,
        components: usize,
        bin: impl Fn(Scalar, &[u8], Endian) -> T,
        text: impl Fn(&mut Cursor<'a>, Scalar, &str) -> Result<T, IoError>,
    ) -> Result<Vec<T>, IoError> {
        let name = el.attr("Name").unwrap_or("(unnamed)").to_string();
        let comps: usize = match el.attr("NumberOfComponents") {
            Some(c) => c.trim().parse().map_err(|_| err(format!("array `{name}`: invalid NumberOfComponents `{}`", truncate(c))))?,
            None => 1,
        };
        if comps != components {
            return Err(err(format!("array `{name}` has {comps} components, expected {components}")));
        }
        let n = count.checked_mul(components).ok_or_else(|| err("array size overflows"))?;
        let ty = scalar_type(el.attr("type").ok_or_else(|| err(format!("array `{name}` has no type")))?)?;
        let expected = n.checked_mul(ty.size()).ok_or_else(|| err("array size overflows"))?;
        match self.payload(el, &name, ty, expected)? {
            Payload::Binary(ty, raw) => {
                if Some(raw.len()) != n.checked_mul(ty.size()) {
                    return Err(err(format!("array `{name}` holds {} bytes, expected {n} values × {} bytes", raw.len(), ty.size())));
                }
                Ok(raw.chunks_exact(ty.size()).map(|b| bin(ty, b, self.endian)).collect())
            }
            Payload::Text(ty, mut c) => {
                c.check_count(n as u64, 1, &format!("array `{name}`"))?;
                let what = format!("a value of array `{name}`");
                let mut v = Vec::with_capacity(n);
                for _ in 0..n {
                    v.push(text(&mut c, ty, &what)?);
                }
                if c.token()?.is_some() {
                    return Err(err(format!("array `{name}` holds more than {n} values")));
                }
                Ok(v)
            }
        }
    }

    fn floats(&self, el: &Element, count: usize, components: usize) -> Result<Vec<f64>, IoError> {
        self.array(el, count, components, |ty, b, e| ty.decode_f64(b, e), |c, ty, what| {
            if ty.is_float() { c.parse_token::<f64>(what) } else { Ok(c.int_token(what)? as f64) }
        })
    }

    fn ints(&self, el: &Element, count: usize) -> Result<Vec<i64>, IoError> {
        self.array(el, count, 1, |ty, b, e| ty.decode_i64(b, e), |c, _, what| c.int_token(what))
    }

    /// Every DataArray of a `PointData`/`CellData` element as a field of `count` tuples.
    fn fields(&self, section: Option<&Element>, count: usize) -> Result<Vec<Field>, IoError> {
        let mut out = Vec::new();
        for el in section.into_iter().flat_map(|s| s.children_named("DataArray")) {
            let name = el.attr("Name").ok_or_else(|| err("a data array has no Name"))?.to_string();
            let comps: usize = el.attr("NumberOfComponents").map_or(Some(1), |c| c.trim().parse().ok()).filter(|&c| c > 0).ok_or_else(|| err(format!("array `{name}`: invalid NumberOfComponents")))?;
            let values = self.floats(el, count, comps)?;
            let value_type = FieldType::of_scalar(scalar_type(el.attr("type").unwrap_or("Float64"))?);
            out.push(Field { name, components: comps, values, value_type });
        }
        Ok(out)
    }
}

fn count_attr(piece: &Element, name: &str) -> Result<usize, IoError> {
    match piece.attr(name) {
        None => Ok(0),
        Some(v) => v.trim().parse().map_err(|_| err(format!("Piece attribute {name}=\"{}\" is not a count", truncate(v)))),
    }
}

/// Parses a `.vtp` mesh held in memory.
pub fn parse(bytes: &[u8]) -> Result<MeshData, IoError> {
    let appended_at = xml::find_bytes(bytes, b"<AppendedData");
    let (root, _) = xml::parse_document(&bytes[..appended_at.unwrap_or(bytes.len())]).map_err(err)?;
    if root.name != "VTKFile" {
        return Err(err(format!("the root element is <{}>, expected <VTKFile>", root.name)));
    }
    match root.attr("type") {
        Some("PolyData") => {}
        other => return Err(IoError::unsupported(FORMAT, format!("VTKFile type `{}` (accepted: PolyData)", other.unwrap_or("(none)")))),
    }
    // A compressor only applies to binary arrays: ascii arrays of such a file are read as they are.
    let compressor = root.attr("compressor").map(str::trim).filter(|c| !c.is_empty()).map(str::to_string);
    if let Some(c) = compressor.as_deref().filter(|&c| c != ZLIB) {
        return Err(IoError::unsupported(
            FORMAT,
            format!("the file is compressed with `{}`; only {ZLIB} (zlib) is read (save with zlib or without compression, e.g. pyvista `mesh.save(path, compression=None)`, or use .vtk/.ply)", truncate(c)),
        ));
    }
    let endian = match root.attr("byte_order").unwrap_or("LittleEndian") {
        "LittleEndian" => Endian::Little,
        "BigEndian" => Endian::Big,
        other => return Err(err(format!("byte_order `{}` (accepted: LittleEndian, BigEndian)", truncate(other)))),
    };
    let header = match root.attr("header_type").unwrap_or("UInt32") {
        "UInt32" => Scalar::U32,
        "UInt64" => Scalar::U64,
        other => return Err(err(format!("header_type `{}` (accepted: UInt32, UInt64)", truncate(other)))),
    };
    let appended = match appended_at {
        None => None,
        Some(at) => {
            let (attrs, after) = xml::parse_start_tag(&bytes[at..]).map_err(err)?;
            let encoding = attrs.iter().find(|(k, _)| k == "encoding").map(|(_, v)| v.as_str()).unwrap_or("raw");
            let base64_encoded = match encoding {
                "raw" => false,
                "base64" => true,
                other => return Err(err(format!("AppendedData encoding `{}` (accepted: raw, base64)", truncate(other)))),
            };
            let rest = &bytes[at + after..];
            let underscore = rest.iter().position(|&b| b == b'_').ok_or_else(|| err("AppendedData without its `_` marker"))?;
            Some((base64_encoded, at + after + underscore + 1))
        }
    };
    let ctx = Ctx { bytes, endian, header, appended, compressor };

    let poly = root.child("PolyData").ok_or_else(|| err("no <PolyData> element"))?;
    let mut pieces = poly.children_named("Piece");
    let piece = pieces.next().ok_or_else(|| err("no <Piece> element"))?;
    if pieces.next().is_some() {
        return Err(IoError::unsupported(FORMAT, "more than one Piece (merge the pieces first)"));
    }
    let nv = count_attr(piece, "NumberOfPoints")?;
    let np = count_attr(piece, "NumberOfPolys")?;
    let others = count_attr(piece, "NumberOfVerts")?.saturating_add(count_attr(piece, "NumberOfLines")?).saturating_add(count_attr(piece, "NumberOfStrips")?);
    if np > 0 && others > 0 {
        return Err(IoError::unsupported(FORMAT, "Verts, Lines or Strips next to Polys; only triangle meshes are accepted"));
    }
    // every stored value takes at least one byte, or 1/1032 of one compressed: bound counts
    // before allocating
    let capacity = if ctx.compressor.is_some() { bytes.len().saturating_mul(MAX_INFLATE_RATIO) } else { bytes.len() };
    if nv.saturating_add(np) > capacity {
        return Err(err(format!("the Piece announces {nv} points and {np} polygons, more than a file of {} bytes can hold", bytes.len())));
    }
    let vertices = if nv == 0 {
        Vec::new()
    } else {
        let pts = piece.child("Points").and_then(|p| p.child("DataArray")).ok_or_else(|| err("no <Points> DataArray"))?;
        let flat = ctx.floats(pts, nv, 3)?;
        flat.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect()
    };
    let point_fields = ctx.fields(piece.child("PointData"), nv)?;
    let mut triangles = Vec::with_capacity(np);
    let mut cell_arrays = Vec::new();
    if np > 0 {
        let polys = piece.child("Polys").ok_or_else(|| err("NumberOfPolys > 0 but no <Polys>"))?;
        let named = |n: &str| polys.children_named("DataArray").find(|a| a.attr("Name") == Some(n));
        let offsets = ctx.ints(named("offsets").ok_or_else(|| err("no Polys `offsets` array"))?, np)?;
        let conn_el = named("connectivity").ok_or_else(|| err("no Polys `connectivity` array"))?;
        let total = *offsets.last().unwrap_or(&0);
        let total = usize::try_from(total).ok().filter(|&t| t <= capacity).ok_or_else(|| err(format!("invalid last polygon offset {total}")))?;
        let conn = ctx.ints(conn_el, total)?;
        let mut prev = 0i64;
        for (t, &o) in offsets.iter().enumerate() {
            if o.wrapping_sub(prev) != 3 {
                return Err(IoError::unsupported(FORMAT, format!("polygon {t} has {} vertices; only triangle meshes are accepted", o.wrapping_sub(prev))));
            }
            let s = prev as usize;
            triangles.push([
                index_from_i64(conn[s], t, nv, FORMAT)?,
                index_from_i64(conn[s + 1], t, nv, FORMAT)?,
                index_from_i64(conn[s + 2], t, nv, FORMAT)?,
            ]);
            prev = o;
        }
        cell_arrays = ctx.fields(piece.child("CellData"), np)?;
    }
    let (labels, triangle_fields) = split_labels(cell_arrays, np, FORMAT)?;
    let mut metadata = ctx.metadata(poly.child("FieldData"))?;
    metadata.extend(ctx.metadata(piece.child("FieldData"))?);
    assemble(vertices, triangles, labels, point_fields, triangle_fields, metadata, FORMAT)
}

/// Appends one inline binary DataArray (UInt64 byte count + values, one base64 stream).
fn put_array(out: &mut String, indent: &str, ty: &str, name: &str, components: usize, raw: &[u8]) {
    out.push_str(&format!(
        "{indent}<DataArray type=\"{ty}\" Name=\"{}\" NumberOfComponents=\"{components}\" format=\"binary\">\n{indent}  ",
        xml::escape(name)
    ));
    let mut block = Vec::with_capacity(8 + raw.len());
    block.extend_from_slice(&(raw.len() as u64).to_le_bytes());
    block.extend_from_slice(raw);
    base64::encode_into(&block, out);
    out.push_str(&format!("\n{indent}</DataArray>\n"));
}

fn f64_bytes(values: &[f64]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// One field as an inline array of its [`FieldType`] (values already checked to fit it).
fn put_field(out: &mut String, f: &Field) {
    let (ty, raw): (&str, Vec<u8>) = match f.value_type {
        FieldType::Float64 => ("Float64", f64_bytes(&f.values)),
        FieldType::Int32 => ("Int32", f.values.iter().flat_map(|&v| (v as i32).to_le_bytes()).collect()),
        FieldType::UInt8 => ("UInt8", f.values.iter().map(|&v| v as u8).collect()),
    };
    put_array(out, "        ", ty, &f.name, f.components, &raw);
}

fn put_fields(out: &mut String, section: &str, fields: &[Field]) {
    if fields.is_empty() {
        return;
    }
    out.push_str(&format!("      <{section}>\n"));
    for f in fields {
        put_field(out, f);
    }
    out.push_str(&format!("      </{section}>\n"));
}

fn header(out: &mut String, nv: usize, verts: usize, polys: usize, metadata: &[(String, String)]) {
    out.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n  <PolyData>\n");
    if !metadata.is_empty() {
        out.push_str("    <FieldData>\n");
        for (key, value) in metadata {
            let codes: Vec<String> = value.bytes().chain([0]).map(|b| b.to_string()).collect();
            out.push_str(&format!(
                "      <DataArray type=\"String\" Name=\"{}\" NumberOfTuples=\"1\" format=\"ascii\">\n        {}\n      </DataArray>\n",
                xml::escape(key),
                codes.join(" ")
            ));
        }
        out.push_str("    </FieldData>\n");
    }
    out.push_str(&format!(
        "    <Piece NumberOfPoints=\"{nv}\" NumberOfVerts=\"{verts}\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"{polys}\">\n"
    ));
}

fn put_points(out: &mut String, points: &[[f64; 3]]) {
    out.push_str("      <Points>\n");
    let flat: Vec<f64> = points.iter().flatten().copied().collect();
    put_array(out, "        ", "Float64", "Points", 3, &f64_bytes(&flat));
    out.push_str("      </Points>\n");
}

fn put_cells(out: &mut String, section: &str, connectivity: impl Iterator<Item = i64>, offsets: impl Iterator<Item = i64>) {
    out.push_str(&format!("      <{section}>\n"));
    let c: Vec<u8> = connectivity.flat_map(|v| v.to_le_bytes()).collect();
    put_array(out, "        ", "Int64", "connectivity", 1, &c);
    let o: Vec<u8> = offsets.flat_map(|v| v.to_le_bytes()).collect();
    put_array(out, "        ", "Int64", "offsets", 1, &o);
    out.push_str(&format!("      </{section}>\n"));
}

const FOOTER: &str = "    </Piece>\n  </PolyData>\n</VTKFile>\n";

/// Writes a `.vtp` mesh (see the module documentation for the layout).
pub fn write_vtp(mut w: impl Write, data: &MeshData) -> Result<(), IoError> {
    // Crop faces are stored as (0, cell) triangles flagged by the `crop_face` field.
    let data = &*super::fields::file_form(data)?;
    let mesh = &data.mesh;
    let (nv, nt) = (mesh.num_vertices(), mesh.num_triangles());
    check_fields(&data.point_fields, nv, "point")?;
    check_fields(&data.triangle_fields, nt, "triangle")?;
    check_metadata(&data.metadata)?;
    let mut out = String::with_capacity(64 * nv + 64 * nt + 1024);
    header(&mut out, nv, 0, nt, &data.metadata);
    put_fields(&mut out, "PointData", &data.point_fields);
    out.push_str("      <CellData>\n");
    let ty = if labels_fit_i32(mesh.materials()) { "Int32" } else { "UInt32" };
    for (k, name) in [LABEL_A, LABEL_B].iter().enumerate() {
        let raw: Vec<u8> = mesh.materials().iter().flat_map(|m| m[k].to_le_bytes()).collect();
        put_array(&mut out, "        ", ty, name, 1, &raw);
    }
    for f in &data.triangle_fields {
        put_field(&mut out, f);
    }
    out.push_str("      </CellData>\n");
    put_points(&mut out, mesh.vertices());
    put_cells(&mut out, "Polys", mesh.triangles().iter().flatten().map(|&v| v as i64), (1..=nt as i64).map(|t| 3 * t));
    out.push_str(FOOTER);
    w.write_all(out.as_bytes())?;
    Ok(())
}

/// Writes a point cloud with per-point fields and metadata records as `.vtp`: one vertex cell
/// per point (`Verts`), same array encoding as [`write_vtp`].
pub fn write_points_vtp_to(mut w: impl Write, points: &[[f64; 3]], point_fields: &[Field], metadata: &[(String, String)]) -> Result<(), IoError> {
    check_fields(point_fields, points.len(), "point")?;
    check_metadata(metadata)?;
    if let Some((i, p)) = points.iter().enumerate().find(|(_, p)| !p.iter().all(|x| x.is_finite())) {
        return Err(IoError::unsupported(FORMAT, format!("point {i} has a non-finite coordinate {p:?}")));
    }
    let n = points.len();
    let mut out = String::with_capacity(64 * n + 1024);
    header(&mut out, n, n, 0, metadata);
    put_fields(&mut out, "PointData", point_fields);
    put_points(&mut out, points);
    put_cells(&mut out, "Verts", 0..n as i64, 1..=n as i64);
    out.push_str(FOOTER);
    w.write_all(out.as_bytes())?;
    Ok(())
}
