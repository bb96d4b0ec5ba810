//! `stokes bench`: single-thread speed of the transport and the poly/mono
//! efficiency on the central-zone d. Prints photons/s and
//! collision events/s for (a) the bare random walk — the speed limit —,
//! (b) the transport kernel in an unbounded medium, (c) a reference scene in
//! both modes, each as a fraction of (a), and the efficiency 1/(Var(d) × time)
//! of d for poly and mono with their ratio — d and its standard error are
//! `analyze`'s (`center.d`, `center.d_stderr` of metrics.json: batch means
//! with the delta method, `analyze::stats`), so `Mode::DEFAULT` rests on the
//! estimator every run reports. The reference scene is a built-in
//! equivalent of `white-led.toml` (bulk HG g = 0.87, μ_s = 25/mm, absorption
//! band and Gaussian-shift EEM), or a scene file with its `.spectra`.

use std::path::PathBuf;

use anyhow::{Context, Result};
use tally::{Mode, Tally};
use trace::bench::{self, Throughput};
use trace::transport::Transport;

use crate::scene::{self, SceneArgs};
use crate::trace_setup::{self, GeometryChoice, TraceInputs};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scene to use as the reference scene [default: the built-in white-LED-like scene].
    #[arg(value_name = "SCENE")]
    pub scene: Option<PathBuf>,
    /// Optical data of SCENE [default: SCENE with extension .spectra].
    #[arg(long, value_name = "FILE.spectra")]
    pub spectra: Option<PathBuf>,
    /// Override a scene key of SCENE (dotted path), repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Volume fraction of the first particle component of SCENE.
    #[arg(long, value_name = "F")]
    pub concentration: Option<f64>,
    /// Photons per mode on the reference scene (split into --batches batches).
    #[arg(long, value_name = "N", default_value_t = 100_000)]
    pub photons: u64,
    /// Batches per mode (for Var(d) by batch means; at least 20).
    #[arg(long, value_name = "B", default_value_t = 20)]
    pub batches: u64,
    /// Turns of the bare random walk.
    #[arg(long, value_name = "N", default_value_t = 20_000_000)]
    pub walk_events: u64,
    /// Photons of the unbounded-medium walk (≈ 100 collisions each).
    #[arg(long, value_name = "N", default_value_t = 100_000)]
    pub infinite_photons: u64,
    /// Runs of each timing; the fastest is reported (the machine is shared).
    #[arg(long, value_name = "N", default_value_t = 3)]
    pub repeat: u32,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Time only this mode on the reference scene and the unbounded medium
    /// (no efficiency comparison): a quicker speed check.
    #[arg(long, value_name = "MODE")]
    pub mode: Option<Mode>,
}

fn line(name: &str, t: &Throughput, limit: f64) -> String {
    format!(
        "{name:<34} {:>12.0} {:>14.0} {:>8.3}",
        t.photons_per_s(),
        t.events_per_s(),
        t.events_per_s() / limit
    )
}

fn scene_label(args: &Args) -> String {
    match &args.scene {
        Some(p) => p.display().to_string(),
        None => "built-in white-LED-like (12 %)".to_string(),
    }
}

fn throughput_json(t: &Throughput, limit: f64) -> serde_json::Value {
    serde_json::json!({
        "photons": t.photons, "events": t.events, "seconds": t.seconds,
        "photons_per_s": t.photons_per_s(), "events_per_s": t.events_per_s(),
        "fraction_of_limit": t.events_per_s() / limit,
    })
}

/// The table's title, column heads and the speed-limit row.
fn print_header(repeat: u32, scene: &str, limit: f64) -> Result<()> {
    outln!("stokes bench — one thread, fastest of {repeat} runs; reference scene: {scene}")?;
    outln!(
        "{:<34} {:>12} {:>14} {:>8}",
        "",
        "photons/s",
        "events/s",
        "÷ limit"
    )?;
    outln!(
        "{:<34} {:>12} {:>14.0} {:>8.3}",
        "(a) bare random walk (limit)",
        "-",
        limit,
        1.0
    )
}

/// The `--mode` report: speeds only.
fn print_one_mode(
    args: &Args,
    mode: Mode,
    limit: f64,
    walk: &Throughput,
    inf: &Throughput,
    reference: &Throughput,
    farfield: &(Throughput, Throughput),
) -> Result<()> {
    if args.json {
        let v = serde_json::json!({
            "threads": 1,
            "reference_scene": scene_label(args),
            "mode": mode.as_str(),
            "bare_walk": throughput_json(walk, limit),
            "infinite": throughput_json(inf, limit),
            "reference": throughput_json(reference, limit),
            "farfield": farfield_json(farfield, limit),
        });
        outln!("{}", serde_json::to_string_pretty(&v)?)?;
        return Ok(());
    }
    print_header(args.repeat.max(1), &scene_label(args), limit)?;
    let m = mode.as_str();
    outln!(
        "{}",
        line(&format!("(b) unbounded medium, {m}"), inf, limit)
    )?;
    outln!(
        "{}",
        line(&format!("(c) reference scene, {m}"), reference, limit)
    )?;
    print_farfield(m, farfield, limit)
}

/// (d): the reference scene's photons/s without and with a far-field.
fn print_farfield(mode: &str, (off, on): &(Throughput, Throughput), limit: f64) -> Result<()> {
    outln!(
        "{}",
        line(&format!("(d) far-field off, {mode} (+adds)"), off, limit)
    )?;
    outln!(
        "{}",
        line(&format!("(d) far-field 5°×24 on, {mode}"), on, limit)
    )?;
    outln!(
        "  far-field on/off photons/s = {:.3} (slowdown {:.1} %)",
        on.photons_per_s() / off.photons_per_s(),
        100.0 * (1.0 - on.photons_per_s() / off.photons_per_s())
    )?;
    Ok(())
}

fn farfield_json((off, on): &(Throughput, Throughput), limit: f64) -> serde_json::Value {
    serde_json::json!({
        "off": throughput_json(off, limit),
        "on": throughput_json(on, limit),
        "ratio_on_over_off": on.photons_per_s() / off.photons_per_s(),
    })
}

/// The central-zone d of a tally and its variance, as `stokes analyze`
/// reports them (`center.d`, `center.d_stderr`²).
fn center_d_with_variance(tally: &Tally) -> Result<(f64, f64)> {
    let a = analyze::analyze(tally, None).context("cannot analyse the benchmark tally")?;
    Ok((a.metrics.center.d, a.metrics.center.d_stderr.powi(2)))
}

pub fn run(args: Args) -> Result<()> {
    if args.batches < 20 {
        anyhow::bail!(
            "--batches must be at least 20 (Var(d) by batch means), got {}",
            args.batches
        );
    }
    if args.photons < args.batches {
        anyhow::bail!(
            "--photons ({}) must be at least --batches ({})",
            args.photons,
            args.batches
        );
    }
    let reference = match &args.scene {
        None => Transport::from_setup(bench::reference_like_setup(0.12))
            .context("built-in reference scene")?,
        Some(path) => {
            let loaded = scene::load_scene(&SceneArgs {
                scene: path.clone(),
                set: args.set.clone(),
                concentration: args.concentration,
            })?;
            let spectra_path = args
                .spectra
                .clone()
                .unwrap_or_else(|| trace_setup::with_extension(path, "spectra"));
            let mesh_path = trace_setup::with_extension(path, "ply");
            let prepared = trace_setup::prepare(&TraceInputs {
                loaded: &loaded,
                spectra_path: &spectra_path,
                mesh_path: &mesh_path,
                geometry: GeometryChoice::Analytic,
            })?;
            Transport::new(prepared.scene).context("cannot set up the transport")?
        }
    };
    let infinite =
        Transport::from_setup(bench::infinite_medium_setup()).context("unbounded-medium scene")?;

    let repeat = args.repeat.max(1);
    // The fastest of `repeat` identical runs (same seeds: same work).
    let best = |f: &dyn Fn() -> Result<(Throughput, Tally)>| -> Result<(Throughput, Tally)> {
        let mut b = f()?;
        for _ in 1..repeat {
            let r = f()?;
            if r.0.seconds < b.0.seconds {
                b = r;
            }
        }
        Ok(b)
    };
    // Batches 0 … batches−1 of `per_batch` photons of `t` in `mode` from `seed`.
    let timed = |t: &Transport, mode: Mode, seed: u64, batches: u64, per_batch: u64| {
        bench::timed_batches(t, bench::bench_header(t, mode, seed, per_batch), batches)
            .context("the benchmark's batches do not make a tally")
    };
    // (a) the speed limit.
    let mut walk = bench::bare_random_walk(args.walk_events, 1).0;
    for _ in 1..repeat {
        let r = bench::bare_random_walk(args.walk_events, 1).0;
        if r.seconds < walk.seconds {
            walk = r;
        }
    }
    let limit = walk.events_per_s();
    // (b) the kernel in an unbounded medium.
    let ib = 20u64;
    let ip = args.infinite_photons.div_ceil(ib);
    let per_batch = args.photons / args.batches;
    // (d) the far-field's cost: the reference scene with and without a
    // 5° × 24 far-field, tracing and adding batches both timed.
    let farfield_cost = |mode: Mode| -> Result<(Throughput, Throughput)> {
        let header = bench::bench_header(&reference, mode, 6, per_batch);
        let plain = Tally::new(header.clone());
        let mut with = Tally::new(header);
        let weights = analyze::farfield::projection_weights(&with.header)?;
        let n = with.header.layout.n_bins;
        with.sections.farfield =
            Some(tally::FarField::new(36, 24, n, weights).map_err(|e| anyhow::anyhow!("{e}"))?);
        let run = |t: &Tally| {
            bench::timed_batches_into(&reference, t.clone(), args.batches)
                .context("the benchmark's batches do not make a tally")
        };
        let (off, _) = best(&|| run(&plain))?;
        let (on, _) = best(&|| run(&with))?;
        Ok((off, on))
    };
    if let Some(mode) = args.mode {
        let (inf, _) = best(&|| timed(&infinite, mode, 2, ib, ip))?;
        let (reference_t, _) = best(&|| timed(&reference, mode, 4, args.batches, per_batch))?;
        let ff = farfield_cost(mode)?;
        return print_one_mode(&args, mode, limit, &walk, &inf, &reference_t, &ff);
    }
    let (inf_mono, _) = best(&|| timed(&infinite, Mode::Mono, 2, ib, ip))?;
    let (inf_poly, _) = best(&|| timed(&infinite, Mode::Poly, 3, ib, ip))?;
    // (c) the reference scene, both modes, same photons.
    let (ref_mono, tally_mono) =
        best(&|| timed(&reference, Mode::Mono, 4, args.batches, per_batch))?;
    let (ref_poly, tally_poly) =
        best(&|| timed(&reference, Mode::Poly, 5, args.batches, per_batch))?;
    let ff = farfield_cost(Mode::DEFAULT)?;
    let (d_mono, var_mono) = center_d_with_variance(&tally_mono)?;
    let (d_poly, var_poly) = center_d_with_variance(&tally_poly)?;
    let eff_mono = 1.0 / (var_mono * ref_mono.seconds);
    let eff_poly = 1.0 / (var_poly * ref_poly.seconds);
    let ratio = eff_poly / eff_mono;
    let favoured = if ratio > 1.0 { "poly" } else { "mono" };
    let scene_name = scene_label(&args);

    if args.json {
        let t = |t: &Throughput| throughput_json(t, limit);
        let v = serde_json::json!({
            "threads": 1,
            "reference_scene": scene_name,
            "bare_walk": t(&walk),
            "infinite_mono": t(&inf_mono),
            "infinite_poly": t(&inf_poly),
            "reference_mono": t(&ref_mono),
            "reference_poly": t(&ref_poly),
            "farfield": farfield_json(&ff, limit),
            "d": { "mono": d_mono, "poly": d_poly,
                   "var_mono": var_mono, "var_poly": var_poly,
                   "efficiency_mono": eff_mono, "efficiency_poly": eff_poly,
                   "efficiency_ratio_poly_over_mono": ratio, "more_efficient": favoured },
        });
        outln!("{}", serde_json::to_string_pretty(&v)?)?;
        return Ok(());
    }
    print_header(repeat, &scene_name, limit)?;
    outln!("{}", line("(b) unbounded medium, mono", &inf_mono, limit))?;
    outln!("{}", line("(b) unbounded medium, poly", &inf_poly, limit))?;
    outln!("{}", line("(c) reference scene, mono", &ref_mono, limit))?;
    outln!("{}", line("(c) reference scene, poly", &ref_poly, limit))?;
    print_farfield(Mode::DEFAULT.as_str(), &ff, limit)?;
    outln!(
        "central-zone d, {} photons per mode in {} batches:",
        per_batch * args.batches,
        args.batches
    )?;
    outln!(
        "  mono d = {d_mono:.4} ± {:.4}, {:.2} s, efficiency 1/(Var·t) = {eff_mono:.4e}",
        var_mono.sqrt(),
        ref_mono.seconds
    )?;
    outln!(
        "  poly d = {d_poly:.4} ± {:.4}, {:.2} s, efficiency 1/(Var·t) = {eff_poly:.4e}",
        var_poly.sqrt(),
        ref_poly.seconds
    )?;
    outln!("  efficiency poly/mono = {ratio:.3} → {favoured} is more efficient for d")?;
    Ok(())
}
