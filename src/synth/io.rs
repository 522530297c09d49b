//! File output and input of this module's images, through the [`crate::image`] readers and
//! writers (so spacing metadata is written and read one way across the crate): 16-bit membrane
//! stacks, label images, and membrane images to segment.

use super::{Image3, SynthError};
use crate::image::{self, LabelImage};
use std::path::Path;

fn image_error(e: image::ImageError) -> SynthError {
    SynthError::Io { message: e.to_string() }
}

/// Writes a 16-bit stack (`.tif`/`.tiff`: one u16 page per z slice with ImageJ spacing metadata;
/// `.npy`: `<u2`), shape and spacing kept.
pub fn write_u16_stack(path: &Path, stack: &Image3<u16>) -> Result<(), SynthError> {
    // The crate's writers take a LabelImage; the values are camera counts here.
    let as_labels = LabelImage {
        labels: image::LabelData::Narrow(stack.data.clone()),
        shape: stack.shape,
        spacing: stack.spacing,
        dims: if stack.shape[0] == 1 { 2 } else { 3 },
    };
    image::write_labels(path, &as_labels, true).map_err(image_error)
}

/// Writes a label image: u16 pages (`<u2`) when every label is ≤ 65535, u32 otherwise.
pub fn write_label_image(path: &Path, labels: &LabelImage) -> Result<(), SynthError> {
    let narrow = labels.labels.max() <= u16::MAX as u32;
    image::write_labels(path, labels, narrow).map_err(image_error)
}

/// Reads a membrane image to segment: a greyscale integer TIFF stack or `.npy` array (u8, u16,
/// u32; floating-point pixels are not supported by the crate's readers), spacing from the
/// metadata unless `spacing_override` `(sz, sy, sx)` is given.
pub fn read_membrane_stack(path: &Path, spacing_override: Option<[f64; 3]>) -> Result<Image3<u32>, SynthError> {
    let ext = path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).unwrap_or_default();
    let raw = match ext.as_str() {
        "tif" | "tiff" => image::tiff_io::read_tiff(path),
        "npy" => image::npy::read_npy(path),
        _ => Err(image::ImageError::UnsupportedExtension { path: path.to_path_buf() }),
    }
    .map_err(image_error)?;
    Image3::new(raw.data, raw.shape, spacing_override.unwrap_or(raw.spacing))
}
