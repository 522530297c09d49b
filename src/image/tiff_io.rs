//! Multipage TIFF stacks of integer labels: reading (u8/u16/u32 and signed greyscale pages, one
//! page per z slice) with voxel spacing and its unit from the metadata, and writing u16/u32
//! stacks with ImageJ spacing metadata.
//!
//! Spacing and unit, the first kind of metadata present wins:
//! - OME-XML `ImageDescription`, parsed as XML: `<Pixels PhysicalSizeX=… PhysicalSizeY=…
//!   PhysicalSizeZ=…>` with `PhysicalSize*Unit` (default µm, as in the OME schema; axes in
//!   different units are converted to the x axis's unit);
//! - ImageJ `ImageDescription` (`ImageJ=…` header): `spacing=` gives sz, and X/YResolution
//!   (pixels per `unit=`) give sx = 1/XResolution and sy = 1/YResolution, in `unit=` (`micron`,
//!   `\u00B5m`, `um` → µm; `pixel` means no unit);
//! - without either, X/YResolution are used only with `ResolutionUnit` = centimetre (converted to
//!   micrometres, sx = 10⁴/XResolution): inch or no unit is how ordinary image writers record a
//!   display resolution (72 dpi), not a voxel size;
//! - otherwise none: spacing 1 and no unit (the caller says "voxel" and warns).
//!
//! A voxel size that the metadata used gives and that is not a finite number > 0 (NaN, 0, −1,
//! inf, a zero denominator) is recorded with its tag's name ([`SpacingMetadata::invalid`]):
//! [`super::read_labels`] refuses it unless the spacing is overridden.
//!
//! A stack that declares several channels or time frames (ImageJ `channels=`/`frames=` > 1, OME
//! `SizeC`/`SizeT` > 1) is 4D or more and rejected.

use std::io::BufReader;
use std::path::Path;

use tiff::ColorType;
use tiff::decoder::{Decoder, DecodingResult, ifd::Value};
use tiff::encoder::{Rational, TiffEncoder, colortype};
use tiff::tags::{ResolutionUnit, Tag};

use super::{ImageError, LabelImage, RawHeader, RawLabels, SpacingMetadata};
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

/// Length units and their size in metres: the OME `UnitsLength` names and the spellings ImageJ
/// writes, so that the axes of one file can be brought to one unit.
const LENGTH_UNITS: [(&str, f64); 8] =
    [("m", 1.0), ("cm", 1e-2), ("mm", 1e-3), ("µm", 1e-6), ("nm", 1e-9), ("pm", 1e-12), ("Å", 1e-10), ("in", 0.0254)];

/// The unit a file names, normalised: `micron`, `um`, `μm` (Greek mu), ImageJ's escaped
/// `\u00B5m` → `µm`; `angstrom` → `Å`; `inch` → `in`. `pixel`, `pixels`, `voxel` or an empty name
/// mean "no physical unit" (`None`). Any other name is kept as written.
pub(crate) fn normalise_unit(unit: &str) -> Option<String> {
    let u = unit.trim().trim_matches('"');
    let lower = u.to_ascii_lowercase();
    Some(match lower.as_str() {
        "" | "pixel" | "pixels" | "voxel" | "voxels" => return None,
        "micron" | "microns" | "um" | "µm" | "μm" | "\\u00b5m" | "micrometer" | "micrometre" => "µm".into(),
        "nanometer" | "nanometre" => "nm".into(),
        "millimeter" | "millimetre" => "mm".into(),
        "angstrom" | "å" => "Å".into(),
        "inch" | "inches" => "in".into(),
        _ => u.to_string(),
    })
}

/// Size of `unit` in metres, when it is one of [`LENGTH_UNITS`].
fn metres(unit: &str) -> Option<f64> {
    LENGTH_UNITS.iter().find(|(n, _)| *n == unit).map(|(_, m)| *m)
}

fn positive(v: Option<f64>) -> Option<f64> {
    v.filter(|x| x.is_finite() && *x > 0.0)
}

/// A resolution tag's number as stored, invalid values included (a zero denominator gives NaN),
/// so that the caller can refuse them by name.
fn tag_number(value: Value) -> Option<f64> {
    match value {
        Value::Rational(n, d) => Some(n as f64 / d as f64),
        Value::SRational(n, d) => Some(n as f64 / d as f64),
        Value::Float(f) => Some(f as f64),
        Value::Double(f) => Some(f),
        Value::Unsigned(u) => Some(u as f64),
        Value::Signed(i) => Some(i as f64),
        _ => None,
    }
}

/// Metadata of the first page that determines spacing, its unit and dimensionality.
struct StackMetadata {
    /// `(sz, sy, sx)` where the metadata gives them, in `unit`.
    spacing: [Option<f64>; 3],
    /// The spacing's unit (normalised), when the metadata names one.
    unit: Option<String>,
    /// A voxel size given by the metadata that is not a finite number > 0: (tag, value).
    invalid: Option<(String, String)>,
    /// Number of channels × frames declared (> 1 means 4D or more).
    extra_dims: Vec<(&'static str, usize)>,
    /// ImageJ `images=`: the number of planes the file declares.
    imagej_images: Option<usize>,
}

/// The OME-XML `<Pixels>` element's voxel sizes, their unit and the channel and time counts, or
/// `None` when the description is no OME-XML. Parsed as XML (namespaces and entities handled by
/// `roxmltree`); each axis's `PhysicalSize*Unit` defaults to µm (the OME schema's default), and
/// axes in different units are brought to the x axis's unit.
fn ome_metadata(path: &Path, description: &str, meta: &mut StackMetadata) -> Result<bool, ImageError> {
    let trimmed = description.trim_start();
    if !trimmed.starts_with('<') {
        return Ok(false);
    }
    let doc = match roxmltree::Document::parse(trimmed) {
        Ok(doc) => doc,
        // Only a description that claims to be OME is an error; other text that starts with '<' is
        // not metadata this reader knows.
        Err(e) if description.contains("<OME") || description.contains("PhysicalSize") => {
            return Err(ImageError::Tiff {
                path: path.to_path_buf(),
                message: format!("the OME-XML ImageDescription is not well-formed XML ({e})"),
            });
        }
        Err(_) => return Ok(false),
    };
    let Some(pixels) = doc.descendants().find(|n| n.is_element() && n.tag_name().name() == "Pixels") else {
        return Ok(false);
    };
    let count = |name: &str| pixels.attribute(name).and_then(|v| v.trim().parse::<usize>().ok()).unwrap_or(1);
    meta.extra_dims.push(("channels (OME SizeC)", count("SizeC")));
    meta.extra_dims.push(("time points (OME SizeT)", count("SizeT")));
    let mut sizes: [Option<(f64, String)>; 3] = [None, None, None];
    for (axis, letter) in [(0, "Z"), (1, "Y"), (2, "X")] {
        let tag = format!("PhysicalSize{letter}");
        let Some(text) = pixels.attribute(tag.as_str()) else { continue };
        let value = text.trim().parse::<f64>().ok();
        if positive(value).is_none() {
            meta.invalid.get_or_insert((format!("OME {tag}"), text.to_string()));
            continue;
        }
        let unit = pixels.attribute(format!("{tag}Unit").as_str()).map_or(Some("µm".to_string()), normalise_unit);
        sizes[axis] = value.map(|v| (v, unit.unwrap_or_else(|| "voxel".into())));
    }
    let common = sizes[2].as_ref().or(sizes[1].as_ref()).or(sizes[0].as_ref()).map(|(_, u)| u.clone());
    for (axis, size) in sizes.into_iter().enumerate() {
        let Some((value, unit)) = size else { continue };
        let target = common.as_deref().unwrap_or(&unit);
        meta.spacing[axis] = Some(if unit == target {
            value
        } else {
            match (metres(&unit), metres(target)) {
                (Some(a), Some(b)) => value * a / b,
                _ => {
                    return Err(ImageError::Tiff {
                        path: path.to_path_buf(),
                        message: format!(
                            "the OME voxel sizes are in different units ({unit} and {target}) that cannot be converted; accepted units: m, cm, mm, µm, nm, pm, Å, in"
                        ),
                    });
                }
            }
        });
    }
    meta.unit = common.filter(|u| u != "voxel");
    Ok(true)
}

/// Reads the spacing, its unit and the declared dimensions (see the module documentation). A
/// voxel size the metadata gives that is not a finite number > 0 is recorded in
/// [`StackMetadata::invalid`] (an error unless the caller overrides the spacing).
fn read_metadata<R: std::io::Read + std::io::Seek>(
    path: &Path,
    decoder: &mut Decoder<R>,
) -> Result<StackMetadata, ImageError> {
    let description =
        decoder.find_tag(Tag::ImageDescription).ok().flatten().and_then(|v| v.into_string().ok()).unwrap_or_default();
    let x_res = decoder.find_tag(Tag::XResolution).ok().flatten().and_then(tag_number);
    let y_res = decoder.find_tag(Tag::YResolution).ok().flatten().and_then(tag_number);
    let resolution_unit = decoder.find_tag_unsigned::<u16>(Tag::ResolutionUnit).ok().flatten();
    let mut meta =
        StackMetadata { spacing: [None; 3], unit: None, invalid: None, extra_dims: Vec::new(), imagej_images: None };
    // A voxel size from a resolution (pixels per unit), `factor` converting the unit; an invalid
    // resolution is recorded under its tag's name.
    let from_resolution = |meta: &mut StackMetadata, res: Option<f64>, tag: &str, factor: f64| -> Option<f64> {
        let r = res?;
        let size = factor / r;
        if r.is_finite() && r > 0.0 && size.is_finite() && size > 0.0 {
            Some(size)
        } else {
            meta.invalid.get_or_insert((tag.to_string(), r.to_string()));
            None
        }
    };
    let count = |s: Option<&str>| s.and_then(|v| v.parse::<usize>().ok()).unwrap_or(1);
    if ome_metadata(path, &description, &mut meta)? {
    } else if description.starts_with("ImageJ") {
        if let Some(text) = imagej_value(&description, "spacing") {
            let value = text.parse::<f64>().ok();
            match positive(value) {
                Some(v) => meta.spacing[0] = Some(v),
                None => {
                    meta.invalid.get_or_insert(("ImageJ spacing=".into(), text.to_string()));
                }
            }
        }
        meta.spacing[1] = from_resolution(&mut meta, y_res, "YResolution", 1.0);
        meta.spacing[2] = from_resolution(&mut meta, x_res, "XResolution", 1.0);
        meta.unit = imagej_value(&description, "unit").and_then(normalise_unit);
        meta.extra_dims.push(("channels (ImageJ channels=)", count(imagej_value(&description, "channels"))));
        meta.extra_dims.push(("time frames (ImageJ frames=)", count(imagej_value(&description, "frames"))));
        meta.imagej_images = imagej_value(&description, "images").and_then(|v| v.parse().ok());
    } else if resolution_unit == Some(ResolutionUnit::Centimeter.to_u16()) {
        // Pixels per centimetre, converted to micrometres.
        meta.spacing[1] = from_resolution(&mut meta, y_res, "YResolution", 1e4);
        meta.spacing[2] = from_resolution(&mut meta, x_res, "XResolution", 1e4);
        if meta.spacing[1].is_some() || meta.spacing[2].is_some() {
            meta.unit = Some("µm".into());
        }
    }
    Ok(meta)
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
    let (mut decoder, meta) = open_stack(path)?;
    let limit = max_voxels();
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
    let (spacing, metadata) = meta.into_spacing();
    Ok(RawLabels { data, shape, spacing, metadata })
}

/// Opens a TIFF stack and reads its metadata, refusing a stack declared 4D or more.
fn open_stack(path: &Path) -> Result<(Decoder<BufReader<std::fs::File>>, StackMetadata), ImageError> {
    let (file, _) = open_regular(path).map_err(|source| ImageError::Io { path: path.to_path_buf(), source })?;
    let mut decoder = Decoder::new(BufReader::new(file)).map_err(|e| tiff_err(path, e))?;
    let meta = read_metadata(path, &mut decoder)?;
    if let Some(&(what, count)) = meta.extra_dims.iter().find(|(_, n)| *n > 1) {
        return Err(ImageError::ExtraDimensions { path: path.to_path_buf(), what, count });
    }
    Ok((decoder, meta))
}

impl StackMetadata {
    /// The spacing (1 where the metadata gives none) and what the metadata said about it.
    fn into_spacing(self) -> ([f64; 3], SpacingMetadata) {
        let metadata = SpacingMetadata { unit: self.unit, found: self.spacing.map(|s| s.is_some()), invalid: self.invalid };
        (self.spacing.map(|s| s.unwrap_or(1.0)), metadata)
    }
}

/// The shape and spacing metadata of a TIFF stack without decoding a pixel: the first page's
/// size and the number of pages (each page's directory is read, its strips are not), with the
/// same metadata rules as [`read_tiff`].
pub(crate) fn read_tiff_header(path: &Path) -> Result<RawHeader, ImageError> {
    let (mut decoder, meta) = open_stack(path)?;
    let (width, height) = decoder.dimensions().map_err(|e| tiff_err(path, e))?;
    let mut pages = 1usize;
    while decoder.more_images() {
        decoder.next_image().map_err(|e| tiff_err(path, e))?;
        pages += 1;
    }
    let shape = [pages, height as usize, width as usize];
    if shape.contains(&0) {
        return Err(ImageError::Empty { shape });
    }
    let (spacing, metadata) = meta.into_spacing();
    Ok(RawHeader { shape, spacing, metadata })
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

/// The ImageJ `unit=` spelling of a length unit: `micron` for µm, `pixel` for lengths in
/// voxels (or of no stated unit), other units as written, with non-ASCII characters escaped
/// `\uXXXX` as ImageJ does and control characters dropped.
pub(crate) fn imagej_unit(unit: &str) -> String {
    match normalise_unit(unit).as_deref() {
        Some("µm") => "micron".into(),
        None | Some(super::VOXEL_UNIT | super::UNSPECIFIED_UNIT) => "pixel".into(),
        Some(u) => u.chars().filter(|c| !c.is_control()).map(|c| if c.is_ascii() { c.to_string() } else { format!("\\u{:04X}", c as u32) }).collect(),
    }
}

fn imagej_description(image: &LabelImage, unit: &str) -> String {
    let nz = image.shape[0];
    let mut s = format!("ImageJ=1.11a\nimages={nz}\n");
    if nz > 1 {
        s.push_str(&format!("slices={nz}\n"));
    }
    s.push_str(&format!("unit={}\nspacing={}\nloop=false\n", imagej_unit(unit), image.spacing[0]));
    s
}

fn write_stack<C>(path: &Path, image: &LabelImage, unit: &str, pages: impl Fn(&[Label]) -> Vec<C::Inner>) -> Result<(), ImageError>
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
    let description = imagej_description(image, unit);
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
/// (`spacing=sz`, X/YResolution = 1/sx, 1/sy pixels per unit, `unit=` from [`imagej_unit`]).
pub(crate) fn write_tiff_u16(path: &Path, image: &LabelImage, unit: &str) -> Result<(), ImageError> {
    let max = image.labels.max();
    if max > u16::MAX as Label {
        return Err(ImageError::LabelsTooWideForFormat { max, format: "16-bit TIFF" });
    }
    write_stack::<colortype::Gray16>(path, image, unit, |s| s.iter().map(|&l| l as u16).collect())
}

/// Writes a stack of u32 pages with ImageJ spacing metadata (as [`write_tiff_u16`]).
pub(crate) fn write_tiff_u32(path: &Path, image: &LabelImage, unit: &str) -> Result<(), ImageError> {
    write_stack::<colortype::Gray32>(path, image, unit, |s| s.to_vec())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn imagej_values_and_units() {
        let d = "ImageJ=1.53t\nimages=10\nslices=10\nunit=micron\nspacing=2.5\n";
        assert_eq!(imagej_value(d, "spacing"), Some("2.5"));
        assert_eq!(imagej_value(d, "frames"), None);
        for (written, unit) in [("micron", Some("µm")), ("\\u00B5m", Some("µm")), ("um", Some("µm")), ("nm", Some("nm")), ("pixel", None), ("furlong", Some("furlong"))] {
            assert_eq!(normalise_unit(written).as_deref(), unit, "{written}");
        }
        // what the writer puts in `unit=` reads back as the unit given
        for (given, back) in [("µm", Some("µm")), ("nm", Some("nm")), ("voxel", None), ("unspecified", None), ("mm", Some("mm"))] {
            assert_eq!(normalise_unit(&imagej_unit(given)).as_deref(), back, "{given}");
        }
        assert_eq!(imagej_unit("Å"), "\\u00C5");
    }

    #[test]
    fn rationals_are_accurate() {
        for x in [1.0 / 0.3, 4.0, 0.001, 1e6] {
            let r = to_rational(x);
            assert!(((r.n as f64 / r.d as f64) - x).abs() <= 1e-8 * x.max(1.0), "{x}");
        }
    }
}
