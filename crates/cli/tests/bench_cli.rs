//! `stokes bench` runs once on a tiny budget, so it cannot rot: every
//! timing present, finite and positive, the photon counts the ones asked
//! for, and the efficiency it reports is 1/(Var(d) · time) of its own
//! numbers. Speed itself is not asserted (no wall-clock limits in tests).

mod common;

use common::stokes;

#[test]
fn bench_runs_on_a_tiny_budget_and_its_numbers_hang_together() {
    let o = stokes([
        "bench",
        "--photons",
        "2000",
        "--batches",
        "20",
        "--walk-events",
        "20000",
        "--infinite-photons",
        "200",
        "--repeat",
        "1",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let f = |a: &str, b: &str| {
        v[a][b]
            .as_f64()
            .unwrap_or_else(|| panic!("{a}.{b} missing in {v}"))
    };
    for (section, photons) in [
        ("reference_mono", 2000.0),
        ("reference_poly", 2000.0),
        ("infinite_mono", 200.0),
        ("infinite_poly", 200.0),
    ] {
        assert_eq!(f(section, "photons"), photons, "{section}");
        let (s, ev) = (f(section, "seconds"), f(section, "events"));
        assert!(s > 0.0 && s.is_finite(), "{section}.seconds = {s}");
        assert!(ev > photons, "{section}: {ev} events for {photons} photons");
        let rate = f(section, "photons_per_s");
        assert!(
            (rate * s / photons - 1.0).abs() < 1e-6,
            "{section}: photons_per_s {rate} is not photons / seconds"
        );
    }
    assert_eq!(f("bare_walk", "events"), 20000.0);
    for m in ["mono", "poly"] {
        let d = f("d", m);
        let var = f("d", &format!("var_{m}"));
        assert!(d > 0.0 && d < 10.0 && var > 0.0, "d of {m}: {d}, Var {var}");
        let eff = f("d", &format!("efficiency_{m}"));
        let secs = f(&format!("reference_{m}"), "seconds");
        assert!(
            (eff * var * secs - 1.0).abs() < 1e-6,
            "efficiency_{m} = {eff} is not 1/(Var(d) · time) = 1/({var} · {secs})"
        );
    }
    let ratio = f("d", "efficiency_ratio_poly_over_mono");
    assert!((ratio * f("d", "efficiency_mono") / f("d", "efficiency_poly") - 1.0).abs() < 1e-9);
    let more = v["d"]["more_efficient"].as_str().unwrap();
    assert_eq!(more, if ratio > 1.0 { "poly" } else { "mono" });
}
