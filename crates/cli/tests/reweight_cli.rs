//! End-to-end tests of reweighting (`stokes trace --reweight`, docs/physics.md §2.7):
//! the curve of one reweighted run agrees with direct traces at the other
//! concentrations within 3σ (σ from the batch-means errors of both), the
//! shards of a reweighted run merge into the unsharded tally byte for byte,
//! what reweighting cannot do is refused by name, and the curve is drawn
//! (curve.svg/png, beside a direct sweep, in report.html).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn reference_scene() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/scenes/white-led.toml")
}

fn stokes(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stokes"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run stokes")
}

fn ok(o: Output) -> Output {
    assert!(
        o.status.success(),
        "exit {:?}: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// A directory with the reference scene's optical data as `ref.spectra`.
fn reference_dir() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let scene = reference_scene();
    ok(stokes(
        &["spectra", scene.to_str().unwrap(), "-o", "ref.spectra"],
        dir.path(),
    ));
    dir
}

/// `stokes trace` of the reference scene (analytic cap, mono) into `out`.
fn trace(dir: &Path, out: &str, extra: &[&str]) -> Output {
    let scene = reference_scene();
    let mut args = vec![
        "trace",
        scene.to_str().unwrap(),
        "--geometry",
        "analytic",
        "--spectra",
        "ref.spectra",
        "--mode",
        "mono",
        "-q",
        "-o",
        out,
    ];
    args.extend_from_slice(extra);
    stokes(&args, dir)
}

/// The rows of a CSV as maps from column name to value.
fn csv_rows(text: &str) -> Vec<std::collections::HashMap<String, f64>> {
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    lines
        .map(|l| {
            head.iter()
                .zip(l.split(','))
                .map(|(k, v)| (k.to_string(), v.parse::<f64>().unwrap_or(f64::NAN)))
                .collect()
        })
        .collect()
}

/// metrics.json of a direct trace at volume fraction `c` (`directC.tally`, analysed into `directC/`).
fn direct_metrics(d: &Path, c: &str, photons: &str, seed: &str) -> serde_json::Value {
    let out = format!("direct{c}.tally");
    ok(trace(
        d,
        &out,
        &["--concentration", c, "--photons", photons, "--seed", seed],
    ));
    let mdir = d.join(format!("direct{c}"));
    std::fs::create_dir_all(&mdir).unwrap();
    ok(stokes(
        &["analyze", &out, "-o", mdir.to_str().unwrap(), "-q"],
        d,
    ));
    metrics(&mdir)
}

fn metrics(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap()
}

/// One run at 12 % reweighted over 9 … 15 % against direct runs at 9 % and
/// 15 % (the ends of the range, where the weights spread most): R, G, B, d
/// of the central zone and every bucket agree within 3σ of the difference,
/// σ² the sum of both batch-means variances; and the ESS is N at s = 1 and
/// falls away from it.
#[test]
fn one_reweighted_run_agrees_with_direct_traces_at_other_concentrations() {
    let dir = reference_dir();
    let d = dir.path();
    ok(trace(
        d,
        "rw.tally",
        &[
            "--concentration",
            "0.12",
            "--photons",
            "200000",
            "--seed",
            "11",
            "--reweight",
            "0.75..1.25:21",
        ],
    ));
    std::fs::create_dir_all(d.join("rw")).unwrap();
    ok(stokes(&["analyze", "rw.tally", "-o", "rw", "-q"], d));
    let curve = csv_rows(&std::fs::read_to_string(d.join("rw/curve.csv")).unwrap());
    assert_eq!(curve.len(), 21);
    let at_one = &curve[10];
    assert!((at_one["volume_fraction"] - 0.12).abs() < 1e-12);
    assert!(
        (at_one["ess"] - 200000.0).abs() < 1e-3 * 200000.0,
        "{}",
        at_one["ess"]
    );
    assert!(curve[0]["ess"] < 0.5 * at_one["ess"] && curve[20]["ess"] < 0.5 * at_one["ess"]);
    // At s = 1 the curve is the plain tally's own numbers.
    std::fs::create_dir_all(d.join("rw_plain")).unwrap();
    let m = {
        ok(stokes(&["analyze", "rw.tally", "-o", "rw_plain", "-q"], d));
        metrics(&d.join("rw_plain"))
    };
    for k in ["R", "G", "B", "d"] {
        let a = at_one[k];
        let b = m["center"][k].as_f64().unwrap();
        assert!((a - b).abs() <= 1e-9 * b.abs(), "{k}: {a} vs {b}");
    }

    for (row, c, seed) in [(0, "0.09", "21"), (20, "0.15", "31")] {
        let m = direct_metrics(d, c, "200000", seed);
        let p = &curve[row];
        assert!((p["volume_fraction"] - c.parse::<f64>().unwrap()).abs() < 1e-12);
        let mut checks: Vec<(String, f64, f64, f64, f64)> = ["R", "G", "B", "d"]
            .iter()
            .map(|k| {
                (
                    k.to_string(),
                    p[*k],
                    p[&format!("{k}_stderr")],
                    m["center"][*k].as_f64().unwrap(),
                    m["center"][&format!("{k}_stderr")].as_f64().unwrap(),
                )
            })
            .collect();
        for b in ["exit.top", "exit.side", "exit.bottom", "absorbed.die"] {
            checks.push((
                b.to_string(),
                p[&format!("bucket.{b}")],
                p[&format!("bucket.{b}_stderr")],
                m["buckets"][b].as_f64().unwrap(),
                m["buckets"][&format!("{b}_stderr")].as_f64().unwrap(),
            ));
        }
        for (k, a, sa, b, sb) in checks {
            let sigma = (sa * sa + sb * sb).sqrt();
            assert!(sigma > 0.0 && sigma.is_finite(), "{c} {k}: σ {sigma}");
            assert!(
                (a - b).abs() <= 3.0 * sigma,
                "at {c}: {k} reweighted {a} ± {sa}, direct {b} ± {sb} ({:.1}σ)",
                (a - b).abs() / sigma
            );
        }
    }
}

/// Shards of a reweighted run merge into the unsharded tally byte for
/// byte (the section's totals are fixed point, its records in batch
/// order); continuing a tally with other factors is refused.
#[test]
fn reweighted_shards_merge_byte_identically_and_factors_must_match() {
    let dir = reference_dir();
    let d = dir.path();
    let common = [
        "--photons",
        "6000",
        "--batch-photons",
        "500",
        "--reweight",
        "0.8..1.2:5",
    ];
    ok(trace(d, "all.tally", &common));
    for s in ["0/3", "1/3", "2/3"] {
        let out = format!("s{}.tally", &s[..1]);
        let mut a = common.to_vec();
        a.extend_from_slice(&["--shard", s, "--threads", "1"]);
        ok(trace(d, &out, &a));
    }
    ok(stokes(
        &["merge", "s0.tally", "s1.tally", "s2.tally", "-o", "m.tally"],
        d,
    ));
    let all = std::fs::read(d.join("all.tally")).unwrap();
    let merged = std::fs::read(d.join("m.tally")).unwrap();
    assert!(
        all == merged,
        "3 merged reweighted shards differ from one run"
    );

    let o = trace(
        d,
        "all.tally",
        &["--photons", "12000", "--reweight", "0.7..1.3:5"],
    );
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("all.tally") && e.contains("--reweight"), "{e}");
    let o = trace(d, "all.tally", &["--photons", "12000"]);
    assert!(!o.status.success());
}

/// Poly, a scene without particles and Percus–Yevick dependent scattering
/// are refused with the reason, and a bad grid names the fix.
#[test]
fn what_reweighting_cannot_do_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = reference_scene();
    let s = scene.to_str().unwrap();
    let o = stokes(
        &[
            "trace",
            s,
            "--mode",
            "poly",
            "--reweight",
            "0.8..1.2:5",
            "-o",
            "p.tally",
        ],
        d,
    );
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("mono mode only") && e.contains("--mode mono"),
        "{e}"
    );
    assert!(!d.join("p.tally").exists());

    let o = stokes(
        &["trace", s, "--reweight", "1.2..0.8:5", "-o", "q.tally"],
        d,
    );
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("increasing") && e.contains("A..B:N"), "{e}");

    let text = std::fs::read_to_string(&scene).unwrap().replace(
        "kind = \"particles\"",
        "kind = \"particles\"\ndependent_scattering = \"percus-yevick\"",
    );
    let eem = scene.with_file_name("white-led-eem.csv");
    std::fs::copy(eem, d.join("white-led-eem.csv")).unwrap();
    std::fs::write(d.join("py.toml"), text).unwrap();
    ok(stokes(&["spectra", "py.toml", "-o", "py.spectra"], d));
    let o = stokes(
        &[
            "trace",
            "py.toml",
            "--geometry",
            "analytic",
            "--mode",
            "mono",
            "--photons",
            "100",
            "--reweight",
            "0.8..1.2:5",
            "-o",
            "py.tally",
        ],
        d,
    );
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("Percus–Yevick") && e.contains("directly"), "{e}");
}

/// One reweighted trace per (c₀, grid) of `runs` (10⁵ photons, seeds
/// `seed0`, `seed0 + 1`, …, `extra` flags) named `{prefix}{c₀}.tally`, then
/// `stokes curve` of them all into `out`: the tallies' names and the rows of
/// `out/curve.csv` (41 points 0 … 20 %).
fn trace_and_combine(
    d: &Path,
    runs: &[(&str, &str)],
    prefix: &str,
    seed0: usize,
    extra: &[&str],
    out: &str,
) -> (Vec<String>, Vec<std::collections::HashMap<String, f64>>) {
    let mut names = Vec::new();
    for (i, (c, grid)) in runs.iter().enumerate() {
        let name = format!("{prefix}{c}.tally");
        let seed = (seed0 + i).to_string();
        let mut flags = vec![
            "--concentration",
            c,
            "--photons",
            "100000",
            "--seed",
            &seed,
            "--reweight",
            grid,
        ];
        flags.extend_from_slice(extra);
        ok(trace(d, &name, &flags));
        names.push(name);
    }
    let mut args: Vec<&str> = vec!["curve"];
    args.extend(names.iter().map(String::as_str));
    args.extend(["-o", out, "-q"]);
    ok(stokes(&args, d));
    let curve = csv_rows(&std::fs::read_to_string(d.join(out).join("curve.csv")).unwrap());
    assert_eq!(curve.len(), 41, "0 … 20 % in 0.5 % steps");
    for (i, p) in curve.iter().enumerate() {
        assert!((p["volume_fraction"] - 0.005 * i as f64).abs() < 1e-12);
    }
    (names, curve)
}

/// R, G, B and d of `curve`'s rows against direct traces (10⁵ photons) at
/// (row, c, seed) of `points`: each |z| ≤ `z_max`, z the difference over
/// √(sum of both batch-means variances). Returns the direct runs as a
/// sweep.csv and the count of |z| ≤ 3.
fn against_direct_traces(
    d: &Path,
    curve: &[std::collections::HashMap<String, f64>],
    points: &[(usize, &str, &str)],
    z_max: f64,
) -> (String, usize) {
    let mut sweep =
        String::from("run,volume_fraction,R,R_stderr,G,G_stderr,B,B_stderr,d,d_stderr\n");
    let mut within = 0;
    for &(row, c, seed) in points {
        let m = direct_metrics(d, c, "100000", seed);
        let p = &curve[row];
        assert!((p["volume_fraction"] - c.parse::<f64>().unwrap()).abs() < 1e-12);
        sweep += &format!("c{c},{c}");
        for k in ["R", "G", "B", "d"] {
            let (a, sa) = (p[k], p[&format!("{k}_stderr")]);
            let b = m["center"][k].as_f64().unwrap();
            let sb = m["center"][&format!("{k}_stderr")].as_f64().unwrap();
            sweep += &format!(",{b},{sb}");
            let z = z_of(a, sa, b, sb);
            assert!(
                z.abs() <= z_max,
                "at {c}: {k} curve {a} ± {sa}, direct {b} ± {sb} ({z:.1}σ, threshold {z_max:.2})"
            );
            within += usize::from(z.abs() <= 3.0);
        }
        sweep += "\n";
    }
    (sweep, within)
}

/// The anchors of the 0 … 20 % curve from four runs (`stokes curve` help):
/// c₀ and the `--reweight` grid, all on one 0.5 % grid of concentrations.
const ANCHORS: [(&str, &str); 4] = [
    ("0.01", "0..3:7"),
    ("0.04", "0.25..2:15"),
    ("0.09", "0.5555555555555556..1.5555555555555556:19"),
    ("0.16", "0.6875..1.25:19"),
];

/// `stokes curve` of four reweighted runs (10⁵ photons each) covers
/// 0 … 20 % in 0.5 % steps; at 2 % (mixed from the 1 % and 4 % runs), 6 %
/// (4 % and 9 %), 12 % (9 % and 16 %, the weakest point: ESS ~4 % of the
/// photons) and 19 % (the 16 % run alone) its R, G, B and d agree with
/// direct traces (10⁵ photons) within 3σ of the difference, σ² the sum of
/// both batch-means variances (16 comparisons, family false-alarm rate
/// ≤ 16 · 0.27 % ≈ 4 % for normal errors, fixed seeds). A point shared by
/// two runs mixes them (empty `scale`), its ESS is the sum of theirs, and
/// a run without reweighted tallies is refused.
#[test]
fn four_reweighted_runs_give_the_whole_curve_and_agree_with_direct_traces() {
    let dir = reference_dir();
    let d = dir.path();
    let (names, curve) = trace_and_combine(d, &ANCHORS, "rw", 101, &[], "combined");
    let opt: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(d.join("combined/curve_optimum.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(opt["runs"].as_array().unwrap().len(), 4);
    assert_eq!(opt["photons"].as_u64(), Some(400000));

    // The 2 % point mixes the 1 % run's s = 2 and the 4 % run's s = 0.5.
    let alone = |name: &str, row: usize| {
        let out = format!("alone_{row}");
        ok(stokes(&["curve", name, "-o", &out, "-q"], d));
        csv_rows(&std::fs::read_to_string(d.join(out).join("curve.csv")).unwrap())[row].clone()
    };
    let (a, b) = (alone(&names[0], 4), alone(&names[1], 2));
    let mixed = &curve[4];
    assert!(mixed["scale"].is_nan(), "a mixed point has no single scale");
    assert!((mixed["ess"] - (a["ess"] + b["ess"])).abs() <= 1e-6 * mixed["ess"]);
    let (lo, hi) = (a["R"].min(b["R"]), a["R"].max(b["R"]));
    assert!(
        lo <= mixed["R"] && mixed["R"] <= hi,
        "a mixture lies between its runs"
    );

    against_direct_traces(
        d,
        &curve,
        &[
            (4, "0.02", "201"),
            (12, "0.06", "202"),
            (24, "0.12", "203"),
            (38, "0.19", "204"),
        ],
        3.0,
    );

    // A run without reweighted tallies is refused by name, nothing written.
    let o = stokes(
        &["curve", &names[0], "direct0.02.tally", "-o", "bad", "-q"],
        d,
    );
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("run 2") && e.contains("--reweight"), "{e}");
    assert!(!d.join("bad/curve.csv").exists());
}

/// The anchors of the per-photon mixture (`--reweight-anchors`): c₀ and
/// its grid, every run on the same 41 points 0 … 20 %.
const MIXTURE: [(&str, &str); 4] = [
    ("0.01", "0..20:41"),
    ("0.05", "0..4:41"),
    ("0.11", "0..1.8181818181818183:41"),
    ("0.19", "0..1.0526315789473684:41"),
];
const MIXTURE_ANCHORS: &str = "0.01,0.05,0.11,0.19";

/// Four anchor runs of one mixture (`--reweight-anchors`, 10⁵ photons
/// each, every photon weighted by the balance heuristic over the anchors)
/// summed by `stokes curve`: at 3 %, 7 %, 15 % and 20 % (between
/// anchors, where the ESS mixture was weakest, and past the last) R, G, B
/// and d agree with direct traces (10⁵ photons) within the Šidák threshold
/// for 16 comparisons at a family false-alarm rate of 1e-3 (|z| ≤ 4.0),
/// z the difference over √(sum of both batch-means variances), fixed
/// seeds; the printed comparison with a sweep counts the |z| ≤ 3 the same
/// way. (Over 10 seed sets at these photon counts the mixture's z against
/// a direct sweep had mean z² 1.00 over 440 comparisons, README.) An anchor run alone writes no
/// curve (its tallies are its part of each point) and says why; a missing
/// anchor, a run that is not one of the anchors, runs of different grids
/// and `--reweight-anchors` without `--reweight` are refused by name with
/// nothing written.
#[test]
fn anchor_runs_combined_per_photon_agree_with_direct_traces() {
    let dir = reference_dir();
    let d = dir.path();
    let anchors = ["--reweight-anchors", MIXTURE_ANCHORS];
    let (names, _) = trace_and_combine(d, &MIXTURE, "mix", 301, &anchors, "mixed");
    // One anchor alone: analysed, but no curve.csv, and the reason.
    let o = ok(stokes(&["analyze", &names[1], "-o", "alone"], d));
    let e = String::from_utf8_lossy(&o.stderr).to_string() + &String::from_utf8_lossy(&o.stdout);
    assert!(e.contains("stokes curve") && e.contains("anchor"), "{e}");
    assert!(d.join("alone/metrics.json").exists());
    assert!(!d.join("alone/curve.csv").exists());
    refused(
        &stokes(
            &[
                "curve", &names[0], &names[1], &names[2], "-o", "three", "-q",
            ],
            d,
        ),
        &["0.19", "has no run", "--concentration 0.19"],
    );
    assert!(!d.join("three/curve.csv").exists());

    let curve = csv_rows(&std::fs::read_to_string(d.join("mixed/curve.csv")).unwrap());
    let z_max = testkit::normal_threshold(testkit::sidak_alpha(1e-3, 16));
    let (sweep, within) = against_direct_traces(
        d,
        &curve,
        &[
            (6, "0.03", "401"),
            (14, "0.07", "402"),
            (30, "0.15", "403"),
            (40, "0.2", "404"),
        ],
        z_max,
    );
    // The same comparison as `stokes curve --sweep` prints it.
    std::fs::write(d.join("sweep.csv"), sweep).unwrap();
    let mut args: Vec<&str> = vec!["curve"];
    args.extend(names.iter().map(String::as_str));
    args.extend(["--sweep", "sweep.csv", "-o", "mixed2"]);
    let out = String::from_utf8_lossy(&ok(stokes(&args, d)).stdout).to_string();
    assert!(out.contains(&format!("{within} of 16 within 3σ")), "{out}");

    // A run that is not one of its anchors, and anchors without --reweight.
    refused(
        &trace(
            d,
            "not.tally",
            &[
                "--concentration",
                "0.04",
                "--photons",
                "1000",
                "--reweight",
                "0..5:41",
                "--reweight-anchors",
                MIXTURE_ANCHORS,
            ],
        ),
        &["0.04", "not one of --reweight-anchors"],
    );
    assert!(!d.join("not.tally").exists());
    refused(
        &trace(
            d,
            "none.tally",
            &[
                "--concentration",
                "0.05",
                "--photons",
                "1000",
                "--reweight-anchors",
                MIXTURE_ANCHORS,
            ],
        ),
        &["--reweight-anchors", "add --reweight"],
    );
    assert!(!d.join("none.tally").exists());
    // An anchor run on another grid than the others.
    ok(trace(
        d,
        "coarse.tally",
        &[
            "--concentration",
            "0.19",
            "--photons",
            "1000",
            "--seed",
            "9",
            "--reweight",
            "0..1.0526315789473684:21",
            "--reweight-anchors",
            MIXTURE_ANCHORS,
        ],
    ));
    refused(
        &stokes(
            &[
                "curve",
                &names[0],
                &names[1],
                &names[2],
                "coarse.tally",
                "-o",
                "grids",
                "-q",
            ],
            d,
        ),
        &["same volume fractions", "run 4"],
    );
    assert!(!d.join("grids/curve.csv").exists());
}

/// The rows of a CSV file as maps.
fn csv_file(path: &Path) -> Vec<std::collections::HashMap<String, f64>> {
    csv_rows(&std::fs::read_to_string(path).unwrap())
}

/// z of a reweighted value against a direct one, σ² the sum of both variances.
fn z_of(a: f64, sa: f64, b: f64, sb: f64) -> f64 {
    let sigma = (sa * sa + sb * sb).sqrt();
    assert!(sigma > 0.0 && sigma.is_finite(), "σ {sigma}");
    (a - b) / sigma
}

/// The far-field and the reflector cup are reweighted too. With a
/// far-field: the s = 1 rows of curve_angle.csv equal the run's own
/// color_over_angle.csv (and curve.csv's `angle.*` its metrics.json) to
/// 1e-6 relative (the same photons; only the fixed-point rounding
/// differs), and at 10 % (s = 5/6 of a 12 % run, 10⁵ photons) every
/// included ring's intensity and the largest Δu′v′ agree with a direct 10 %
/// run within the Šidák threshold of a family false-alarm rate of 1e-3
/// over those comparisons. With the reflector cup (cup-led at 9.6 %): the
/// s = 1 buckets, `absorbed.reflector` among them, equal the plain tally's
/// exactly, and at 8 % the buckets and d agree with a direct 8 % run in
/// the same way.
#[test]
fn reweighted_far_field_and_reflector_cup_agree_with_direct_traces() {
    let dir = reference_dir();
    let d = dir.path();
    let ff = [
        "--set",
        "farfield.theta_step_deg=5",
        "--set",
        "farfield.phi_bins=24",
    ];
    let run = |out: &str, scene: &Path, c: &str, photons: &str, seed: &str, rw: Option<&str>| {
        let mut a: Vec<String> = [
            "run",
            scene.to_str().unwrap(),
            "-o",
            out,
            "--mode",
            "mono",
            "--geometry",
            "analytic",
            "--concentration",
            c,
            "--photons",
            photons,
            "--seed",
            seed,
            "-q",
        ]
        .map(String::from)
        .to_vec();
        if let Some(g) = rw {
            a.extend(["--reweight".to_string(), g.to_string()]);
        }
        a
    };
    let go = |a: Vec<String>| ok(stokes(&a.iter().map(String::as_str).collect::<Vec<_>>(), d));
    let scene = reference_scene();
    let mut a = run("rw", &scene, "0.12", "100000", "31", Some("0.75..1.25:13"));
    a.extend(ff.map(String::from));
    go(a);
    let mut a = run("direct", &scene, "0.1", "100000", "32", None);
    a.extend(ff.map(String::from));
    go(a);

    let angle = csv_file(&d.join("rw/curve_angle.csv"));
    let own = csv_file(&d.join("rw/color_over_angle.csv"));
    let at = |c: f64| -> Vec<_> {
        angle
            .iter()
            .filter(|r| (r["volume_fraction"] - c).abs() < 1e-9)
            .cloned()
            .collect()
    };
    let rel = |a: f64, b: f64| (a - b).abs() <= 1e-6 * b.abs().max(1e-12);
    let s1 = at(0.12);
    assert_eq!(s1.len(), 36);
    for (a, b) in s1.iter().zip(&own) {
        assert_eq!(a["included"], b["included"]);
        for k in [
            "intensity_w_sr",
            "intensity_cd",
            "u_prime",
            "v_prime",
            "delta_uv",
        ] {
            assert!(
                rel(a[k], b[k]),
                "s = 1, θ {}: {k} {} vs {}",
                a["theta_min_deg"],
                a[k],
                b[k]
            );
            let e = format!("{k}_stderr");
            assert!(
                (a[&e] - b[&e]).abs() <= 1e-3 * b[&e],
                "s = 1: {e} {} vs {}",
                a[&e],
                b[&e]
            );
        }
    }
    let curve = csv_file(&d.join("rw/curve.csv"));
    let m = metrics(&d.join("rw"));
    let row1 = curve
        .iter()
        .find(|r| (r["scale"] - 1.0).abs() < 1e-12)
        .unwrap();
    for k in ["delta_uv_max", "duv_max"] {
        let b = m["angle"][k].as_f64().unwrap();
        assert!(rel(row1[&format!("angle.{k}")], b), "angle.{k}");
    }

    // The plot of the yellow ring along the curve: one dot per point.
    let svg = parse_svg(&d.join("rw/curve_angle.svg"));
    assert_eq!(
        svg.circles.get("Δu′v′ max (curve)").map(Vec::len),
        Some(curve.len())
    );
    assert!(d.join("rw/curve_angle.png").is_file());

    let direct = csv_file(&d.join("direct/color_over_angle.csv"));
    let dm = metrics(&d.join("direct"));
    let rw10 = at(0.1);
    let row10 = curve
        .iter()
        .find(|r| (r["volume_fraction"] - 0.1).abs() < 1e-9)
        .unwrap();
    let mut zs: Vec<(String, f64)> = rw10
        .iter()
        .zip(&direct)
        .filter(|(_, b)| b["included"] == 1.0)
        .map(|(a, b)| {
            (
                format!("θ {} intensity_cd", b["theta_min_deg"]),
                z_of(
                    a["intensity_cd"],
                    a["intensity_cd_stderr"],
                    b["intensity_cd"],
                    b["intensity_cd_stderr"],
                ),
            )
        })
        .collect();
    zs.push((
        "angle.delta_uv_max".into(),
        z_of(
            row10["angle.delta_uv_max"],
            row10["angle.delta_uv_max_stderr"],
            dm["angle"]["delta_uv_max"].as_f64().unwrap(),
            dm["angle"]["delta_uv_max_stderr"].as_f64().unwrap(),
        ),
    ));
    assert!(zs.len() >= 10, "{} included rings", zs.len() - 1);
    let z_max = testkit::normal_threshold(testkit::sidak_alpha(1e-3, zs.len()));
    for (what, z) in &zs {
        assert!(
            z.abs() <= z_max,
            "at 10 %: {what} {z:.2}σ (threshold {z_max:.2})"
        );
    }

    // The cup: its reflector bucket reweighted.
    let cup = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/scenes/cup-led.toml");
    go(run(
        "cup",
        &cup,
        "0.096",
        "50000",
        "41",
        Some("0.75..1.25:13"),
    ));
    go(run("cupdirect", &cup, "0.08", "50000", "42", None));
    let curve = csv_file(&d.join("cup/curve.csv"));
    let m = metrics(&d.join("cup"));
    let row1 = curve
        .iter()
        .find(|r| (r["scale"] - 1.0).abs() < 1e-12)
        .unwrap();
    for b in [
        "exit.top",
        "absorbed.die",
        "absorbed.substrate",
        "absorbed.reflector",
    ] {
        let plain = m["buckets"][b].as_f64().unwrap();
        assert!(plain > 0.0, "{b}");
        assert!(
            (row1[&format!("bucket.{b}")] - plain).abs() < 1e-6,
            "s = 1: {b}"
        );
    }
    let dm = metrics(&d.join("cupdirect"));
    let row8 = curve
        .iter()
        .find(|r| (r["volume_fraction"] - 0.08).abs() < 1e-9)
        .unwrap();
    let mut zs: Vec<(String, f64)> = [
        "exit.top",
        "absorbed.die",
        "absorbed.substrate",
        "absorbed.reflector",
    ]
    .iter()
    .map(|b| {
        let k = format!("bucket.{b}");
        (
            k.clone(),
            z_of(
                row8[&k],
                row8[&format!("{k}_stderr")],
                dm["buckets"][*b].as_f64().unwrap(),
                dm["buckets"][&format!("{b}_stderr")].as_f64().unwrap(),
            ),
        )
    })
    .collect();
    zs.push((
        "d".into(),
        z_of(
            row8["d"],
            row8["d_stderr"],
            dm["center"]["d"].as_f64().unwrap(),
            dm["center"]["d_stderr"].as_f64().unwrap(),
        ),
    ));
    let z_max = testkit::normal_threshold(testkit::sidak_alpha(1e-3, zs.len()));
    for (what, z) in &zs {
        assert!(
            z.abs() <= z_max,
            "cup at 8 %: {what} {z:.2}σ (threshold {z_max:.2})"
        );
    }
}

/// `stokes optimize --one-run`: one reweighted run at the middle of
/// --range (one evaluation, no search) whose answer is its curve's optimum
/// (exactly curve_optimum.json's, with the jackknife error), inside the
/// range; a parameter other than the concentration, or a target, is
/// refused by name before anything is traced.
#[test]
fn optimize_one_run_answers_from_the_curve_of_one_reweighted_run() {
    let dir = reference_dir();
    let d = dir.path();
    let scene = reference_scene();
    let base = |param: &str, out: &str, extra: &[&str]| {
        let mut a = vec![
            "optimize",
            scene.to_str().unwrap(),
            "--param",
            param,
            "--range",
            "0.09..0.15",
            "--one-run",
            "--mode",
            "mono",
            "--geometry",
            "analytic",
            "--spectra",
            "ref.spectra",
            "--photons",
            "100000",
            "--seed",
            "11",
            "-o",
            out,
        ];
        a.extend_from_slice(extra);
        stokes(&a, d)
    };
    let o = ok(base("concentration", "opt", &[]));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("one reweighted run at 0.12"), "{stdout}");
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("opt/optimize.json")).unwrap())
            .unwrap();
    let curve: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(d.join("opt/eval-01/curve_optimum.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(doc["method"], "one_reweighted_run");
    assert_eq!(doc["answer"]["method"], "curve");
    assert_eq!(doc["answer"]["x"], curve["fit"]["x_opt"]);
    assert_eq!(doc["answer"]["x_stderr"], curve["fit"]["x_opt_stderr"]);
    let (x, e) = (
        doc["answer"]["x"].as_f64().unwrap(),
        doc["answer"]["x_stderr"].as_f64().unwrap(),
    );
    assert!(
        (0.09..0.15).contains(&x) && e > 0.0 && e < 0.01,
        "{x} ± {e}"
    );
    assert_eq!(
        doc["reweight"].as_str().unwrap().split(':').nth(1),
        Some("21")
    );
    assert!(!d.join("opt/eval-02").exists(), "one evaluation, no search");

    let o = base("cap.height_mm", "opt1", &[]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--one-run answers --param concentration"));
    let o = base("concentration", "opt2", &["--target-cct", "5000"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--one-run minimises d only"));
    assert!(!d.join("opt1").exists() && !d.join("opt2").exists());
}

// ---------------------------------------------------------------------------
// The concentration-curve plot end to end: `stokes curve … -o DIR` and
// `stokes analyze` of a reweighted tally write `curve.svg` and `curve.png`
// (the PNG the SVG rendered), the SVG has its axis titles as text and one
// dot per row of curve.csv, placed at the rows' volume fractions; `--sweep`
// and `stokes report --curve` draw the direct runs on the same axes (one
// hollow circle per run), and report.html embeds the curve image.

/// The volume fractions of a curve.csv (or sweep.csv), in file order.
fn volume_fractions(csv: &Path) -> Vec<f64> {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let i = head.iter().position(|h| *h == "volume_fraction").unwrap();
    lines
        .map(|l| l.split(',').nth(i).unwrap().parse().unwrap())
        .collect()
}

/// What the tests read from a curve SVG.
struct CurveSvg {
    /// Every `<text>`'s content.
    texts: Vec<String>,
    /// The circles' centres (x) of the series group named `name`.
    circles: std::collections::HashMap<String, Vec<f64>>,
    /// The x axis's tick labels and their x positions.
    x_ticks: Vec<(f64, f64)>,
    width: f64,
    height: f64,
}

fn parse_svg(path: &Path) -> CurveSvg {
    let text = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&text).expect("curve.svg is well-formed XML");
    let root = doc.root_element();
    let num = |n: roxmltree::Node, a: &str| n.attribute(a).unwrap().parse::<f64>().unwrap();
    let mut svg = CurveSvg {
        texts: Vec::new(),
        circles: Default::default(),
        x_ticks: Vec::new(),
        width: num(root, "width"),
        height: num(root, "height"),
    };
    for n in root.descendants() {
        match n.tag_name().name() {
            "text" => {
                let t = n.text().unwrap_or("").to_string();
                if n.attribute("text-anchor") == Some("middle")
                    && n.attribute("transform").is_none()
                {
                    if let Ok(v) = t.replace('\u{2212}', "-").parse::<f64>() {
                        svg.x_ticks.push((v, num(n, "x")));
                    }
                }
                svg.texts.push(t);
            }
            "circle" => {
                if let Some(name) = n
                    .ancestors()
                    .find_map(|a| a.attribute("data-series"))
                    .filter(|s| !s.is_empty())
                {
                    svg.circles
                        .entry(name.to_string())
                        .or_default()
                        .push(num(n, "cx"));
                }
            }
            _ => {}
        }
    }
    svg
}

/// The pixel x of a volume fraction (in %) from two of the x axis's ticks.
fn px_of(svg: &CurveSvg, percent: f64) -> f64 {
    let (a, b) = (svg.x_ticks[0], svg.x_ticks[svg.x_ticks.len() - 1]);
    a.1 + (percent - a.0) / (b.0 - a.0) * (b.1 - a.1)
}

/// Checks `dir`'s curve.svg and curve.png against the curve.csv `csv`
/// (and the volume fractions `sweep` of the direct runs drawn beside it).
fn check_curve_svg(dir: &Path, csv: &Path, sweep: &[f64]) {
    let svg = parse_svg(&dir.join("curve.svg"));
    for label in [
        "volume fraction of the phosphor (%)",
        "R, G, B relative to the largest W;  d (dimensionless)",
        "effective sample size of the curve (photons)",
    ] {
        assert!(svg.texts.iter().any(|t| t == label), "axis title {label}");
    }
    let cs = volume_fractions(csv);
    for k in ["R", "G", "B", "d"] {
        let xs = &svg.circles[&format!("{k} (curve)")];
        assert_eq!(xs.len(), cs.len(), "one {k} dot per curve point");
        for (x, c) in xs.iter().zip(&cs) {
            assert!(
                (x - px_of(&svg, 100.0 * c)).abs() < 0.6,
                "{k} dot at {x} px for {c}"
            );
        }
        let direct = svg.circles.get(&format!("{k} (direct runs)"));
        assert_eq!(direct.map_or(0, Vec::len), sweep.len(), "{k} direct runs");
        for (x, c) in direct.into_iter().flatten().zip(sweep) {
            assert!((x - px_of(&svg, 100.0 * c)).abs() < 0.6);
        }
    }
    assert!(
        svg.texts
            .iter()
            .any(|t| t.starts_with("optimum of the curve ")),
        "the curve's optimum in the legend"
    );
    // The PNG is that SVG rendered at twice its size.
    let png = std::fs::read(dir.join("curve.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"));
    let be = |i: usize| u32::from_be_bytes([png[i], png[i + 1], png[i + 2], png[i + 3]]) as f64;
    assert_eq!((be(16), be(20)), (2.0 * svg.width, 2.0 * svg.height));
}

/// One reweighted run and three direct runs (small: the test checks the
/// drawing, not the numbers), through `analyze`, `curve`, `curve --sweep`
/// and `report --curve`.
#[test]
fn the_curve_plot_shows_every_point_and_the_direct_runs_beside_it() {
    let dir = reference_dir();
    let d = dir.path();
    ok(trace(
        d,
        "rw.tally",
        &[
            "--concentration",
            "0.12",
            "--photons",
            "6000",
            "--reweight",
            "0.75..1.25:11",
        ],
    ));
    // analyze of a reweighted tally writes the plot beside curve.csv
    ok(stokes(&["analyze", "rw.tally", "-o", "an", "-q"], d));
    check_curve_svg(&d.join("an"), &d.join("an/curve.csv"), &[]);
    // stokes curve: the same
    ok(stokes(&["curve", "rw.tally", "-o", "cu", "-q"], d));
    check_curve_svg(&d.join("cu"), &d.join("cu/curve.csv"), &[]);

    // three direct runs and their report
    let mut runs = Vec::new();
    for c in ["0.1", "0.12", "0.14"] {
        let t = format!("c{c}.tally");
        ok(trace(d, &t, &["--concentration", c, "--photons", "3000"]));
        let run = format!("run{c}");
        ok(stokes(&["analyze", &t, "-o", &run, "-q"], d));
        runs.push(run);
    }
    let mut args = vec!["report"];
    args.extend(runs.iter().map(String::as_str));
    args.extend(["-o", "rep", "-q"]);
    ok(stokes(&args, d));
    assert!(!d.join("rep/curve.svg").exists(), "no curve unless given");

    // stokes curve --sweep: the report's runs on the curve's axes
    ok(stokes(
        &["curve", "rw.tally", "--sweep", "rep", "-o", "cs", "-q"],
        d,
    ));
    let sweep = volume_fractions(&d.join("rep/sweep.csv"));
    assert_eq!(sweep, [0.1, 0.12, 0.14]);
    check_curve_svg(&d.join("cs"), &d.join("cs/curve.csv"), &sweep);

    // stokes report --curve: curve.svg/png in the report, and in report.html
    let mut args = vec!["report"];
    args.extend(runs.iter().map(String::as_str));
    args.extend(["--curve", "cu", "-o", "rep2", "-q"]);
    ok(stokes(&args, d));
    check_curve_svg(&d.join("rep2"), &d.join("cu/curve.csv"), &sweep);
    let html = std::fs::read_to_string(d.join("rep2/report.html")).unwrap();
    let png = std::fs::read(d.join("rep2/curve.png")).unwrap();
    use base64::Engine;
    let uri = format!(
        "id=\"fig-curve\" alt=\"{}",
        "concentration curve from reweighted runs"
    );
    assert!(html.contains(&uri), "report.html has the curve figure");
    assert!(
        html.contains(&base64::engine::general_purpose::STANDARD.encode(&png)),
        "report.html embeds curve.png itself"
    );

    // Refused by name: a file that is not a curve, and a study of another parameter.
    let mut args = vec!["report"];
    args.extend(runs.iter().map(String::as_str));
    args.extend(["--curve", "rep/sweep.csv", "-o", "rep3", "-q"]);
    refused(&stokes(&args, d), &["rep/sweep.csv", "`ess`"]);
    assert!(!d.join("rep3/report.html").exists());
    let mut args = vec!["report"];
    args.extend(runs.iter().map(String::as_str));
    args.extend(["--param", "photons", "--curve", "cu", "-o", "rep4", "-q"]);
    refused(&stokes(&args, d), &["--curve", "volume fraction"]);
    assert!(!d.join("rep4/report.html").exists());
}

/// Exit 2, no panic, and every needle in the message.
fn refused(o: &Output, needles: &[&str]) {
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(!e.contains("panicked"), "{e}");
    for n in needles {
        assert!(e.contains(n), "`{n}` not in: {e}");
    }
}
