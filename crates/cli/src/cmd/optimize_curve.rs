//! `stokes optimize --param concentration --range A..B --one-run`: no
//! search; the optimum of d from the curve of one reweighted run at the
//! middle of the range (`analyze::curve`: d of the R, G, B fits against the
//! concentration, its error by the jackknife over batch groups).

use anyhow::{bail, Context, Result};
use serde::Serialize;

use analyze::numfmt;

use super::optimize::{Answer, Args};
use super::optimize_eval::{say, write_optimize_json, Evaluator};
use crate::cmd::trace::{ScaleGrid, TraceFlags};

/// Points of the default grid over --range.
pub const DEFAULT_POINTS: usize = 21;

/// optimize.json of a one-run answer.
#[derive(Serialize)]
struct CurveDoc<'a> {
    param: &'a str,
    objective: &'static str,
    /// `"one_reweighted_run"`.
    method: &'static str,
    seed: u64,
    photons: Option<u64>,
    /// The run's volume fraction c₀ (the middle of --range).
    base_volume_fraction: f64,
    /// The `--reweight` grid it was traced with.
    reweight: String,
    answer: Answer,
    channels: [&'static str; 3],
    fit: Option<analyze::fit::Optimum>,
    fit_error: Option<String>,
    best_run: std::path::PathBuf,
}

/// The one-run answer (see the module docs); `trace` has the seed fixed.
pub fn run(args: &Args, param: &str, (lo, hi): (f64, f64), mut trace: TraceFlags) -> Result<()> {
    if param != "concentration" {
        bail!("--one-run answers --param concentration only (the reweighted curve is over the first particle component's volume fraction); drop --one-run to search {param}");
    }
    if args.target_cct.is_some()
        || args.target_duv.is_some()
        || args.target_x.is_some()
        || args.target_y.is_some()
    {
        bail!("--one-run minimises d only; drop the --target-* options or --one-run");
    }
    if !(lo > 0.0) {
        bail!("--one-run needs --range A..B with A > 0 (the run is at the middle; a factor reaches 0)");
    }
    if trace.reweight_anchors.is_some() {
        bail!("--one-run traces one run at the middle of --range, not the anchors of a mixture: drop --reweight-anchors (trace the anchors with `stokes trace` and combine them with `stokes curve`)");
    }
    let c0 = 0.5 * (lo + hi);
    if trace.reweight.is_none() {
        let text = format!("{}..{}:{DEFAULT_POINTS}", lo / c0, hi / c0);
        let scales = tally::reweight::parse_scale_grid(&text)
            .map_err(|e| anyhow::anyhow!("--range {lo}..{hi}: {e}"))?;
        trace.reweight = Some(ScaleGrid { text, scales });
    }
    let grid = trace.reweight.as_ref().expect("set").text.clone();
    let seed = trace.seed.expect("the caller fixes the seed");
    let evaluator = Evaluator::new(
        &args.output,
        &args.scene,
        &[param.to_string()],
        trace,
        args.spectra.clone(),
        args.mesh.clone(),
    )?;
    let scene = super::optimize::scene_with(&args.scene, param, c0);
    let (dir, _) = evaluator
        .evaluate(1, &scene)
        .with_context(|| format!("the reweighted run at {param} = {c0} (--reweight {grid})"))?;
    let tally_path = dir.join("scene.tally");
    let t = tally::read_tally_file(&tally_path)
        .with_context(|| format!("cannot read {}", tally_path.display()))?;
    let curve = analyze::curve::curve(&t).with_context(|| {
        format!(
            "{}: --one-run needs a reweighted mono run (give --mode mono)",
            tally_path.display()
        )
    })?;
    let fit = curve.optimum();
    let answer = match &fit {
        Ok(o) if o.inside => Answer {
            x: o.x_opt,
            x_stderr: o.x_opt_stderr,
            method: "curve",
            at_range_edge: false,
        },
        Ok(o) => Answer {
            x: o.x_opt,
            x_stderr: f64::NAN,
            method: "edge",
            at_range_edge: true,
        },
        Err(e) => bail!("the curve of {} has no optimum of d: {e}", dir.display()),
    };
    let say = |line: String| say(args.json, line);
    let o = fit.as_ref().expect("matched");
    let (first, last) = (&curve.points[0], &curve.points[curve.points.len() - 1]);
    say(format!(
        "{param} = {}  (one reweighted run at {} over {} … {}, {} points; d of the R, G, B fits; jackknife over batch groups; seed {seed})",
        numfmt::pm(answer.x, answer.x_stderr),
        numfmt::sig4(c0),
        numfmt::sig4(first.volume_fraction),
        numfmt::sig4(last.volume_fraction),
        curve.points.len(),
    ))?;
    say(format!(
        "center.d there = {}",
        numfmt::pm(o.y_opt, o.y_opt_stderr)
    ))?;
    if answer.at_range_edge {
        say(format!("note: d is lowest at the end of the curve ({}): the optimum may lie outside --range; move it", numfmt::sig4(answer.x)))?;
    }
    let doc = CurveDoc {
        param,
        objective: "center.d",
        method: "one_reweighted_run",
        seed,
        photons: args.trace.photons,
        base_volume_fraction: c0,
        reweight: grid,
        answer,
        channels: ["center.R", "center.G", "center.B"],
        fit_error: None,
        fit: fit.ok(),
        best_run: dir,
    };
    write_optimize_json(&args.output, &doc, args.json)
}
