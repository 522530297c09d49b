//! The `mechatlas` command line: thin wrappers over the library (clap at the edge, anyhow for
//! errors). Every failure prints one sentence naming the file, the problem and what is accepted,
//! and exits non-zero.

mod cli;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "mechatlas", version, about = "Force atlases of embryos and cell aggregates: multimaterial meshes, tensions, pressures, stress.")]
struct Cli {
    /// Hide progress bars.
    #[arg(long, global = true)]
    quiet: bool,
    /// Order of the coordinate columns of `.rec` files read and written: xyz (the coordinates as
    /// they are) or zyx (dw3d's, whose points follow the mask's (z, y, x) axes).
    #[arg(long, global = true, value_enum, default_value_t = cli::mesh_files::RecAxesArg::Xyz)]
    rec_axes: cli::mesh_files::RecAxesArg,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the pipeline on the bundled scene and write ./mechatlas-demo/.
    Demo {
        /// Output folder.
        #[arg(long, default_value = "mechatlas-demo")]
        out: PathBuf,
    },
    /// Counts, cell volumes, interface areas, junction lines, contact angles and validation of a mesh.
    Info {
        /// Mesh file (.vtk, .vtp, .ply, .rec).
        mesh: PathBuf,
        /// Print JSON on stdout instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Convert a mesh between formats (chosen by extension: .vtk, .vtp, .ply, .rec).
    Convert { input: PathBuf, output: PathBuf },
    /// Mesh a 3D label image (.tif/.tiff stack or .npy) into a multimaterial surface mesh.
    Mesh {
        /// Label image: TIFF stack or .npy, u8/u16/u32 (or non-negative integer .npy), axes (z, y, x).
        labels: PathBuf,
        /// Output mesh (.vtp, .vtk, .ply, .rec).
        #[arg(short = 'o', long = "output")]
        output: PathBuf,
        #[command(flatten)]
        mesh: cli::args::MeshArgs,
        /// Write counts and per-stage timings as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Infer tensions, pressures and stress from a label image or a mesh.
    Infer {
        /// Label image (.tif/.tiff/.npy, meshed first) or mesh (.vtp, .vtk, .ply, .rec).
        input: PathBuf,
        #[command(flatten)]
        mesh: cli::args::MeshArgs,
        #[command(flatten)]
        infer: cli::infer::InferArgs,
        #[command(flatten)]
        outputs: cli::infer::InferOutputs,
    },
    /// Infer every frame of a time series (frames in parallel, resumable, past failing frames)
    /// and write tables and a plot over all frames.
    #[command(after_long_help = cli::batch::BATCH_RULES)]
    Batch(cli::batch::BatchArgs),
    /// Build the tables over all frames and their plot from DIR/frames/ (what `batch` does last;
    /// the Snakemake workflow's final job).
    Gather {
        /// The folder `batch --out` or the workflow wrote (DIR/frames/NAME/ per frame).
        dir: PathBuf,
    },
    /// Draw an atlas as a PNG: interfaces by tension, cells by pressure, or stress axes.
    Render(cli::render::RenderArgs),
    /// Simulate a foam cluster at equilibrium for random tensions (ground truth mesh + truth JSON).
    Simulate(cli::simulate::SimulateArgs),
    /// Synthetic microscopy of a mesh: membrane image (PSF, noise) and the exact label image.
    Synth(cli::synth::SynthArgs),
    /// Segment a membrane image into a label image (threshold, seeded watershed).
    Segment(cli::synth::SegmentArgs),
    /// The comparison study: benchmark set generation and the sweep of meshers × methods.
    #[command(subcommand)]
    Study(cli::study::StudyCommand),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    cli::mesh_files::set_rec_axes(cli.rec_axes);
    let result = match cli.command {
        Command::Demo { out } => cli::demo::run(&out, cli.quiet),
        Command::Info { mesh, json } => cli::info::run(&mesh, json),
        Command::Convert { input, output } => cli::convert::run(&input, &output),
        Command::Mesh { labels, output, mesh, json } => cli::mesh::run(&labels, &output, &mesh, json.as_deref(), cli.quiet),
        Command::Infer { input, mesh, infer, outputs } => cli::infer::run(&input, &mesh, &infer, &outputs, cli.quiet),
        Command::Batch(args) => cli::batch::run(&args, cli.quiet),
        Command::Gather { dir } => cli::batch::run_gather(&dir, cli.quiet),
        Command::Render(args) => cli::render::run(&args),
        Command::Simulate(args) => cli::simulate::run(&args),
        Command::Synth(args) => cli::synth::run_synth(&args),
        Command::Segment(args) => cli::synth::run_segment(&args),
        Command::Study(command) => cli::study::run(&command, cli.quiet),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("mechatlas: {}", one_sentence(&e));
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes on one line, leaving out a cause whose text the previous message
/// already contains (library errors embed their sources in their own messages).
fn one_sentence(e: &anyhow::Error) -> String {
    let mut out = String::new();
    let mut last = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if last.contains(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
        last = text;
    }
    out
}
