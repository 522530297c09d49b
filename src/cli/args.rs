//! Options shared by the subcommands that mesh a label image (`mesh`, `infer`).

use clap::builder::PossibleValue;
use clap::{Args, ValueEnum};
use mechatlas::mesher::{BorderMode, MesherKind};
use mechatlas::run::MeshOptions;

/// The command line's view of [`MesherKind`]: its names and help as clap's possible values.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct MesherArg(pub MesherKind);

impl ValueEnum for MesherArg {
    fn value_variants<'a>() -> &'a [Self] {
        &[MesherArg(MesherKind::Dw), MesherArg(MesherKind::Cgal)]
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(PossibleValue::new(self.0.as_str()).help(self.0.description()))
    }
}

/// What lies beyond the border of a label image (`--border`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BorderArg(pub BorderMode);

impl ValueEnum for BorderArg {
    fn value_variants<'a>() -> &'a [Self] {
        &[BorderArg(BorderMode::Crop), BorderArg(BorderMode::Medium)]
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        let help = match self.0 {
            BorderMode::Crop => "cells reaching the border are cut by it: their faces on the image box are crop faces, left out of inference; cut cells get no pressure or stress",
            BorderMode::Medium => "the border is the medium (a sample wholly inside a padded image): faces on the box are cell–medium interfaces",
        };
        Some(PossibleValue::new(self.0.as_str()).help(help))
    }
}

#[derive(Args, Debug, Clone)]
pub struct MeshArgs {
    /// Mesher for label images.
    #[arg(long, value_enum, default_value_t = MesherArg(MesherKind::Dw))]
    pub mesher: MesherArg,
    /// What lies beyond the image border (label images; a mesh file carries its own crop faces).
    #[arg(long, value_enum, default_value_t = BorderArg(BorderMode::Crop))]
    pub border: BorderArg,
    /// Voxel spacing Z,Y,X in physical units (overrides the file's metadata).
    #[arg(long, value_parser = parse_triple)]
    pub spacing: Option<[f64; 3]>,
    /// Length unit of the spacing (e.g. µm, nm), carried into every output's unit fields
    /// [default: the file's metadata unit (ImageJ unit=, OME PhysicalSize*Unit), else "voxel"].
    #[arg(long)]
    pub unit: Option<String>,
    /// DW: resolution knob d in voxels (block size of boundary points, window of interior maxima).
    #[arg(long, default_value_t = 3)]
    pub min_distance: usize,
    /// DW: keep vertices on voxel centres (no sub-voxel placement), as the Python peer does.
    #[arg(long)]
    pub no_subvoxel: bool,
    /// CGAL: facet size (radius of the surface Delaunay balls) in voxels [default: 2].
    #[arg(long)]
    pub facet_size: Option<f64>,
    /// CGAL: facet distance (surface approximation error) in voxels [default: 0.5].
    #[arg(long)]
    pub facet_distance: Option<f64>,
    /// CGAL: lower bound of the facet angles, degrees, 0–30.
    #[arg(long, default_value_t = 30.0)]
    pub facet_angle: f64,
    /// CGAL: do not detect and protect junction lines (needs CGAL ≥ 5.6 to protect them).
    #[arg(long)]
    pub no_features: bool,
    /// CGAL: random seed (output is bit-identical for a seed).
    #[arg(long, default_value_t = 0)]
    pub seed: u32,
    /// CGAL: largest number of triangles, estimated from the image before CGAL runs (interface
    /// area over the squared facet size, plus the voxel corners where four or more labels
    /// meet); a larger estimate is refused with the reason.
    // = mechatlas::mesher::cgal::budget::DEFAULT_MAX_TRIANGLES, which builds without the
    // `cgal` feature do not have
    #[arg(long, default_value_t = 1_000_000)]
    pub max_triangles: u64,
}

/// Parses `Z,Y,X` into three finite positive numbers.
pub fn parse_triple(s: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(format!("expected three comma-separated numbers Z,Y,X, got `{s}`"));
    }
    let mut out = [0.0; 3];
    for (o, p) in out.iter_mut().zip(&parts) {
        *o = p.parse::<f64>().map_err(|_| format!("`{p}` is not a number (expected Z,Y,X)"))?;
        if !(o.is_finite() && *o > 0.0) {
            return Err(format!("`{p}`: each of Z,Y,X must be a finite number > 0"));
        }
    }
    Ok(out)
}

impl MeshArgs {
    /// The library's options of these flags.
    pub fn options(&self) -> MeshOptions {
        MeshOptions {
            mesher: self.mesher.0,
            border: self.border.0,
            spacing: self.spacing,
            unit: self.unit.clone(),
            min_distance: self.min_distance,
            subvoxel: !self.no_subvoxel,
            facet_size: self.facet_size,
            facet_distance: self.facet_distance,
            facet_angle: self.facet_angle,
            features: !self.no_features,
            seed: self.seed,
            max_triangles: self.max_triangles,
        }
    }
}

/// True when the path names a mesh file rather than a label image.
pub fn is_mesh_path(path: &std::path::Path) -> bool {
    mechatlas::io::MeshFormat::from_path(path).is_ok()
}
