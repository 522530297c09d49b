//! `mechatlas study generate|sweep`: the comparison study's benchmark set and sweep,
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
    /// The named suite of stiff and extreme cases (tension ratios 1:10 and 1:20, a tiny cell,
    /// near-flat interfaces, contact angles near 0° and 180°, border cuts, anisotropic voxels,
    /// over- and under-segmentation): every method's values, condition number, warnings, verdict.
    Extreme(ExtremeArgs),
}

#[derive(Args, Debug, Clone)]
pub struct ExtremeArgs {
    /// Output folder: extreme.md and extreme.json.
    #[arg(long)]
    pub out: PathBuf,
    /// The CI subset (8 cases, DW only, small images).
    #[arg(long)]
    pub quick: bool,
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
    /// One DW setting, first-ring and annulus angles only (the test command's version).
    #[arg(long)]
    pub quick: bool,
    /// Recompute cases whose files exist.
    #[arg(long)]
    pub force: bool,
    /// Do not write the meshes (no pyvista read-back possible).
    #[arg(long)]
    pub no_export: bool,
    /// Only the scenes whose names start with one of these comma-separated prefixes (e.g.
    /// `cluster-02,doublet`); cases.jsonl then holds only those.
    #[arg(long)]
    pub only: Option<String>,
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
        StudyCommand::Extreme(args) => {
            use mechatlas::study::extreme::{ExtremeOptions, run_extreme_suite};
            let options = if args.quick { ExtremeOptions::quick() } else { ExtremeOptions::full() };
            super::outputs::OutputPlan::new().folder("--out", &args.out, &["extreme.md", "extreme.json"]).check()?;
            let report = run_extreme_suite(&options);
            let md = args.out.join("extreme.md");
            super::outputs::write_text(&md, &report.to_markdown())?;
            let js = args.out.join("extreme.json");
            super::outputs::write_text(&js, &report.to_json())?;
            println!("extreme suite → {} and {}", md.display(), js.display());
            Ok(())
        }
        StudyCommand::Sweep(args) => {
            let set_file = args.set.join("set.json");
            let text = std::fs::read_to_string(&set_file)
                .with_context(|| format!("cannot read {} (run `mechatlas study generate --out {}` first)", set_file.display(), args.set.display()))?;
            let mut set: SetRecord = serde_json::from_str(&text).with_context(|| format!("{} is not a set record", set_file.display()))?;
            if let Some(only) = &args.only {
                let prefixes: Vec<&str> = only.split(',').map(str::trim).filter(|p| !p.is_empty()).collect();
                set.scenes.retain(|s| prefixes.iter().any(|p| s.starts_with(p)));
            }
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
