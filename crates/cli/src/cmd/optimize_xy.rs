//! `stokes optimize SCENE --param A --range … --param B --range …
//! --target-cct K [--target-duv D] | --target-ansi NAME | --target-x X --target-y Y`:
//! two parameters (e.g. the volume fractions of a garnet and a red nitride)
//! that put the top face at a target chromaticity — two equations in two
//! unknowns, F(p) = (u − u*, v − v*) in CIE 1960 (u, v), solved by
//! `analyze::root2` (Newton with a finite-difference start and Broyden
//! updates). Every evaluation is a full `stokes run` into `OUT/eval-NN`
//! with the same seed (common random numbers), so F is smooth in p.
//!
//! The answer is the best evaluation, with the errors of p from the noise
//! of (u, v) there (delta method through the Jacobian), and its metrics:
//! CCT, Duv, lumens, Ra, R9, TM-30 Rf and Rg with their standard errors.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use serde::Serialize;

use analyze::numfmt;
use analyze::root2::{Root2Options, Root2Result, Root2Stop};

use super::optimize::{parse_range, scene_with, Args};
use super::optimize_eval::{say, strip_large_files, write_optimize_json, AtAnswer, Evaluator};

/// The target chromaticity, as given and in CIE 1960 (u, v).
#[derive(Debug, Clone, Serialize)]
struct Target {
    /// How it was given, e.g. `CCT 3000 K, Duv 0`.
    given: String,
    u_prime: f64,
    v_prime: f64,
    x: f64,
    y: f64,
    cct_k: f64,
    duv: f64,
}

impl Target {
    fn of(args: &Args) -> Result<Self> {
        let (given, (u_prime, v_prime)) = match (
            args.target_cct,
            args.target_ansi.as_deref(),
            args.target_x.zip(args.target_y),
        ) {
            (Some(k), None, None) => {
                if !(k.is_finite() && (1000.0..=100_000.0).contains(&k)) {
                    bail!("--target-cct {k}: give a CCT between 1000 and 100000 K");
                }
                let d = args.target_duv.unwrap_or(0.0);
                if !(d.is_finite() && d.abs() <= 0.05) {
                    bail!("--target-duv {d}: give a Duv within ±0.05");
                }
                (
                    format!("CCT {k} K, Duv {d}"),
                    spectra::color::uv_prime_of_cct_duv(k, d),
                )
            }
            (None, Some(name), None) if args.target_duv.is_none() => {
                let q = spectra::color::ansi_c78377_quadrangle_named(name).with_context(|| {
                    let names: Vec<&str> =
                        spectra::color::ansi_c78377_quadrangles().iter().map(|q| q.name).collect();
                    format!(
                        "--target-ansi {name}: not an ANSI C78.377-2017 nominal CCT; give one of {}",
                        names.join(", ")
                    )
                })?;
                let (t, d) = (q.target_cct_k, q.target_duv);
                (
                    format!("ANSI C78.377 {name} centre: CCT {t} K, Duv {d:.5}"),
                    spectra::color::uv_prime_of_cct_duv(t, d),
                )
            }
            (None, None, Some((x, y))) if args.target_duv.is_none() => {
                let den = -2.0 * x + 12.0 * y + 3.0;
                if !(x > 0.0 && y > 0.0 && x + y < 1.0 && den > 0.0) {
                    bail!("--target-x {x} --target-y {y}: not a chromaticity (x, y > 0, x + y < 1)");
                }
                (
                    format!("x = {x}, y = {y}"),
                    (4.0 * x / den, 9.0 * y / den),
                )
            }
            _ => bail!(
                "two parameters meet one target chromaticity: give --target-cct K (with --target-duv D, default 0), \
                 or --target-ansi 3000K, or --target-x X --target-y Y"
            ),
        };
        let den = 6.0 * u_prime - 16.0 * v_prime + 12.0;
        let (cct_k, duv) =
            spectra::color::cct_duv_ohno(u_prime, v_prime).unwrap_or((f64::NAN, f64::NAN));
        Ok(Target {
            given,
            u_prime,
            v_prime,
            x: 9.0 * u_prime / den,
            y: 4.0 * v_prime / den,
            cct_k,
            duv,
        })
    }
}

#[derive(Serialize)]
struct Answer2 {
    params: [String; 2],
    /// The best evaluation's parameter values …
    values: [f64; 2],
    /// … their standard errors from the noise of (u, v) there …
    stderr: [f64; 2],
    /// … and the correlation of the two errors.
    correlation: f64,
    /// One Newton step from the best evaluation (not evaluated).
    newton_estimate: [f64; 2],
    /// `converged` (within --tol-uv), `noise_floor`, `max_evaluations`, `singular`.
    stop: Root2Stop,
    /// Traces run (every evaluation is one `stokes run`).
    traces: usize,
}

#[derive(Serialize)]
struct Doc2<'a> {
    params: &'a [String],
    objective: String,
    target: Target,
    tol_uv: f64,
    seed: u64,
    photons: Option<u64>,
    answer: Answer2,
    at_answer: AtAnswer,
    best_run: PathBuf,
    runs: Vec<PathBuf>,
    result: &'a Root2Result,
}

/// Two parameters to a target chromaticity (see the module doc).
pub fn run(args: Args) -> Result<()> {
    let target = Target::of(&args)?;
    if !(args.tol_uv.is_finite() && args.tol_uv > 0.0) {
        bail!(
            "--tol-uv {}: give a positive distance in CIE 1960 (u, v), e.g. 0.0005",
            args.tol_uv
        );
    }
    if args.tol.is_some() {
        bail!(
            "--tol is the bracket width of a one-parameter search; two parameters stop at --tol-uv"
        );
    }
    let params = [args.param[0].clone(), args.param[1].clone()];
    if params[0] == params[1] {
        bail!(
            "--param {} is given twice: give two different parameters",
            params[0]
        );
    }
    let ranges = [parse_range(&args.range[0])?, parse_range(&args.range[1])?];
    let start = [
        0.5 * (ranges[0].0 + ranges[0].1),
        0.5 * (ranges[1].0 + ranges[1].1),
    ];
    // Refuse a bad scene before anything is written: every corner and the start.
    let mut seed = 0;
    for a in [ranges[0].0, ranges[0].1, start[0]] {
        for b in [ranges[1].0, ranges[1].1, start[1]] {
            let scene = scene_with(&scene_with(&args.scene, &params[0], a), &params[1], b);
            let loaded = crate::scene::load_scene(&scene).with_context(|| {
                format!("--param {} = {a}, --param {} = {b}", params[0], params[1])
            })?;
            seed = args.trace.seed.unwrap_or(loaded.spec.run.seed);
        }
    }
    let mut trace = args.trace.clone();
    trace.seed = Some(seed);
    let evaluator = Evaluator::new(
        &args.output,
        &args.scene,
        &params,
        trace,
        args.spectra.clone(),
        args.mesh.clone(),
    )?;
    let say = |line: String| say(args.json, line);
    let objective = format!(
        "top (u, v) at {} (u' = {:.5}, v' = {:.5})",
        target.given, target.u_prime, target.v_prime
    );
    say(format!(
        "target: {objective}; seed {seed}, the same for every evaluation"
    ))?;
    say(format!(
        "{:>4} {:>12} {:>12} {:>16} {:>18}",
        "eval", params[0], params[1], "CCT K", "Duv"
    ))?;
    let (tu, tv) = (target.u_prime, target.v_prime * 2.0 / 3.0);
    let opts = Root2Options {
        start,
        step: [
            0.1 * (ranges[0].1 - ranges[0].0),
            0.1 * (ranges[1].1 - ranges[1].0),
        ],
        lo: [ranges[0].0, ranges[1].0],
        hi: [ranges[0].1, ranges[1].1],
        tol: [args.tol_uv, args.tol_uv],
        noise_k: args.noise_k,
        max_evals: args.max_evals.unwrap_or(30).max(3),
    };
    let mut runs: Vec<(PathBuf, analyze::metrics::Metrics)> = Vec::new();
    let result = analyze::root2::solve(opts, |p| -> Result<([f64; 2], [f64; 2])> {
        let n_eval = runs.len() + 1;
        let scene = scene_with(&scene_with(&args.scene, &params[0], p[0]), &params[1], p[1]);
        let (dir, a) = evaluator.evaluate(n_eval, &scene).with_context(|| {
            format!(
                "evaluation {n_eval} at {} = {}, {} = {}",
                params[0], p[0], params[1], p[1]
            )
        })?;
        let t = &a.metrics.top;
        let f = [t.u_prime - tu, t.v_prime * 2.0 / 3.0 - tv];
        if !(f[0].is_finite() && f[1].is_finite()) {
            bail!("evaluation {n_eval}: no light left the top face (no chromaticity)");
        }
        say(format!(
            "{n_eval:>4} {:>12} {:>12} {:>16} {:>18}",
            numfmt::sig4(p[0]),
            numfmt::sig4(p[1]),
            numfmt::pm(t.cct_k, t.cct_k_stderr),
            numfmt::pm(t.duv, t.duv_stderr)
        ))?;
        let e = [t.u_prime_stderr, t.v_prime_stderr * 2.0 / 3.0];
        runs.push((dir, a.metrics));
        Ok((f, e))
    })?;
    let (best_dir, m) = &runs[result.best];
    let t = &m.top;
    let stop = match result.stop {
        Root2Stop::Converged => "u and v are within --tol-uv of the target",
        Root2Stop::NoiseFloor => "u and v are within the noise of the target (more photons would refine it)",
        Root2Stop::MaxEvaluations => "--max-evals was reached",
        Root2Stop::Singular => {
            "the two parameters move the colour the same way (or the answer is on the edge of a --range)"
        }
    };
    say(format!(
        "{} = {}, {} = {}  (correlation {:.2}; evaluation {} of {}, stopped because {stop})",
        params[0],
        numfmt::pm(result.p[0], result.p_stderr[0]),
        params[1],
        numfmt::pm(result.p[1], result.p_stderr[1]),
        result.p_correlation,
        result.best + 1,
        result.evaluations.len()
    ))?;
    let at_answer = AtAnswer::of(best_dir.clone(), t);
    say(format!("there: {}", at_answer.summary()))?;
    if result.stop != Root2Stop::Converged && result.stop != Root2Stop::NoiseFloor {
        say(
            "note: the target was not reached; widen the --range or allow more --max-evals".into(),
        )?;
    }
    let best_dir = best_dir.clone();
    strip_large_files(
        runs.iter().map(|(d, _)| d.as_path()),
        &best_dir,
        args.keep_all,
    )?;
    say(format!("best evaluation: {}", best_dir.display()))?;
    let doc = Doc2 {
        params: &args.param,
        objective,
        target,
        tol_uv: args.tol_uv,
        seed,
        photons: args.trace.photons,
        answer: Answer2 {
            params: params.clone(),
            values: result.p,
            stderr: result.p_stderr,
            correlation: result.p_correlation,
            newton_estimate: result.p_newton,
            stop: result.stop,
            traces: result.evaluations.len(),
        },
        at_answer,
        best_run: best_dir,
        runs: runs.into_iter().map(|(d, _)| d).collect(),
        result: &result,
    };
    write_optimize_json(&args.output, &doc, args.json)
}
