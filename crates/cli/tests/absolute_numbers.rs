//! Absolute numbers of `metrics.json`, `angular.csv` and `sweep.csv`
//! against closed forms, through `stokes run` and `stokes report`.
//!
//! - **Bare die**: a cap of index 1 with nothing in it (no interface, no
//!   medium) over a black die: photons fly straight from the 1 × 1 mm
//!   Lambertian source. The central-zone photon fraction is the view factor
//!   between two coaxial parallel squares (Hottel's closed form), the
//!   top/side/bottom split the mean view factor of the cap's top and bottom
//!   disks from the source (the point-to-coaxial-disk view factor averaged
//!   over the square), the angular power Lambertian, P (sin²θ₁ − sin²θ₀)
//!   per bin. With a flat power spectrum over 380–780 nm the central zone's
//!   mean exitance has X = F/A · (1/400 nm) ∫ x̄ dλ per watt (x̄, ȳ, z̄ read
//!   here from `data/cie/cie1931_2deg_cmf.csv`, integrated by the trapezoid
//!   rule), so `center.X,Y,Z` and `center.R,G,B,W` (IEC 61966-2-1 matrix)
//!   are checked in W/mm² against values computed without the colour code.
//! - **Clear slab**: index 1.5, 50 mm radius (the side is out of reach):
//!   each Lambertian-incident photon leaves the top with the Fresnel series
//!   (1 − R)²/(1 − R²) = (1 − R)/(1 + R), averaged over 2μ dμ.
//! - **sweep.csv**: every row holds the numbers of the metrics.json it came
//!   from.
//!
//! Statistics: each check is a z-score of the binomial or the reported
//! batch-means standard error, thresholds at a family false-alarm rate of
//! 1e-3 over the 18 checks of the file, Šidák-corrected (per check α ≈ 5.6e-5,
//! |z| < 4.03). The closed forms are integrated to < 1e-6 absolute, below
//! the smallest standard error (≥ 4e-4 relative).

mod common;

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use common::stokes;
use testkit::{normal_threshold, sidak_alpha};

/// Number of z-checks in this file (both tests), for the Šidák correction.
const N_CHECKS: usize = 18;

fn z_max() -> f64 {
    normal_threshold(sidak_alpha(1e-3, N_CHECKS))
}

fn scene(index: f64, radius_mm: f64, height_mm: f64) -> String {
    format!(
        r#"
name = "absolute"
[grid]
min_nm = 380
max_nm = 780
step_nm = 5
[source]
shape = "square"
size_mm = [1.0, 1.0]
emission = "lambertian"
spectrum = 1.0
power_w = 2.0
[die]
size_mm = [1.0, 1.0]
reflectance = 0.0
[cap]
shape = "cylinder"
radius_mm = {radius_mm}
height_mm = {height_mm}
gap_mm = 0.005
index = {index}
absorption_per_mm = 0.0
[tally]
pixels = 16
central_zone_mm = [1.0, 1.0]
angle_bins = 18
[run]
photons = 400000
seed = {seed}
"#,
        // TOML integers are i64: keep the shifted seed below 2⁶².
        seed = testkit::seed(3) & 0x3FFF_FFFF_FFFF_FFFF
    )
}

fn run(dir: &Path, name: &str, text: &str) -> (PathBuf, serde_json::Value) {
    let scene = dir.join(format!("{name}.toml"));
    std::fs::write(&scene, text).unwrap();
    let out = dir.join(name);
    let o = stokes([
        "run".as_ref(),
        scene.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
        "--geometry".as_ref(),
        "analytic".as_ref(),
        "--threads".as_ref(),
        "1".as_ref(),
        "-q".as_ref(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    (out, m)
}

fn num(v: &serde_json::Value, path: &str) -> f64 {
    let mut x = v;
    for p in path.split('/') {
        x = &x[p];
    }
    x.as_f64()
        .unwrap_or_else(|| panic!("{path} is not a number: {x}"))
}

fn check(what: &str, got: f64, want: f64, sigma: f64) {
    let z = (got - want) / sigma;
    eprintln!("{what}: {got:.6} vs closed form {want:.6} (σ {sigma:.1e}, z = {z:+.2})");
    assert!(
        z.abs() < z_max(),
        "{what}: {got} vs closed form {want}, z = {z:.2} (limit {:.2})",
        z_max()
    );
}

/// View factor between two coaxial, parallel, directly opposed rectangles
/// a × b at distance c (Hottel; Howell's catalogue of configuration
/// factors, C-11).
fn view_factor_rectangles(a: f64, b: f64, c: f64) -> f64 {
    let (x, y) = (a / c, b / c);
    let (x2, y2) = (x * x, y * y);
    2.0 / (PI * x * y)
        * (0.5 * ((1.0 + x2) * (1.0 + y2) / (1.0 + x2 + y2)).ln()
            + x * (1.0 + y2).sqrt() * (x / (1.0 + y2).sqrt()).atan()
            + y * (1.0 + x2).sqrt() * (y / (1.0 + x2).sqrt()).atan()
            - x * x.atan()
            - y * y.atan())
}

/// View factor from a differential area to a parallel disk of radius r at
/// height h whose axis passes at distance s (Howell B-13):
/// ½ [1 − (h² + s² − r²) / √((h² + s² + r²)² − 4 r² s²)].
fn view_factor_point_disk(s: f64, h: f64, r: f64) -> f64 {
    let z = h * h + s * s;
    0.5 * (1.0 - (z - r * r) / ((z + r * r).powi(2) - 4.0 * r * r * s * s).sqrt())
}

/// The mean over the unit square source of the view factor to a coaxial
/// disk (midpoint rule, 400 × 400, error < 1e-7 here).
fn mean_view_factor_square_disk(h: f64, r: f64) -> f64 {
    let m = 400;
    let mut s = 0.0;
    for i in 0..m {
        for j in 0..m {
            let x = (i as f64 + 0.5) / m as f64 - 0.5;
            let y = (j as f64 + 0.5) / m as f64 - 0.5;
            s += view_factor_point_disk((x * x + y * y).sqrt(), h, r);
        }
    }
    s / (m * m) as f64
}

/// For a flat power spectrum over 380–780 nm, from the repository's 1 nm
/// CIE 1931 table (trapezoid rule): the mean (1/400 nm) ∫ x̄ dλ of each
/// colour-matching function, and the second moment per photon of its
/// power-weighted contribution. Photons have the pdf λ/∫λ dλ and carry
/// E(λ)/⟨E⟩ = ∫λ dλ/(400 λ) of the mean power, so a photon of λ adds
/// c(λ) = ∫λ dλ/(400 λ) · x̄(λ), with E[c] = (1/400) ∫ x̄ and
/// E[c²] = ∫λ dλ/400² · ∫ x̄²/λ dλ.
fn flat_spectrum_xyz() -> ([f64; 3], [f64; 3]) {
    let text = include_str!("../../../data/cie/cie1931_2deg_cmf.csv");
    let rows: Vec<[f64; 4]> = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("wavelength"))
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|c| c.trim().parse().unwrap()).collect();
            [v[0], v[1], v[2], v[3]]
        })
        .filter(|r| (380.0..=780.0).contains(&r[0]))
        .collect();
    let (mut s, mut s2, mut lam) = ([0.0; 3], [0.0; 3], 0.0);
    for w in rows.windows(2) {
        let h = w[1][0] - w[0][0];
        lam += 0.5 * h * (w[0][0] + w[1][0]);
        for c in 0..3 {
            s[c] += 0.5 * h * (w[0][c + 1] + w[1][c + 1]);
            s2[c] += 0.5 * h * (w[0][c + 1].powi(2) / w[0][0] + w[1][c + 1].powi(2) / w[1][0]);
        }
    }
    (s.map(|x| x / 400.0), s2.map(|x| x * lam / 400.0 / 400.0))
}

/// Unpolarised Fresnel reflectance in the angle form (Born & Wolf §1.5.2),
/// R_s = sin²(θi − θt)/sin²(θi + θt), R_p = tan²(θi − θt)/tan²(θi + θt):
/// not the engine's index form, so the slab's truth does not come from the
/// code under test.
fn fresnel_angle_form(cos_i: f64, n1: f64, n2: f64) -> f64 {
    let ti = cos_i.clamp(0.0, 1.0).acos();
    let st = n1 / n2 * ti.sin();
    if st >= 1.0 {
        return 1.0;
    }
    let tt = st.asin();
    if ti < 1e-7 {
        return ((n1 - n2) / (n1 + n2)).powi(2);
    }
    let rs = ((ti - tt).sin() / (ti + tt).sin()).powi(2);
    let rp = ((ti - tt).tan() / (ti + tt).tan()).powi(2);
    0.5 * (rs + rp)
}

/// The standard error of a power (W) carried by a fraction p of n photons
/// of the flat power spectrum over 380–780 nm: a photon of λ carries
/// e(λ) = ∫λ dλ/(400 λ) of the mean photon power, E[e²] = ∫λ dλ · ∫dλ/λ /
/// 400² over the photon pdf λ/∫λ dλ, so Var = P² (p E[e²] − p²)/n (more
/// than the binomial P² p(1 − p)/n: photons differ in energy).
fn power_sigma(power_w: f64, p: f64, n: f64) -> f64 {
    let e2 = 0.5 * (780f64.powi(2) - 380f64.powi(2)) * (780f64 / 380.0).ln() / 400f64.powi(2);
    power_w * ((p * e2 - p * p).max(0.0) / n).sqrt()
}

#[test]
fn bare_die_exitance_central_zone_and_angles_in_closed_form() {
    let dir = tempfile::tempdir().unwrap();
    let (radius, height, gap) = (1.25, 0.25, 0.005);
    let (out, m) = run(dir.path(), "bare", &scene(1.0, radius, height));
    let n = num(&m, "photons");
    let power_in = 2.0;
    let binom = |p: f64| (p * (1.0 - p) / n).sqrt();

    // Buckets: straight lines through an index-1 cap.
    let f_top = mean_view_factor_square_disk(gap + height, radius);
    let f_bottom_disk = mean_view_factor_square_disk(gap, radius);
    let want = [
        ("exit.top", f_top),
        ("exit.side", f_bottom_disk - f_top),
        ("exit.bottom", 1.0 - f_bottom_disk),
    ];
    for (k, p) in want {
        check(
            k,
            num(&m, &format!("buckets/{k}")),
            p,
            binom(p).max(1.0 / n),
        );
    }

    // Central zone: Hottel's view factor, then its power and colour in W/mm².
    let f_zone = view_factor_rectangles(1.0, 1.0, gap + height);
    let got_fraction = num(&m, "center/photon_fraction");
    check(
        "center.photon_fraction",
        got_fraction,
        f_zone,
        binom(f_zone),
    );
    let zone_area_mm2 = 1.0;
    let (cmf, cmf2) = flat_spectrum_xyz();
    let xyz = cmf.map(|c| f_zone / zone_area_mm2 * c);
    let rel = binom(f_zone) / f_zone;
    for (c, k) in ["X", "Y", "Z"].iter().enumerate() {
        // Per photon: F·c with probability F; Var = F E[c²] − (F E[c])².
        let var = f_zone * cmf2[c] - (f_zone * cmf[c]).powi(2);
        let sigma = (var / n).sqrt() / zone_area_mm2;
        check(
            &format!("center.{k} (W/mm² per W)"),
            num(&m, &format!("center/{k}")),
            xyz[c],
            sigma,
        );
    }
    let rgb = [
        3.2406 * xyz[0] - 1.5372 * xyz[1] - 0.4986 * xyz[2],
        -0.9689 * xyz[0] + 1.8758 * xyz[1] + 0.0415 * xyz[2],
        0.0557 * xyz[0] - 0.2040 * xyz[1] + 1.0570 * xyz[2],
    ];
    let w = (rgb[0] + rgb[1] + rgb[2]) / 3.0;
    for (k, want) in [("R", rgb[0]), ("G", rgb[1]), ("B", rgb[2]), ("W", w)] {
        // The reported batch-means error (larger than the photon fraction's:
        // R, G, B are differences of X, Y, Z), bounded so that it cannot
        // make the check empty.
        let se = num(&m, &format!("center/{k}_stderr"));
        let scale = rel * rgb.iter().fold(0.0f64, |a, c| a.max(c.abs()));
        assert!(
            se > 0.0 && se < 10.0 * scale,
            "center.{k}_stderr = {se} against the photon-fraction scale {scale}"
        );
        check(
            &format!("center.{k} (W/mm² per W)"),
            num(&m, &format!("center/{k}")),
            want,
            se,
        );
    }
    // d = √Σ(c − W)²/W depends only on the spectrum: exact up to the error.
    let d = ((rgb[0] - w).powi(2) + (rgb[1] - w).powi(2) + (rgb[2] - w).powi(2)).sqrt() / w;
    check(
        "center.d",
        num(&m, "center/d"),
        d,
        num(&m, "center/d_stderr").max(1e-9),
    );
    // All power leaves, unchanged.
    check(
        "top radiant power (W)",
        num(&m, "top/radiant_w"),
        power_in * f_top,
        power_sigma(power_in, f_top, n),
    );

    // angular.csv: Lambertian, P (sin²θ₁ − sin²θ₀) per bin (nothing below 90°).
    let csv = std::fs::read_to_string(out.join("angular.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (c0, c1, cp) = (col("theta_min_deg"), col("theta_max_deg"), col("power_w"));
    let mut rows = 0;
    for l in lines {
        let v: Vec<f64> = l
            .split(',')
            .map(|c| c.parse().unwrap_or(f64::NAN))
            .collect();
        let (t0, t1) = (v[c0].to_radians(), v[c1].to_radians());
        if t0 >= 0.5 * PI - 1e-9 {
            assert!(v[cp].abs() < 1e-12, "power below the horizon: {l}");
            continue;
        }
        let p = t1.sin().powi(2) - t0.sin().powi(2);
        // Tested on 3 of the 9 upward bins (the Šidák count above).
        if rows % 3 == 0 {
            check(
                &format!("angular.csv {}–{}°", v[c0], v[c1]),
                v[cp],
                power_in * p,
                power_sigma(power_in, p, n),
            );
        }
        rows += 1;
    }
    assert_eq!(rows, 9, "nine upward 10° bins");
}

#[test]
fn clear_slab_top_exit_follows_the_fresnel_series_and_sweep_csv_holds_the_metrics() {
    let dir = tempfile::tempdir().unwrap();
    let (out, m) = run(dir.path(), "slab", &scene(1.5, 50.0, 0.25));
    let n = num(&m, "photons");
    // ∫ (1 − R)/(1 + R) 2μ dμ for Lambertian incidence from air (midpoint, 10⁵ nodes).
    let k = 100_000;
    let mut want = 0.0;
    for i in 0..k {
        let mu = (i as f64 + 0.5) / k as f64;
        let r = fresnel_angle_form(mu, 1.0, 1.5);
        want += (1.0 - r) / (1.0 + r) * 2.0 * mu / k as f64;
    }
    let got = num(&m, "buckets/exit.top");
    check(
        "clear slab exit.top",
        got,
        want,
        (want * (1.0 - want) / n).sqrt(),
    );
    check(
        "clear slab top radiant power (W)",
        num(&m, "top/radiant_w"),
        2.0 * want,
        power_sigma(2.0, want, n),
    );

    // sweep.csv from two runs of one scene swept in its cap height (this slab
    // and a thicker one): each row holds its run's metrics.
    let (out2, m2) = run(dir.path(), "thick", &scene(1.5, 50.0, 0.4));
    let report = dir.path().join("report");
    let o = stokes([
        "report".as_ref(),
        out.as_os_str(),
        out2.as_os_str(),
        "--param".as_ref(),
        "cap.height_mm".as_ref(),
        "-o".as_ref(),
        report.as_os_str(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(report.join("sweep.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let keys = [
        ("R", "center/R"),
        ("R_stderr", "center/R_stderr"),
        ("G", "center/G"),
        ("B", "center/B"),
        ("d", "center/d"),
        ("d_stderr", "center/d_stderr"),
        ("x", "top/x"),
        ("y", "top/y"),
        ("cct_k", "top/cct_k"),
        ("duv", "top/duv"),
        ("luminous_lm", "top/luminous_lm"),
        ("efficiency", "power/efficiency"),
        ("photons", "photons"),
    ];
    let mut seen = 0;
    for l in lines {
        let cells: Vec<&str> = l.split(',').collect();
        let run_name = cells[0];
        let metrics = if run_name.contains("thick") {
            &m2
        } else if run_name.contains("slab") {
            &m
        } else {
            panic!("unknown run {run_name} in sweep.csv")
        };
        for (col, path) in keys {
            let i = header
                .iter()
                .position(|h| *h == col)
                .unwrap_or_else(|| panic!("sweep.csv has no column {col}: {header:?}"));
            let v: f64 = cells[i].parse().unwrap();
            let want = num(metrics, path);
            assert!(
                (v - want).abs() <= 1e-6 * want.abs().max(1e-12),
                "sweep.csv {run_name} {col} = {v}, metrics.json {path} = {want}"
            );
        }
        seen += 1;
    }
    assert_eq!(seen, 2, "{csv}");
}
