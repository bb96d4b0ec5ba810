//! `stokes optimize SCENE --param KEY --range A..B`: golden-section search
//! (`analyze::search`) for the parameter value that minimises the central
//! zone's deviation from white d, or meets a target CCT or Duv of the top
//! face. Every evaluation is a full `stokes run` into `OUT/eval-NN` with the
//! **same seed** (common random numbers), so the noise is a smooth function
//! of the parameter and does not send the search the wrong way.
//!
//! The answer is one number with its error: the minimum of the objective of
//! weighted quadratic fits of its smooth ingredients (R, G, B of the central
//! zone for d, top.cct_k or top.duv for a target) through the evaluations
//! nearest the best (`analyze::fit::fit_channels_minimum`), or the search's
//! final bracket when the fit does not determine an inner minimum.
//!
//! With `--target-x X --target-y Y` the one parameter is fitted to a
//! measured chromaticity (the calibration of a k scale): the objective is
//! the distance in CIE 1931 (x, y), fitted from top.x and top.y.
//!
//! With **two** parameters (`--param A --range … --param B --range …`) the
//! package is put at a target chromaticity, two equations in two unknowns
//! ([`super::optimize_xy`]).

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use serde::Serialize;

use analyze::numfmt;

use super::optimize_eval::{say, strip_large_files, write_optimize_json, AtAnswer, Evaluator};
use crate::cmd::run::TraceFlags;
use crate::scene::SceneArgs;

const LONG_HELP: &str = "\
KEY is `concentration` (the volume fraction of the first particle component,
as --concentration) or any scene key path accepted by --set, e.g.
cap.height_mm or cap.components.0.k.scale.value. The objective is center.d
unless --target-cct K (|top.cct_k - K|), --target-duv D (|top.duv - D|) or
--target-x X --target-y Y (the distance of top.x, top.y from (X, Y): the
calibration of a k scale to a measured sample) is given; its standard
error comes from the analysis.

Two parameters (--param A --range A0..A1 --param B --range B0..B1, e.g. the
volume fractions of two phosphors): the top face is put at a target
chromaticity — --target-cct K with --target-duv D (default 0), an ANSI
C78.377 bin centre --target-ansi 3000K, or --target-x X --target-y Y — by a
Newton-Broyden iteration on CIE 1960 (u, v) from the middle of the ranges;
it stops when both u and v are within --tol-uv (default 0.0005) or within
--noise-k standard errors, or after --max-evals. optimize.json then holds
the answer for both parameters with their errors and correlation, the
metrics there (lumens, Ra, R9, TM-30 Rf and Rg with their errors) and every
evaluation. The search stops when the bracket is narrower
than --tol, when the bracket is flat within --noise-k standard errors (the
noise floor: more photons would be needed; not before 5 evaluations), or
after --max-evals. All evaluations use one seed (--seed, else the scene's
run.seed), recorded in optimize.json.

The answer: the minimum of the objective of weighted quadratic fits of its
smooth ingredients (R, G, B for d — d itself is V-shaped at its minimum —,
top.cct_k or top.duv for a target) through all the evaluations, with its
standard error (delta method); when that minimum falls on the end of the
evaluated points, no number but a note that the optimum may lie outside
--range.

--one-run (--param concentration, d only): no search; one mono run at the
middle c0 of --range traced with --reweight (default: 21 factors from
A/c0 to B/c0, i.e. the whole range) into OUT/eval-01, and the answer is the
optimum of its curve (curve_optimum.json: d of the R, G, B fits against the
concentration, its error by the jackknife over batch groups). Keep --range
within about +-25 % of its middle: the reweighted errors grow away from c0.

Files: OUT/optimize.json (the answer, the fit, every evaluation; printed on
stdout instead of the table with --json) and OUT/eval-NN, one per
evaluation. The best evaluation keeps everything; the others keep their
small outputs (metrics.json, spectra.csv, angular.csv, image.png, enough
for `stokes report`) and lose their tally, .spectra, .ply and image.exr,
unless --keep-all. With --spectra/--mesh the stages that make them are
skipped (give them only when KEY does not change them: a concentration does
not change .spectra).";

/// Search a parameter (see LONG_HELP).
#[derive(Debug, clap::Args)]
#[command(after_long_help = LONG_HELP)]
pub struct Args {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// The parameter: `concentration` or a --set key path (give it twice for two parameters).
    #[arg(long, value_name = "KEY", required = true)]
    pub param: Vec<String>,
    /// Search interval A..B (one per --param, in order).
    #[arg(long, value_name = "A..B", required = true)]
    pub range: Vec<String>,
    /// Meet this top-face CCT (K) instead of minimising d (two parameters: with --target-duv).
    #[arg(long, value_name = "K")]
    pub target_cct: Option<f64>,
    /// Meet this top-face Duv instead of minimising d (two parameters: with --target-cct, default 0).
    #[arg(long, value_name = "D", allow_negative_numbers = true)]
    pub target_duv: Option<f64>,
    /// Meet this top-face CIE 1931 x (with --target-y).
    #[arg(long, value_name = "X", requires = "target_y")]
    pub target_x: Option<f64>,
    /// Meet this top-face CIE 1931 y (with --target-x).
    #[arg(long, value_name = "Y", requires = "target_x")]
    pub target_y: Option<f64>,
    /// Two parameters: meet the centre of this ANSI C78.377 bin (2700K … 6500K).
    #[arg(long, value_name = "NAME")]
    pub target_ansi: Option<String>,
    /// Two parameters: stop when u and v (CIE 1960) are this close to the target.
    #[arg(long, value_name = "D", default_value_t = 0.0005)]
    pub tol_uv: f64,
    /// Stop when the parameter is bracketed to this width [default: 1 % of the range].
    #[arg(long, value_name = "T")]
    pub tol: Option<f64>,
    /// Noise floor: a bracket flat within this many standard errors stops the search.
    #[arg(long, value_name = "K", default_value_t = 1.0)]
    pub noise_k: f64,
    /// At most this many evaluations (traces) [default: 20; two parameters: 30].
    #[arg(long, value_name = "N")]
    pub max_evals: Option<usize>,
    /// Output directory.
    #[arg(
        short = 'o',
        long = "output",
        value_name = "DIR",
        default_value = "optimize"
    )]
    pub output: PathBuf,
    #[command(flatten)]
    pub trace: TraceFlags,
    /// Use this .spectra for every evaluation.
    #[arg(long, value_name = "FILE.spectra")]
    pub spectra: Option<PathBuf>,
    /// Use this .ply for every evaluation.
    #[arg(long, value_name = "FILE.ply")]
    pub mesh: Option<PathBuf>,
    /// Keep every evaluation's tally, .spectra, .ply and image.exr (default:
    /// only the best evaluation's).
    #[arg(long)]
    pub keep_all: bool,
    /// Print optimize.json on stdout (the progress table goes to stderr).
    #[arg(long)]
    pub json: bool,
    /// No search: the answer from one reweighted run at the middle of
    /// --range (--param concentration, objective d, mono): its curve's
    /// optimum (--reweight, default the factors covering --range in 21 points).
    #[arg(long)]
    pub one_run: bool,
}

/// Parses `A..B`.
pub fn parse_range(s: &str) -> Result<(f64, f64)> {
    let (a, b) = s
        .split_once("..")
        .with_context(|| format!("--range `{s}`: expected A..B, e.g. 0.02..0.2"))?;
    let a: f64 = a
        .trim()
        .parse()
        .with_context(|| format!("--range `{s}`: `{a}` is not a number"))?;
    let b: f64 = b
        .trim()
        .parse()
        .with_context(|| format!("--range `{s}`: `{b}` is not a number"))?;
    if !(a.is_finite() && b.is_finite() && a < b) {
        bail!("--range `{s}`: need finite A < B");
    }
    Ok((a, b))
}

/// The noise floor does not stop the search before this many evaluations.
const MIN_EVALS: usize = 5;

/// What a one-parameter search minimises.
#[derive(Debug, Clone, Copy)]
enum Objective {
    /// center.d
    White,
    /// |top.cct_k − K|
    Cct(f64),
    /// |top.duv − D|
    Duv(f64),
    /// distance of (top.x, top.y) from (X, Y)
    Xy(f64, f64),
}

impl Objective {
    fn of(args: &Args) -> Result<Self> {
        if args.target_ansi.is_some() {
            bail!("--target-ansi needs two parameters (e.g. the volume fractions of two phosphors); for one give --target-cct or --target-duv");
        }
        Ok(
            match (args.target_cct, args.target_duv, args.target_x.zip(args.target_y)) {
                (None, None, None) => Objective::White,
                (Some(k), None, None) => Objective::Cct(k),
                (None, Some(d), None) => Objective::Duv(d),
                (None, None, Some((x, y))) => Objective::Xy(x, y),
                _ => bail!(
                    "one parameter meets one target: give one of --target-cct, --target-duv, --target-x/--target-y (a CCT and a Duv together need two parameters)"
                ),
            },
        )
    }

    fn name(&self) -> String {
        match self {
            Objective::White => "center.d".to_string(),
            Objective::Cct(k) => format!("|top.cct_k - {k}|"),
            Objective::Duv(d) => format!("|top.duv - {d}|"),
            Objective::Xy(x, y) => format!("|top.(x, y) - ({x}, {y})|"),
        }
    }

    /// The metrics.json keys the answer is fitted from.
    fn channel_keys(&self) -> Vec<&'static str> {
        match self {
            Objective::White => vec!["center.R", "center.G", "center.B"],
            Objective::Cct(_) => vec!["top.cct_k"],
            Objective::Duv(_) => vec!["top.duv"],
            Objective::Xy(..) => vec!["top.x", "top.y"],
        }
    }

    /// The channels and their standard errors.
    fn channels(&self, m: &analyze::metrics::Metrics) -> (Vec<f64>, Vec<f64>) {
        match self {
            Objective::White => (
                vec![m.center.R, m.center.G, m.center.B],
                vec![m.center.R_stderr, m.center.G_stderr, m.center.B_stderr],
            ),
            Objective::Cct(_) => (vec![m.top.cct_k], vec![m.top.cct_k_stderr]),
            Objective::Duv(_) => (vec![m.top.duv], vec![m.top.duv_stderr]),
            Objective::Xy(..) => (vec![m.top.x, m.top.y], vec![m.top.x_stderr, m.top.y_stderr]),
        }
    }

    /// The objective of the channel values.
    fn of_channels(&self, v: &[f64]) -> f64 {
        match *self {
            Objective::White => spectra::color::deviation_from_white([v[0], v[1], v[2]]),
            Objective::Cct(k) => (v[0] - k).abs(),
            Objective::Duv(d) => (v[0] - d).abs(),
            Objective::Xy(x, y) => (v[0] - x).hypot(v[1] - y),
        }
    }

    /// The objective of an evaluation and its standard error.
    fn value(&self, m: &analyze::metrics::Metrics) -> (f64, f64) {
        match *self {
            Objective::White => (m.center.d, m.center.d_stderr),
            Objective::Cct(k) => ((m.top.cct_k - k).abs(), m.top.cct_k_stderr),
            Objective::Duv(d) => ((m.top.duv - d).abs(), m.top.duv_stderr),
            Objective::Xy(x, y) => {
                let (dx, dy) = (m.top.x - x, m.top.y - y);
                let r = dx.hypot(dy);
                let e = (dx * m.top.x_stderr).hypot(dy * m.top.y_stderr) / r;
                (
                    r,
                    if r > 0.0 {
                        e
                    } else {
                        m.top.x_stderr.hypot(m.top.y_stderr)
                    },
                )
            }
        }
    }
}

/// The scene with parameter `param` set to `x` (`concentration` or a --set key).
pub(crate) fn scene_with(scene: &SceneArgs, param: &str, x: f64) -> SceneArgs {
    let mut scene = scene.clone();
    if param == "concentration" {
        scene.concentration = Some(x);
    } else {
        scene.set.push(format!("{param}={x}"));
    }
    scene
}

/// True when `param` changes neither the `.spectra` nor the mesh: a volume
/// fraction (trace applies it to the number density).
pub(crate) fn keeps_optics(param: &str) -> bool {
    param == "concentration"
        || (param.starts_with("cap.components.") && param.ends_with(".volume_fraction"))
}

/// The one answer of optimize.json.
#[derive(Serialize)]
pub(crate) struct Answer {
    pub x: f64,
    pub x_stderr: f64,
    /// `fit` (the minimum of the objective of the channel fits), `edge` (the
    /// fits are lowest at the end of the evaluated points: x is that point,
    /// no error, the optimum may lie beyond), `bracket` (the final
    /// bracket's midpoint ± half its width, when there is no fit) or, with
    /// `--one-run`, `curve` (the curve's optimum inside its points).
    pub method: &'static str,
    /// True when the answer is at an end of what was evaluated (see
    /// `method`): the optimum may lie outside --range.
    pub at_range_edge: bool,
}

/// One evaluation's run and the channels the answer is fitted from.
#[derive(Serialize)]
struct Run {
    dir: PathBuf,
    x: f64,
    /// Its top face's metrics.
    #[serde(skip)]
    top: analyze::metrics::Top,
    channels: Vec<f64>,
    channels_stderr: Vec<f64>,
    /// False when its large files were removed (not the best, no --keep-all).
    complete: bool,
}

#[derive(Serialize)]
struct Doc<'a> {
    param: &'a str,
    objective: String,
    seed: u64,
    photons: Option<u64>,
    answer: Answer,
    /// Names of the fitted channels (metrics.json keys).
    channels: Vec<&'static str>,
    fit: Option<analyze::fit::Optimum>,
    fit_error: Option<String>,
    best_run: PathBuf,
    /// The best evaluation's top-face metrics.
    at_best: AtAnswer,
    runs: Vec<Run>,
    result: &'a analyze::search::SearchResult,
}

/// The large files of a run directory (the small ones are enough for `stokes report`).
pub(crate) const LARGE_FILES: [&str; 6] = [
    "scene.tally",
    "scene.tally.run.json",
    "scene.tally.scene.json",
    "scene.spectra",
    "scene.ply",
    "image.exr",
];

pub fn run(args: Args) -> Result<()> {
    if args.param.len() != args.range.len() {
        bail!(
            "{} --param but {} --range: give one --range A..B after each --param",
            args.param.len(),
            args.range.len()
        );
    }
    if args
        .param
        .iter()
        .any(|p| p == "concentration" && args.scene.concentration.is_some())
    {
        bail!("--param concentration and --concentration both given: drop --concentration");
    }
    match args.param.len() {
        1 => {}
        2 => return super::optimize_xy::run(args),
        n => bail!(
            "{n} --param given: optimize searches one parameter, or two to a target chromaticity"
        ),
    }
    let (param, range) = (args.param[0].clone(), args.range[0].clone());
    let (lo, hi) = parse_range(&range)?;
    let tol = args.tol.unwrap_or(0.01 * (hi - lo));
    if !(tol > 0.0) {
        bail!("--tol must be positive");
    }
    let max_evals = args.max_evals.unwrap_or(20);
    let target = Objective::of(&args)?;
    let objective = target.name();
    let channel_keys = target.channel_keys();
    // Refuse a bad scene or --param before anything is created in the output
    // directory: check the scene with the parameter at both ends of the range
    // and its midpoint (the same scene validation as every stage); the seed
    // is the midpoint scene's.
    let mut seed = 0;
    for x in [lo, hi, 0.5 * (lo + hi)] {
        let scene = scene_with(&args.scene, &param, x);
        let loaded = crate::scene::load_scene(&scene)
            .with_context(|| format!("--param {param} = {x} in --range {range}"))?;
        seed = args.trace.seed.unwrap_or(loaded.spec.run.seed);
    }
    let mut trace = args.trace.clone();
    trace.seed = Some(seed);
    if args.one_run {
        return super::optimize_curve::run(&args, &param, (lo, hi), trace);
    }
    let evaluator = Evaluator::new(
        &args.output,
        &args.scene,
        std::slice::from_ref(&param),
        trace,
        args.spectra.clone(),
        args.mesh.clone(),
    )?;
    // The table goes to stdout, or to stderr when stdout carries the JSON.
    let say = |line: String| say(args.json, line);
    say(format!(
        "{:>4} {:>12} {:>20}   (seed {seed}, same for every evaluation)",
        "eval", param, objective
    ))?;
    let opts = analyze::search::SearchOptions {
        lo,
        hi,
        tol,
        max_evals: max_evals.max(2),
        min_evals: MIN_EVALS.min(max_evals.max(2)),
        noise_k: args.noise_k,
    };
    let mut runs: Vec<Run> = Vec::new();
    let result = analyze::search::golden_section(opts, |x| -> Result<(f64, f64)> {
        let n_eval = runs.len() + 1;
        let scene = scene_with(&args.scene, &param, x);
        let (dir, a) = evaluator
            .evaluate(n_eval, &scene)
            .with_context(|| format!("evaluation {n_eval} at {param} = {x}"))?;
        let m = &a.metrics;
        let (v, e) = target.value(m);
        if !v.is_finite() {
            bail!("evaluation {n_eval} at {param} = {x}: the objective is not a number (no light in the zone, or no CCT)");
        }
        let (channels, channels_stderr) = target.channels(m);
        runs.push(Run {
            dir,
            x,
            top: m.top.clone(),
            channels,
            channels_stderr,
            complete: true,
        });
        say(format!(
            "{n_eval:>4} {:>12} {:>20}",
            numfmt::sig4(x),
            numfmt::pm(v, e)
        ))?;
        Ok((v, e))
    })?;

    // The answer: the objective of the channel fits, minimised.
    let samples: Vec<analyze::fit::ChannelSample> = runs
        .iter()
        .map(|r| analyze::fit::ChannelSample {
            x: r.x,
            values: r.channels.clone(),
            sigmas: r.channels_stderr.clone(),
        })
        .collect();
    let objective_of = move |v: &[f64]| target.of_channels(v);
    // Every evaluation takes part: the golden section's first points span the
    // range, which keeps the channel fits from following the noise of the
    // final, narrow bracket.
    let fit = analyze::fit::fit_channels_minimum(
        &samples,
        &channel_keys,
        &objective_of,
        runs.len(),
        1000,
        seed,
    );
    let best_i = (0..result.evaluations.len())
        .min_by(|&a, &b| {
            result.evaluations[a]
                .value
                .total_cmp(&result.evaluations[b].value)
        })
        .expect("two evaluations");
    let best_x = result.evaluations[best_i].x;
    // At the range's edge: the fitted minimum falls on the lowest (highest)
    // evaluated point, or, without a fit, the bracket reaches an end of
    // --range on the side of the best evaluation.
    let edge = 0.02 * (hi - lo);
    let xs: Vec<f64> = result.evaluations.iter().map(|e| e.x).collect();
    let (x_min, x_max) = xs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let (nearest_lo, nearest_hi) = (x_min == best_x, x_max == best_x);
    let at_range_edge = match &fit {
        Ok(o) => !o.inside,
        Err(_) => {
            (result.bracket_lo - lo < edge && nearest_lo)
                || (hi - result.bracket_hi < edge && nearest_hi)
        }
    };
    let answer = match &fit {
        Ok(o) if o.inside && o.x_opt_stderr.is_finite() => Answer {
            x: o.x_opt,
            x_stderr: o.x_opt_stderr,
            method: "fit",
            at_range_edge,
        },
        Ok(o) if !o.inside => Answer {
            x: o.x_opt,
            x_stderr: f64::NAN,
            method: "edge",
            at_range_edge,
        },
        _ => Answer {
            x: result.x,
            x_stderr: result.x_halfwidth,
            method: "bracket",
            at_range_edge,
        },
    };
    let stop = match result.stop {
        analyze::search::StopReason::Tolerance => "the bracket reached --tol",
        analyze::search::StopReason::NoiseFloor => {
            "the bracket is flat within the noise (more photons would narrow it)"
        }
        analyze::search::StopReason::MaxEvaluations => "--max-evals was reached",
    };
    let how = match (&fit, answer.method) {
        (Ok(o), "fit") => format!(
            "minimum of {objective} of weighted quadratic fits of {} through the {} evaluations {} … {}; delta method{}",
            channel_keys.join(", "),
            o.fit_x.len(),
            numfmt::sig4(o.fit_x[0]),
            numfmt::sig4(o.fit_x[o.fit_x.len() - 1]),
            if o.channels.iter().all(|c| c.dof == 0) {
                "; 3 points determine each fit exactly, so the error is the noise's, not the model's"
            } else {
                ""
            }
        ),
        (Ok(_), "edge") => String::new(),
        (Ok(_), _) => "the final bracket: the fit has no error".to_string(),
        (Err(e), _) => format!("the final bracket ({e})"),
    };
    if answer.method == "edge" {
        let end = if (answer.x - x_min).abs() <= (answer.x - x_max).abs() {
            lo
        } else {
            hi
        };
        say(format!(
            "{param}: no minimum inside the evaluated points: {objective} keeps falling toward {param} = {} (the fits of {} through all {} evaluations are lowest at the evaluation {}); the optimum may lie outside --range {range}: widen the range",
            numfmt::sig4(end),
            channel_keys.join(", "),
            result.evaluations.len(),
            numfmt::sig4(answer.x),
        ))?;
    } else {
        say(format!(
            "{param} = {}  ({how}; {} evaluations, stopped because {stop}; final bracket {} … {})",
            numfmt::pm(answer.x, answer.x_stderr),
            result.evaluations.len(),
            numfmt::sig4(result.bracket_lo),
            numfmt::sig4(result.bracket_hi),
        ))?;
        // (For a target, the objective |q − q*| of the fit is 0 at its root
        // by construction: the metrics below say how close the run came.)
        if let (Ok(o), "fit", Objective::White | Objective::Xy(..)) = (&fit, answer.method, target)
        {
            say(format!(
                "{objective} there = {}",
                numfmt::pm(o.y_opt, o.y_opt_stderr)
            ))?;
        }
        if answer.at_range_edge {
            say(format!("note: the answer is at the edge of --range {range}: the optimum may lie outside it; widen the range"))?;
        }
    }
    // Keep the best run whole, the others' small outputs only.
    let best_dir = runs[best_i].dir.clone();
    if strip_large_files(
        runs.iter().map(|r| r.dir.as_path()),
        &best_dir,
        args.keep_all,
    )? {
        for r in runs.iter_mut().filter(|r| r.dir != best_dir) {
            r.complete = false;
        }
    }
    let at_best = AtAnswer::of(best_dir.clone(), &runs[best_i].top);
    say(format!(
        "at the best evaluation ({param} = {}): {}",
        numfmt::sig4(best_x),
        at_best.summary()
    ))?;
    say(format!(
        "best evaluation: {} ({param} = {}){}",
        best_dir.display(),
        numfmt::sig4(best_x),
        if args.keep_all {
            ""
        } else {
            "; the other evaluations keep only their small outputs (--keep-all keeps everything)"
        }
    ))?;
    let doc = Doc {
        param: &param,
        objective,
        seed,
        photons: args.trace.photons,
        answer,
        channels: channel_keys,
        fit_error: fit.as_ref().err().map(|e| e.to_string()),
        fit: fit.ok(),
        best_run: best_dir,
        at_best,
        runs,
        result: &result,
    };
    write_optimize_json(&args.output, &doc, args.json)
}
