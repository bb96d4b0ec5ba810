//! Chi-square tests of the samplers the transport actually uses, through
//! one kit (`testkit`): the re-emission direction (`isotropic_direction`),
//! the die's and the source's Lambertian direction, the deflection
//! (`deflect`, whose azimuth is under test: the harness measures θ and φ
//! of the returned vector in its own frame about a tilted axis) of mono's
//! compact phase samplers (`PhaseSamplers`, begin/finish as mono calls
//! them) on real Mie tables and on an HG slot, poly's alias bank
//! (`PhaseBank::sample_cos_theta`) on resampled per-bin Mie tables, the
//! alias tables of EEM rows and of the source spectrum (`DiscreteAlias`),
//! source positions on a square and a disk, a box die's emission (face
//! shares, positions, Lambertian about each side's normal), the Fresnel choice at 24
//! angles each way, the mono collision outcome with its QY branch (an
//! unbounded medium: the joint law of scatterings and re-emissions per
//! photon) and the free path (a matched absorbing slab: the angular law of
//! the transmitted photons, exp(−τ/μ) 2μ dμ).
//!
//! Significance: a false alarm rate of 1 % for the whole file of
//! `N_TESTS` chi-square tests, Šidák-corrected: α = 1 − 0.99^{1/N} per
//! test. With 10⁶–2·10⁶ draws over 100–480 cells, a 2 % error in one large
//! cell is rejected (see `a_two_percent_cell_bias_
//! is_caught`). Seeds shift with `STOKES_TEST_SEED_OFFSET`
//! (`make test-seeds`).

mod transport_support;

use std::f64::consts::PI;

use geometry::DVec3;
use medium::complex::C64;
use medium::mie::mie;
use medium::phase::{PhaseFunction, TabulatedPhase};
use medium::table::resample_to_common_nodes;
use medium::{Fluorescence, OpticalData};
use testkit::{
    chi2_counts, chi2_direction_test, chi2_discrete, chi2_sf, equal_solid_angle_edges,
    forward_biased_edges, sidak_alpha,
};
use trace::cap::CapGeometry;
use trace::fresnel::{self, Interaction};
use trace::kernels::{
    cosine_hemisphere_up, deflect, isotropic_direction, DiscreteAlias, PhaseBank, PhaseSamplers,
};
use trace::rng::Rng;
use trace::setup::{DieModel, Emission, EmissionFaces, SourceShape};
use trace::source::SourceSampler;
use trace::tally::{BatchTally, Bucket};
use trace::transport::Transport;
use trace::Mode;
use transport_support::*;

/// The chi-square tests of this file (a test with several parts splits its
/// share again by Šidák).
const N_TESTS: usize = 12;

fn alpha() -> f64 {
    sidak_alpha(0.01, N_TESTS)
}

fn rng(base: u64) -> Rng {
    Rng::for_batch(testkit::seed(base), 0)
}

fn v(d: DVec3) -> [f64; 3] {
    [d.x, d.y, d.z]
}

/// A tilted unit axis, so no sampler is tested only about +z.
fn tilted() -> DVec3 {
    DVec3::new(0.3, -0.5, 0.81).normalize()
}

fn mie_table(x: f64) -> PhaseFunction {
    // m = 2.0/1.5 with weak absorption, as the reference phosphor.
    let c = mie(x, C64::new(2.0 / 1.5, 1e-4)).unwrap();
    PhaseFunction::Tabulated(TabulatedPhase::adaptive(|mu| c.intensity(mu), x).unwrap())
}

#[test]
fn isotropic_direction_is_uniform_on_the_sphere() {
    let mut r = rng(101);
    let out = chi2_direction_test(
        || v(isotropic_direction(&mut r)),
        [0.0, 0.0, 1.0],
        |_| 1.0 / (4.0 * PI),
        &equal_solid_angle_edges(40, PI),
        12,
        1_000_000,
    );
    out.assert_passes("isotropic_direction", alpha());
}

/// The Lambertian hemisphere of the die (and of the source, below): pdf
/// cos θ/π above, nothing below (one extra cell over the lower hemisphere
/// that must stay empty).
#[test]
fn cosine_hemisphere_is_lambertian() {
    let mut r = rng(102);
    let mut edges = equal_solid_angle_edges(30, 0.5 * PI);
    edges.push(PI);
    let out = chi2_direction_test(
        || v(cosine_hemisphere_up(&mut r)),
        [0.0, 0.0, 1.0],
        |mu| mu.max(0.0) / PI,
        &edges,
        12,
        1_000_000,
    );
    out.assert_passes("cosine_hemisphere_up", alpha());
}

/// mono's compact sampler for slot `slot` as mono calls it (begin, then
/// finish), deflected from a tilted direction by the transport's `deflect`.
fn check_mono_slot(phases: &[PhaseFunction], slot: usize, seed: u64, what: &str) {
    let samplers = PhaseSamplers::new(phases).unwrap();
    let axis = tilted();
    let mut r = rng(seed);
    let out = chi2_direction_test(
        || {
            let d = samplers.begin(slot, &mut r);
            let mu = samplers.finish(&d);
            v(deflect(axis, mu, &mut r))
        },
        v(axis),
        |mu| phases[slot].pdf(mu),
        &forward_biased_edges(60),
        8,
        2_000_000,
    );
    out.assert_passes(what, alpha());
}

#[test]
fn mono_phase_sampler_mie_x30() {
    check_mono_slot(
        &[mie_table(160.0), mie_table(30.0)],
        1,
        103,
        "mono Mie x = 30",
    );
}

#[test]
fn mono_phase_sampler_mie_x160() {
    check_mono_slot(
        &[mie_table(30.0), mie_table(160.0)],
        1,
        104,
        "mono Mie x = 160",
    );
}

#[test]
fn mono_phase_sampler_hg_slot() {
    let phases = [mie_table(30.0), PhaseFunction::HenyeyGreenstein { g: 0.85 }];
    check_mono_slot(&phases, 1, 105, "mono HG g = 0.85");
}

/// poly's alias bank on per-bin Mie tables with their own nodes, as the
/// transport builds it (resampled onto one node set): the draws follow the
/// resampled tables, bin by bin.
#[test]
fn poly_alias_bank_on_resampled_mie_tables() {
    let per_bin = [mie_table(40.0), mie_table(60.0), mie_table(90.0)];
    let common = resample_to_common_nodes(&per_bin).expect("per-bin tables on different nodes");
    let bank = PhaseBank::new(&common);
    let axis = tilted();
    for (k, seed) in [(0usize, 106u64), (2, 107)] {
        let mut r = rng(seed);
        let out = chi2_direction_test(
            || {
                let mu = bank.sample_cos_theta(k, &mut r).expect("a tabulated bank");
                v(deflect(axis, mu, &mut r))
            },
            v(axis),
            |mu| common[k].pdf(mu),
            &forward_biased_edges(60),
            8,
            1_000_000,
        );
        out.assert_passes(
            &format!("poly alias bank, bin {k}"),
            sidak_alpha(alpha(), 2),
        );
    }
}

/// The alias tables of EEM rows (mono's re-emission bin) on the Gaussian-
/// shift EEM, two rows with different shapes.
#[test]
fn eem_row_alias_tables() {
    let g = grid();
    let mu_a = absorption_band(&g, 1.0);
    let fl = spec_eem(&g, &mu_a);
    let n = g.len();
    for (k, seed) in [(5usize, 108u64), (25, 109)] {
        let row = &fl.emission_pdf[k * n..(k + 1) * n];
        let table = DiscreteAlias::new(row);
        let mut r = rng(seed);
        let out = chi2_discrete(|| table.draw(&mut r), row, 1_000_000);
        out.assert_passes(&format!("EEM row {k}"), sidak_alpha(alpha(), 2));
    }
}

#[test]
fn source_bin_position_and_direction() {
    let g = grid();
    let pdf = gaussian_pdf(&g, 450.0, 20.0);
    let a = sidak_alpha(alpha(), 4);
    // Bins.
    let sq = SourceSampler::new(&lambertian_square(), None, &pdf);
    let mut r = rng(110);
    chi2_discrete(|| sq.sample_bin(&mut r), &pdf, 1_000_000).assert_passes("source bins", a);
    // Square 1 × 1 mm: 12 × 12 equal cells.
    let mut r = rng(111);
    let cells = 12usize;
    let p = vec![1.0 / (cells * cells) as f64; cells * cells];
    chi2_discrete(
        || {
            let q = sq.sample_position(&mut r);
            assert!(q.z == 0.0 && q.x.abs() <= 0.5 && q.y.abs() <= 0.5, "{q}");
            let ix = ((q.x + 0.5) * cells as f64).min(cells as f64 - 1.0) as usize;
            let iy = ((q.y + 0.5) * cells as f64).min(cells as f64 - 1.0) as usize;
            iy * cells + ix
        },
        &p,
        1_000_000,
    )
    .assert_passes("square source positions", a);
    // Disk of radius 0.7 mm: 10 equal-area rings × 12 sectors.
    let disk = SourceSampler::new(
        &source(SourceShape::Disk { radius_mm: 0.7 }, Emission::Lambertian),
        None,
        &pdf,
    );
    let mut r = rng(112);
    let (rings, sectors) = (10usize, 12usize);
    let p = vec![1.0 / (rings * sectors) as f64; rings * sectors];
    chi2_discrete(
        || {
            let q = disk.sample_position(&mut r);
            let rr = (q.x * q.x + q.y * q.y) / 0.49;
            assert!(rr <= 1.0 + 1e-12);
            let ir = ((rr * rings as f64) as usize).min(rings - 1);
            let phi = q.y.atan2(q.x).rem_euclid(2.0 * PI);
            let is = ((phi / (2.0 * PI) * sectors as f64) as usize).min(sectors - 1);
            ir * sectors + is
        },
        &p,
        1_000_000,
    )
    .assert_passes("disk source positions", a);
    // Direction: Lambertian about +z.
    let mut r = rng(113);
    let mut edges = equal_solid_angle_edges(30, 0.5 * PI);
    edges.push(PI);
    chi2_direction_test(
        || v(sq.sample_direction(&mut r)),
        [0.0, 0.0, 1.0],
        |mu| mu.max(0.0) / PI,
        &edges,
        12,
        1_000_000,
    )
    .assert_passes("source directions", a);
}

/// A box die's emission (`source.faces`): the face shares (top, then each
/// side ∝ its area), positions uniform over each face (4 cells along, 3
/// up), and the Lambertian cosine about each side face's outward normal,
/// measured in the face's own frame (tangents +z and n × z, normal n).
#[test]
fn box_die_face_shares_positions_and_side_directions() {
    let a = sidak_alpha(alpha(), 2);
    let (w, d, t) = (1.0, 0.6, 0.15);
    let die = DieModel {
        size_mm: [w, d],
        thickness_mm: t,
    };
    let mut model = source(
        SourceShape::Square {
            width_mm: w,
            depth_mm: d,
        },
        Emission::Lambertian,
    );
    model.faces = EmissionFaces::new(0.75, 0.25).unwrap();
    let s = SourceSampler::new(&model, Some(&die), &[1.0]);
    // Cells: the top (1), then per side face (+x, −x, +y, −y) 4 × 3 cells.
    let (along, up) = (4usize, 3usize);
    let per_face = along * up;
    let lengths = [d, d, w, w];
    let perimeter = 2.0 * (w + d);
    let mut p = vec![0.75];
    for len in lengths {
        p.extend(std::iter::repeat_n(
            0.25 * len / perimeter / per_face as f64,
            per_face,
        ));
    }
    let mut r = rng(114);
    let eps = 1e-12;
    chi2_discrete(
        || {
            let (q, dir) = s.sample_start(&mut r);
            if q.z == t {
                assert!(
                    q.x.abs() <= w / 2.0 && q.y.abs() <= d / 2.0 && dir.z >= 0.0,
                    "{q}"
                );
                return 0;
            }
            assert!(q.z >= 0.0 && q.z <= t, "{q}");
            let (face, s_along, len) = if q.x == w / 2.0 {
                (0, q.y + d / 2.0, d)
            } else if q.x == -w / 2.0 {
                (1, q.y + d / 2.0, d)
            } else if q.y == d / 2.0 {
                (2, q.x + w / 2.0, w)
            } else {
                assert_eq!(q.y, -d / 2.0, "{q} on no face");
                (3, q.x + w / 2.0, w)
            };
            let n = [DVec3::X, DVec3::NEG_X, DVec3::Y, DVec3::NEG_Y][face];
            assert!(dir.dot(n) >= -eps, "{dir} leaves face {face} inward");
            let ia = ((s_along / len * along as f64) as usize).min(along - 1);
            let iu = ((q.z / t * up as f64) as usize).min(up - 1);
            1 + face * per_face + iu * along + ia
        },
        &p,
        1_000_000,
    )
    .assert_passes("box die face shares and positions", a);
    // Directions of the side photons about their face's normal.
    let mut r = rng(115);
    let mut edges = equal_solid_angle_edges(30, 0.5 * PI);
    edges.push(PI);
    chi2_direction_test(
        || loop {
            let (q, dir) = s.sample_start(&mut r);
            if q.z == t {
                continue;
            }
            let n = if q.x.abs() == w / 2.0 {
                DVec3::new(q.x.signum(), 0.0, 0.0)
            } else {
                DVec3::new(0.0, q.y.signum(), 0.0)
            };
            let e2 = n.cross(DVec3::Z);
            break [dir.z, dir.dot(e2), dir.dot(n)];
        },
        [0.0, 0.0, 1.0],
        |mu| mu.max(0.0) / PI,
        &edges,
        12,
        1_000_000,
    )
    .assert_passes("box die side directions", a);
}

/// Fresnel reflectance in the angle form (Born & Wolf §1.5.2), written
/// independently of `fresnel::reflectance`'s index form.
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

/// The reflect-or-refract choice of `fresnel::interact` at 24 angles from
/// air into n = 1.5 and 24 from inside (past the critical angle too): the
/// reflected counts against the angle-form R, Σ (r − NR)²/(NR(1 − R)) ~ χ²
/// with one degree of freedom per angle where 0 < R < 1; the reflected and
/// refracted directions by the law of reflection and Snell's law; R itself
/// against the angle form to 1e-12.
#[test]
fn fresnel_choice_at_every_angle() {
    let mut r = rng(114);
    let per_angle = 40_000u64;
    let (mut stat, mut dof) = (0.0, 0usize);
    for (n1, n2) in [(1.0, 1.5), (1.5, 1.0)] {
        for j in 0..24 {
            let cos_i = 1.0 - (j as f64 + 0.5) / 24.0;
            let sin_i = (1.0 - cos_i * cos_i).sqrt();
            let want = fresnel_angle_form(cos_i, n1, n2);
            let (got, _) = fresnel::reflectance(cos_i, n1, n2);
            assert!(
                (got - want).abs() < 1e-12,
                "R({cos_i}, {n1} → {n2}) = {got}, angle form {want}"
            );
            // Going down onto a surface with normal +z.
            let d = DVec3::new(sin_i, 0.0, -cos_i);
            let mut refl = 0u64;
            for _ in 0..per_angle {
                match fresnel::interact(d, DVec3::Z, n1, n2, r.uniform()) {
                    Interaction::Reflected(o) => {
                        refl += 1;
                        assert!((o - DVec3::new(sin_i, 0.0, cos_i)).length() < 1e-12);
                    }
                    Interaction::Refracted(o) => {
                        assert!(o.z < 0.0 && (n1 * sin_i - n2 * o.x).abs() < 1e-12, "{o}");
                    }
                }
            }
            if want > 0.0 && want < 1.0 {
                let e = want * per_angle as f64;
                stat += (refl as f64 - e).powi(2) / (e * (1.0 - want));
                dof += 1;
            } else {
                assert_eq!(
                    refl, per_angle,
                    "total internal reflection at cos θ = {cos_i}"
                );
            }
        }
    }
    let p = chi2_sf(stat, dof);
    eprintln!("Fresnel choice: chi2 = {stat:.1}, dof = {dof}, p = {p:.3e}");
    assert!(
        p >= alpha(),
        "Fresnel choice rejected: chi2 = {stat:.1} on {dof} dof, p = {p:.3e}"
    );
}

/// An unbounded medium of grey coefficients: scattering μ_s, absorption by a
/// fluorescing component μ_a with QY `qy` that re-emits into the same bin
/// (identity EEM), binder absorption μ_b.
fn unbounded(mu_s: f64, mu_a: f64, qy: f64, mu_b: f64) -> Transport {
    let mut o: OpticalData = grey_optics(1.5, 0.0, 0.0, 0.0, 0.0);
    let n = o.grid.len();
    let mut e = vec![0.0; n * n];
    for k in 0..n {
        e[k * n + k] = 1.0;
    }
    o.components = vec![bulk(
        n,
        vec![mu_s; n],
        vec![mu_a; n],
        vec![PhaseFunction::HenyeyGreenstein { g: 0.5 }; n],
        Some(Fluorescence {
            quantum_yield: vec![qy; n],
            emission_pdf: e,
        }),
    )];
    o.cap_absorption_per_mm = vec![mu_b; n];
    Transport::from_setup(setup(
        o,
        lambertian_square(),
        CapGeometry::Unbounded,
        None,
        1.0,
    ))
    .unwrap()
}

/// The mono collision outcome and its QY branch: in an unbounded medium
/// every collision scatters (p_s = μ_s/μ_t), re-emits (p_f = μ_a QY/μ_t) or
/// ends the photon; the numbers (S, F) of scatterings and re-emissions of a
/// photon then have P(S, F) = C(S + F, S) p_s^S p_f^F (1 − p_s − p_f).
/// Chi-square over S + F ≤ 25 (the rest one cell).
#[test]
fn mono_collision_outcome_and_qy_branch() {
    let (mu_s, mu_a, qy, mu_b) = (3.0, 1.5, 0.6, 0.5);
    let t = unbounded(mu_s, mu_a, qy, mu_b);
    let mu_t = mu_s + mu_a + mu_b;
    let (ps, pf) = (mu_s / mu_t, mu_a * qy / mu_t);
    let pe = 1.0 - ps - pf;
    let cap = 25usize;
    let idx = |s: usize, f: usize| s * (cap + 1) + f;
    let mut probs = vec![0.0; (cap + 1) * (cap + 1) + 1];
    let mut ln_fact = vec![0.0f64; 2 * cap + 2];
    for i in 1..ln_fact.len() {
        ln_fact[i] = ln_fact[i - 1] + (i as f64).ln();
    }
    for s in 0..=cap {
        for f in 0..=cap - s {
            probs[idx(s, f)] = (ln_fact[s + f] - ln_fact[s] - ln_fact[f]
                + s as f64 * ps.ln()
                + f as f64 * pf.ln())
            .exp()
                * pe;
        }
    }
    let tail = 1.0 - probs.iter().sum::<f64>();
    *probs.last_mut().unwrap() = tail;
    let photons = 400_000usize;
    let mut r = rng(115);
    let mut b = BatchTally::new(t.tally_layout().clone());
    let out = chi2_discrete(
        || {
            b.clear();
            t.trace_batch(Mode::Mono, &mut r, 1, &mut b);
            assert_eq!(b.buckets[Bucket::AbsorbedMedium as usize], 1);
            let (s, f) = (b.events[0] as usize, b.events[1] as usize);
            if s + f <= cap {
                idx(s, f)
            } else {
                probs.len() - 1
            }
        },
        &probs,
        photons,
    );
    out.assert_passes("mono collision outcome (S, F)", alpha());
}

/// The free path: a matched (n = 1) absorbing slab of optical thickness
/// τ = 1 over a Lambertian source, no scattering: a photon at cos θ = μ
/// crosses with probability exp(−τ/μ), so the transmitted photons in
/// angle bin [μ_b, μ_a] number N ∫ 2μ exp(−τ/μ) dμ, the rest are absorbed.
/// Chi-square over the tally's 18 angle bins (9 of them upward) and the
/// absorbed count.
#[test]
fn free_path_by_transmission_angles() {
    let o = grey_optics(1.0, 0.0, 2.0, 0.0, 0.0);
    let thickness = 0.5;
    let tau = 2.0 * thickness;
    let t = Transport::from_setup(setup(
        o,
        lambertian_square(),
        CapGeometry::Slab {
            z_bottom_mm: GAP_MM,
            z_top_mm: GAP_MM + thickness,
        },
        None,
        1.0,
    ))
    .unwrap();
    let photons = 1_000_000u64;
    let mut r = rng(116);
    let mut b = BatchTally::new(t.tally_layout().clone());
    t.trace_batch(Mode::Mono, &mut r, photons, &mut b);
    let nb = t.tally_layout().angle_bins;
    let n = t.tally_layout().n_bins;
    let mut counts: Vec<u64> = (0..nb)
        .map(|a| b.angular[a * n..(a + 1) * n].iter().sum::<f64>().round() as u64)
        .collect();
    counts.push(b.buckets[Bucket::AbsorbedMedium as usize]);
    // Expected: ∫ 2μ e^{−τ/μ} dμ over each upward bin (Simpson, 2000 panels).
    let integral = |lo: f64, hi: f64| {
        let m = 2000;
        let h = (hi - lo) / m as f64;
        let f = |mu: f64| {
            if mu > 0.0 {
                2.0 * mu * (-tau / mu).exp()
            } else {
                0.0
            }
        };
        let mut s = f(lo) + f(hi);
        for j in 1..m {
            s += f(lo + j as f64 * h) * if j % 2 == 1 { 4.0 } else { 2.0 };
        }
        s * h / 3.0
    };
    let mut expected: Vec<f64> = (0..nb)
        .map(|a| {
            let th0 = PI * a as f64 / nb as f64;
            let th1 = PI * (a + 1) as f64 / nb as f64;
            if th1 <= 0.5 * PI + 1e-12 {
                integral(th1.cos(), th0.cos()) * photons as f64
            } else {
                0.0
            }
        })
        .collect();
    let transmitted: f64 = expected.iter().sum();
    expected.push(photons as f64 - transmitted);
    chi2_counts(&counts, &expected).assert_passes("free path (transmission by angle)", alpha());
}

/// The kit can fail: the source-spectrum alias table with 2 % extra weight
/// in its largest cell (the rest renormalised) is rejected at the file's α
/// with the 10⁶ draws used above.
#[test]
fn a_two_percent_cell_bias_is_caught() {
    let g = grid();
    let pdf = gaussian_pdf(&g, 450.0, 20.0);
    let k = (0..pdf.len())
        .max_by(|a, b| pdf[*a].total_cmp(&pdf[*b]))
        .unwrap();
    let mut biased = pdf.clone();
    biased[k] *= 1.02;
    let table = DiscreteAlias::new(&biased);
    let mut r = rng(117);
    let out = chi2_discrete(|| table.draw(&mut r), &pdf, 1_000_000);
    eprintln!(
        "biased cell {k} (p = {:.3}): p-value {:.2e}",
        pdf[k], out.p_value
    );
    assert!(out.p_value < alpha(), "a 2 % bias went unnoticed: {out:?}");
}
