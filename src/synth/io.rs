//! File output and input of this module's images, through the [`crate::image`] readers and
//! writers (so spacing metadata is written and read one way across the crate): 16-bit membrane
//! stacks, label images, and membrane images to segment.

use super::{Image3, SynthError};
use crate::image::{self, LabelImage};
use std::path::Path;

fn image_error(e: image::ImageError) -> SynthError {
    SynthError::Io { message: e.to_string() }
}

/// Writes a 16-bit stack with its spacing in µm ([`write_u16_stack_with_unit`]).
pub fn write_u16_stack(path: &Path, stack: &Image3<u16>) -> Result<(), SynthError> {
    write_u16_stack_with_unit(path, stack, "µm")
}

/// Writes a 16-bit stack (`.tif`/`.tiff`: one u16 page per z slice with ImageJ spacing metadata
/// in `unit`; `.npy`: `<u2`), shape and spacing kept.
pub fn write_u16_stack_with_unit(path: &Path, stack: &Image3<u16>, unit: &str) -> Result<(), SynthError> {
    // The crate's writers take a LabelImage; the values are camera counts here.
    let as_labels = LabelImage {
        labels: image::LabelData::Narrow(stack.data.clone()),
        shape: stack.shape,
        spacing: stack.spacing,
        dims: if stack.shape[0] == 1 { 2 } else { 3 },
    };
    image::write_labels_with_unit(path, &as_labels, true, unit).map_err(image_error)
}

/// Writes a label image with its spacing in µm ([`write_label_image_with_unit`]).
pub fn write_label_image(path: &Path, labels: &LabelImage) -> Result<(), SynthError> {
    write_label_image_with_unit(path, labels, "µm")
}

/// Writes a label image: u16 pages (`<u2`) when every label is ≤ 65535, u32 otherwise, the
/// spacing in `unit`.
pub fn write_label_image_with_unit(path: &Path, labels: &LabelImage, unit: &str) -> Result<(), SynthError> {
    let narrow = labels.labels.max() <= u16::MAX as u32;
    image::write_labels_with_unit(path, labels, narrow, unit).map_err(image_error)
}

/// A membrane image read from a file, with the unit of its spacing.
#[derive(Debug, Clone)]
pub struct MembraneFile {
    /// The image.
    pub image: Image3<u32>,
    /// The spacing's unit as the metadata names it (normalised, e.g. `µm`); `None` when it
    /// names none.
    pub unit: Option<String>,
}

/// Reads a membrane image to segment ([`read_membrane_file`] without the unit).
pub fn read_membrane_stack(path: &Path, spacing_override: Option<[f64; 3]>) -> Result<Image3<u32>, SynthError> {
    read_membrane_file(path, spacing_override).map(|f| f.image)
}

/// Reads a membrane image to segment: a greyscale integer TIFF stack or `.npy` array (u8, u16,
/// u32; floating-point pixels are not supported by the crate's readers), spacing from the
/// metadata unless `spacing_override` `(sz, sy, sx)` is given. A voxel size in the metadata
/// that is not a finite number > 0 is the label reader's error
/// ([`image::ImageError::InvalidSpacingMetadata`]) unless overridden.
pub fn read_membrane_file(path: &Path, spacing_override: Option<[f64; 3]>) -> Result<MembraneFile, SynthError> {
    let ext = path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).unwrap_or_default();
    let raw = match ext.as_str() {
        "tif" | "tiff" => image::tiff_io::read_tiff(path),
        "npy" => image::npy::read_npy(path),
        _ => Err(image::ImageError::UnsupportedExtension { path: path.to_path_buf() }),
    }
    .map_err(image_error)?;
    if spacing_override.is_none()
        && let Some((tag, value)) = raw.metadata.invalid.clone()
    {
        return Err(image_error(image::ImageError::InvalidSpacingMetadata { path: path.to_path_buf(), tag, value }));
    }
    let unit = raw.metadata.unit.clone();
    Ok(MembraneFile { image: Image3::new(raw.data, raw.shape, spacing_override.unwrap_or(raw.spacing))?, unit })
}
