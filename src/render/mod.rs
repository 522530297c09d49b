//! Pictures of an atlas without a GUI or GPU: an orthographic camera ([`camera`]), a software
//! rasteriser with a depth buffer and headlight shading ([`raster`]), colour maps ([`colour`]),
//! a colour bar with round ticks and its unit (`legend`) and PNG output ([`picture`]); and line
//! plots of values against the frame of a time series ([`plot`]).
//!
//! Three pictures of one atlas ([`Quantity`]):
//! - **tension**: every interface in the colour of its tension; cell–medium interfaces are
//!   translucent so that the cell–cell interfaces inside show;
//! - **pressure**: every cell in the colour of its pressure (a surface shows the pressure of the
//!   cell seen through it);
//! - **stress**: translucent cells with each cell's principal stress axes as segments through
//!   its centroid, each half-length proportional to `|σ_k|` (the largest reaching 85 % of the
//!   cell's radius) and coloured by `σ_k` on a diverging map centred on 0.
//!
//! Undetermined values are drawn in [`colour::NO_DATA`], with a swatch under the colour bar.
//! Output is deterministic: same scene and options, same pixels.

pub mod camera;
pub mod colour;
pub(crate) mod legend;
pub mod picture;
pub mod plot;
pub mod raster;

pub use camera::{Camera, Rect, View};
pub use raster::Paint;
pub use colour::{ColourMap, Rgb, ValueRange};
pub use picture::{Picture, PictureError};

use crate::atlas::{Atlas, PRINCIPAL_AXIS_PREFIX, PRINCIPAL_STRESSES, STRESS_LABEL, TENSION};
use crate::geometry::triangle_normal;
use crate::core::vector::{cross, dot, norm, normalize, sub};
use crate::core::Label;
use crate::mesh::MultiMaterialMesh;
use colour::{BACKGROUND, NEUTRAL_SURFACE, NO_DATA, TEXT};
use legend::ColourBar;
use raster::Canvas;

/// Which result a picture shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// Every interface in the colour of its tension.
    Tension,
    /// Every cell in the colour of its pressure.
    Pressure,
    /// Each cell's principal stress axes as coloured segments through its centroid.
    Stress,
}

impl Quantity {
    /// Parses `tension`, `pressure` or `stress`.
    pub fn from_name(name: &str) -> Option<Self> {
        Some(match name {
            "tension" => Quantity::Tension,
            "pressure" => Quantity::Pressure,
            "stress" => Quantity::Stress,
            _ => return None,
        })
    }
}

/// One cell's principal stresses (ascending) and unit axes, at its centroid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StressGlyph {
    /// The cell's label.
    pub cell: Label,
    /// The cell's centroid `(x, y, z)`, mesh coordinates.
    pub centre: [f64; 3],
    /// Principal stresses `σ_k`, ascending, units of the pressures.
    pub principal: [f64; 3],
    /// `axes[k]`: unit principal axis of `principal[k]`.
    pub axes: [[f64; 3]; 3],
}

/// What a picture is drawn from: the mesh and the results as plain per-triangle and per-cell data.
#[derive(Debug, Clone, PartialEq)]
pub struct AtlasScene<'a> {
    /// The atlas mesh.
    pub mesh: &'a MultiMaterialMesh,
    /// Tension of each triangle's interface, `None` where undetermined.
    pub tensions: Option<Vec<Option<f64>>>,
    /// Pressure of each cell whose pressure is determined.
    pub pressures: Option<Vec<(Label, f64)>>,
    /// Stress glyph of each cell whose stress is known.
    pub stress: Option<Vec<StressGlyph>>,
    /// Length unit of the coordinates, for the pressure and stress unit "tension / unit".
    pub length_unit: String,
}

/// Picture size and viewpoint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderOptions {
    /// Which result to draw. Default tension.
    pub quantity: Quantity,
    /// Viewpoint. Default [`View::Iso`].
    pub view: View,
    /// Picture width in pixels, within `MIN_SIZE[0]..=8192`. Default 1200.
    pub width: u32,
    /// Picture height in pixels, within `MIN_SIZE[1]..=8192`. Default 800.
    pub height: u32,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self { quantity: Quantity::Tension, view: View::Iso, width: 1200, height: 800 }
    }
}

/// A picture with where things went: the plot area, the colour bar and its value range, the
/// camera (so that a caller can find where a point of the scene is drawn).
#[derive(Debug, Clone)]
pub struct Rendering {
    /// The picture.
    pub picture: Picture,
    /// Where the scene is drawn, in pixels.
    pub plot: Rect,
    /// Where the colour bar is drawn, in pixels.
    pub bar: Rect,
    /// The colour map used.
    pub map: ColourMap,
    /// The value range the colour bar spans.
    pub range: ValueRange,
    /// The camera that maps scene points to pixels of `plot`.
    pub camera: Camera,
}

/// Errors of drawing an atlas.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RenderError {
    /// The requested picture is smaller than [`MIN_SIZE`] or larger than 8192 pixels on a side.
    #[error("picture size {width}×{height} is not accepted; width and height must be within {min_w}..=8192 and {min_h}..=8192 pixels", min_w = MIN_SIZE[0], min_h = MIN_SIZE[1])]
    BadSize {
        /// Requested width, pixels.
        width: u32,
        /// Requested height, pixels.
        height: u32,
    },
    /// The atlas lacks the field the requested quantity is drawn from.
    #[error("the atlas has no {what}, so its {quantity} cannot be drawn; write the atlas with `mechatlas infer … -o ATLAS.vtp`{hint}")]
    MissingData {
        /// The quantity asked for: `"tension"`, `"pressure"` or `"stress"`.
        quantity: &'static str,
        /// The field or file that is missing.
        what: String,
        /// The `infer` option that writes it, appended to the message (may be empty).
        hint: &'static str,
    },
    /// The atlas mesh has no triangle.
    #[error("the atlas mesh has no triangles; there is nothing to draw")]
    Empty,
    /// A field of the companion stress file is missing or has the wrong size or number of
    /// components.
    #[error("the stress file's field `{name}`: {problem}")]
    BadStressField {
        /// The field's name.
        name: String,
        /// What is wrong with it.
        problem: String,
    },
}

/// Smallest accepted picture, width × height.
pub const MIN_SIZE: [u32; 2] = [200, 150];
/// Cell–medium interfaces in the tension picture: glass, mostly clear where seen face-on.
pub const MEDIUM_GLASS: Paint = Paint::Translucent { face: 0.12, edge: 0.6 };
/// The cells behind the stress glyphs.
pub const CONTEXT_GLASS: Paint = Paint::Translucent { face: 0.08, edge: 0.5 };

impl<'a> AtlasScene<'a> {
    /// The scene of an atlas (fields named as in [`crate::atlas`]); results absent from the
    /// atlas are `None` here.
    pub fn from_atlas(atlas: &'a Atlas, length_unit: &str) -> Result<Self, RenderError> {
        let stress = match &atlas.stress {
            None => None,
            Some(s) => {
                let n = s.points.len();
                let field = |name: &str, components: usize| -> Result<&[f64], RenderError> {
                    let f = s.fields.iter().find(|f| f.name == name).ok_or_else(|| RenderError::BadStressField {
                        name: name.into(),
                        problem: "missing".into(),
                    })?;
                    if f.components != components || f.values.len() != n * components {
                        return Err(RenderError::BadStressField {
                            name: name.into(),
                            problem: format!("{} components × {} values for {n} points; expected {components} components", f.components, f.values.len()),
                        });
                    }
                    Ok(&f.values)
                };
                let labels = field(STRESS_LABEL, 1)?;
                let principal = field(PRINCIPAL_STRESSES, 3)?;
                let axes: Vec<&[f64]> =
                    (1..=3).map(|k| field(&format!("{PRINCIPAL_AXIS_PREFIX}{k}"), 3)).collect::<Result<_, _>>()?;
                let glyphs = (0..n)
                    .map(|i| StressGlyph {
                        cell: labels[i] as Label,
                        centre: s.points[i],
                        principal: [0, 1, 2].map(|k| principal[3 * i + k]),
                        axes: [0, 1, 2].map(|a| [0, 1, 2].map(|k| axes[a][3 * i + k])),
                    })
                    .collect();
                Some(glyphs)
            }
        };
        Ok(Self {
            mesh: &atlas.mesh.mesh,
            tensions: atlas.determined_values(TENSION),
            pressures: atlas.cell_pressures(),
            stress,
            length_unit: length_unit.to_string(),
        })
    }
}

/// Draws `scene` as `options` ask (see the module documentation).
pub fn render(scene: &AtlasScene<'_>, options: &RenderOptions) -> Result<Rendering, RenderError> {
    let (w, h) = (options.width, options.height);
    if !(MIN_SIZE[0]..=8192).contains(&w) || !(MIN_SIZE[1]..=8192).contains(&h) {
        return Err(RenderError::BadSize { width: w, height: h });
    }
    let mesh = scene.mesh;
    if mesh.num_triangles() == 0 {
        return Err(RenderError::Empty);
    }
    let unit_of_pressure = format!("tension / {}", scene.length_unit);
    let missing = |quantity, what: &str, hint| RenderError::MissingData { quantity, what: what.into(), hint };
    let (map, range, title, unit) = match options.quantity {
        Quantity::Tension => {
            let t = scene.tensions.as_ref().ok_or_else(|| missing("tension", "`tension` triangle field", ""))?;
            (ColourMap::Viridis, ValueRange::of(t.iter().flatten().copied()), "surface tension", "relative, mean 1".to_string())
        }
        Quantity::Pressure => {
            let p = scene.pressures.as_ref().ok_or_else(|| missing("pressure", "`pressure_a`/`pressure_b` triangle fields", " with a pressure method"))?;
            (ColourMap::Viridis, ValueRange::of(p.iter().map(|x| x.1)), "pressure", unit_of_pressure)
        }
        Quantity::Stress => {
            let s = scene.stress.as_ref().ok_or_else(|| missing("stress", "companion `<stem>_stress.vtp` file", " --stress"))?;
            (ColourMap::BlueWhiteRed, ValueRange::symmetric(s.iter().flat_map(|g| g.principal)), "principal stress", unit_of_pressure)
        }
    };
    let range = range.unwrap_or(ValueRange { lo: 0.0, hi: 1.0 });

    let zoom = ((h as f64 / 400.0).round() as u32).max(1);
    let mut colour_bar = ColourBar { map, range, title: title.into(), unit, no_data: false };
    let margin = 12 * zoom;
    let bar_width = (w / 48).max(12);
    let title_width = picture::text_width(&colour_bar.title, zoom).max(picture::text_width(&format!("({})", colour_bar.unit), zoom));
    let legend_width = (bar_width as i64 + colour_bar.label_width(zoom)).max(title_width) as u32 + 2 * margin;
    let plot = Rect { x: 0, y: 0, width: w.saturating_sub(legend_width).max(w / 2), height: h };
    let bar = Rect { x: plot.width + margin, y: h / 5, width: bar_width, height: (3 * h) / 5 };

    let camera = camera::Camera::fit(options.view, mesh.vertices(), plot);
    let mut canvas = Canvas::new(Picture::filled(w, h, BACKGROUND), plot);
    let projected: Vec<[f64; 3]> = mesh.vertices().iter().map(|&p| camera.project(p)).collect();
    let corners = |t: &[u32; 3]| t.map(|v| projected[v as usize]);
    let normals = corner_normals(mesh);
    let corner_cos = |t: usize| normals[t].map(|n| dot(n, camera.forward));
    let colour_of = |value: Option<f64>| match value {
        Some(v) => map.at(range.fraction(v)),
        None => NO_DATA,
    };
    // Translucent triangles are blended farthest first; ties keep triangle order.
    let mut translucent: Vec<(f64, usize, Rgb, Paint)> = Vec::new();
    let centroid_depth = |t: &[u32; 3]| t.iter().map(|&v| projected[v as usize][2]).sum::<f64>() / 3.0;
    let mut any_missing = false;

    match options.quantity {
        Quantity::Tension => {
            let tensions = scene.tensions.as_deref().unwrap_or_default();
            for (i, (tri, pair)) in mesh.triangles().iter().zip(mesh.materials()).enumerate() {
                let value = tensions.get(i).copied().flatten();
                any_missing |= value.is_none();
                if pair[0] == 0 || pair[1] == 0 {
                    translucent.push((centroid_depth(tri), i, colour_of(value), MEDIUM_GLASS));
                } else {
                    canvas.triangle(corners(tri), colour_of(value), corner_cos(i), Paint::Opaque);
                }
            }
        }
        Quantity::Pressure => {
            let pressures = scene.pressures.as_deref().unwrap_or_default();
            let pressure = |label: Label| pressures.iter().find(|x| x.0 == label).map(|x| x.1);
            let cells: Vec<Label> = mesh.topology().cells.iter().map(|c| c.label).collect();
            any_missing = cells.iter().any(|&c| pressure(c).is_none());
            let verts = mesh.vertices();
            for (i, (tri, pair)) in mesh.triangles().iter().zip(mesh.materials()).enumerate() {
                // On the medium a surface shows its cell. Between two cells the normal points
                // from a into b: seen from b's side (normal towards the camera) it shows a.
                let seen = if pair[0] == 0 {
                    pair[1]
                } else {
                    let n = triangle_normal(verts[tri[0] as usize], verts[tri[1] as usize], verts[tri[2] as usize]);
                    if dot(n, camera.forward) < 0.0 { pair[0] } else { pair[1] }
                };
                canvas.triangle(corners(tri), colour_of(pressure(seen)), corner_cos(i), Paint::Opaque);
            }
        }
        Quantity::Stress => {
            for (i, tri) in mesh.triangles().iter().enumerate() {
                translucent.push((centroid_depth(tri), i, NEUTRAL_SURFACE, CONTEXT_GLASS));
            }
        }
    }
    translucent.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    for &(_, i, colour, paint) in &translucent {
        canvas.triangle(corners(&mesh.triangles()[i]), colour, corner_cos(i), paint);
    }
    if let (Quantity::Stress, Some(glyphs)) = (options.quantity, &scene.stress) {
        draw_stress_glyphs(&mut canvas, mesh, glyphs, &camera, map, range, zoom);
    }
    colour_bar.no_data = any_missing;
    let mut picture = canvas.picture;
    draw_cell_labels(&mut picture, mesh, &camera, zoom);
    draw_axes(&mut picture, &camera, plot, zoom);
    colour_bar.draw(&mut picture, bar, zoom);
    Ok(Rendering { picture, plot, bar, map, range, camera })
}

/// The unit normal at each corner of each triangle: the area-weighted mean of the normals
/// (oriented from `a` into `b`) of the triangles of the same interface around that vertex, so
/// that shading is smooth across an interface and breaks at junctions. A corner whose mean
/// vanishes keeps its triangle's normal.
pub(crate) fn corner_normals(mesh: &MultiMaterialMesh) -> Vec<[[f64; 3]; 3]> {
    use std::collections::HashMap;
    let verts = mesh.vertices();
    let face: Vec<[f64; 3]> = mesh
        .triangles()
        .iter()
        .map(|t| {
            let (a, b, c) = (verts[t[0] as usize], verts[t[1] as usize], verts[t[2] as usize]);
            cross(sub(b, a), sub(c, a))
        })
        .collect();
    let mut sums: HashMap<(u32, [Label; 2]), [f64; 3]> = HashMap::new();
    for ((t, pair), n) in mesh.triangles().iter().zip(mesh.materials()).zip(&face) {
        for &v in t {
            let s = sums.entry((v, *pair)).or_insert([0.0; 3]);
            *s = [s[0] + n[0], s[1] + n[1], s[2] + n[2]];
        }
    }
    mesh.triangles()
        .iter()
        .zip(mesh.materials())
        .zip(&face)
        .map(|((t, pair), n)| {
            t.map(|v| {
                let s = sums[&(v, *pair)];
                if norm(s) > 1e-300 { normalize(s) } else { normalize(*n) }
            })
        })
        .collect()
}

/// Radius of each cell: the mean half-extent of the bounding box of its triangles' vertices.
fn cell_radius(mesh: &MultiMaterialMesh, label: Label) -> Option<f64> {
    let topo = mesh.topology();
    let cell = &topo.cells[topo.cell_index(label)?];
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for &t in &cell.triangles {
        for &v in &mesh.triangles()[t as usize] {
            let p = mesh.vertices()[v as usize];
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
    }
    Some((0..3).map(|k| hi[k] - lo[k]).sum::<f64>() / 6.0)
}

/// Share of a cell's radius the half-length of its largest principal axis takes.
pub(crate) const GLYPH_REACH: f64 = 0.85;

fn draw_stress_glyphs(canvas: &mut Canvas, mesh: &MultiMaterialMesh, glyphs: &[StressGlyph], camera: &Camera, map: ColourMap, range: ValueRange, zoom: u32) {
    let mut segments = Vec::new();
    for g in glyphs {
        let largest = g.principal.iter().fold(0.0f64, |m, s| m.max(s.abs()));
        let Some(radius) = cell_radius(mesh, g.cell) else { continue };
        if !(largest > 0.0) {
            continue;
        }
        for k in 0..3 {
            let half = GLYPH_REACH * radius * g.principal[k].abs() / largest;
            let d = g.axes[k].map(|x| x * half);
            let a = camera.project(sub(g.centre, d));
            let b = camera.project([g.centre[0] + d[0], g.centre[1] + d[1], g.centre[2] + d[2]]);
            segments.push((a[2].max(b[2]), a, b, map.at(range.fraction(g.principal[k]))));
        }
    }
    segments.sort_by(|x, y| y.0.total_cmp(&x.0));
    let half_width = 2.0 * zoom as f64;
    for (_, a, b, colour) in segments {
        canvas.segment(a, b, half_width + 1.0, TEXT);
        canvas.segment(a, b, half_width, colour);
    }
}

/// Each cell's label at its projected centroid, with a dark outline so it reads on any colour.
fn draw_cell_labels(picture: &mut Picture, mesh: &MultiMaterialMesh, camera: &Camera, zoom: u32) {
    let topo = mesh.topology();
    for cell in &topo.cells {
        let p = camera.project(crate::geometry::cell_centroid(mesh, cell));
        let text = cell.label.to_string();
        let (x, y) = ((p[0] - picture::text_width(&text, zoom) as f64 / 2.0).round() as i64, (p[1] - 4.0 * zoom as f64).round() as i64);
        for (dx, dy) in [(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (1, 1), (-1, 1), (1, -1)] {
            picture.draw_text(x + dx * zoom as i64, y + dy * zoom as i64, &text, zoom, BACKGROUND);
        }
        picture.draw_text(x, y, &text, zoom, TEXT);
    }
}

/// A small x/y/z axis triad in the plot's lower-left corner, so the view's orientation reads.
fn draw_axes(picture: &mut Picture, camera: &Camera, plot: Rect, zoom: u32) {
    let z = zoom as f64;
    let origin = [plot.x as f64 + 34.0 * z, (plot.y + plot.height) as f64 - 34.0 * z];
    let length = 22.0 * z;
    let axes: [([f64; 3], &str, Rgb); 3] =
        [([1.0, 0.0, 0.0], "x", [228, 87, 86]), ([0.0, 1.0, 0.0], "y", [89, 161, 79]), ([0.0, 0.0, 1.0], "z", [78, 121, 167])];
    let full = Rect { x: 0, y: 0, width: picture.width, height: picture.height };
    let mut canvas = Canvas::new(std::mem::replace(picture, Picture::filled(1, 1, BACKGROUND)), full);
    for (axis, name, colour) in axes {
        let (u, v) = (dot(axis, camera.right), dot(axis, camera.up));
        if (u * u + v * v).sqrt() < 1e-6 {
            // Pointing at the viewer: a dot.
            canvas.segment([origin[0], origin[1], 0.0], [origin[0], origin[1], 0.0], 2.0 * z, colour);
            continue;
        }
        let end = [origin[0] + length * u, origin[1] - length * v, 0.0];
        canvas.segment([origin[0], origin[1], 0.0], end, 0.8 * z, colour);
        let label = [origin[0] + (length + 8.0 * z) * u - 4.0 * z, origin[1] - (length + 8.0 * z) * v - 4.0 * z];
        canvas.picture.draw_text(label[0].round() as i64, label[1].round() as i64, name, zoom, TEXT);
    }
    *picture = canvas.picture;
}
