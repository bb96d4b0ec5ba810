//! `stokes curve RUN.tally… -o DIR`: one concentration curve from several
//! reweighted runs of one scene at different volume fractions
//! (`analyze::curve::combined_curve`: each point mixes the runs that have
//! it, weighted by their effective sample sizes) → `curve.csv` and
//! `curve_optimum.json` (docs/reference.md).

use std::path::PathBuf;

use anyhow::{Context, Result};

const LONG_HELP: &str = "\
Every RUN is a tally of one scene traced with --reweight A..B:N (mono) at
its own --concentration c0; its points are the volume fractions s*c0. A
volume fraction that several runs have (equal to 1e-9 relative) is one point
of the curve, the runs' estimates mixed with weights proportional to their
effective sample sizes there (docs/physics.md 2.7, \"Combining runs\"); the
others come from the one run that has them. Standard errors: each run's
batch-means errors, added in quadrature over the runs.

Choose the grids so that neighbouring runs share points, e.g. for 0-20 %
in 0.5 % steps from four runs (anchors equally spaced in sqrt(c), where
the weights' spread exp(tau (s-1)^2) is about even):
  --concentration 0.01 --reweight 0..3:7        0 ... 3 %
  --concentration 0.04 --reweight 0.25..2:15    1 ... 8 %
  --concentration 0.09 --reweight 0.5555555555555556..1.5555555555555556:19
                                                5 ... 14 %
  --concentration 0.16 --reweight 0.6875..1.25:19   11 ... 20 %
(write a factor that is not a short binary fraction to 16 digits, so that
s*c0 meets the other runs' points within 1e-9).

Outputs (all or nothing): curve.csv, curve_optimum.json, as `stokes analyze`
writes for one reweighted tally (curve_optimum.json also lists the runs).";

/// One curve from several reweighted runs (see LONG_HELP).
#[derive(Debug, clap::Args)]
#[command(after_long_help = LONG_HELP)]
pub struct Args {
    /// The reweighted tallies (`stokes trace --reweight`), one scene at several concentrations.
    #[arg(required = true, num_args = 1.., value_name = "RUN.tally")]
    pub tallies: Vec<PathBuf>,
    /// Output directory (made if missing).
    #[arg(short = 'o', long = "output", value_name = "DIR")]
    pub output: PathBuf,
    /// No summary line.
    #[arg(short, long)]
    pub quiet: bool,
}

pub fn run(args: Args) -> Result<()> {
    let tallies = args
        .tallies
        .iter()
        .map(|p| tally::read_tally_file(p).with_context(|| format!("cannot read {}", p.display())))
        .collect::<Result<Vec<_>>>()?;
    let refs: Vec<&tally::Tally> = tallies.iter().collect();
    let curve = analyze::curve::combined_curve(&refs).with_context(|| {
        format!(
            "cannot make one curve of {}",
            args.tallies
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )
    })?;
    crate::files::output_dir(&args.output)?;
    crate::cmd::analyze::guard_curve_outputs(&args.output, &args.tallies)?;
    let summary = crate::cmd::analyze::write_curve_into(&curve, &args.output)?;
    if !args.quiet {
        crate::files::print(&format!(
            "{summary}wrote {}/{{curve.csv, curve_optimum.json}} from {} runs\n",
            args.output.display(),
            curve.runs.len()
        ))?;
    }
    Ok(())
}
