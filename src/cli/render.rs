//! `mechatlas render ATLAS -o atlas.png`: a picture of an atlas written by `infer` (tension,
//! pressure or stress; four views), drawn by the library's software renderer.

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use mechatlas::atlas::{Atlas, META_LENGTH_UNIT, stress_path};
use mechatlas::render::{AtlasScene, Quantity, RenderOptions, View, render};
use std::path::{Path, PathBuf};

#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum FieldChoice {
    /// Interfaces coloured by tension; cell–medium interfaces translucent.
    Tension,
    /// Cells coloured by pressure.
    Pressure,
    /// Principal stress axes of each cell (needs `<stem>_stress.vtp` beside the atlas).
    Stress,
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum ViewChoice {
    Iso,
    X,
    Y,
    Z,
}

#[derive(Args, Debug, Clone)]
pub struct RenderArgs {
    /// Atlas mesh written by `mechatlas infer … -o ATLAS` (.vtp, .vtk, .ply).
    pub atlas: PathBuf,
    /// Output picture (.png).
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    /// What to colour.
    #[arg(long, value_enum, default_value_t = FieldChoice::Tension)]
    pub field: FieldChoice,
    /// Viewpoint: iso (oblique), or along x, y or z.
    #[arg(long, value_enum, default_value_t = ViewChoice::Iso)]
    pub view: ViewChoice,
    /// Picture size W,H in pixels.
    #[arg(long, value_parser = parse_size, default_value = "1200,800")]
    pub size: [u32; 2],
    /// Length unit of the atlas coordinates, shown in the pressure and stress units [default:
    /// the atlas's `length_unit` record (written by `infer`), else µm].
    #[arg(long)]
    pub length_unit: Option<String>,
}

fn parse_size(s: &str) -> Result<[u32; 2], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    match parts.as_slice() {
        [w, h] => match (w.parse::<u32>(), h.parse::<u32>()) {
            (Ok(w), Ok(h)) => Ok([w, h]),
            _ => Err(format!("`{s}`: expected two whole numbers of pixels W,H, e.g. 1200,800")),
        },
        _ => Err(format!("`{s}`: expected W,H, e.g. 1200,800")),
    }
}

impl RenderArgs {
    pub fn options(&self) -> RenderOptions {
        RenderOptions {
            quantity: match self.field {
                FieldChoice::Tension => Quantity::Tension,
                FieldChoice::Pressure => Quantity::Pressure,
                FieldChoice::Stress => Quantity::Stress,
            },
            view: match self.view {
                ViewChoice::Iso => View::Iso,
                ViewChoice::X => View::X,
                ViewChoice::Y => View::Y,
                ViewChoice::Z => View::Z,
            },
            width: self.size[0],
            height: self.size[1],
        }
    }
}

/// The length unit used for an atlas without a `length_unit` record and no `--length-unit`.
pub const FALLBACK_LENGTH_UNIT: &str = "µm";

/// Draws `atlas` as `options` ask and writes the PNG to `output`; the legend's length unit is
/// `length_unit`, else the atlas's record, else [`FALLBACK_LENGTH_UNIT`].
pub fn render_atlas(atlas: &Atlas, source: &Path, length_unit: Option<&str>, options: &RenderOptions, output: &Path) -> Result<()> {
    let unit = length_unit.or(atlas.record(META_LENGTH_UNIT)).unwrap_or(FALLBACK_LENGTH_UNIT);
    let scene = AtlasScene::from_atlas(atlas, unit).with_context(|| format!("cannot draw {}", source.display()))?;
    let rendering = render(&scene, options).with_context(|| format!("cannot draw {}", source.display()))?;
    rendering.picture.write_png(output).with_context(|| format!("cannot write picture {}", output.display()))
}

pub fn run(args: &RenderArgs) -> Result<()> {
    let ext = args.output.extension().map(|e| e.to_string_lossy().to_ascii_lowercase());
    if ext.as_deref() != Some("png") {
        bail!("{}: the picture is written as PNG; give an output name ending in .png", args.output.display());
    }
    super::outputs::OutputPlan::new()
        .input("the atlas", &args.atlas)
        .input("the atlas's stress file", &stress_path(&args.atlas))
        .output("-o", &args.output)
        .check()?;
    let atlas = Atlas::read(&args.atlas).with_context(|| format!("cannot read atlas {}", args.atlas.display()))?;
    if args.field == FieldChoice::Stress && atlas.stress.is_none() {
        bail!(
            "{}: no stress file {} beside the atlas; write it with `mechatlas infer … --stress -o {}`",
            args.atlas.display(),
            stress_path(&args.atlas).display(),
            args.atlas.display()
        );
    }
    render_atlas(&atlas, &args.atlas, args.length_unit.as_deref(), &args.options(), &args.output)
}
