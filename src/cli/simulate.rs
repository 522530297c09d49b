//! `mechatlas simulate`: a foam cluster at equilibrium for random tensions (the ground truth).

use super::args::parse_triple;
use anyhow::{Context, Result, bail};
use clap::Args;
use mechatlas::io::MeshData;
use mechatlas::sim::{DEFAULT_SHELL_STIFFNESS, Ellipsoid, SceneSpec, Shell, simulate};
use std::path::PathBuf;

#[derive(Args, Debug, Clone)]
pub struct SimulateArgs {
    /// Number of cells (≥ 2).
    #[arg(long, default_value_t = 4)]
    pub cells: usize,
    /// Seed of every random choice (positions, tensions); same seed, same bytes.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Cell–cell tensions, log-uniform in LO,HI (cell–medium tensions are uniform in 0.9–1.1).
    #[arg(long, value_parser = parse_pair, default_value = "0.5,0.9")]
    pub tension_range: [f64; 2],
    /// Approximate number of triangles.
    #[arg(long, default_value_t = 5000)]
    pub triangles: usize,
    /// Rigid ellipsoidal shell with semi-axes A,B,C (cell radii), centred on the cluster.
    #[arg(long, value_parser = parse_triple)]
    pub shell: Option<[f64; 3]>,
    /// The equilibrium mesh (.vtp, .vtk, .ply, .rec).
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    /// The truth: tensions per interface ("a-b"), pressures per cell, volumes, residuals.
    #[arg(long)]
    pub truth: PathBuf,
}

fn parse_pair(s: &str) -> Result<[f64; 2], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let [lo, hi] = parts.as_slice() else { return Err(format!("expected LO,HI, got `{s}`")) };
    let (lo, hi): (f64, f64) = (lo.parse().map_err(|_| format!("`{lo}` is not a number"))?, hi.parse().map_err(|_| format!("`{hi}` is not a number"))?);
    if !(lo > 0.0 && hi >= lo && hi.is_finite()) {
        return Err(format!("need 0 < LO ≤ HI, got {lo},{hi}"));
    }
    Ok([lo, hi])
}

pub fn run(args: &SimulateArgs) -> Result<()> {
    mechatlas::io::MeshFormat::from_path(&args.output).with_context(|| format!("cannot write {}", args.output.display()))?;
    super::outputs::OutputPlan::new().output("-o", &args.output).output("--truth", &args.truth).check()?;
    let spec = SceneSpec {
        cells: args.cells,
        seed: args.seed,
        tension_range: args.tension_range,
        triangles: args.triangles,
        shell: args.shell.map(|s| Shell { ellipsoid: Ellipsoid { centre: [0.0; 3], semi_axes: s }, stiffness: DEFAULT_SHELL_STIFFNESS }),
        ..SceneSpec::default()
    };
    let result = simulate(&spec).context("simulation failed")?;
    let data = MeshData::from_mesh(result.relaxed.mesh.clone());
    super::mesh_files::write(&args.output, &data).with_context(|| format!("cannot write {}", args.output.display()))?;
    super::outputs::write_text(&args.truth, &result.truth.to_json())?;
    if !result.truth.residuals.converged {
        bail!("the simulation did not converge to its tolerances (see the residuals in {}); the mesh was written but is not an equilibrium", args.truth.display());
    }
    println!(
        "{} cells at equilibrium in {} iterations ({:.1} s): {} and {}",
        args.cells,
        result.relaxed.iterations,
        result.relaxed.seconds,
        args.output.display(),
        args.truth.display()
    );
    Ok(())
}
