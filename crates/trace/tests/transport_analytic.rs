//! Transport against analytic answers (issue 5, "done" items 1–2): clear and
//! absorbing slabs of index 1.5 under a Lambertian source (the Fresnel series
//! integrated over the cosine distribution here), the van de Hulst / Prahl
//! matched slab under a pencil beam, photon conservation, truncation,
//! determinism and the refusal of bad input. Tolerances are 4σ of the
//! binomial (or batch-means) error at the photon count used (3σ for the
//! published slab values).

mod transport_support;

use medium::PhaseFunction;
use trace::cap::CapGeometry;
use trace::fresnel::reflectance;
use trace::rng::Rng;
use trace::setup::{Emission, SourceShape};
use trace::tally::{BatchTally, Bucket};
use trace::transport::Transport;
use trace::Mode;
use transport_support::*;

const SLAB_T_MM: f64 = 0.2;

fn slab() -> CapGeometry {
    CapGeometry::Slab {
        z_bottom_mm: GAP_MM,
        z_top_mm: GAP_MM + SLAB_T_MM,
    }
}

/// Top transmission, bottom (total) reflectance of a slab of index n and
/// absorption μ_a·t lit from air at cos θ_i = μ, with all internal
/// reflections: T = (1−R)² τ / (1 − R² τ²), R_tot = R + (1−R)² R τ² / (1 − R² τ²),
/// τ = exp(−μ_a t / cos θ_t), R the Fresnel reflectance (the same inside and
/// outside by reciprocity; no total internal reflection for light that came in).
fn slab_rt(mu: f64, n: f64, mua_t: f64) -> (f64, f64) {
    let (r, cos_t) = reflectance(mu, 1.0, n);
    let tau = (-mua_t / cos_t).exp();
    let d = 1.0 - r * r * tau * tau;
    (
        (1.0 - r).powi(2) * tau / d,
        r + (1.0 - r).powi(2) * r * tau * tau / d,
    )
}

/// ∫₀¹ f(μ) 2μ dμ (Lambertian incidence), midpoint rule with 200 000 nodes.
fn lambertian_average(f: impl Fn(f64) -> (f64, f64)) -> (f64, f64) {
    let m = 200_000;
    let (mut a, mut b) = (0.0, 0.0);
    for i in 0..m {
        let mu = (i as f64 + 0.5) / m as f64;
        let (x, y) = f(mu);
        a += x * 2.0 * mu / m as f64;
        b += y * 2.0 * mu / m as f64;
    }
    (a, b)
}

/// The z-checks of this file against closed forms and published values,
/// for the Šidák correction.
const N_CHECKS: usize = 50;

/// |z| limit for a family false-alarm rate of 1e-3 over the file's
/// `N_CHECKS` checks, Šidák-corrected (α = 2.0e-5 each, |z| < 4.26). The
/// `k` a call passes is what it used to be (3σ or 4σ per check) and is now
/// only a floor.
fn check(name: &str, got: f64, want: f64, sigma: f64, k: f64) {
    let k = k.max(testkit::normal_threshold(testkit::sidak_alpha(
        1e-3, N_CHECKS,
    )));
    let z = (got - want) / sigma;
    assert!(
        z.abs() < k,
        "{name}: got {got:.6}, expected {want:.6} ± {sigma:.2e} ({z:.2}σ, limit {k}σ)"
    );
    eprintln!("{name}: {got:.6} vs {want:.6} ({z:+.2}σ)");
}

#[test]
fn clear_slab_matches_the_fresnel_series() {
    let (t_exp, r_exp) = lambertian_average(|mu| slab_rt(mu, 1.5, 0.0));
    assert!((t_exp + r_exp - 1.0).abs() < 1e-9);
    let t = Transport::from_setup(setup(
        grey_optics(1.5, 0.0, 0.0, 0.0, 0.0),
        lambertian_square(),
        slab(),
        None,
        1.0,
    ))
    .unwrap();
    for mode in [Mode::Mono, Mode::Poly] {
        let ts = run_batches(&t, mode, 1, 10, 100_000);
        let n = 1_000_000;
        let top = fraction(&ts, Bucket::ExitTop);
        let bottom = fraction(&ts, Bucket::ExitBottom);
        check(
            &format!("{mode:?} clear T"),
            top,
            t_exp,
            binomial_sigma(t_exp, n),
            4.0,
        );
        assert_eq!(
            top + bottom,
            1.0,
            "a clear slab without die only transmits or reflects"
        );
    }
}

#[test]
fn absorbing_slab_matches_beer_lambert_with_fresnel() {
    let mu_a = 2.0;
    let (t_exp, r_exp) = lambertian_average(|mu| slab_rt(mu, 1.5, mu_a * SLAB_T_MM));
    let a_exp = 1.0 - t_exp - r_exp;
    let t = Transport::from_setup(setup(
        grey_optics(1.5, 0.0, mu_a, 0.0, 0.0),
        source(SourceShape::Disk { radius_mm: 0.5 }, Emission::Lambertian),
        slab(),
        None,
        1.0,
    ))
    .unwrap();
    for mode in [Mode::Mono, Mode::Poly] {
        let ts = run_batches(&t, mode, 2, 10, 100_000);
        let n = 1_000_000;
        check(
            &format!("{mode:?} absorbing T"),
            fraction(&ts, Bucket::ExitTop),
            t_exp,
            binomial_sigma(t_exp, n),
            4.0,
        );
        check(
            &format!("{mode:?} absorbing R"),
            fraction(&ts, Bucket::ExitBottom),
            r_exp,
            binomial_sigma(r_exp, n),
            4.0,
        );
        check(
            &format!("{mode:?} absorbing A"),
            fraction(&ts, Bucket::AbsorbedMedium),
            a_exp,
            binomial_sigma(a_exp, n),
            4.0,
        );
    }
}

/// Absorption that varies over the grid: the poly packet's spectral tracking
/// (majorant, null-collision reweighting) must give each band its own
/// Beer–Lambert–Fresnel transmission.
#[test]
fn spectrally_varying_absorption_per_band() {
    let mut optics = grey_optics(1.5, 0.0, 0.0, 0.0, 0.0);
    let n = optics.grid.len();
    let mu_a: Vec<f64> = (0..n).map(|k| 6.0 * k as f64 / (n - 1) as f64).collect();
    optics.source_photon_pdf = vec![1.0 / n as f64; n];
    optics.components = vec![bulk(
        n,
        vec![0.0; n],
        mu_a.clone(),
        vec![PhaseFunction::Isotropic; n],
        None,
    )];
    let expected: Vec<f64> = (0..n)
        .map(|k| lambertian_average(|mu| slab_rt(mu, 1.5, mu_a[k] * SLAB_T_MM)).0 / n as f64)
        .collect();
    let band = 10;
    let exp_bands = bands(&expected, band);
    let t = Transport::from_setup(setup(
        optics,
        source(SourceShape::Point, Emission::Lambertian),
        slab(),
        None,
        1.0,
    ))
    .unwrap();
    for mode in [Mode::Mono, Mode::Poly] {
        let per_batch = 50_000;
        let ts = run_batches(&t, mode, 3, 20, per_batch);
        for (i, e) in exp_bands.iter().enumerate() {
            let vals: Vec<f64> = ts
                .iter()
                .map(|b| bands(&b.face_spectra[0], band)[i] / per_batch as f64)
                .collect();
            let (m, se) = batch_mean(&vals);
            check(&format!("{mode:?} band {i} T"), m, *e, se, 4.0);
        }
    }
}

/// van de Hulst / Prahl: matched slab (n = 1), τ = 2, albedo 0.9, g = 0.75,
/// normal pencil beam: total diffuse reflectance 0.09734, total
/// transmittance 0.66096 (van de Hulst's tables as reproduced by Prahl's adding-doubling), within 3σ.
#[test]
fn matched_slab_pencil_beam_matches_van_de_hulst() {
    let t = Transport::from_setup(setup(
        grey_optics(1.0, 9.0, 1.0, 0.75, 0.0),
        source(SourceShape::Point, Emission::Collimated),
        slab(),
        None,
        1.0,
    ))
    .unwrap();
    for mode in [Mode::Mono, Mode::Poly] {
        let ts = run_batches(&t, mode, 4, 20, 100_000);
        let n = 2_000_000;
        let r = fraction(&ts, Bucket::ExitBottom);
        let tt = fraction(&ts, Bucket::ExitTop);
        check(
            &format!("{mode:?} R_d"),
            r,
            0.09734,
            binomial_sigma(0.09734, n),
            3.0,
        );
        check(
            &format!("{mode:?} T_t"),
            tt,
            0.66096,
            binomial_sigma(0.66096, n),
            3.0,
        );
        // Every event recorded: scattering happened, no fluorescence here.
        let ev: u64 = ts.iter().map(|b| b.events[0]).sum();
        assert!(ev > n, "scatter events {ev}");
        assert_eq!(ts.iter().map(|b| b.events[1]).sum::<u64>(), 0);
    }
}

#[test]
fn truncation_is_counted_and_batches_replay() {
    let mut s = setup(
        grey_optics(1.5, 50.0, 0.0, 0.0, 0.6),
        source(SourceShape::Point, Emission::Lambertian),
        CapGeometry::Cylinder {
            radius_mm: 1.25,
            z_bottom_mm: GAP_MM,
            z_top_mm: 1.0,
        },
        Some(trace::setup::DieModel {
            size_mm: [1.0, 1.0],
            thickness_mm: 0.0,
        }),
        1.25,
    );
    s.max_events = 20;
    let t = Transport::from_setup(s).unwrap();
    for mode in [Mode::Mono, Mode::Poly] {
        let ts = run_batches(&t, mode, 5, 2, 20_000);
        assert!(
            fraction(&ts, Bucket::Truncated) > 0.1,
            "a thick white cap with 20 events must truncate"
        );
        let mut again = BatchTally::new(t.tally_layout().clone());
        t.trace_batch(
            mode,
            &mut Rng::for_batch(testkit::seed(5), 1),
            20_000,
            &mut again,
        );
        assert_eq!(again, ts[1], "the same stream must give the same tally");
    }
}

#[test]
fn bad_optics_are_refused_with_a_message() {
    let base = || {
        setup(
            grey_optics(1.5, 1.0, 0.0, 0.0, 0.5),
            source(SourceShape::Point, Emission::Lambertian),
            slab(),
            None,
            1.0,
        )
    };
    let mut s = base();
    s.optics.cap_index.pop();
    let e = Transport::from_setup(s).err().unwrap().to_string();
    assert!(e.contains("cap_index") && e.contains("80 values"), "{e}");
    let mut s = base();
    s.optics.die_reflectance[3] = 1.5;
    let e = Transport::from_setup(s).err().unwrap().to_string();
    assert!(e.contains("die_reflectance[3]"), "{e}");
    let mut s = base();
    s.optics.cap_absorption_per_mm[0] = f64::NAN;
    assert!(Transport::from_setup(s).is_err());
    let mut s = base();
    s.optics.components[0].phase[2] = PhaseFunction::HenyeyGreenstein { g: 1.0 };
    let e = Transport::from_setup(s).err().unwrap().to_string();
    assert!(e.contains("g = 1"), "{e}");
    let mut s = base();
    s.tally_layout.n_bins = 10;
    assert!(Transport::from_setup(s).is_err());
    let mut s = base();
    s.optics.source_photon_pdf.fill(0.0);
    assert!(Transport::from_setup(s).is_err());
    assert!(Transport::from_setup(base()).is_ok());
}

/// A dispersive binder (index 1.3 … 1.9 over the grid): a poly packet must
/// collapse to one wavelength at the first interface, and each band must see
/// its own Fresnel series. Flat source spectrum, clear slab.
#[test]
fn dispersive_slab_collapses_and_matches_per_band() {
    let mut optics = grey_optics(1.5, 0.0, 0.0, 0.0, 0.0);
    let n = optics.grid.len();
    let index: Vec<f64> = (0..n)
        .map(|k| 1.3 + 0.6 * k as f64 / (n - 1) as f64)
        .collect();
    optics.cap_index = index.clone();
    optics.source_photon_pdf = vec![1.0 / n as f64; n];
    let expected: Vec<f64> = (0..n)
        .map(|k| lambertian_average(|mu| slab_rt(mu, index[k], 0.0)).0 / n as f64)
        .collect();
    let exp_bands = bands(&expected, 10);
    let t = Transport::from_setup(setup(
        optics,
        source(SourceShape::Point, Emission::Lambertian),
        slab(),
        None,
        1.0,
    ))
    .unwrap();
    assert!(t.is_dispersive());
    for mode in [Mode::Mono, Mode::Poly] {
        let per_batch = 50_000;
        // Separate streams: with a flat spectrum the poly collapse draws the
        // bin from the same uniform mono's source draw would use.
        let seed = if mode == Mode::Mono { 6 } else { 7 };
        let ts = run_batches(&t, mode, seed, 20, per_batch);
        for (i, e) in exp_bands.iter().enumerate() {
            let vals: Vec<f64> = ts
                .iter()
                .map(|b| bands(&b.face_spectra[0], 10)[i] / per_batch as f64)
                .collect();
            let (m, se) = batch_mean(&vals);
            check(&format!("{mode:?} dispersive band {i} T"), m, *e, se, 4.0);
        }
    }
}

/// A cap sitting on the die (gap 0): the source emits straight into the
/// binder and the binder touches the die, so the only interface is the top
/// face. A clear slab of index 1.5 on a die of diffuse reflectance R
/// covering the floor: each arrival at the top escapes with the
/// Lambertian-averaged Fresnel transmittance T_d (TIR included), the rest
/// returns to the die, which re-emits Lambertian with probability R, so
/// exit.top = T_d / (1 − (1 − T_d) R) and absorbed.die is the rest; nothing
/// leaves by the bottom.
#[test]
fn cap_on_the_die_has_no_bottom_interface() {
    let r_die = 0.6;
    // Fresnel from inside (n = 1.5 → 1) averaged over the cosine
    // distribution; `reflectance` gives 1 beyond the critical angle.
    let (t_d, _) = lambertian_average(|mu| (1.0 - reflectance(mu, 1.5, 1.0).0, 0.0));
    let top_exp = t_d / (1.0 - (1.0 - t_d) * r_die);
    let cap = CapGeometry::Slab {
        z_bottom_mm: 0.0,
        z_top_mm: SLAB_T_MM,
    };
    let die = trace::setup::DieModel {
        size_mm: [1.0e4, 1.0e4],
        thickness_mm: 0.0,
    };
    let t = Transport::from_setup(setup(
        grey_optics(1.5, 0.0, 0.0, 0.0, r_die),
        lambertian_square(),
        cap,
        Some(die),
        1.0,
    ))
    .unwrap();
    for mode in [Mode::Mono, Mode::Poly] {
        let ts = run_batches(&t, mode, 3, 10, 50_000);
        let n = 500_000;
        let top = fraction(&ts, Bucket::ExitTop);
        check(
            &format!("{mode:?} gap-0 top"),
            top,
            top_exp,
            binomial_sigma(top_exp, n),
            4.0,
        );
        assert_eq!(
            fraction(&ts, Bucket::ExitBottom),
            0.0,
            "{mode:?}: no bottom interface"
        );
        assert_eq!(top + fraction(&ts, Bucket::AbsorbedDie), 1.0);
    }
    // The same slab over a 5 µm air gap loses light at the bottom interface
    // and returns less to the top: the two set-ups must differ clearly.
    let gap = Transport::from_setup(setup(
        grey_optics(1.5, 0.0, 0.0, 0.0, r_die),
        lambertian_square(),
        slab(),
        Some(trace::setup::DieModel {
            size_mm: [1.0e4, 1.0e4],
            thickness_mm: 0.0,
        }),
        1.0,
    ))
    .unwrap();
    let ts = run_batches(&gap, Mode::Mono, 3, 10, 50_000);
    let top_gap = fraction(&ts, Bucket::ExitTop);
    assert!(
        (top_gap - top_exp).abs() > 20.0 * binomial_sigma(top_exp, 500_000),
        "gap 5 µm {top_gap} vs gap 0 {top_exp}"
    );
}
