//! `mechatlas study generate|sweep`: the comparison study's benchmark set and sweep (issue 9),
//! over `mechatlas::study`. The report (tables and plots) is drawn from the sweep's
//! `cases.jsonl` by `comparisons/study/report.py`; `comparisons/study/run.sh` runs it all.

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use mechatlas::study::set::{SetRecord, SetSpec, generate_set};
use mechatlas::study::sweep::{SweepSpec, run_sweep, write_cases};
use std::path::PathBuf;

#[derive(Subcommand, Debug, Clone)]
pub enum StudyCommand {
    /// Generate (or complete) the benchmark set: simulated clusters with truth, synthetic
    /// images, segmentations, exact label images, and the reference scenes at several resolutions.
    Generate(GenerateArgs),
    /// Mesh every scene with every mesher setting, infer with every method, score against the
    /// truth; writes DIR/cases/*.json and DIR/cases.jsonl.
    Sweep(SweepArgs),
}

#[derive(Args, Debug, Clone)]
pub struct GenerateArgs {
    /// The set folder.
    #[arg(long)]
    pub out: PathBuf,
    /// The small set of the test command (2 clusters + 4 reference scenes at 64³).
    #[arg(long)]
    pub quick: bool,
    /// Number of simulated clusters (default 47, as the SN).
    #[arg(long)]
    pub clusters: Option<usize>,
    /// Cell counts of the clusters, LO,HI (default 2,11).
    #[arg(long)]
    pub cells: Option<String>,
    /// Voxels along the longest axis of each cluster image (default 128).
    #[arg(long)]
    pub cluster_box: Option<usize>,
    /// Box sizes of the reference scenes, comma-separated (default 64,128,256; "none" for none).
    #[arg(long)]
    pub reference_boxes: Option<String>,
}

#[derive(Args, Debug, Clone)]
pub struct SweepArgs {
    /// The set folder made by `study generate`.
    pub set: PathBuf,
    /// One DW setting and one angle estimator only (the test command's version).
    #[arg(long)]
    pub quick: bool,
    /// Recompute cases whose files exist.
    #[arg(long)]
    pub force: bool,
    /// Do not write the meshes (no pyvista read-back possible).
    #[arg(long)]
    pub no_export: bool,
}

pub fn run(command: &StudyCommand, quiet: bool) -> Result<()> {
    let mut log = |line: &str| {
        if !quiet {
            eprintln!("{line}");
        }
    };
    match command {
        StudyCommand::Generate(args) => {
            let mut spec = if args.quick { SetSpec::quick() } else { SetSpec::default() };
            if let Some(n) = args.clusters {
                spec.clusters = n;
            }
            if let Some(c) = &args.cells {
                let parts: Vec<usize> = c.split(',').filter_map(|s| s.trim().parse().ok()).collect();
                anyhow::ensure!(parts.len() == 2, "--cells: expected LO,HI (e.g. 2,11), got '{c}'");
                spec.cells = [parts[0], parts[1]];
            }
            if let Some(b) = args.cluster_box {
                spec.cluster_box = b;
            }
            if let Some(list) = &args.reference_boxes {
                spec.reference_boxes = if list.trim() == "none" {
                    Vec::new()
                } else {
                    list.split(',')
                        .map(|s| s.trim().parse::<usize>().with_context(|| format!("--reference-boxes: '{s}' is not a box size (voxels, e.g. 64,128)")))
                        .collect::<Result<_>>()?
                };
            }
            let record = generate_set(&spec, &args.out, &mut log).with_context(|| format!("cannot generate the set in {}", args.out.display()))?;
            println!(
                "{} scenes in {} ({} simulations failed; short cell counts: {:?})",
                record.scenes.len(),
                args.out.display(),
                record.failed_simulations.len(),
                record.short
            );
            Ok(())
        }
        StudyCommand::Sweep(args) => {
            let set_file = args.set.join("set.json");
            let text = std::fs::read_to_string(&set_file)
                .with_context(|| format!("cannot read {} (run `mechatlas study generate --out {}` first)", set_file.display(), args.set.display()))?;
            let set: SetRecord = serde_json::from_str(&text).with_context(|| format!("{} is not a set record", set_file.display()))?;
            let mut spec = if args.quick { SweepSpec::quick() } else { SweepSpec::full() };
            spec.force = args.force;
            spec.export_meshes = !args.no_export;
            let cases = run_sweep(&args.set, &set, &spec, &mut log).with_context(|| format!("sweep of {} failed", args.set.display()))?;
            write_cases(&args.set, &cases)?;
            let failed = cases.iter().filter(|c| c.failure.is_some()).count();
            println!("{} cases ({} mesher failures) → {}", cases.len(), failed, args.set.join("cases.jsonl").display());
            Ok(())
        }
    }
}
