//! The far-field end to end: a bare Lambertian die against I(θ) = P/π ·
//! cos θ (chi-square over the bins with the batch-means errors), I(0) in
//! W/sr and in cd, and shards of a far-field run merged byte for byte into
//! the single run's tally.

mod common;

use common::{csv_rows, ok, stokes_in};

/// A bare die: a Lambertian square emitter under a cap of index 1 with no
/// particles, so every photon leaves in its emission direction. One grid
/// bin, 550–560 nm.
const BARE: &str = r#"
name = "bare-lambertian"
[grid]
min_nm = 550
max_nm = 560
step_nm = 10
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
radius_mm = 1.25
height_mm = 0.25
gap_mm = 0.005
index = 1.0
components = []
[tally]
pixels = 8
[farfield]
theta_step_deg = 5
phi_bins = 24
[run]
photons = 320000
seed = 11
"#;

/// Mean of cos θ over the solid angle of [θ1, θ2] (degrees).
fn mean_cos(t1: f64, t2: f64) -> f64 {
    let (a, b) = (t1.to_radians(), t2.to_radians());
    0.5 * (b.sin().powi(2) - a.sin().powi(2)) / (a.cos() - b.cos())
}

/// The expected spread of a chi-square over `k` terms whose errors are
/// batch means over `g` groups: each term is t²-distributed with g − 1
/// degrees of freedom, E = ν/(ν−2), Var = 2ν²(ν−1)/((ν−2)²(ν−4)).
fn chi2_limit(k: usize, g: f64) -> f64 {
    let nu = g - 1.0;
    let mean = nu / (nu - 2.0);
    let var = 2.0 * nu * nu * (nu - 1.0) / ((nu - 2.0).powi(2) * (nu - 4.0));
    k as f64 * mean + 4.0 * (k as f64 * var).sqrt()
}

/// Weighted least-squares amplitude A of obs ≈ A · model, with its error.
fn amplitude(obs: &[(f64, f64, f64)]) -> (f64, f64) {
    let (mut num, mut den) = (0.0, 0.0);
    for &(o, e, m) in obs {
        num += o * m / (e * e);
        den += m * m / (e * e);
    }
    (num / den, den.sqrt().recip())
}

#[test]
fn a_bare_lambertian_die_has_a_cosine_far_field_of_p_over_pi() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("bare.toml"), BARE).unwrap();
    ok(stokes_in(&["run", "bare.toml", "-o", "out"], d));
    let out = d.join("out");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    let groups = m["stderr_groups"].as_f64().unwrap();
    assert!(groups >= 20.0, "{groups} groups");
    let p_w = 2.0;
    let i0_w_sr = p_w / std::f64::consts::PI;
    // CIE 1931 V(λ) at 550 … 560 nm (CIE 15:2004, table T.2, 1 nm), averaged
    // over the one grid bin by the trapezoid rule.
    let v = [
        0.994950, 0.996061, 0.997404, 0.998462, 0.999230, 1.000000, 0.999136, 0.998106, 0.996898,
        0.995498, 0.995000,
    ];
    let v_mean = (v.iter().sum::<f64>() - 0.5 * (v[0] + v[10])) / 10.0;
    let i0_cd = 683.002 * v_mean * i0_w_sr;

    for (file, k_of) in [("farfield.csv", 24usize), ("color_over_angle.csv", 1)] {
        let rows = csv_rows(&out.join(file));
        assert_eq!(rows.len(), 36 * k_of, "{file}");
        let (mut chi2, mut terms) = (0.0, 0);
        let mut obs_w = Vec::new();
        let mut obs_cd = Vec::new();
        for r in &rows {
            let (t1, t2) = (r["theta_min_deg"], r["theta_max_deg"]);
            let (i, e) = (r["intensity_w_sr"], r["intensity_w_sr_stderr"]);
            if t2 <= 90.0 {
                let model = mean_cos(t1, t2);
                assert!(e > 0.0, "{file} θ {t1}: stderr {e}");
                chi2 += ((i - i0_w_sr * model) / e).powi(2);
                terms += 1;
                obs_w.push((i, e, model));
                obs_cd.push((r["intensity_cd"], r["intensity_cd_stderr"], model));
            } else {
                // Nothing is emitted downward and nothing scatters.
                assert!(i.abs() < 1e-3 * i0_w_sr, "{file} θ {t1}: {i} W/sr");
            }
        }
        let limit = chi2_limit(terms, groups);
        assert!(
            chi2 < limit,
            "{file}: chi-square {chi2:.1} over {terms} bins (limit {limit:.1})"
        );
        let (a, ae) = amplitude(&obs_w);
        assert!(
            (a - i0_w_sr).abs() < 4.0 * ae,
            "{file}: I(0) = {a} ± {ae} W/sr, P/π = {i0_w_sr}"
        );
        let (c, ce) = amplitude(&obs_cd);
        assert!(
            (c - i0_cd).abs() < 4.0 * ce + 1e-3 * i0_cd,
            "{file}: I(0) = {c} ± {ce} cd, K_m V P/π = {i0_cd}"
        );
    }
    // Everything leaves: total.* is the source (up to the sampling of its
    // two grid bins' photon energies).
    let total_w = m["total"]["radiant_w"].as_f64().unwrap();
    let total_e = m["total"]["radiant_w_stderr"].as_f64().unwrap();
    assert!(
        (total_w - p_w).abs() < 4.0 * total_e + 1e-9,
        "total {total_w} ± {total_e} W"
    );
}

#[test]
fn far_field_shards_merge_byte_for_byte_into_one_run() {
    let dir = common::tiny_dir_with_spectra();
    let d = dir.path();
    let trace = |out: &str, extra: &[&str]| {
        let mut args = vec![
            "trace",
            "tiny.toml",
            "--spectra",
            "tiny.spectra",
            "--geometry",
            "analytic",
            "-o",
            out,
            "--photons",
            "4000",
            "--batch-photons",
            "250",
            "--set",
            "farfield.theta_step_deg=10",
            "--set",
            "farfield.phi_bins=8",
        ];
        args.extend_from_slice(extra);
        ok(stokes_in(&args, d));
    };
    trace("one.tally", &["--threads", "2"]);
    let one = std::fs::read(d.join("one.tally")).unwrap();
    let t = tally::read_tally(&one).unwrap();
    let ff = t.sections.farfield.as_ref().expect("a far-field section");
    assert_eq!((ff.theta_bins, ff.phi_bins), (18, 8));
    assert_eq!(ff.batches.len(), 16);
    // Every escape is in the far-field: its photon projection sums to the
    // escaped photons of the buckets.
    let escaped: u64 = t.totals.buckets[..3].iter().sum();
    let in_ff: f64 = ff.spectra.iter().map(|&v| tally::from_fixed(v)).sum();
    assert!(
        (in_ff - escaped as f64).abs() < 1e-6 * escaped as f64,
        "{in_ff} vs {escaped}"
    );
    for i in 0..2 {
        trace(&format!("s{i}.tally"), &["--shard", &format!("{i}/2")]);
    }
    ok(stokes_in(
        &["merge", "s1.tally", "s0.tally", "-o", "m.tally"],
        d,
    ));
    assert!(
        std::fs::read(d.join("m.tally")).unwrap() == one,
        "merged far-field shards differ from one run"
    );
}
