//! `stokes report DIR… -o OUT`: gather the analyses of a sweep (the
//! directories `stokes analyze` wrote) into `sweep.csv`, plots (SVG + PNG),
//! a montage and the optimum concentration (`analyze::output::report`).

use std::path::PathBuf;

use anyhow::{bail, Context, Result};

const LONG_HELP: &str = "\
Each DIR is a directory written by `stokes analyze` (metrics.json, spectra.csv,
angular.csv, image.exr), or a metrics.json inside one. Outputs in OUT:
  sweep.csv                     one row per run, sorted by the parameter
  optimum.json                  the minimum of d of weighted quadratic fits of R, G and B
                                through the 5 runs around the smallest d (d is V-shaped at
                                its minimum, so it is not fitted itself), with its standard
                                error (delta method) and a parametric bootstrap (fixed seed)
The runs must be one sweep: one transport mode, and scenes (as recorded in
metrics.json's scene_params) that differ only in --param; anything else is
refused with the differences named.
A design study over several parameters (--param A --param B, or --param A,B):
sweep.csv and the table get one column per parameter, and optimum.json holds the
best run and the minimum of d of weighted quadratic response surfaces of R, G, B
in all the parameters (needs at least 3 values of each), with standard errors.
  rgbd, spectra, angular,       plots, each as .svg and .png (the PNG is the SVG rendered
  chromaticity                  with the built-in DejaVu Sans font)
  polar, color_over_angle       far-field plots of the run nearest the optimum, when its
                                directory has farfield.csv / color_over_angle.csv
  curve                         with --curve: a concentration curve of reweighted runs
                                (curve.csv of `stokes curve` or `stokes analyze`) with its
                                +-1 SE bands, ESS and optimum, the sweep's runs and optimum
                                on the same axes (.svg and .png; a sweep over the volume
                                fraction only)
  montage.png                   top-face images: normalised per image, and on one scale
  report.html                   one self-contained page: optimum, table, plots, montage";

/// Gather a sweep's analyses (see LONG_HELP).
#[derive(Debug, clap::Args)]
#[command(after_long_help = LONG_HELP)]
pub struct Args {
    /// Run directories (or their metrics.json files).
    #[arg(required = true, value_name = "DIR")]
    pub runs: Vec<PathBuf>,
    /// Output directory.
    #[arg(
        short = 'o',
        long = "output",
        value_name = "OUT",
        default_value = "report"
    )]
    pub output: PathBuf,
    /// The swept parameter: a metrics.json key path or a scene key path
    /// (`cap.height_mm`) [default: the volume fraction]; repeat it (or
    /// separate keys by commas) for a design study over several parameters.
    #[arg(long, value_name = "KEY", default_value = "volume_fraction", value_delimiter = ',', action = clap::ArgAction::Append)]
    pub param: Vec<String>,
    /// A concentration curve to draw beside the runs (curve.svg/png, in
    /// report.html): a curve.csv or the directory holding it (with its
    /// curve_optimum.json).
    #[arg(long, value_name = "DIR_OR_CSV")]
    pub curve: Option<PathBuf>,
    /// No table on stdout.
    #[arg(short, long)]
    pub quiet: bool,
}

pub fn run(args: Args) -> Result<()> {
    let params: Vec<&str> = args.param.iter().map(String::as_str).collect();
    if let Some(p) = params
        .iter()
        .enumerate()
        .find(|(i, p)| params[..*i].contains(p))
    {
        bail!("--param {} is given twice", p.1);
    }
    let curve = match &args.curve {
        Some(p) if params != ["volume_fraction"] => bail!(
            "--curve {}: a concentration curve can be drawn only beside a sweep over the volume fraction; this report is over --param {}",
            p.display(),
            params.join(",")
        ),
        Some(p) => Some(
            analyze::output::report::read_curve_input(p)
                .with_context(|| format!("cannot read the curve {}", p.display()))?,
        ),
        None => None,
    };
    let mut runs = Vec::new();
    for d in &args.runs {
        runs.push(
            analyze::output::report::read_run_params(d, &params)
                .with_context(|| format!("cannot report on {}", d.display()))?,
        );
    }
    for r in &runs {
        if let Some((p, _)) = params.iter().zip(&r.xs).find(|(_, x)| !x.is_finite()) {
            bail!(
                "{}: metrics.json has no number at `{p}` (neither a metrics key nor a recorded scene key); pass the swept parameter with --param, e.g. --param cap.height_mm",
                r.dir.display(),
            );
        }
    }
    analyze::output::report::check_one_study(&runs, &params)
        .context("cannot report these runs together")?;

    let (label, scale) = if params[0] == "volume_fraction" {
        ("volume fraction (%)", 100.0)
    } else {
        (params[0], 1.0)
    };
    let rep = analyze::output::report::write_report(
        &mut runs,
        &params,
        &args.output,
        label,
        scale,
        curve.as_ref(),
    )
    .with_context(|| format!("cannot write the report into {}", args.output.display()))?;
    if !args.quiet {
        out!("{}", rep.table)?;
        outln!(
            "wrote {} files into {}",
            rep.written.len(),
            args.output.display()
        )?;
    }
    Ok(())
}
