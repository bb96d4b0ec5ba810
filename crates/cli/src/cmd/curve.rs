//! `stokes curve RUN.tally… -o DIR`: one concentration curve from several
//! reweighted runs of one scene at different volume fractions
//! (`analyze::curve::combined_curve`: the anchor runs of a per-photon
//! mixture summed, or independent runs mixed per point by their effective
//! sample sizes) → `curve.csv`,
//! `curve_optimum.json` and the plot `curve.svg`/`curve.png`, with a direct
//! sweep's runs beside the curve when `--sweep` names its report
//! (docs/reference.md).

use std::path::PathBuf;

use anyhow::{Context, Result};

const LONG_HELP: &str = "\
Every RUN is a tally of one scene traced with --reweight A..B:N (mono) at
its own --concentration c0; its points are the volume fractions s*c0.

Runs traced with --reweight-anchors (one run per anchor, every run with the
same anchors and the same points) are the parts of one estimate, combined
per photon by the balance heuristic (docs/physics.md 2.7, \"Combining runs
per photon\"): each point is their sum, exact with every anchor present.
The whole 0-20 % in 0.5 % steps from four runs (`make curve-study`):
  A=0.01,0.05,0.11,0.19
  --concentration 0.01 --reweight 0..20:41 --reweight-anchors $A
  --concentration 0.05 --reweight 0..4:41  --reweight-anchors $A
  --concentration 0.11 --reweight 0..1.8181818181818183:41 --reweight-anchors $A
  --concentration 0.19 --reweight 0..1.0526315789473684:41 --reweight-anchors $A
A missing or doubled anchor, or runs of other anchors or points, are refused.

Runs traced without --reweight-anchors are independent estimates. A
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

Outputs (all or nothing): curve.csv, curve_optimum.json, curve.svg and
curve.png, and with a far-field curve_angle.csv, .svg and .png, as `stokes
analyze` writes for one reweighted tally
(curve_optimum.json also lists the runs). The plot: R, G, B (relative to the
largest W) and d against the volume fraction in %, each a line with its
+-1 SE band, the effective sample size on the right-hand axis and the
curve's optimum of d with its error bars. --sweep DIR_OR_CSV adds a direct
sweep's runs (sweep.csv of `stokes report` over the volume fraction, or the
report directory holding it) as hollow circles with +-1 SE, and its optimum
(optimum.json beside sweep.csv, when there is one), on the same axes, and
prints z = (curve - sweep) / combined SE of R, G, B and d at the sweep's runs.";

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
    /// A direct sweep to draw beside the curve: `stokes report`'s sweep.csv
    /// (over the volume fraction) or the directory holding it (with its optimum.json).
    #[arg(long, value_name = "DIR_OR_CSV")]
    pub sweep: Option<PathBuf>,
    /// No summary line.
    #[arg(short, long)]
    pub quiet: bool,
}

pub fn run(args: Args) -> Result<()> {
    let sweep = match &args.sweep {
        Some(p) => analyze::output::report::read_sweep_overlay(p)
            .with_context(|| format!("cannot read the sweep {}", p.display()))?,
        None => Default::default(),
    };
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
    let summary = crate::cmd::analyze::write_curve_into(&curve, &args.output, &sweep)?;
    if !args.quiet && !sweep.points.is_empty() {
        crate::files::print(&comparison_table(
            &analyze::output::curve::compare_with_sweep(&curve, &sweep),
        ))?;
    }
    if !args.quiet {
        crate::files::print(&format!(
            "{summary}wrote {}/{{{}}} from {} runs{}\n",
            args.output.display(),
            crate::cmd::analyze::curve_file_list(&curve).trim_start_matches(", "),
            curve.runs.len(),
            if sweep.points.is_empty() {
                String::new()
            } else {
                format!(", beside the {} runs of the sweep", sweep.points.len())
            }
        ))?;
    }
    Ok(())
}

/// The table of the curve against the sweep's runs: per run, z of R, G, B
/// and d (the difference over the combined standard error), and a count.
fn comparison_table(rows: &[analyze::output::curve::SweepComparison]) -> String {
    use analyze::output::curve::COMPARED;
    if rows.is_empty() {
        return "  beside the sweep: none of its runs is at a point of the curve\n".into();
    }
    let mut t = format!(
        "  curve − sweep, in combined standard errors:\n  {:>8} {}\n",
        "c %",
        COMPARED.map(|n| format!("{n:>7}")).join(" ")
    );
    let (mut within, mut worst) = (0usize, (0.0f64, 0usize, 0usize));
    for (r, row) in rows.iter().enumerate() {
        t += &format!(
            "  {:>8.3} {}\n",
            100.0 * row.volume_fraction,
            row.z.map(|z| format!("{z:>+7.2}")).join(" ")
        );
        for (i, z) in row.z.iter().enumerate() {
            if z.abs() <= 3.0 {
                within += 1;
            }
            if !(z.abs() <= worst.0) {
                worst = (z.abs(), r, i);
            }
        }
    }
    let (z, r, i) = worst;
    t += &format!(
        "  {within} of {} within 3σ; largest |z| {z:.2} ({} at {:.3} %)\n",
        4 * rows.len(),
        COMPARED[i],
        100.0 * rows[r].volume_fraction
    );
    t
}
