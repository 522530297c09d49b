//! Pictures checked by their content: analytic scenes with known values, where the colour at a
//! known point, the silhouette's extent and the colour bar's ends follow from the scene and the
//! colour maps alone; and the `render` command end to end.

use mechatlas::mesh::builders::{Doublet, icosphere};
use mechatlas::core::Label;
use mechatlas::mesh::MultiMaterialMesh;
use mechatlas::render::colour::{BACKGROUND, NO_DATA, blend};
use mechatlas::render::{AtlasScene, ColourMap, Paint, Quantity, RenderError, RenderOptions, StressGlyph, View, render};
use std::process::Command;

/// Squares in planes z = const (two triangles each, both wound with the normal along +z).
fn squares(list: &[([f64; 2], f64, f64, [Label; 2])]) -> MultiMaterialMesh {
    let (mut v, mut t, mut m) = (Vec::new(), Vec::new(), Vec::new());
    for &([x, y], side, z, pair) in list {
        let b = v.len() as u32;
        v.extend([[x, y, z], [x + side, y, z], [x + side, y + side, z], [x, y + side, z]]);
        t.extend([[b, b + 1, b + 2], [b, b + 2, b + 3]]);
        m.extend([pair, pair]);
    }
    MultiMaterialMesh::new(v, t, m).unwrap()
}

fn options(quantity: Quantity, view: View) -> RenderOptions {
    RenderOptions { quantity, view, width: 600, height: 400 }
}

fn pixel_at(r: &mechatlas::render::Rendering, p: [f64; 3]) -> [u8; 3] {
    let q = r.camera.project(p);
    r.picture.get(q[0].floor() as u32, q[1].floor() as u32)
}

#[test]
fn tension_colours_are_the_map_at_the_tension_and_the_medium_is_glass() {
    // A: cells 1|2 at z = 0, tension 0.5 (low end); B: cells 2|3 at z = 1, tension 2 (high
    // end), over A's middle; M: medium|cell 1 at z = 2, tension 1.25, over A's lower-left
    // corner; U: cells 3|4 at z = 0.5, undetermined, right of A.
    let mesh = squares(&[
        ([0.0, 0.0], 4.0, 0.0, [1, 2]),
        ([1.5, 1.5], 1.0, 1.0, [2, 3]),
        ([-0.5, -0.5], 1.0, 2.0, [0, 1]),
        ([4.5, 0.0], 1.0, 0.5, [3, 4]),
    ]);
    let tensions = vec![Some(0.5), Some(0.5), Some(2.0), Some(2.0), Some(1.25), Some(1.25), None, None];
    let scene = AtlasScene { mesh: &mesh, tensions: Some(tensions), pressures: None, stress: None, length_unit: "µm".into() };
    let r = render(&scene, &options(Quantity::Tension, View::Z)).unwrap();
    let map = ColourMap::Viridis;
    assert_eq!((r.range.lo, r.range.hi), (0.5, 2.0));
    // Faces seen head-on keep their map colour exactly (headlight shading, cos = 1). Points
    // are triangle centroids, off the squares' diagonals.
    assert_eq!(pixel_at(&r, [2.0 + 1.0 / 6.0, 1.5 + 1.0 / 3.0, 1.0]), map.at(1.0), "B at tension 2");
    assert_eq!(pixel_at(&r, [3.5, 0.5, 0.0]), map.at(0.0), "A at tension 0.5");
    assert_eq!(pixel_at(&r, [4.8, 0.2, 0.5]), NO_DATA, "U undetermined");
    let Paint::Translucent { face, .. } = mechatlas::render::MEDIUM_GLASS else { panic!("the medium is glass") };
    let glass = blend(map.at(0.0), map.at(0.5), face);
    assert_eq!(pixel_at(&r, [0.2, 0.35, 2.0]), glass, "M over A: glass of tension 1.25 (mid-map) over A");
    let bg = blend(BACKGROUND, map.at(0.5), face);
    assert_eq!(pixel_at(&r, [-0.3, -0.1, 2.0]), bg, "M over nothing");
    assert_eq!(r.picture.get(2, 2), BACKGROUND);
    // The colour bar: high end on its top row, low end on its bottom row, "no data" swatch below.
    let mid = r.bar.x + r.bar.width / 2;
    assert_eq!(r.picture.get(mid, r.bar.y), map.at(1.0));
    assert_eq!(r.picture.get(mid, r.bar.y + r.bar.height - 1), map.at(0.0));
    let swatch = (r.bar.y + r.bar.height..r.picture.height).map(|y| r.picture.get(mid, y)).any(|c| c == NO_DATA);
    assert!(swatch, "undetermined values get a no-data swatch");
    // Same scene, same pixels.
    assert_eq!(render(&scene, &options(Quantity::Tension, View::Z)).unwrap().picture, r.picture);
}

/// Extent in pixels of the non-background run along a row or a column through `p`.
fn extent(r: &mechatlas::render::Rendering, p: [f64; 3], horizontal: bool) -> u32 {
    let q = r.camera.project(p);
    let (x, y) = (q[0] as u32, q[1] as u32);
    let lit: Vec<u32> = if horizontal {
        (r.plot.x..r.plot.x + r.plot.width).filter(|&i| r.picture.get(i, y) != BACKGROUND).collect()
    } else {
        (r.plot.y..r.plot.y + r.plot.height).filter(|&j| r.picture.get(x, j) != BACKGROUND).collect()
    };
    lit.last().map_or(0, |l| l - lit[0] + 1)
}

#[test]
fn silhouettes_have_the_doublets_extent() {
    // Two spheres of radius R = 1 with centres (±d, 0, 0) 2d = 1 apart: along z the silhouette
    // is 2(R + d) wide and 2R high through a sphere's centre, along x a disc of diameter 2R.
    let (radius, d) = (1.0, 0.5);
    let mesh = Doublet::symmetric(radius, d).mesh(96);
    let tensions = Some(mesh.materials().iter().map(|p| Some(if p[0] == 0 { 1.0 } else { 1.5 })).collect());
    let scene = AtlasScene { mesh: &mesh, tensions, pressures: None, stress: None, length_unit: "µm".into() };
    for (view, width, height) in [(View::Z, 2.0 * (radius + d), 2.0 * radius), (View::X, 2.0 * radius, 2.0 * radius)] {
        let r = render(&scene, &options(Quantity::Tension, view)).unwrap();
        let centre = [d, 0.0, 0.0];
        let (w, h) = (extent(&r, centre, true) as f64, extent(&r, centre, false) as f64);
        let s = r.camera.scale;
        assert!((w - width * s).abs() <= 2.0, "{view:?}: width {w} px, expected {}", width * s);
        assert!((h - height * s).abs() <= 2.0, "{view:?}: height {h} px, expected {}", height * s);
    }
}

#[test]
fn pressures_colour_the_cells() {
    let mesh = Doublet::symmetric(1.0, 0.5).mesh(96);
    let scene = AtlasScene { mesh: &mesh, tensions: None, pressures: Some(vec![(1, 1.0), (2, 3.0)]), stress: None, length_unit: "µm".into() };
    let r = render(&scene, &options(Quantity::Pressure, View::Z)).unwrap();
    // Seen from above, the top of each sphere (centres at x = ∓d) faces the camera.
    let close = |a: [u8; 3], b: [u8; 3]| (0..3).all(|k| (a[k] as i32 - b[k] as i32).abs() <= 4);
    let top1 = pixel_at(&r, [-0.5, 0.0, 1.0]);
    let top2 = pixel_at(&r, [0.5, 0.0, 1.0]);
    assert!(close(top1, ColourMap::Viridis.at(0.0)), "cell 1 (p = 1, low end): {top1:?}");
    assert!(close(top2, ColourMap::Viridis.at(1.0)), "cell 2 (p = 3, high end): {top2:?}");
    // A cell without a pressure is drawn as no data.
    let partial = AtlasScene { pressures: Some(vec![(2, 3.0)]), ..scene.clone() };
    let r = render(&partial, &options(Quantity::Pressure, View::Z)).unwrap();
    assert!(close(pixel_at(&r, [-0.5, 0.0, 1.0]), NO_DATA));
}

#[test]
fn stress_axes_are_drawn_in_the_colour_of_their_principal_stress() {
    let mesh = icosphere([0.0, 0.0, 0.0], 1.0, 3, 1);
    let glyph = StressGlyph { cell: 1, centre: [0.0; 3], principal: [-2.0, 0.5, 1.0], axes: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] };
    let scene = AtlasScene { mesh: &mesh, tensions: None, pressures: None, stress: Some(vec![glyph]), length_unit: "µm".into() };
    let r = render(&scene, &options(Quantity::Stress, View::Z)).unwrap();
    assert_eq!((r.range.lo, r.range.hi), (-2.0, 2.0), "symmetric about 0");
    let map = ColourMap::BlueWhiteRed;
    // Half-lengths 0.85 × radius × |σ_k| / 2 (radius ≈ 1): x reaches ≈ 0.85, y ≈ 0.21.
    assert_eq!(pixel_at(&r, [0.5, 0.0, 1.0]), map.at(0.0), "σ = −2 along x: the compressive end");
    assert_eq!(pixel_at(&r, [-0.5, 0.0, 1.0]), map.at(0.0));
    assert_eq!(pixel_at(&r, [0.0, 0.12, 1.0]), map.at(0.625), "σ = 0.5 along y");
    assert_ne!(pixel_at(&r, [0.0, 0.5, 1.0]), map.at(0.625), "the y axis is a quarter of the x axis");
}

#[test]
fn missing_results_and_bad_sizes_are_errors() {
    let mesh = icosphere([0.0; 3], 1.0, 1, 1);
    let scene = AtlasScene { mesh: &mesh, tensions: None, pressures: None, stress: None, length_unit: "µm".into() };
    for q in [Quantity::Tension, Quantity::Pressure, Quantity::Stress] {
        let e = render(&scene, &options(q, View::Iso)).unwrap_err();
        assert!(matches!(e, RenderError::MissingData { .. }), "{e}");
    }
    let bad = RenderOptions { width: 50, ..options(Quantity::Tension, View::Iso) };
    assert_eq!(render(&scene, &bad).unwrap_err(), RenderError::BadSize { width: 50, height: 400 });
}

#[test]
fn render_command_draws_the_demo_atlas() {
    let dir = std::env::temp_dir().join(format!("mechatlas-render-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let bin = env!("CARGO_BIN_EXE_mechatlas");
    let demo = Command::new(bin).args(["demo", "--quiet", "--out", dir.to_str().unwrap()]).output().unwrap();
    assert!(demo.status.success(), "{}", String::from_utf8_lossy(&demo.stderr));
    let size = |path: &std::path::Path| {
        let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
        let info = decoder.read_info().unwrap();
        (info.info().width, info.info().height)
    };
    assert_eq!(size(&dir.join("atlas.png")), (1200, 800), "demo writes atlas.png");
    let atlas = dir.join("atlas.vtp");
    for field in ["tension", "pressure", "stress"] {
        let out = dir.join(format!("{field}.png"));
        let run = Command::new(bin)
            .args(["render", atlas.to_str().unwrap(), "-o", out.to_str().unwrap(), "--field", field, "--view", "x", "--size", "400,300"])
            .output()
            .unwrap();
        assert!(run.status.success(), "{field}: {}", String::from_utf8_lossy(&run.stderr));
        assert_eq!(size(&out), (400, 300));
    }
    let bad = Command::new(bin).args(["render", atlas.to_str().unwrap(), "-o", dir.join("x.jpg").to_str().unwrap()]).output().unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains(".png"), "{}", String::from_utf8_lossy(&bad.stderr));
    std::fs::copy(&atlas, dir.join("bare.vtp")).unwrap();
    let no_stress = Command::new(bin)
        .args(["render", dir.join("bare.vtp").to_str().unwrap(), "-o", dir.join("s.png").to_str().unwrap(), "--field", "stress"])
        .output()
        .unwrap();
    let msg = String::from_utf8_lossy(&no_stress.stderr);
    assert!(!no_stress.status.success() && msg.contains("bare_stress.vtp") && msg.contains("--stress"), "{msg}");
    let _ = std::fs::remove_dir_all(&dir);
}
