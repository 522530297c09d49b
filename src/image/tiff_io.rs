//! Multipage TIFF stacks of integer labels: reading (u8/u16/u32 and signed greyscale pages, one
//! page per z slice) with voxel spacing from the metadata, and writing u16/u32 stacks with ImageJ
//! spacing metadata.
//!
//! Spacing, first match wins per axis:
//! - OME-XML `ImageDescription` (`<Pixels PhysicalSizeX=… PhysicalSizeY=… PhysicalSizeZ=…>`);
//! - ImageJ `ImageDescription` (`ImageJ=…` header): `spacing=` gives sz, and X/YResolution
//!   (pixels per `unit=`) give sx = 1/XResolution and sy = 1/YResolution;
//! - without either, X/YResolution are used only with `ResolutionUnit` = centimetre (converted to
//!   micrometres, sx = 10⁴/XResolution): inch or no unit is how ordinary image writers record a
//!   display resolution (72 dpi), not a voxel size;
//! - otherwise 1.
//!
//! A stack that declares several channels or time frames (ImageJ `channels=`/`frames=` > 1, OME
//! `SizeC`/`SizeT` > 1) is 4D or more and rejected.

use std::io::BufReader;
use std::path::Path;

use tiff::ColorType;
use tiff::decoder::{Decoder, DecodingResult, ifd::Value};
use tiff::encoder::{Rational, TiffEncoder, colortype};
use tiff::tags::{ResolutionUnit, Tag};

use super::{ImageError, LabelImage, RawLabels};
use crate::core::Label;
use crate::core::atomic_file::write_atomically;
use crate::core::input_file::open_regular;
use super::max_voxels;

fn tiff_err(path: &Path, e: impl std::fmt::Display) -> ImageError {
    ImageError::Tiff { path: path.to_path_buf(), message: e.to_string() }
}

/// Value of `key=` on its own line of an ImageJ description.
fn imagej_value<'a>(description: &'a str, key: &str) -> Option<&'a str> {
    description.lines().filter_map(|l| l.trim().split_once('=')).find(|(k, _)| k.trim() == key).map(|(_, v)| v.trim())
}

/// Value of XML attribute `name="…"` (first occurrence) in an OME-XML description.
fn xml_attribute<'a>(xml: &'a str, name: &str) -> Option<&'a str> {
    let mut from = 0;
    while let Some(pos) = xml[from..].find(name) {
        let start = from + pos;
        let before_ok = start == 0 || xml.as_bytes()[start - 1].is_ascii_whitespace();
        let rest = xml[start + name.len()..].trim_start();
        if before_ok && let Some(rest) = rest.strip_prefix('=') {
            let rest = rest.trim_start();
            let quote = rest.chars().next()?;
            if quote == '"' || quote == '\'' {
                let body = &rest[1..];
                return body.find(quote).map(|end| &body[..end]);
            }
        }
        from = start + name.len();
    }
    None
}

fn positive(v: Option<f64>) -> Option<f64> {
    v.filter(|x| x.is_finite() && *x > 0.0)
}

fn rational(value: Option<Value>) -> Option<f64> {
    match value? {
        Value::Rational(n, d) if n > 0 && d > 0 => Some(n as f64 / d as f64),
        Value::Float(f) => Some(f as f64),
        Value::Double(f) => Some(f),
        Value::Unsigned(u) if u > 0 => Some(u as f64),
        _ => None,
    }
}

/// Metadata of the first page that determines spacing and dimensionality.
struct StackMetadata {
    spacing: [f64; 3],
    /// Number of channels × frames declared (> 1 means 4D or more).
    extra_dims: Vec<(&'static str, usize)>,
    /// ImageJ `images=`: the number of planes the file declares.
    imagej_images: Option<usize>,
}

fn read_metadata<R: std::io::Read + std::io::Seek>(decoder: &mut Decoder<R>) -> StackMetadata {
    let description =
        decoder.find_tag(Tag::ImageDescription).ok().flatten().and_then(|v| v.into_string().ok()).unwrap_or_default();
    let x_res = positive(rational(decoder.find_tag(Tag::XResolution).ok().flatten()));
    let y_res = positive(rational(decoder.find_tag(Tag::YResolution).ok().flatten()));
    let unit = decoder.find_tag_unsigned::<u16>(Tag::ResolutionUnit).ok().flatten();
    let mut spacing = [None, None, None];
    let mut extra_dims = Vec::new();
    let mut imagej_images = None;
    let count = |s: Option<&str>| s.and_then(|v| v.parse::<usize>().ok()).unwrap_or(1);
    if description.contains("<OME") || description.contains("PhysicalSize") || description.contains("<Pixels") {
        let size = |name| positive(xml_attribute(&description, name).and_then(|v| v.parse().ok()));
        spacing = [size("PhysicalSizeZ"), size("PhysicalSizeY"), size("PhysicalSizeX")];
        extra_dims.push(("channels (OME SizeC)", count(xml_attribute(&description, "SizeC"))));
        extra_dims.push(("time points (OME SizeT)", count(xml_attribute(&description, "SizeT"))));
    } else if description.starts_with("ImageJ") {
        spacing[0] = positive(imagej_value(&description, "spacing").and_then(|v| v.parse().ok()));
        spacing[1] = y_res.map(|r| 1.0 / r);
        spacing[2] = x_res.map(|r| 1.0 / r);
        extra_dims.push(("channels (ImageJ channels=)", count(imagej_value(&description, "channels"))));
        extra_dims.push(("time frames (ImageJ frames=)", count(imagej_value(&description, "frames"))));
        imagej_images = imagej_value(&description, "images").and_then(|v| v.parse().ok());
    }
    if unit == Some(ResolutionUnit::Centimeter.to_u16()) {
        spacing[1] = spacing[1].or(y_res.map(|r| 1e4 / r));
        spacing[2] = spacing[2].or(x_res.map(|r| 1e4 / r));
    }
    StackMetadata { spacing: spacing.map(|s| positive(s).unwrap_or(1.0)), extra_dims, imagej_images }
}

/// Appends a decoded page to `out`, range-checking signed and 64-bit values into `u32` labels.
fn append_page(path: &Path, page: DecodingResult, out: &mut Vec<Label>) -> Result<(), ImageError> {
    let base = out.len();
    let negative =
        |value: i64, i: usize| ImageError::NegativeLabel { path: path.to_path_buf(), value, index: base + i };
    match page {
        DecodingResult::U8(v) => out.extend(v.into_iter().map(Label::from)),
        DecodingResult::U16(v) => out.extend(v.into_iter().map(Label::from)),
        DecodingResult::U32(v) => out.extend(v),
        DecodingResult::U64(v) => {
            for (i, x) in v.into_iter().enumerate() {
                let l = Label::try_from(x).map_err(|_| ImageError::LabelTooLarge {
                    path: path.to_path_buf(),
                    value: x,
                    index: base + i,
                })?;
                out.push(l);
            }
        }
        DecodingResult::I8(v) => {
            for (i, x) in v.into_iter().enumerate() {
                out.push(Label::try_from(x).map_err(|_| negative(x as i64, i))?);
            }
        }
        DecodingResult::I16(v) => {
            for (i, x) in v.into_iter().enumerate() {
                out.push(Label::try_from(x).map_err(|_| negative(x as i64, i))?);
            }
        }
        DecodingResult::I32(v) => {
            for (i, x) in v.into_iter().enumerate() {
                out.push(Label::try_from(x).map_err(|_| negative(x as i64, i))?);
            }
        }
        DecodingResult::I64(v) => {
            for (i, x) in v.into_iter().enumerate() {
                if x < 0 {
                    return Err(negative(x, i));
                }
                out.push(Label::try_from(x).map_err(|_| ImageError::LabelTooLarge {
                    path: path.to_path_buf(),
                    value: x as u64,
                    index: base + i,
                })?);
            }
        }
        DecodingResult::F16(_) => {
            return Err(ImageError::FloatPixels { path: path.to_path_buf(), found: "f16".into() });
        }
        DecodingResult::F32(_) => {
            return Err(ImageError::FloatPixels { path: path.to_path_buf(), found: "f32".into() });
        }
        DecodingResult::F64(_) => {
            return Err(ImageError::FloatPixels { path: path.to_path_buf(), found: "f64".into() });
        }
    }
    Ok(())
}

/// Reads a TIFF stack: one greyscale integer page per z slice (a single page is a 2D image).
/// Spacing from the metadata as described in the module documentation.
pub(crate) fn read_tiff(path: &Path) -> Result<RawLabels, ImageError> {
    let (file, _) = open_regular(path).map_err(|source| ImageError::Io { path: path.to_path_buf(), source })?;
    let mut decoder = Decoder::new(BufReader::new(file)).map_err(|e| tiff_err(path, e))?;
    let limit = max_voxels();
    let meta = read_metadata(&mut decoder);
    if let Some(&(what, count)) = meta.extra_dims.iter().find(|(_, n)| *n > 1) {
        return Err(ImageError::ExtraDimensions { path: path.to_path_buf(), what, count });
    }
    let (width, height) = decoder.dimensions().map_err(|e| tiff_err(path, e))?;
    let mut data: Vec<Label> = Vec::new();
    let mut pages = 0usize;
    loop {
        let dims = decoder.dimensions().map_err(|e| tiff_err(path, e))?;
        if dims != (width, height) {
            return Err(ImageError::InconsistentPages {
                path: path.to_path_buf(),
                page: pages,
                found: dims,
                expected: (width, height),
            });
        }
        match decoder.colortype().map_err(|e| tiff_err(path, e))? {
            ColorType::Gray(_) => {}
            other => {
                return Err(ImageError::UnsupportedPixelType {
                    path: path.to_path_buf(),
                    found: format!("{other:?} pixels"),
                });
            }
        }
        // The decoded size is known from the headers before decoding: a deflate bomb or a
        // stack beyond memory is refused here, not by an aborted allocation.
        let page_voxels = width as u64 * height as u64;
        let known_pages = meta.imagej_images.unwrap_or(0).max(pages + 1) as u64;
        let voxels = known_pages.saturating_mul(page_voxels);
        if voxels > limit {
            return Err(ImageError::TooLarge { path: path.to_path_buf(), voxels, limit });
        }
        data.try_reserve(page_voxels as usize)
            .map_err(|_| ImageError::OutOfMemory { path: path.to_path_buf(), voxels })?;
        let page = decoder.read_image().map_err(|e| tiff_err(path, e))?;
        append_page(path, page, &mut data)?;
        pages += 1;
        if !decoder.more_images() {
            break;
        }
        decoder.next_image().map_err(|e| tiff_err(path, e))?;
    }
    if let Some(declared) = meta.imagej_images
        && declared != pages
    {
        // ImageJ writes stacks over 4 GiB as one IFD followed by raw planes: not read here.
        return Err(ImageError::PageCountMismatch { path: path.to_path_buf(), declared, found: pages });
    }
    let shape = [pages, height as usize, width as usize];
    if shape.contains(&0) {
        return Err(ImageError::Empty { shape });
    }
    if data.len() != pages * height as usize * width as usize {
        return Err(ImageError::Truncated {
            path: path.to_path_buf(),
            expected: (pages * height as usize * width as usize) as u64,
            found: data.len() as u64,
        });
    }
    Ok(RawLabels { data, shape, spacing: meta.spacing })
}

/// The rational `n/d` closest to `x > 0` with the largest power-of-two denominator that keeps
/// `n` within `u32` (relative error ≤ 2⁻³¹ for x ≥ 1, ≤ 2⁻³¹/x… bounded by u32 range otherwise).
fn to_rational(x: f64) -> Rational {
    let mut d: u64 = 1 << 31;
    while d > 1 && x * d as f64 > u32::MAX as f64 {
        d >>= 1;
    }
    let n = (x * d as f64).round().clamp(1.0, u32::MAX as f64) as u32;
    Rational { n, d: d as u32 }
}

fn imagej_description(image: &LabelImage) -> String {
    let nz = image.shape[0];
    let mut s = format!("ImageJ=1.11a\nimages={nz}\n");
    if nz > 1 {
        s.push_str(&format!("slices={nz}\n"));
    }
    s.push_str(&format!("unit=micron\nspacing={}\nloop=false\n", image.spacing[0]));
    s
}

fn write_stack<C>(path: &Path, image: &LabelImage, pages: impl Fn(&[Label]) -> Vec<C::Inner>) -> Result<(), ImageError>
where
    C: colortype::ColorType,
    [C::Inner]: tiff::encoder::TiffValue,
{
    let werr =
        |e: tiff::TiffError| ImageError::Tiff { path: path.to_path_buf(), message: format!("writing failed: {e}") };
    let [nz, ny, nx] = image.shape;
    let (w, h) = (
        u32::try_from(nx).map_err(|_| ImageError::LabelsTooWideForFormat { max: 0, format: "TIFF width > u32" })?,
        u32::try_from(ny).map_err(|_| ImageError::LabelsTooWideForFormat { max: 0, format: "TIFF height > u32" })?,
    );
    let description = imagej_description(image);
    // The TIFF error of a failed page, carried through the io::Result of the atomic writer.
    let mut tiff_error = None;
    let written = write_atomically(path, |file| {
        let encode = || -> Result<(), tiff::TiffError> {
            let mut encoder = TiffEncoder::new(file)?;
            for z in 0..nz {
                let slice: Vec<Label> = (z * nx * ny..(z + 1) * nx * ny).map(|v| image.label(v)).collect();
                let mut page = encoder.new_image::<C>(w, h)?;
                if z == 0 {
                    page.encoder().write_tag(Tag::ImageDescription, description.as_str())?;
                }
                page.resolution_unit(ResolutionUnit::None);
                page.x_resolution(to_rational(1.0 / image.spacing[2]));
                page.y_resolution(to_rational(1.0 / image.spacing[1]));
                page.write_data(&pages(&slice))?;
            }
            Ok(())
        };
        encode().map_err(|e| {
            tiff_error = Some(e);
            std::io::Error::other("TIFF encoding failed")
        })
    });
    match (written, tiff_error) {
        (_, Some(e)) => Err(werr(e)),
        (Err(source), None) => Err(ImageError::Write { path: path.to_path_buf(), source }),
        (Ok(()), None) => Ok(()),
    }
}

/// Writes a stack of u16 pages (every label must be ≤ 65535) with ImageJ spacing metadata
/// (`spacing=sz`, X/YResolution = 1/sx, 1/sy pixels per unit).
pub(crate) fn write_tiff_u16(path: &Path, image: &LabelImage) -> Result<(), ImageError> {
    let max = image.labels.max();
    if max > u16::MAX as Label {
        return Err(ImageError::LabelsTooWideForFormat { max, format: "16-bit TIFF" });
    }
    write_stack::<colortype::Gray16>(path, image, |s| s.iter().map(|&l| l as u16).collect())
}

/// Writes a stack of u32 pages with ImageJ spacing metadata.
pub(crate) fn write_tiff_u32(path: &Path, image: &LabelImage) -> Result<(), ImageError> {
    write_stack::<colortype::Gray32>(path, image, |s| s.to_vec())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn imagej_and_ome_values() {
        let d = "ImageJ=1.53t\nimages=10\nslices=10\nunit=micron\nspacing=2.5\n";
        assert_eq!(imagej_value(d, "spacing"), Some("2.5"));
        assert_eq!(imagej_value(d, "frames"), None);
        let x = r#"<OME><Image><Pixels SizeC="1" PhysicalSizeX="0.25" PhysicalSizeY='0.5' PhysicalSizeZ="2"/></Image></OME>"#;
        assert_eq!(xml_attribute(x, "PhysicalSizeX"), Some("0.25"));
        assert_eq!(xml_attribute(x, "PhysicalSizeY"), Some("0.5"));
        assert_eq!(xml_attribute(x, "SizeC"), Some("1"));
        assert_eq!(xml_attribute(x, "SizeZ"), None);
    }

    #[test]
    fn rationals_are_accurate() {
        for x in [1.0 / 0.3, 4.0, 0.001, 1e6] {
            let r = to_rational(x);
            assert!(((r.n as f64 / r.d as f64) - x).abs() <= 1e-8 * x.max(1.0), "{x}");
        }
    }
}
