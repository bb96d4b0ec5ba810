//! `stokes merge A B … -o OUT`: one tally from tallies of one run (shards,
//! or pieces traced on different machines).

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use tally::RunInfo;

const LONG_HELP: &str = "\
The tallies must be of one run (same scene and overrides, .spectra, .ply,
seed, mode, batch size and stokes version) and hold disjoint batches, e.g.
the shards of `stokes trace ... --shard I/N`. Shards that together hold
batches 0..B give exactly the bytes one run of B batches would have
written. The sidecar OUT.run.json sums the pieces' elapsed times, and
OUT.scene.json is the pieces' scene parameters (for `stokes report --param`).";

/// Merge tallies of one run (see LONG_HELP).
#[derive(Debug, clap::Args)]
#[command(after_long_help = LONG_HELP)]
pub struct Args {
    /// The tallies to merge.
    #[arg(required = true, value_name = "TALLY")]
    pub inputs: Vec<PathBuf>,
    /// The merged tally.
    #[arg(short = 'o', long = "output", value_name = "OUT.tally")]
    pub output: PathBuf,
    /// No summary line.
    #[arg(short, long)]
    pub quiet: bool,
}

pub fn run(args: Args) -> Result<()> {
    let mut inputs = args.inputs.clone();
    inputs.extend(args.inputs.iter().map(|p| tally::sidecar_path(p)));
    crate::files::guard_output(&args.output, crate::files::Kind::Tally, &inputs)?;
    crate::files::guard_output(
        &tally::sidecar_path(&args.output),
        crate::files::Kind::Json,
        &inputs,
    )?;
    let _lock = tally::TallyLock::acquire(&args.output, &crate::cmd::trace::lock_holder("merge"))?;
    let first_path = &args.inputs[0];
    let mut merged = tally::read_tally_file(first_path)?;
    for path in &args.inputs[1..] {
        let t = tally::read_tally_file(path)?;
        merged.merge(&t).map_err(|e| {
            anyhow::anyhow!(
                "{} cannot be merged with {}: {e}\n(merge only tallies of one scene, seed, mode and batch size, \
                 traced as disjoint shards, e.g. `stokes trace … --shard I/N`)",
                path.display(),
                first_path.display()
            )
        })?;
    }
    tally::write_tally_file(&args.output, &merged)
        .with_context(|| format!("writing the merged tally {}", args.output.display()))?;

    // The scene parameters (copied into metrics.json by `stokes analyze`): the
    // pieces are of one scene, so the first piece's file is every piece's.
    if let Ok(params) = std::fs::read(crate::scene_params::path_for(first_path)) {
        let p = crate::scene_params::path_for(&args.output);
        tally::write_atomic(&p, &params)
            .with_context(|| format!("cannot write {}", p.display()))?;
    }

    // The sidecar: total cost of the pieces, when every piece has one.
    let infos: Option<Vec<RunInfo>> = args
        .inputs
        .iter()
        .map(|p| crate::cmd::trace::run_record(p))
        .collect();
    if let Some(infos) = infos {
        let elapsed_s: f64 = infos.iter().map(|i| i.elapsed_s).sum();
        let last = infos.last().expect("at least one input");
        let info = RunInfo {
            elapsed_s,
            elapsed_s_last_run: infos.iter().map(|i| i.elapsed_s_last_run).sum(),
            photons_last_run: infos.iter().map(|i| i.photons_last_run).sum(),
            photons_per_s: infos.iter().map(|i| i.photons_last_run).sum::<u64>() as f64
                / elapsed_s.max(1e-9),
            photons_total: merged.photons(),
            threads: last.threads,
            host: last.host.clone(),
            producer: last.producer.clone(),
        };
        tally::write_run_sidecar(&args.output, &info)?;
    }

    if !args.quiet {
        let idx = merged.batch_indices();
        let contiguous = idx.iter().enumerate().all(|(i, &b)| b == i as u64);
        let coverage = if contiguous {
            format!("batches 0..{}, as one run would", idx.len())
        } else {
            let max = idx.last().copied().unwrap_or(0);
            let missing: Vec<String> = (0..max)
                .filter(|b| !merged.has_batch(*b))
                .take(8)
                .map(|b| b.to_string())
                .collect();
            format!(
                "{} batches, with gaps (missing {}…)",
                idx.len(),
                missing.join(", ")
            )
        };
        eprintln!(
            "{}: {} tallies merged, {} photons in {coverage}",
            args.output.display(),
            args.inputs.len(),
            merged.photons()
        );
    }
    if merged.batches.is_empty() {
        bail!("the merged tally holds no batches");
    }
    Ok(())
}
