//! `stokes optimize SCENE --param KEY --range A..B`: golden-section search
//! (`analyze::search`) for the parameter value that minimises the central
//! zone's deviation from white d, or meets a target CCT or Duv of the top
//! face. Every evaluation is a full `stokes run` into `OUT/eval-NN` with the
//! **same seed** (common random numbers), so the noise is a smooth function
//! of the parameter and does not send the search the wrong way.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use serde::Serialize;

use crate::cmd::run::{run_pipeline, TraceFlags};
use crate::scene::SceneArgs;

const LONG_HELP: &str = "\
KEY is `concentration` (the volume fraction of the first particle component,
as --concentration) or any scene key path accepted by --set, e.g.
cap.height_mm. The objective is center.d unless --target-cct K
(|top.cct_k - K|) or --target-duv D (|top.duv - D|) is given; its standard
error comes from the analysis. The search stops when the bracket is narrower
than --tol, when the bracket is flat within --noise-k standard errors (the
noise floor: more photons would be needed), or after --max-evals. Each
evaluation's outputs stay in OUT/eval-NN; OUT/optimize.json holds the path.
With --spectra/--mesh the stages that make them are skipped (give them only
when KEY does not change them: a concentration does not change .spectra).";

/// Search a parameter (see LONG_HELP).
#[derive(Debug, clap::Args)]
#[command(after_long_help = LONG_HELP)]
pub struct Args {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// The parameter: `concentration` or a --set key path.
    #[arg(long, value_name = "KEY")]
    pub param: String,
    /// Search interval A..B.
    #[arg(long, value_name = "A..B")]
    pub range: String,
    /// Meet this top-face CCT (K) instead of minimising d.
    #[arg(long, value_name = "K", conflicts_with = "target_duv")]
    pub target_cct: Option<f64>,
    /// Meet this top-face Duv instead of minimising d.
    #[arg(long, value_name = "D")]
    pub target_duv: Option<f64>,
    /// Stop when the parameter is bracketed to this width [default: 1 % of the range].
    #[arg(long, value_name = "T")]
    pub tol: Option<f64>,
    /// Noise floor: a bracket flat within this many standard errors stops the search.
    #[arg(long, value_name = "K", default_value_t = 1.0)]
    pub noise_k: f64,
    /// At most this many evaluations (traces).
    #[arg(long, value_name = "N", default_value_t = 20)]
    pub max_evals: usize,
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

#[derive(Serialize)]
struct Doc<'a> {
    param: &'a str,
    objective: String,
    seed: Option<u64>,
    result: &'a analyze::search::SearchResult,
}

pub fn run(args: Args) -> Result<()> {
    let (lo, hi) = parse_range(&args.range)?;
    let tol = args.tol.unwrap_or(0.01 * (hi - lo));
    if !(tol > 0.0) {
        bail!("--tol must be positive");
    }
    if args.param == "concentration" && args.scene.concentration.is_some() {
        bail!("--param concentration and --concentration both given: drop --concentration");
    }
    let objective = match (args.target_cct, args.target_duv) {
        (Some(k), _) => format!("|top.cct_k - {k}|"),
        (_, Some(d)) => format!("|top.duv - {d}|"),
        _ => "center.d".to_string(),
    };
    // Refuse a bad scene or --param before anything is created in the output
    // directory: check the scene with the parameter at both ends of the range
    // and its midpoint (the same scene validation as every stage).
    for x in [lo, 0.5 * (lo + hi), hi] {
        let mut scene = args.scene.clone();
        if args.param == "concentration" {
            scene.concentration = Some(x);
        } else {
            scene.set.push(format!("{}={x}", args.param));
        }
        crate::scene::load_scene(&scene).with_context(|| {
            format!(
                "--param {} = {x} in --range {}",
                args.param, args.range
            )
        })?;
    }
    std::fs::create_dir_all(&args.output)
        .with_context(|| format!("cannot create {}", args.output.display()))?;
    // A concentration changes neither the optical data per particle nor the
    // mesh (trace rescales the number density), so make them once.
    let (mut spectra, mut mesh) = (args.spectra.clone(), args.mesh.clone());
    if args.param == "concentration" {
        for (stage, slot, name) in [
            ("spectra", &mut spectra, "scene.spectra"),
            ("mesh", &mut mesh, "scene.ply"),
        ] {
            if slot.is_none() {
                let p = args.output.join(name);
                let mut a = crate::cmd::run::scene_args(&args.scene);
                a.extend(["-o".into(), p.clone().into()]);
                crate::cmd::run::stage(stage, a, true)?;
                *slot = Some(p);
            }
        }
    }
    let mut n_eval = 0usize;
    outln!(
        "{:>4} {:>12} {:>14} {:>12}",
        "eval", args.param, objective, "stderr"
    )?;
    let opts = analyze::search::SearchOptions {
        lo,
        hi,
        tol,
        max_evals: args.max_evals.max(2),
        noise_k: args.noise_k,
    };
    let result = analyze::search::golden_section(opts, |x| -> Result<(f64, f64)> {
        n_eval += 1;
        let mut scene = args.scene.clone();
        if args.param == "concentration" {
            scene.concentration = Some(x);
        } else {
            scene.set.push(format!("{}={x}", args.param));
        }
        let dir = args.output.join(format!("eval-{n_eval:02}"));
        let a = run_pipeline(
            &scene,
            &dir,
            &args.trace,
            spectra.as_deref(),
            mesh.as_deref(),
            true,
        )
        .with_context(|| format!("evaluation {n_eval} at {} = {x}", args.param))?;
        let m = &a.metrics;
        let (v, e) = match (args.target_cct, args.target_duv) {
            (Some(k), _) => ((m.top.cct_k - k).abs(), m.top.cct_k_stderr),
            (_, Some(d)) => ((m.top.duv - d).abs(), m.top.duv_stderr),
            _ => (m.center.d, m.center.d_stderr),
        };
        if !v.is_finite() {
            bail!("evaluation {n_eval} at {} = {x}: the objective is not a number (no light in the zone, or no CCT)", args.param);
        }
        outln!("{n_eval:>4} {x:>12.6} {v:>14.6} {e:>12.6}")?;
        Ok((v, e))
    })?;
    outln!(
        "{} = {:.6} ± {:.6} (bracket {:.6} … {:.6}, stopped by {:?}); best evaluated {:.6} → {:.6} ± {:.6}",
        args.param, result.x, result.x_halfwidth, result.bracket_lo, result.bracket_hi, result.stop, result.best_x, result.best_value, result.best_stderr
    )?;
    let edge = 0.02 * (hi - lo);
    if result.bracket_lo - lo < edge || hi - result.bracket_hi < edge {
        outln!("note: the answer is at the edge of --range {}: the optimum may lie outside it; widen the range", args.range)?;
    }
    if let Some(p) = &result.parabola {
        outln!(
            "parabola through the evaluations near the best: {} = {:.6} ± {:.6}",
            args.param, p.x_opt, p.x_opt_stderr
        )?;
    }
    let doc = Doc {
        param: &args.param,
        objective,
        seed: args.trace.seed,
        result: &result,
    };
    let json = serde_json::to_string_pretty(&doc)? + "\n";
    analyze::output::atomic_write(&args.output.join("optimize.json"), json.as_bytes())?;
    out!("{json}")?;
    Ok(())
}
