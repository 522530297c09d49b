//! `mechatlas synth` (synthetic microscopy of a mesh) and `mechatlas segment` (membrane image →
//! labels), over `mechatlas::synth`.

use super::args::parse_triple;
use super::outputs::OutputPlan;
use anyhow::{Context, Result};
use clap::Args;
use mechatlas::synth::*;
use std::path::PathBuf;

#[derive(Args, Debug, Clone)]
pub struct SynthArgs {
    /// Input mesh (closed cells).
    pub mesh: PathBuf,
    /// The 16-bit membrane image (TIFF stack).
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    /// The exact label image on the same grid.
    #[arg(long)]
    pub labels: PathBuf,
    /// Voxel size Z,Y,X in the mesh's units.
    #[arg(long, value_parser = parse_triple, default_value = "1,1,1")]
    pub spacing: [f64; 3],
    /// Length unit of the mesh coordinates, written as the images' spacing unit (ImageJ
    /// `unit=`; `voxel` writes `pixel`, i.e. no physical unit).
    #[arg(long, default_value = "µm")]
    pub unit: String,
    /// Empty space around the mesh, mesh units.
    #[arg(long, default_value_t = 10.0)]
    pub margin: f64,
    /// Gaussian PSF σ Z,Y,X, mesh units.
    #[arg(long, value_parser = parse_triple, default_value = "2,1,1")]
    pub psf_sigma: [f64; 3],
    /// Expected photons at the brightest voxel (Poisson shot noise).
    #[arg(long, default_value_t = 200.0)]
    pub photons: f64,
    /// σ of the Gaussian read noise, camera units.
    #[arg(long, default_value_t = 2.0)]
    pub read_noise: f64,
    /// Noise seed (same seed, same image).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

#[derive(Args, Debug, Clone)]
pub struct SegmentArgs {
    /// Membrane image (TIFF stack or .npy).
    pub image: PathBuf,
    /// Label image to write (.tif or .npy).
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    /// Voxel spacing Z,Y,X (overrides the file's metadata).
    #[arg(long, value_parser = parse_triple)]
    pub spacing: Option<[f64; 3]>,
    /// Pre-smoothing σ in voxels (0 = none).
    #[arg(long, default_value_t = 1.0)]
    pub smoothing: f64,
    /// Unit of the spacing, written with the labels [default: the membrane image's metadata
    /// unit, else `voxel`].
    #[arg(long)]
    pub unit: Option<String>,
}

pub fn run_synth(args: &SynthArgs) -> Result<()> {
    OutputPlan::new().input("the mesh", &args.mesh).output("-o", &args.output).output("--labels", &args.labels).check()?;
    let mesh = super::mesh_files::read(&args.mesh).with_context(|| format!("cannot read mesh {}", args.mesh.display()))?.mesh;
    let grid = Grid::fit(&mesh, &GridSpec { spacing: args.spacing, margin: args.margin, ..GridSpec::default() })
        .with_context(|| format!("cannot fit a grid to {}", args.mesh.display()))?;
    let optics = OpticsSpec { psf_sigma: args.psf_sigma, photons: args.photons, read_noise: args.read_noise, seed: args.seed, ..OpticsSpec::default() };
    // refused before the work, on the grid's shape
    optics.validate_for(grid.shape, grid.spacing).context("cannot apply the optics")?;
    let truth = rasterise_labels(&mesh, &grid).with_context(|| format!("cannot rasterise {}", args.mesh.display()))?;
    let mut image = membrane_image(&mesh, &grid, &MembraneSpec::for_spacing(grid.spacing))?;
    apply_optics(&mut image, &optics).context("cannot apply the optics")?;
    let stack = to_u16(&image);
    write_u16_stack_with_unit(&args.output, &stack, &args.unit).with_context(|| format!("cannot write {}", args.output.display()))?;
    write_label_image_with_unit(&args.labels, &truth, &args.unit).with_context(|| format!("cannot write {}", args.labels.display()))?;
    println!(
        "wrote {} and {} ({}×{}×{} voxels); voxel (0,0,0) is at mesh point {:?}",
        args.output.display(),
        args.labels.display(),
        grid.shape[0],
        grid.shape[1],
        grid.shape[2],
        grid.origin
    );
    Ok(())
}

pub fn run_segment(args: &SegmentArgs) -> Result<()> {
    OutputPlan::new().input("the membrane image", &args.image).output("-o", &args.output).check()?;
    let MembraneFile { image, unit } =
        read_membrane_file(&args.image, args.spacing).with_context(|| format!("cannot read membrane image {}", args.image.display()))?;
    let unit = args.unit.clone().or(unit).unwrap_or_else(|| mechatlas::image::VOXEL_UNIT.to_string());
    let labels = segment(&image, &SegmentSpec { smoothing: args.smoothing, ..SegmentSpec::default() })
        .with_context(|| format!("cannot segment {}", args.image.display()))?;
    write_label_image_with_unit(&args.output, &labels, &unit).with_context(|| format!("cannot write {}", args.output.display()))?;
    let cells = labels.label_counts().iter().filter(|c| c.0 != 0).count();
    println!("{} cells → {}", cells, args.output.display());
    Ok(())
}
