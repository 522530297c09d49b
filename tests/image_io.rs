//! Readers and writers of label images: round trips, metadata, and one clear error per bad input.

use std::io::Write;
use std::path::{Path, PathBuf};

use mechatlas::image::{ImageError, LabelImage, read_labels, write_labels};

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mechatlas-image-io-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// A 3D test image with labels spread over a range (independent of the code under test).
fn sample_image(shape: [usize; 3], spacing: [f64; 3], max_label: u32) -> LabelImage {
    let n: usize = shape.iter().product();
    let data = (0..n).map(|i| ((i as u64 * 2654435761) % (max_label as u64 + 1)) as u32).collect();
    LabelImage::new(data, shape, spacing).unwrap()
}

/// Writes a raw .npy file with the given header dictionary and payload.
fn write_raw_npy(path: &Path, dict: &str, payload: &[u8]) {
    let mut header = dict.to_string();
    let unpadded = 10 + header.len() + 1;
    header.push_str(&" ".repeat((64 - unpadded % 64) % 64));
    header.push('\n');
    let mut f = std::fs::File::create(path).unwrap();
    f.write_all(b"\x93NUMPY\x01\x00").unwrap();
    f.write_all(&(header.len() as u16).to_le_bytes()).unwrap();
    f.write_all(header.as_bytes()).unwrap();
    f.write_all(payload).unwrap();
}

#[test]
fn npy_round_trip_2d_and_3d() {
    for (shape, narrow, max) in [([4, 5, 6], false, 4_000_000_000u32), ([1, 7, 3], true, 65535), ([3, 2, 9], true, 9)] {
        let image = sample_image(shape, [1.0; 3], max);
        let path = tmp(&format!("rt-{}-{}.npy", shape[0], narrow));
        write_labels(&path, &image, narrow).unwrap();
        let back = read_labels(&path, None).unwrap();
        assert_eq!(back, image);
    }
}

#[test]
fn npy_dtypes_byte_orders_and_fortran_order() {
    // Logical array (2, 3) = [[0, 1, 2], [3, 4, 70000]] in C order.
    let c_values: [i64; 6] = [0, 1, 2, 3, 4, 70000];
    let expected: Vec<u32> = c_values.iter().map(|&v| v as u32).collect();
    let cases: Vec<(&str, Box<dyn Fn(i64) -> Vec<u8>>)> = vec![
        ("<u4", Box::new(|v| (v as u32).to_le_bytes().to_vec())),
        (">u4", Box::new(|v| (v as u32).to_be_bytes().to_vec())),
        ("<i4", Box::new(|v| (v as i32).to_le_bytes().to_vec())),
        (">i4", Box::new(|v| (v as i32).to_be_bytes().to_vec())),
        ("<i8", Box::new(|v| v.to_le_bytes().to_vec())),
        (">i8", Box::new(|v| v.to_be_bytes().to_vec())),
        ("<u8", Box::new(|v| (v as u64).to_le_bytes().to_vec())),
    ];
    for (descr, encode) in &cases {
        for fortran in [false, true] {
            let order: Vec<usize> = if fortran { vec![0, 3, 1, 4, 2, 5] } else { (0..6).collect() };
            let payload: Vec<u8> = order.iter().flat_map(|&i| encode(c_values[i])).collect();
            let path = tmp(&format!("dt-{}-{fortran}.npy", descr.replace(['<', '>'], "x")));
            let f = if fortran { "True" } else { "False" };
            write_raw_npy(&path, &format!("{{'descr': '{descr}', 'fortran_order': {f}, 'shape': (2, 3), }}"), &payload);
            let image = read_labels(&path, None).unwrap_or_else(|e| panic!("{descr} fortran={fortran}: {e}"));
            assert_eq!(image.shape(), [1, 2, 3]);
            assert_eq!(image.dims(), 2);
            assert_eq!(image.labels().to_vec(), expected, "{descr} fortran={fortran}");
        }
    }
    // u1 and u2 small types, 3D Fortran (2, 2, 2): element (i, j, k) = 4i + 2j + k stored i fastest.
    let mut payload = Vec::new();
    for k in 0..2u8 {
        for j in 0..2u8 {
            for i in 0..2u8 {
                payload.push(4 * i + 2 * j + k);
            }
        }
    }
    let path = tmp("u1-f.npy");
    write_raw_npy(&path, "{'descr': '|u1', 'fortran_order': True, 'shape': (2, 2, 2), }", &payload);
    let image = read_labels(&path, Some([2.0, 0.5, 0.5])).unwrap();
    assert_eq!(image.labels().to_vec(), (0..8).collect::<Vec<u32>>());
    assert_eq!(image.spacing(), [2.0, 0.5, 0.5]);
    assert_eq!(image.dims(), 3);
}

fn expect_err(path: &Path, spacing: Option<[f64; 3]>, check: impl Fn(&ImageError) -> bool) {
    match read_labels(path, spacing) {
        Ok(_) => panic!("{} was accepted", path.display()),
        Err(e) => {
            assert!(check(&e), "unexpected error for {}: {e:?}", path.display());
            assert!(!e.to_string().is_empty());
        }
    }
}

#[test]
fn npy_bad_inputs_give_one_clear_error_each() {
    let p = tmp("neg.npy");
    write_raw_npy(
        &p,
        "{'descr': '<i4', 'fortran_order': False, 'shape': (2, 2), }",
        &[1i32, 0, -3, 2].iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<_>>(),
    );
    expect_err(&p, None, |e| matches!(e, ImageError::NegativeLabel { value: -3, index: 2, .. }));

    // Past the first read chunk (65 536 elements), big-endian: the index is still the C index.
    let p = tmp("neg-far.npy");
    let values: Vec<i32> = (0..300 * 300).map(|v| if v == 70_123 { -9 } else { v % 3 }).collect();
    write_raw_npy(
        &p,
        "{'descr': '>i4', 'fortran_order': False, 'shape': (300, 300), }",
        &values.iter().flat_map(|v| v.to_be_bytes()).collect::<Vec<_>>(),
    );
    expect_err(&p, None, |e| matches!(e, ImageError::NegativeLabel { value: -9, index: 70_123, .. }));

    let p = tmp("float.npy");
    write_raw_npy(&p, "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 2), }", &[0u8; 16]);
    expect_err(&p, None, |e| matches!(e, ImageError::FloatPixels { .. }));

    let p = tmp("4d.npy");
    write_raw_npy(&p, "{'descr': '|u1', 'fortran_order': False, 'shape': (2, 1, 2, 2), }", &[0, 1, 0, 1, 0, 1, 0, 1]);
    expect_err(&p, None, |e| matches!(e, ImageError::WrongDimensionality { dims: 4, .. }));

    let p = tmp("1d.npy");
    write_raw_npy(&p, "{'descr': '|u1', 'fortran_order': False, 'shape': (4,), }", &[0, 1, 0, 1]);
    expect_err(&p, None, |e| matches!(e, ImageError::WrongDimensionality { dims: 1, .. }));

    let p = tmp("trunc.npy");
    write_raw_npy(&p, "{'descr': '<u2', 'fortran_order': False, 'shape': (30, 40), }", &[1u8; 100]);
    expect_err(&p, None, |e| matches!(e, ImageError::Truncated { expected: 2400, found: 100, .. }));

    // A corrupt huge shape must not allocate: it is caught as truncation.
    let p = tmp("huge.npy");
    write_raw_npy(&p, "{'descr': '<u4', 'fortran_order': False, 'shape': (100000, 100000, 100000), }", &[1u8; 16]);
    expect_err(&p, None, |e| matches!(e, ImageError::Truncated { .. }));

    let p = tmp("empty.npy");
    write_raw_npy(&p, "{'descr': '<u2', 'fortran_order': False, 'shape': (0, 4), }", &[]);
    expect_err(&p, None, |e| matches!(e, ImageError::Empty { .. }));

    let p = tmp("one.npy");
    write_raw_npy(&p, "{'descr': '<u2', 'fortran_order': False, 'shape': (2, 2), }", &[7, 0, 7, 0, 7, 0, 7, 0]);
    expect_err(&p, None, |e| matches!(e, ImageError::SingleLabel { label: 7 }));

    let p = tmp("wide.npy");
    write_raw_npy(
        &p,
        "{'descr': '<i8', 'fortran_order': False, 'shape': (1, 2), }",
        &[1i64 << 33, 0].iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<_>>(),
    );
    expect_err(&p, None, |e| matches!(e, ImageError::LabelTooLarge { value: 8589934592, index: 0, .. }));

    let p = tmp("bool.npy");
    write_raw_npy(&p, "{'descr': '|b1', 'fortran_order': False, 'shape': (1, 2), }", &[1, 0]);
    expect_err(&p, None, |e| matches!(e, ImageError::UnsupportedPixelType { .. }));

    let p = tmp("magic.npy");
    std::fs::write(&p, b"PK\x03\x04 not a numpy file at all").unwrap();
    expect_err(&p, None, |e| matches!(e, ImageError::Npy { .. }));

    let p = tmp("short.npy");
    std::fs::write(&p, b"\x93NUM").unwrap();
    expect_err(&p, None, |e| matches!(e, ImageError::Npy { .. }));

    expect_err(&tmp("does-not-exist.npy"), None, |e| matches!(e, ImageError::Io { .. }));
    expect_err(&tmp("labels.png"), None, |e| matches!(e, ImageError::UnsupportedExtension { .. }));

    let ok = tmp("ok.npy");
    write_labels(&ok, &sample_image([2, 3, 4], [1.0; 3], 5), false).unwrap();
    for bad in [[0.0, 1.0, 1.0], [1.0, -2.0, 1.0], [1.0, 1.0, f64::NAN], [f64::INFINITY, 1.0, 1.0]] {
        expect_err(&ok, Some(bad), |e| matches!(e, ImageError::InvalidSpacing { .. }));
    }
}

#[test]
fn tiff_round_trip_with_anisotropic_spacing() {
    let spacing = [2.5, 0.3, 0.7];
    for (narrow, max, shape) in [(true, 65535u32, [5, 6, 7]), (false, u32::MAX, [3, 4, 9]), (true, 3, [1, 8, 5])] {
        let image = sample_image(shape, spacing, max);
        let path = tmp(&format!("rt-{narrow}-{}.tif", shape[0]));
        write_labels(&path, &image, narrow).unwrap();
        let back = read_labels(&path, None).unwrap();
        assert_eq!(back.labels().to_vec(), image.labels().to_vec());
        assert_eq!(back.shape(), image.shape());
        assert_eq!(back.dims(), image.dims());
        for a in 0..3 {
            if a == 0 && shape[0] == 1 {
                continue;
            }
            assert!((back.spacing()[a] - spacing[a]).abs() < 1e-7 * spacing[a], "axis {a}: {:?}", back.spacing());
        }
        let overridden = read_labels(&path, Some([1.0, 2.0, 3.0])).unwrap();
        assert_eq!(overridden.spacing(), [1.0, 2.0, 3.0]);
    }
    // u16 cannot hold a label above 65535.
    let wide = sample_image([2, 2, 2], [1.0; 3], 70000);
    let err = write_labels(&tmp("wide.tif"), &LabelImage::new(vec![0, 1, 2, 3, 4, 5, 6, 70000], wide.shape(), wide.spacing()).unwrap(), true);
    assert!(matches!(err, Err(ImageError::LabelsTooWideForFormat { max: 70000, .. })));
}

/// Writes pages with the tiff crate directly, to build inputs our writer never produces.
fn write_pages<C: tiff::encoder::colortype::ColorType>(
    path: &Path,
    pages: &[Vec<C::Inner>],
    w: u32,
    h: u32,
    description: Option<&str>,
) where
    [C::Inner]: tiff::encoder::TiffValue,
{
    let file = std::fs::File::create(path).unwrap();
    let mut enc = tiff::encoder::TiffEncoder::new(file).unwrap();
    for (z, page) in pages.iter().enumerate() {
        let mut img = enc.new_image::<C>(w, h).unwrap();
        if let (0, Some(d)) = (z, description) {
            img.encoder().write_tag(tiff::tags::Tag::ImageDescription, d).unwrap();
        }
        img.write_data(page).unwrap();
    }
}

#[test]
fn tiff_metadata_and_bad_inputs() {
    use tiff::encoder::colortype::{Gray8, Gray32Float, RGB8};
    let page = |v: u8| vec![0u8, v, v, 0, 0, v];
    // OME-XML physical sizes.
    let p = tmp("ome.tif");
    let ome = r#"<?xml version="1.0"?><OME><Image ID="Image:0"><Pixels DimensionOrder="XYZCT" SizeX="3" SizeY="2" SizeZ="2" SizeC="1" SizeT="1" PhysicalSizeX="0.125" PhysicalSizeY="0.25" PhysicalSizeZ="1.5" Type="uint8"/></Image></OME>"#;
    write_pages::<Gray8>(&p, &[page(1), page(2)], 3, 2, Some(ome));
    let image = read_labels(&p, None).unwrap();
    assert_eq!(image.shape(), [2, 2, 3]);
    assert_eq!(image.spacing(), [1.5, 0.25, 0.125]);
    assert_eq!(image.labels().to_vec()[..6], [0, 1, 1, 0, 0, 1]);

    // No metadata: spacing 1.
    let p = tmp("plain.tif");
    write_pages::<Gray8>(&p, &[page(1)], 3, 2, None);
    let image = read_labels(&p, None).unwrap();
    assert_eq!((image.dims(), image.spacing()), (2, [1.0; 3]));

    // ImageJ hyperstack with two channels: 4D.
    let p = tmp("channels.tif");
    write_pages::<Gray8>(&p, &[page(1), page(2)], 3, 2, Some("ImageJ=1.53t\nimages=2\nchannels=2\nhyperstack=true\n"));
    expect_err(&p, None, |e| matches!(e, ImageError::ExtraDimensions { count: 2, .. }));

    // ImageJ says 5 planes, the file holds 2 pages (ImageJ's raw layout of huge stacks).
    let p = tmp("raw-layout.tif");
    write_pages::<Gray8>(&p, &[page(1), page(2)], 3, 2, Some("ImageJ=1.53t\nimages=5\nslices=5\n"));
    expect_err(&p, None, |e| matches!(e, ImageError::PageCountMismatch { declared: 5, found: 2, .. }));

    let p = tmp("float.tif");
    write_pages::<Gray32Float>(&p, &[vec![0.0f32, 1.0, 2.0, 0.0, 1.0, 2.0]], 3, 2, None);
    expect_err(&p, None, |e| matches!(e, ImageError::FloatPixels { .. }));

    let p = tmp("rgb.tif");
    write_pages::<RGB8>(&p, &[vec![0u8; 18]], 3, 2, None);
    expect_err(&p, None, |e| matches!(e, ImageError::UnsupportedPixelType { .. }));

    let p = tmp("single.tif");
    write_pages::<Gray8>(&p, &[vec![4u8; 6]], 3, 2, None);
    expect_err(&p, None, |e| matches!(e, ImageError::SingleLabel { label: 4 }));

    // Truncated: cut a valid stack in the middle of its pixel data.
    let full = tmp("full.tif");
    write_labels(&full, &sample_image([4, 16, 16], [1.0; 3], 1000), false).unwrap();
    let bytes = std::fs::read(&full).unwrap();
    let p = tmp("truncated.tif");
    std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
    expect_err(&p, None, |e| {
        matches!(e, ImageError::Tiff { .. } | ImageError::Io { .. } | ImageError::Truncated { .. })
    });

    let p = tmp("garbage.tif");
    std::fs::write(&p, b"this is not a tiff").unwrap();
    expect_err(&p, None, |e| matches!(e, ImageError::Tiff { .. }));
}

#[test]
fn constructor_validates() {
    assert!(matches!(LabelImage::new(vec![], [0, 2, 2], [1.0; 3]), Err(ImageError::Empty { .. })));
    assert!(matches!(LabelImage::new(vec![1, 2, 3], [1, 2, 2], [1.0; 3]), Err(ImageError::ShapeMismatch { .. })));
    assert!(matches!(
        LabelImage::new(vec![1, 1, 1, 1], [1, 2, 2], [1.0; 3]),
        Err(ImageError::SingleLabel { label: 1 })
    ));
    assert!(matches!(
        LabelImage::new(vec![1, 2, 1, 1], [1, 2, 2], [1.0, 0.0, 1.0]),
        Err(ImageError::InvalidSpacing { .. })
    ));
    let ok = LabelImage::new(vec![1, 2, 1, u32::MAX], [1, 2, 2], [1.0; 3]).unwrap();
    assert_eq!(ok.dims(), 2);
    assert_eq!(ok.label_counts(), vec![(1, 2), (2, 1), (u32::MAX, 1)]);
}

/// What a test writes into the first page's resolution tags.
enum Resolution {
    Rational(u32, u32),
    Signed(i32, i32),
    Double(f64),
}

/// Two 3×2 u8 pages (labels 0 and 1) with an ImageDescription and X/YResolution as given.
fn write_with_metadata(path: &Path, description: Option<&str>, resolution: Option<(Resolution, Resolution)>, cm: bool) {
    use tiff::encoder::{Rational, SRational, colortype::Gray8};
    use tiff::tags::{ResolutionUnit, Tag};
    let file = std::fs::File::create(path).unwrap();
    let mut enc = tiff::encoder::TiffEncoder::new(file).unwrap();
    for z in 0..2 {
        let mut img = enc.new_image::<Gray8>(3, 2).unwrap();
        if z == 0 {
            if let Some(d) = description {
                img.encoder().write_tag(Tag::ImageDescription, d).unwrap();
            }
            if cm {
                img.resolution_unit(ResolutionUnit::Centimeter);
            }
            if let Some((x, y)) = &resolution {
                for (tag, r) in [(Tag::XResolution, x), (Tag::YResolution, y)] {
                    match *r {
                        Resolution::Rational(n, d) => img.encoder().write_tag(tag, Rational { n, d }).unwrap(),
                        Resolution::Signed(n, d) => img.encoder().write_tag(tag, SRational { n, d }).unwrap(),
                        Resolution::Double(v) => img.encoder().write_tag(tag, v).unwrap(),
                    }
                }
            }
        }
        img.write_data(&[0u8, 1, 1, 0, 0, 1]).unwrap();
    }
}

/// The unit of the spacing is read from ImageJ `unit=` and OME `PhysicalSize*Unit` (parsed as
/// XML, namespace prefixes and mixed units included) and normalised; a file without voxel size
/// gets spacing 1, the unit "voxel" and a warning; an override without a unit is "unspecified".
#[test]
fn spacing_units_from_imagej_and_ome() {
    use mechatlas::image::read_labels_with_unit;
    let p = tmp("imagej-nm.tif");
    let ij = "ImageJ=1.53t\nimages=2\nslices=2\nunit=nm\nspacing=40\nloop=false\n";
    write_with_metadata(&p, Some(ij), Some((Resolution::Rational(1, 10), Resolution::Rational(1, 20))), false);
    let f = read_labels_with_unit(&p, None, None).unwrap();
    assert_eq!((f.image.spacing(), f.unit.as_str(), f.warnings.len()), ([40.0, 20.0, 10.0], "nm", 0));
    let p = tmp("imagej-micro.tif");
    write_with_metadata(&p, Some("ImageJ=1.53t\nimages=2\nslices=2\nunit=\\u00B5m\nspacing=2\n"), Some((Resolution::Rational(4, 1), Resolution::Rational(4, 1))), false);
    let f = read_labels_with_unit(&p, None, None).unwrap();
    assert_eq!((f.image.spacing(), f.unit.as_str()), ([2.0, 0.25, 0.25], "µm"));
    // An explicit unit names the unit of the metadata's (or the override's) numbers.
    assert_eq!(read_labels_with_unit(&p, None, Some("mm")).unwrap().unit, "mm");

    // OME with a namespace prefix, x and y in nm, z in µm (a character reference: TIFF ASCII
    // tags are 7-bit): z is converted to nm.
    let p = tmp("ome-nm.tif");
    let ome = r#"<?xml version="1.0" encoding="UTF-8"?><ome:OME xmlns:ome="http://www.openmicroscopy.org/Schemas/OME/2016-06"><ome:Image ID="Image:0"><ome:Pixels ID="Pixels:0" DimensionOrder="XYZCT" Type="uint8" SizeX="3" SizeY="2" SizeZ="2" SizeC="1" SizeT="1" PhysicalSizeX="50" PhysicalSizeXUnit="nm" PhysicalSizeY="100" PhysicalSizeYUnit="nm" PhysicalSizeZ="0.5" PhysicalSizeZUnit="&#181;m"/></ome:Image></ome:OME>"#;
    write_with_metadata(&p, Some(ome), None, false);
    let f = read_labels_with_unit(&p, None, None).unwrap();
    assert_eq!(f.unit, "nm");
    assert!(f.image.spacing().iter().zip([500.0, 100.0, 50.0]).all(|(a, b)| (a - b).abs() < 1e-9 * b), "{:?}", f.image.spacing());
    assert!(f.warnings.is_empty(), "{:?}", f.warnings);
    // OME sizes without a unit attribute are in µm (the schema's default); a missing z is 1
    // with a warning naming the axis.
    let p = tmp("ome-default.tif");
    write_with_metadata(&p, Some(r#"<OME><Image><Pixels SizeC="1" PhysicalSizeX="0.2" PhysicalSizeY="0.2"/></Image></OME>"#), None, false);
    let f = read_labels_with_unit(&p, None, None).unwrap();
    assert_eq!((f.image.spacing(), f.unit.as_str()), ([1.0, 0.2, 0.2], "µm"));
    assert!(f.warnings.iter().any(|w| w.message.contains("along z")), "{:?}", f.warnings);
    // Not well-formed OME-XML: an error, not a silent spacing 1.
    let p = tmp("ome-broken.tif");
    write_with_metadata(&p, Some(r#"<OME><Image><Pixels PhysicalSizeX="0.2"></Image></OME>"#), None, false);
    expect_err(&p, None, |e| matches!(e, ImageError::Tiff { message, .. } if message.contains("OME-XML")));

    // Centimetre resolution without ImageJ or OME: micrometres.
    let p = tmp("cm.tif");
    write_with_metadata(&p, None, Some((Resolution::Rational(20_000, 1), Resolution::Rational(10_000, 1))), true);
    let f = read_labels_with_unit(&p, None, None).unwrap();
    assert_eq!((f.image.spacing(), f.unit.as_str()), ([1.0, 1.0, 0.5], "µm"));

    // No voxel size: spacing 1, unit "voxel", a warning; the same for .npy.
    let p = tmp("bare.tif");
    write_with_metadata(&p, None, None, false);
    let f = read_labels_with_unit(&p, None, None).unwrap();
    assert_eq!((f.image.spacing(), f.unit.as_str()), ([1.0; 3], "voxel"));
    assert!(f.warnings.iter().any(|w| w.message.contains("no voxel size")), "{:?}", f.warnings);
    let p = tmp("bare.npy");
    write_labels(&p, &sample_image([2, 3, 4], [1.0; 3], 3), false).unwrap();
    let f = read_labels_with_unit(&p, None, None).unwrap();
    assert_eq!(f.unit, "voxel");
    assert!(f.warnings.iter().any(|w| w.message.contains("no voxel size")), "{:?}", f.warnings);
    let f = read_labels_with_unit(&p, Some([2.0, 1.0, 1.0]), None).unwrap();
    assert_eq!((f.image.spacing(), f.unit.as_str()), ([2.0, 1.0, 1.0], "unspecified"));
    assert!(f.warnings.iter().any(|w| w.message.contains("--unit")), "{:?}", f.warnings);
}

/// A voxel size in the metadata that is NaN, 0, negative or infinite is an error naming the tag
/// (not a silent spacing 1); `--spacing` overrides it.
#[test]
fn invalid_metadata_spacing_is_an_error_naming_the_tag() {
    let ij = "ImageJ=1.53t\nimages=2\nslices=2\nunit=micron\nspacing=1\n";
    let good = || Resolution::Rational(1, 1);
    let cases: Vec<(&str, String, Option<(Resolution, Resolution)>, &str)> = vec![
        ("x-zero", ij.into(), Some((Resolution::Rational(0, 1), good())), "XResolution"),
        ("x-nan", ij.into(), Some((Resolution::Rational(1, 0), good())), "XResolution"),
        ("y-negative", ij.into(), Some((good(), Resolution::Signed(-1, 1))), "YResolution"),
        ("x-inf", ij.into(), Some((Resolution::Double(f64::INFINITY), good())), "XResolution"),
        ("z-nan", ij.replace("spacing=1", "spacing=NaN"), Some((good(), good())), "ImageJ spacing="),
        ("z-zero", ij.replace("spacing=1", "spacing=0"), Some((good(), good())), "ImageJ spacing="),
        ("z-negative", ij.replace("spacing=1", "spacing=-1"), Some((good(), good())), "ImageJ spacing="),
        ("z-inf", ij.replace("spacing=1", "spacing=inf"), Some((good(), good())), "ImageJ spacing="),
        ("ome-negative", r#"<OME><Image><Pixels PhysicalSizeX="-1" PhysicalSizeY="1" PhysicalSizeZ="1"/></Image></OME>"#.into(), None, "OME PhysicalSizeX"),
        ("ome-nan", r#"<OME><Image><Pixels PhysicalSizeX="1" PhysicalSizeY="1" PhysicalSizeZ="NaN"/></Image></OME>"#.into(), None, "OME PhysicalSizeZ"),
    ];
    for (name, description, resolution, tag) in cases {
        let p = tmp(&format!("invalid-{name}.tif"));
        write_with_metadata(&p, Some(&description), resolution, false);
        match read_labels(&p, None) {
            Err(e @ ImageError::InvalidSpacingMetadata { .. }) => {
                let message = e.to_string();
                assert!(message.contains(tag) && message.contains("--spacing"), "{name}: {message}");
            }
            other => panic!("{name}: {other:?}"),
        }
        let image = read_labels(&p, Some([1.0, 2.0, 3.0])).unwrap_or_else(|e| panic!("{name} overridden: {e}"));
        assert_eq!(image.spacing(), [1.0, 2.0, 3.0]);
        // the membrane reader of `segment` gives the same error (it used to take spacing 1)
        let e = mechatlas::synth::read_membrane_file(&p, None).unwrap_err().to_string();
        assert!(e.contains(tag) && e.contains("--spacing"), "{name} as a membrane image: {e}");
        let membrane = mechatlas::synth::read_membrane_file(&p, Some([1.0, 2.0, 3.0])).unwrap_or_else(|e| panic!("{name} overridden: {e}"));
        assert_eq!(membrane.image.spacing, [1.0, 2.0, 3.0]);
    }
}

/// The TIFF writer writes the unit it is given (it wrote `micron` whatever the unit), and the
/// reader reads it back: µm, nm and mm as themselves, lengths in voxels as no unit.
#[test]
fn tiff_labels_carry_the_unit_they_are_written_with() {
    use mechatlas::image::{read_labels_with_unit, write_labels_with_unit};
    let image = sample_image([3, 4, 5], [0.4, 0.2, 0.1], 7);
    for (unit, back) in [("µm", "µm"), ("nm", "nm"), ("mm", "mm"), ("voxel", "voxel")] {
        let p = tmp(&format!("unit-{unit}.tif"));
        write_labels_with_unit(&p, &image, true, unit).unwrap();
        let file = read_labels_with_unit(&p, None, None).unwrap();
        assert_eq!(file.unit, back, "{unit}");
        assert_eq!(file.image.spacing(), image.spacing(), "{unit}");
        // and segment's reader sees the same unit (None: no physical unit)
        let membrane = mechatlas::synth::read_membrane_file(&p, None).unwrap();
        assert_eq!(membrane.unit.as_deref(), (unit != "voxel").then_some(back), "{unit}");
    }
}

/// `read_header` reports what `read_labels_with_unit` would, without the pixels: shape, spacing
/// and unit of TIFF stacks (anisotropic, 2D, overridden) and `.npy` files, and the same errors.
#[test]
fn headers_agree_with_the_full_readers() {
    use mechatlas::image::{read_header, read_labels_with_unit};
    let cases = [("h3.tif", [5, 6, 7], [2.5, 0.3, 0.7]), ("h2.tif", [1, 8, 5], [1.0, 0.5, 0.5]), ("h3.npy", [4, 3, 9], [1.0; 3])];
    for (name, shape, spacing) in cases {
        let path = tmp(name);
        write_labels(&path, &sample_image(shape, spacing, 9), true).unwrap();
        for (over, unit) in [(None, None), (Some([1.0, 2.0, 3.0]), Some("nm"))] {
            let full = read_labels_with_unit(&path, over, unit).unwrap();
            let head = read_header(&path, over, unit).unwrap();
            assert_eq!(head.shape, full.image.shape(), "{name}");
            assert_eq!(head.spacing, full.image.spacing(), "{name}");
            assert_eq!(head.unit, full.unit, "{name}");
            assert_eq!(head.voxels(), shape.iter().product::<usize>() as u64);
        }
    }
    // A .npy whose data is shorter than its header says, and a file that is no TIFF.
    let cut = tmp("hcut.npy");
    let bytes = std::fs::read(tmp("h3.npy")).unwrap();
    std::fs::write(&cut, &bytes[..bytes.len() - 10]).unwrap();
    assert!(matches!(read_header(&cut, None, None), Err(ImageError::Truncated { .. })));
    let junk = tmp("hjunk.tif");
    std::fs::write(&junk, b"II*\0garbage").unwrap();
    let (h, f) = (read_header(&junk, None, None).unwrap_err().to_string(), read_labels(&junk, None).unwrap_err().to_string());
    assert!(h.contains("hjunk.tif") && h == f, "{h} / {f}");
}
