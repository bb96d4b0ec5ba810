//! Photon transport, poly and mono (physics §2.2–2.6): the engine that moves
//! photons from the source through the air gap, the cap's interfaces and its
//! fluorescent scattering medium until each ends in exactly one bucket.
//!
//! # Regions and surfaces
//! A photon is either in the **cap** (binder of index n(λ) holding the
//! components) or in **air** (n = 1). The die top is the rectangle
//! |x| ≤ w/2, |y| ≤ d/2 of the plane z = 0: a Lambertian reflector of
//! reflectance R_die(λ), the rest absorbed (`absorbed.die`). Outside the die,
//! z = 0 is the optional substrate (Lambertian, R_sub(λ), the rest
//! `absorbed.substrate`); with no substrate nothing is there, and a photon
//! crossing z = 0 outside the die is lost downward. A photon that leaves the
//! cap and meets nothing more escapes and is tallied by the cap face it last
//! left (`exit.top/side/bottom`; a photon that never entered the cap counts
//! as `exit.bottom`). Every cap boundary is a smooth dielectric interface
//! ([`crate::fresnel`]), reflect-or-refract chosen with probability R.
//!
//! A cap whose bottom lies on z = 0 (gap 0) **touches** the die and the
//! substrate: the source emits straight into the binder, and where the
//! bottom face lies over the die (or the substrate) the binder meets it
//! without an interface — the photon is reflected into a Lambertian
//! direction inside the binder with probability R_die(λ) (R_sub(λ)), else
//! absorbed. Over nothing, the bottom is an ordinary binder/air interface.
//!
//! # Medium
//! μ_t(k) = Σ_c (μ_s,c(k) + μ_a,c(k)) + μ_a,binder(k). Scattering picks
//! component c ∝ μ_s,c(k) and deflects by its phase function p_c,k.
//! Absorption by a fluorescing component re-emits with probability QY_c(k)
//! into bin m ~ E_c(m|k), isotropically; binder absorption, absorption by a
//! non-fluorescing component and the 1 − QY share are `absorbed.medium`.
//!
//! # mono
//! The analog photon of one bin k drawn from the source photon pdf: free
//! path −ln ξ / μ_t(k), event chosen ∝ its coefficient, every quantity of
//! bin k, the bin changing only at a re-emission.
//!
//! # poly (physics §2.3)
//! A packet carries an unnormalised spectrum w_k (photon numbers) whose sum
//! S is kept with it; the packet's photon number is exactly 1 throughout, so
//! at an escape it carries w_k / S photons in bin k. Per bin, with a
//! majorant μ̄ = max_k μ_t(k), the transport keeps t_k = μ_t(k)/μ̄,
//! s_k = μ_s(k)/μ̄ and f_k = Σ_c μ_a,c(k) QY_c(k)/μ̄ (fluorescing components),
//! and with the spectrum the sums T = Σ w t, A = Σ w s, B = Σ w f.
//! 1. **Spectral tracking** (Kutz et al. 2017, "Spectral and decomposition
//!    tracking for rendering heterogeneous volumes", SIGGRAPH): a tentative
//!    flight −ln ξ / μ̄; the collision is real with the spectrum-averaged
//!    probability P = T/S, and the bins are reweighted w_k ← w_k t_k (real)
//!    or w_k ← w_k (1 − t_k) (null) — the normalisations /P and /(1 − P) are
//!    carried by S.
//! 2. **Losses by roulette**: the packet survives a real collision with the
//!    spectrum-averaged survival probability (A + B)/T (the scattered plus
//!    re-emitted share of the collided power); otherwise it ends in
//!    `absorbed.medium`. Its weight is never reduced.
//! 3. **Direction** from the mixture p̄(s′) = [Σ_k w_k s_k p_k(s′) + B/4π] /
//!    (A + B): the fluorescence lobe with probability B/(A + B) (isotropic),
//!    else a scattering bin k ∝ w_k s_k (and component ∝ μ_s,c(k)) and its
//!    phase function.
//! 4. **Spectrum** from the full fluorescent BSDF at s′ with the one-row
//!    estimator: draw kk ∝ w_k f_k (and its component c), then
//!    w′_m = w_m Σ_c s_c,m p_c,m(s′) + B · E_c(m|kk) / 4π.
//! 5. **Normalisation** (the paper's eq. 4): Σ_m w′_m = (A + B) p̄(s′)
//!    exactly, so the estimator P′/(p̄ · survival) has photon number 1: the
//!    weight stays 1 and S′ = Σ w′ is the spectrum's normaliser.
//!
//! Every update of w is a single fused pass over the bins that also
//! produces S, T, A and B for the next event. The die and substrate reflect a
//! packet with survival Σ w R / S by roulette (w ← w R). At a **dispersive**
//! interface (n(λ) not constant) the packet collapses to one bin drawn
//! ∝ w_k and continues as a one-bin packet until a re-emission spreads it.
//!
//! # Speed (what makes the inner loops cheap, none of it approximate)
//! - All per-bin data are flat arrays; poly arrays are zero-padded to a
//!   multiple of four bins, and the one spectral pass runs in AVX2 registers
//!   where the CPU has them — the same products in the same lane order as
//!   the scalar pass (no FMA), so tallies are bitwise identical either way.
//! - Flights that end inside a convex analytic cap skip the surface test;
//!   the geometry crate's analytic cylinder is traced as the transport's
//!   exact [`CapGeometry::Cylinder`].
//! - The scattering-bin draw is skipped when one component has the same
//!   phase function in every bin, the excitation-row draw when every row of
//!   the only fluorescing component is the same (Kasha's rule): the draws
//!   could not change the outcome.
//! - Tabulated (Mie) phase functions are sampled in mono from one compact
//!   structure for all bins ([`crate::kernels::PhaseSamplers`]): a cutpoint
//!   guide of 2 bytes and a node record of 12 bytes per table node, so the
//!   tables of the bins in use stay in cache, and within the chosen
//!   interval an exact draw of the linear density as a mixture of two
//!   ramps (min or max of two uniforms): no square root or division. The
//!   density drawn is the table's to ~1e-7 (f32 nodes and values,
//!   fixed-point probabilities).
//! - A mono photon draws the outcome of its next collision (event and
//!   deflection angle) right after the previous one, so the table lookups
//!   overlap the flight to it; its hot path has no branch that the
//!   predictor would miss half the time (measured: the choice between the
//!   two ramps alone cost a fifth of the run as a branch).
//! - A batch tally remembers the image pixels it touched: clearing it,
//!   checking it and adding it into the run cost per touched pixel, not per
//!   pixel × bin of the 128² × 81 image (a sixth of a mono run before).
//! - A poly real collision needs every bin's phase function at s′. Per-bin
//!   Mie tables have per-bin adaptive nodes, so `from_setup` resamples each
//!   such component onto one common node set
//!   ([`crate::kernels::resample_to_common_nodes`]: deviation ≤ 1e-3 of the
//!   value wherever it carries probability; on the white-LED scene 20 214
//!   nodes for 81 bins, L1 distance ≤ 1.1e-4 and |Δg| ≤ 7e-6 per bin),
//!   stored node-major, so one guided search and one lerp weight serve all
//!   bins in one contiguous pass ([`PhaseBank::TabulatedShared`]). Poly
//!   also *samples* its lobe from those resampled tables (an O(1) alias
//!   table per bin, [`PhaseBank::sample_cos_theta`]): the mixture density
//!   that the spectrum update divides by must be the one sampled, bin for
//!   bin, or every collision is biased by the resampling error. Mono keeps
//!   the per-bin tables as they are (smaller, so faster to sample); the two
//!   modes' phase functions then differ by the resampling error above, far
//!   below any statistical error (`transport_modes` compares them at 4σ).
//!
//! # Accounting
//! Every photon ends in exactly one bucket. Events counted: `Scatter`
//! (elastic scattering; in poly a real collision whose direction came from a
//! scattering lobe), `Fluoresce` (a re-emission; in poly the fluorescence
//! lobe), `Interface` (a Fresnel interface, or a bounce off the die or the
//! substrate). A path whose event count passes `max_events` ends in
//! `truncated`, as does a photon flying forever in an unbounded clear medium.

use geometry::{DVec3, Hit, SurfaceTag};
use medium::{OpticalData, PhaseFunction};

use crate::cap::CapGeometry;
use crate::fresnel::{self, Interaction};
use crate::kernels::{
    cosine_hemisphere_up, deflect, isotropic_direction, resample_to_common_nodes, DiscreteAlias,
    FastPhase, PendingDraw, PhaseBank, PhaseSamplers,
};
use crate::rng::Rng;
use crate::setup::{DieModel, SourceModel, TraceScene, TransportSetup};
use crate::source::{self, SourceSampler};
use crate::tally::{BatchTally, Bucket, Carried, EventKind, ExitFace, TallyLayout};
use crate::{Mode, TraceError};

const INV_4PI: f64 = 1.0 / (4.0 * std::f64::consts::PI);
/// Spectrum sums outside [1/RESCALE, RESCALE] are renormalised (exactly
/// compensated: only the ratio w/S matters).
const RESCALE: f64 = 1e100;

/// The fluorescence of one component, per bin.
#[derive(Debug, Clone)]
struct FluorBins {
    /// QY(k).
    qy: Vec<f64>,
    /// Row k of E(m|k) as an alias table (mono's re-emission bin).
    emission_rows: Vec<DiscreteAlias>,
    /// E(m|k), rows normalised to 1 where used, padded to `np` bins (zeros)
    /// for the poly pass: entry (k, m) at k · np + m.
    emission_pad: Vec<f64>,
}

/// A scene prepared for tracing: per-bin coefficients flattened into
/// contiguous arrays, phase-function banks and the poly majorant.
pub struct Transport {
    n: usize,
    n_comp: usize,
    optics: OpticalData,
    layout: TallyLayout,
    source_model: SourceModel,
    source: SourceSampler,
    cap: CapGeometry,
    die: Option<DieModel>,
    max_events: u64,
    /// μ_t(k), 1/mm.
    mu_t: Vec<f64>,
    /// mono event choice: row k holds the cumulative probabilities of
    /// (scatter c = 0…C−1, absorb c = 0…C−1, binder), stride 2C + 1.
    mono_cdf: Vec<f64>,
    /// What mono samples, slot `c * n + k`: the phase functions of the
    /// optical data as they are.
    mono_phases: PhaseSamplers,
    /// What poly samples, `poly_phases[c * n + k]`: the same functions,
    /// except for a component whose per-bin tables have different nodes,
    /// which poly samples (and evaluates, `banks`) on one common node set
    /// ([`crate::kernels::resample_to_common_nodes`]).
    poly_phases: Vec<FastPhase>,
    banks: Vec<PhaseBank>,
    fluor: Vec<Option<FluorBins>>,
    // poly
    mu_bar: f64,
    t_k: Vec<f64>,
    s_k: Vec<f64>,
    f_k: Vec<f64>,
    /// μ_s,c(k)/μ̄, `s_ck[c * n + k]`.
    s_ck: Vec<f64>,
    /// μ_a,c(k) QY_c(k)/μ̄, `f_ck[c * n + k]` (0 for non-fluorescing c).
    f_ck: Vec<f64>,
    // surfaces
    cap_index: Vec<f64>,
    dispersive: bool,
    die_refl: Vec<f64>,
    die_uniform: Option<f64>,
    /// The cap's bottom lies on z = 0 (gap 0): binder touches die and
    /// substrate, and the source emits straight into the binder.
    cap_on_floor: bool,
    substrate: Option<Vec<f64>>,
    substrate_uniform: Option<f64>,
    /// 1 in every bin (drawing a bin ∝ w).
    ones: Vec<f64>,
    /// Bins rounded up to a multiple of 4: the length of every poly array.
    np: usize,
    /// 0 in every bin (no re-emission term).
    zeros: Vec<f64>,
    /// 1 − t_k (the null-collision reweight).
    one_minus_t: Vec<f64>,
    /// (S, T, A, B) of the source spectrum.
    source_sums: (f64, f64, f64, f64),
    /// The CPU has AVX2 (wider registers for the spectral pass).
    avx2: bool,
    /// One component whose phase function is the same in every bin.
    shared_phase: bool,
    /// (component, row) when one component fluoresces and all its used
    /// emission rows are equal (Kasha's rule): the excitation draw is skipped.
    fixed_row: Option<(usize, usize)>,
}

/// Scratch space of one batch (allocated once per `trace_batch` call).
struct Packet {
    w: Vec<f64>,
    lobe: Vec<f64>,
    tmp: Vec<f64>,
    s: f64,
    t: f64,
    a: f64,
    b: f64,
    /// The only non-empty bin after a dispersive collapse.
    one_hot: Option<usize>,
}

/// What the binder touches at the floor (gap 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FloorContact {
    Die,
    Substrate,
}

/// Where a photon is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Region {
    Cap,
    Air,
}

/// A mono photon in flight.
#[derive(Debug, Clone, Copy)]
struct MonoPhoton {
    pos: DVec3,
    dir: DVec3,
    bin: usize,
    region: Region,
    /// The face it last left the cap by, and where (top face only).
    last_face: ExitFace,
    top_exit: DVec3,
    events: u64,
    /// The outcome of its next real collision, drawn ahead
    /// ([`Transport::draw_mono_collision`]): valid until the bin changes.
    next: MonoCollision,
}

/// A mono photon's pre-drawn next collision ([`Transport::draw_mono_collision`]).
#[derive(Debug, Clone, Copy)]
struct MonoCollision {
    outcome: usize,
    /// For a scattering, its deflection angle, half drawn.
    angle: PendingDraw,
}

/// Largest attenuation coefficient a scene may have, 1/mm: a mean free path
/// of 10 nm, far below any wavelength. Above it, transport is meaningless
/// and the null collisions of a poly packet would never end.
pub const MAX_COEFFICIENT_PER_MM: f64 = 1e5;

fn check_bins(name: &str, v: &[f64], n: usize, max: Option<f64>) -> Result<(), TraceError> {
    if v.len() != n {
        return Err(TraceError::InvalidSetup(format!(
            "{name} has {} values but the wavelength grid has {n} bins; re-run `stokes spectra` for this scene",
            v.len()
        )));
    }
    for (k, x) in v.iter().enumerate() {
        if !x.is_finite() || *x < 0.0 || max.is_some_and(|m| *x > m) {
            let range = match max {
                Some(m) => format!("finite and in [0, {m}]"),
                None => "finite and non-negative".to_string(),
            };
            return Err(TraceError::InvalidSetup(format!(
                "{name}[{k}] = {x} must be {range}"
            )));
        }
    }
    Ok(())
}

fn detect_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

fn uniform_value(v: &[f64]) -> Option<f64> {
    let first = *v.first()?;
    v.iter().all(|&x| x == first).then_some(first)
}

impl Transport {
    /// Prepares a scene whose cap is a [`geometry::Body`].
    pub fn new(scene: TraceScene) -> Result<Self, TraceError> {
        Self::from_setup(scene.into())
    }

    /// Validates the setup (lengths match the grid, values finite and
    /// non-negative, reflectances and yields ≤ 1, emission rows summing to 1)
    /// and flattens it for tracing.
    pub fn from_setup(setup: TransportSetup) -> Result<Self, TraceError> {
        let TransportSetup {
            optics,
            source: source_model,
            cap,
            die,
            tally_layout: layout,
            max_events,
        } = setup;
        let n = optics.grid.len();
        let bad = |m: String| Err(TraceError::InvalidSetup(m));
        if layout.n_bins != n {
            return bad(format!(
                "tally layout has {} bins but the grid has {n}",
                layout.n_bins
            ));
        }
        if layout.pixels == 0 || layout.angle_bins == 0 {
            return bad("tally pixels and angle_bins must be at least 1".into());
        }
        if !layout
            .image_half_extent_mm
            .iter()
            .all(|h| h.is_finite() && *h > 0.0)
        {
            return bad(format!(
                "tally image half extents must be positive (got {:?})",
                layout.image_half_extent_mm
            ));
        }
        if max_events == 0 {
            return bad("max_events must be at least 1".into());
        }
        source::validate_model(&source_model).map_err(TraceError::InvalidSetup)?;
        cap.validate().map_err(TraceError::InvalidSetup)?;
        if let Some(d) = &die {
            if !d.size_mm.iter().all(|s| s.is_finite() && *s > 0.0) {
                return bad(format!(
                    "die size_mm must be positive (got {:?})",
                    d.size_mm
                ));
            }
        }
        check_bins("source_photon_pdf", &optics.source_photon_pdf, n, None)?;
        if optics.source_photon_pdf.iter().sum::<f64>() <= 0.0 {
            return bad("the source spectrum has no photons on the grid: move the grid or the source spectrum".into());
        }
        check_bins("die_reflectance", &optics.die_reflectance, n, Some(1.0))?;
        if let Some(s) = &optics.substrate_reflectance {
            check_bins("substrate_reflectance", s, n, Some(1.0))?;
        }
        check_bins("cap_index", &optics.cap_index, n, None)?;
        if optics.cap_index.iter().any(|&x| x < 1e-3) {
            return bad("cap_index must be positive in every bin".into());
        }
        check_bins(
            "cap_absorption_per_mm",
            &optics.cap_absorption_per_mm,
            n,
            Some(MAX_COEFFICIENT_PER_MM),
        )?;

        let n_comp = optics.components.len();
        let mut mu_s_c = Vec::with_capacity(n_comp);
        let mut mu_a_c = Vec::with_capacity(n_comp);
        let mut poly_phases = Vec::with_capacity(n_comp * n);
        let mut banks = Vec::with_capacity(n_comp);
        let mut fluor = Vec::with_capacity(n_comp);
        for comp in &optics.components {
            let l = &comp.label;
            let mu_s = comp.extinction.mu_s_per_mm();
            let mu_a = comp.extinction.mu_a_per_mm();
            check_bins(&format!("{l}: scattering coefficient"), &mu_s, n, Some(MAX_COEFFICIENT_PER_MM))?;
            check_bins(&format!("{l}: absorption coefficient"), &mu_a, n, Some(MAX_COEFFICIENT_PER_MM))?;
            if comp.phase.len() != n {
                return bad(format!(
                    "{l}: {} phase functions for {n} bins",
                    comp.phase.len()
                ));
            }
            for (k, p) in comp.phase.iter().enumerate() {
                match p {
                    PhaseFunction::HenyeyGreenstein { g } if !(g.is_finite() && g.abs() < 1.0) => {
                        return bad(format!(
                            "{l}: Henyey–Greenstein g = {g} in bin {k} must be in (−1, 1)"
                        ));
                    }
                    PhaseFunction::Tabulated(t)
                        if t.cos_theta.len() < 2
                            || t.pdf.len() != t.cos_theta.len()
                            || t.cdf.len() != t.cos_theta.len()
                            || t.pdf.iter().any(|x| !x.is_finite() || *x < 0.0) =>
                    {
                        return bad(format!("{l}: malformed phase table in bin {k}"));
                    }
                    _ => {}
                }
            }
            match resample_to_common_nodes(&comp.phase) {
                Some(common) => {
                    poly_phases.extend(common.iter().map(FastPhase::new));
                    banks.push(PhaseBank::new(&common));
                }
                None => {
                    poly_phases.extend(comp.phase.iter().map(FastPhase::new));
                    banks.push(PhaseBank::new(&comp.phase));
                }
            }
            let fb = match &comp.fluorescence {
                None => None,
                Some(f) => {
                    // Yields computed as row integrals may exceed 1 by rounding:
                    // accept 1 + 1e-6 and clamp.
                    check_bins(
                        &format!("{l}: quantum_yield"),
                        &f.quantum_yield,
                        n,
                        Some(1.0 + 1e-6),
                    )?;
                    let qy: Vec<f64> = f.quantum_yield.iter().map(|q| q.min(1.0)).collect();
                    check_bins(&format!("{l}: emission_pdf"), &f.emission_pdf, n * n, None)
                        .map_err(|_| TraceError::InvalidSetup(format!(
                            "{l}: emission_pdf must hold {n} × {n} finite non-negative values (got {})",
                            f.emission_pdf.len()
                        )))?;
                    let mut pdf = f.emission_pdf.clone();
                    for k in 0..n {
                        let row = &mut pdf[k * n..(k + 1) * n];
                        let sum: f64 = row.iter().sum();
                        let used = qy[k] > 0.0 && mu_a[k] > 0.0;
                        if used && (sum.is_nan() || (sum - 1.0).abs() >= 1e-6) {
                            return bad(format!(
                                "{l}: emission row of excitation bin {k} ({} nm) sums to {sum}, not 1",
                                optics.grid.centers_nm()[k]
                            ));
                        }
                        if sum > 0.0 {
                            row.iter_mut().for_each(|x| *x /= sum);
                        }
                    }
                    let np = n.div_ceil(4) * 4;
                    let mut pad = vec![0.0; n * np];
                    for k in 0..n {
                        pad[k * np..k * np + n].copy_from_slice(&pdf[k * n..(k + 1) * n]);
                    }
                    Some(FluorBins {
                        qy,
                        emission_rows: (0..n)
                            .map(|k| DiscreteAlias::new(&pdf[k * n..(k + 1) * n]))
                            .collect(),
                        emission_pad: pad,
                    })
                }
            };
            fluor.push(fb);
            mu_s_c.push(mu_s);
            mu_a_c.push(mu_a);
        }

        let binder = &optics.cap_absorption_per_mm;
        let mut mu_t = binder.clone();
        for c in 0..n_comp {
            for k in 0..n {
                mu_t[k] += mu_s_c[c][k] + mu_a_c[c][k];
            }
        }
        let stride = 2 * n_comp + 1;
        let mut mono_cdf = vec![1.0; n * stride];
        for k in 0..n {
            if mu_t[k] <= 0.0 {
                continue;
            }
            let mut acc = 0.0;
            for c in 0..n_comp {
                acc += mu_s_c[c][k];
                mono_cdf[k * stride + c] = acc / mu_t[k];
            }
            for c in 0..n_comp {
                acc += mu_a_c[c][k];
                mono_cdf[k * stride + n_comp + c] = acc / mu_t[k];
            }
            mono_cdf[k * stride + 2 * n_comp] = 1.0;
        }

        let mu_bar = mu_t.iter().cloned().fold(0.0, f64::max);
        let inv = if mu_bar > 0.0 { 1.0 / mu_bar } else { 0.0 };
        let t_k: Vec<f64> = mu_t.iter().map(|m| (m * inv).min(1.0)).collect();
        let mut s_ck = vec![0.0; n_comp * n];
        let mut f_ck = vec![0.0; n_comp * n];
        for c in 0..n_comp {
            for k in 0..n {
                s_ck[c * n + k] = mu_s_c[c][k] * inv;
                if let Some(fb) = &fluor[c] {
                    f_ck[c * n + k] = mu_a_c[c][k] * fb.qy[k] * inv;
                }
            }
        }
        let s_k: Vec<f64> = (0..n)
            .map(|k| (0..n_comp).map(|c| s_ck[c * n + k]).sum())
            .collect();
        let f_k: Vec<f64> = (0..n)
            .map(|k| (0..n_comp).map(|c| f_ck[c * n + k]).sum())
            .collect();

        // The poly arrays are padded with zeros to a multiple of four bins,
        // so the spectral pass runs in whole 4-lane chunks.
        let np = n.div_ceil(4) * 4;
        let pad = |v: &[f64]| {
            let mut p = v.to_vec();
            p.resize(np, 0.0);
            p
        };
        let (t_k, s_k, f_k) = (pad(&t_k), pad(&s_k), pad(&f_k));
        let cap_index = optics.cap_index.clone();
        let dispersive = uniform_value(&cap_index).is_none();
        let die_refl = pad(&optics.die_reflectance);
        let die_uniform = uniform_value(&optics.die_reflectance);
        let substrate = optics.substrate_reflectance.as_deref().map(pad);
        let substrate_uniform = optics
            .substrate_reflectance
            .as_deref()
            .and_then(uniform_value);
        let source = SourceSampler::new(&source_model, &optics.source_photon_pdf);
        let shared_phase = n_comp == 1 && matches!(banks[0], PhaseBank::Shared(_));
        let fixed_row = {
            let fl: Vec<usize> = (0..n_comp)
                .filter(|&c| (0..n).any(|k| f_ck[c * n + k] > 0.0))
                .collect();
            match fl.as_slice() {
                [c] => {
                    let fb = fluor[*c]
                        .as_ref()
                        .expect("f > 0 only for fluorescing components");
                    let used: Vec<usize> = (0..n).filter(|&k| f_ck[c * n + k] > 0.0).collect();
                    let row = |k: usize| &fb.emission_pad[k * np..(k + 1) * np];
                    let k0 = used[0];
                    used.iter().all(|&k| row(k) == row(k0)).then_some((*c, k0))
                }
                _ => None,
            }
        };
        let one_minus_t: Vec<f64> = pad(&t_k[..n].iter().map(|t| 1.0 - t).collect::<Vec<_>>());
        let sp = source.photon_pdf();
        let dotp = |x: &[f64]| sp.iter().zip(x).map(|(a, b)| a * b).sum::<f64>();
        let source_sums = (sp.iter().sum::<f64>(), dotp(&t_k), dotp(&s_k), dotp(&f_k));
        let cap_on_floor = cap.sits_on_floor();

        Ok(Self {
            n,
            n_comp,
            layout,
            source_model,
            source,
            cap,
            die,
            max_events,
            mu_t,
            mono_cdf,
            mono_phases: PhaseSamplers::new(optics.components.iter().flat_map(|c| &c.phase))
                .map_err(|e| TraceError::InvalidSetup(e.to_string()))?,
            poly_phases,
            banks,
            fluor,
            mu_bar,
            t_k,
            s_k,
            f_k,
            s_ck,
            f_ck,
            cap_index,
            dispersive,
            die_refl,
            die_uniform,
            cap_on_floor,
            substrate,
            substrate_uniform,
            ones: vec![1.0; np],
            zeros: vec![0.0; np],
            np,
            one_minus_t,
            source_sums,
            avx2: detect_avx2(),
            shared_phase,
            fixed_row,
            optics,
        })
    }

    /// The optical data the transport was built from.
    pub fn optics(&self) -> &OpticalData {
        &self.optics
    }

    /// The tally shape this transport records into.
    pub fn tally_layout(&self) -> &TallyLayout {
        &self.layout
    }

    pub fn source_model(&self) -> &SourceModel {
        &self.source_model
    }

    pub fn max_events(&self) -> u64 {
        self.max_events
    }

    /// The poly majorant μ̄ = max_k μ_t(k), 1/mm.
    pub fn majorant_per_mm(&self) -> f64 {
        self.mu_bar
    }

    /// Whether the binder index varies with wavelength (poly packets then
    /// collapse to one wavelength at interfaces).
    pub fn is_dispersive(&self) -> bool {
        self.dispersive
    }

    /// Traces `photons` photons of `mode` with `rng` into `out` (which the
    /// caller cleared). Deterministic given the rng state.
    pub fn trace_batch(&self, mode: Mode, rng: &mut Rng, photons: u64, out: &mut BatchTally) {
        debug_assert_eq!(out.layout.n_bins, self.n);
        match mode {
            Mode::Mono => self.trace_mono_batch(rng, photons, out),
            Mode::Poly => {
                let mut p = Packet {
                    w: vec![0.0; self.np],
                    lobe: vec![0.0; self.np],
                    tmp: vec![0.0; self.np],
                    s: 0.0,
                    t: 0.0,
                    a: 0.0,
                    b: 0.0,
                    one_hot: None,
                };
                for _ in 0..photons {
                    self.trace_poly(rng, out, &mut p);
                }
            }
        }
        out.photons += photons;
    }

    #[inline]
    fn in_die(&self, p: DVec3) -> bool {
        match &self.die {
            Some(d) => p.x.abs() <= 0.5 * d.size_mm[0] && p.y.abs() <= 0.5 * d.size_mm[1],
            None => false,
        }
    }

    /// What a photon inside the cap meets where it reaches the cap's bottom
    /// face on the floor plane z = 0 (gap 0): the die or the substrate,
    /// which the binder touches (no interface in between). `None` where the
    /// face is not on the floor, or nothing is under it (binder over air:
    /// an ordinary interface).
    #[inline]
    fn floor_under(&self, hit: &Hit) -> Option<FloorContact> {
        if !self.cap_on_floor
            || hit.normal.z > -0.5
            || hit.point.z.abs() > crate::cap::FLOOR_TOLERANCE_MM
        {
            return None;
        }
        if self.in_die(hit.point) {
            Some(FloorContact::Die)
        } else if self.substrate.is_some() {
            Some(FloorContact::Substrate)
        } else {
            None
        }
    }

    /// Where a photon starts: emitted from z = 0 into the air gap, or, when
    /// the cap sits on the floor over the emitting point, straight into the
    /// binder (with its origin moved off the bottom face for a mesh cap).
    #[inline]
    fn start_region(&self, pos: DVec3, dir: DVec3) -> (Region, DVec3) {
        if self.cap.is_unbounded() {
            return (Region::Cap, pos);
        }
        if self.cap_on_floor
            && self
                .cap
                .contains(pos + DVec3::new(0.0, 0.0, crate::cap::FLOOR_TOLERANCE_MM))
        {
            return (Region::Cap, self.cap.restart_origin(pos, DVec3::NEG_Z, dir));
        }
        (Region::Air, pos)
    }

    #[inline]
    fn face_of(hit: &Hit) -> ExitFace {
        match hit.tag {
            SurfaceTag::CapTop => ExitFace::Top,
            SurfaceTag::CapSide => ExitFace::Side,
            SurfaceTag::CapBottom => ExitFace::Bottom,
            _ => {
                if hit.normal.z > 0.5 {
                    ExitFace::Top
                } else if hit.normal.z < -0.5 {
                    ExitFace::Bottom
                } else {
                    ExitFace::Side
                }
            }
        }
    }

    /// Samples the new bin of a mono re-emission after absorption in bin k.
    #[inline]
    fn sample_emission(fb: &FluorBins, k: usize, rng: &mut Rng) -> usize {
        fb.emission_rows[k].draw(rng)
    }

    /// The outcome of a mono photon's next real collision in bin `bin`:
    /// which entry of the bin's collision row (scatter by component c,
    /// absorption by component c, binder absorption) and, for a scatter, the
    /// deflection cos θ from that component's phase function.
    ///
    /// Drawn right after the previous collision (or the photon's start, or a
    /// re-emission), *before* the flight to the next one, so that the table
    /// lookups of a tabulated (Mie) phase function — cache misses in tables
    /// of thousands of nodes per bin — overlap the flight and the surface
    /// test instead of stalling the collision. Exact: the outcome depends
    /// only on the bin, its random numbers are used for nothing else, and
    /// interfaces do not change the bin; a re-emission draws a new one, and
    /// one left unused when the photon escapes is simply dropped.
    #[inline(always)]
    fn draw_mono_collision(&self, bin: usize, rng: &mut Rng) -> MonoCollision {
        let stride = 2 * self.n_comp + 1;
        let row = &self.mono_cdf[bin * stride..(bin + 1) * stride];
        let u = rng.uniform();
        let outcome = row.iter().position(|&c| u < c).unwrap_or(stride - 1);
        let angle = if outcome < self.n_comp {
            self.mono_phases.begin(outcome * self.n + bin, rng)
        } else {
            PendingDraw::NONE
        };
        MonoCollision { outcome, angle }
    }

    /// A new mono photon at the source.
    #[inline]
    fn start_mono(&self, rng: &mut Rng) -> MonoPhoton {
        let pos = self.source.sample_position(rng);
        let dir = self.source.sample_direction(rng);
        let bin = self.source.sample_bin(rng);
        let (region, pos) = self.start_region(pos, dir);
        MonoPhoton {
            pos,
            dir,
            bin,
            region,
            last_face: ExitFace::Bottom,
            top_exit: DVec3::ZERO,
            events: 0,
            next: self.draw_mono_collision(bin, rng),
        }
    }

    /// The mono photons of one batch, one after the other. (Tracing a few
    /// side by side, so that one photon's lookups overlap another's
    /// arithmetic, was measured slower: the lost branch prediction costs
    /// more than the overlap gains.)
    fn trace_mono_batch(&self, rng: &mut Rng, photons: u64, out: &mut BatchTally) {
        for _ in 0..photons {
            let mut p = self.start_mono(rng);
            while self.step_mono(&mut p, rng, out) {}
        }
    }

    /// Advances a mono photon by one step; `false` once it has ended in its
    /// bucket.
    #[inline]
    fn step_mono(&self, p: &mut MonoPhoton, rng: &mut Rng, out: &mut BatchTally) -> bool {
        if p.events > self.max_events {
            out.record_end(Bucket::Truncated);
            return false;
        }
        let bin = p.bin;
        match p.region {
            Region::Cap => {
                let mu_t = self.mu_t[bin];
                let dist = if mu_t > 0.0 {
                    -rng.uniform_open0().ln() / mu_t
                } else {
                    f64::INFINITY
                };
                if let Some(hit) = self.cap.exit(p.pos, p.dir, dist) {
                    p.events += 1;
                    out.count_event(EventKind::Interface);
                    if let Some(floor) = self.floor_under(&hit) {
                        let (refl, absorbed) = match floor {
                            FloorContact::Die => (self.die_refl[bin], Bucket::AbsorbedDie),
                            FloorContact::Substrate => (
                                self.substrate.as_ref().map_or(0.0, |r| r[bin]),
                                Bucket::AbsorbedSubstrate,
                            ),
                        };
                        if rng.uniform() < refl {
                            p.dir = cosine_hemisphere_up(rng);
                            p.pos = self.cap.restart_origin(hit.point, hit.normal, p.dir);
                            return true;
                        }
                        out.record_end(absorbed);
                        return false;
                    }
                    match fresnel::interact(
                        p.dir,
                        hit.normal,
                        self.cap_index[bin],
                        1.0,
                        rng.uniform(),
                    ) {
                        Interaction::Reflected(d) => p.dir = d,
                        Interaction::Refracted(d) => {
                            p.dir = d;
                            p.region = Region::Air;
                            p.last_face = Self::face_of(&hit);
                            if p.last_face == ExitFace::Top {
                                p.top_exit = hit.point;
                                out.prefetch_top_exit(hit.point, bin);
                            }
                        }
                    }
                    p.pos = self.cap.restart_origin(hit.point, hit.normal, p.dir);
                    return true;
                }
                if !dist.is_finite() {
                    out.record_end(Bucket::Truncated);
                    return false;
                }
                p.pos += dist * p.dir;
                p.events += 1;
                let MonoCollision { outcome: j, angle } = p.next;
                if j < self.n_comp {
                    p.dir = deflect(p.dir, self.mono_phases.finish(&angle), rng);
                    out.count_event(EventKind::Scatter);
                    p.next = self.draw_mono_collision(bin, rng);
                    true
                } else if j < 2 * self.n_comp {
                    let c = j - self.n_comp;
                    match &self.fluor[c] {
                        Some(fb) if rng.uniform() < fb.qy[bin] => {
                            p.bin = Self::sample_emission(fb, bin, rng);
                            p.dir = isotropic_direction(rng);
                            out.count_event(EventKind::Fluoresce);
                            p.next = self.draw_mono_collision(p.bin, rng);
                            true
                        }
                        _ => {
                            out.record_end(Bucket::AbsorbedMedium);
                            false
                        }
                    }
                } else {
                    out.record_end(Bucket::AbsorbedMedium);
                    false
                }
            }
            Region::Air => {
                let (pos, dir) = (p.pos, p.dir);
                let t_plane = if dir.z < 0.0 {
                    -pos.z / dir.z
                } else {
                    f64::INFINITY
                };
                if let Some(hit) = self.cap.entry(pos, dir, t_plane) {
                    if hit.normal.dot(dir) > 0.0 {
                        // Leaving without having entered: the photon is in
                        // fact inside (a safety net: a start inside a cap on
                        // the floor is decided by `start_region`).
                        p.region = Region::Cap;
                        return true;
                    }
                    p.events += 1;
                    out.count_event(EventKind::Interface);
                    match fresnel::interact(
                        dir,
                        hit.normal,
                        1.0,
                        self.cap_index[bin],
                        rng.uniform(),
                    ) {
                        Interaction::Reflected(d) => p.dir = d,
                        Interaction::Refracted(d) => {
                            p.dir = d;
                            p.region = Region::Cap;
                        }
                    }
                    p.pos = self.cap.restart_origin(hit.point, hit.normal, p.dir);
                    return true;
                }
                if !t_plane.is_finite() {
                    out.record_escape(
                        p.last_face,
                        p.top_exit,
                        dir,
                        Carried::Bin { bin, weight: 1.0 },
                    );
                    return false;
                }
                let q = DVec3::new(pos.x + t_plane * dir.x, pos.y + t_plane * dir.y, 0.0);
                let (refl, absorbed) = if self.in_die(q) {
                    (self.die_refl[bin], Bucket::AbsorbedDie)
                } else if let Some(sub) = &self.substrate {
                    (sub[bin], Bucket::AbsorbedSubstrate)
                } else {
                    // Nothing at z = 0 here: lost downward.
                    out.record_escape(
                        p.last_face,
                        p.top_exit,
                        dir,
                        Carried::Bin { bin, weight: 1.0 },
                    );
                    return false;
                };
                p.events += 1;
                out.count_event(EventKind::Interface);
                if rng.uniform() < refl {
                    p.pos = q;
                    p.dir = cosine_hemisphere_up(rng);
                    true
                } else {
                    out.record_end(absorbed);
                    false
                }
            }
        }
    }

    /// Resets a packet to the source spectrum.
    #[inline]
    fn start_packet(&self, p: &mut Packet) {
        p.w[..self.n].copy_from_slice(self.source.photon_pdf());
        p.one_hot = None;
        (p.s, p.t, p.a, p.b) = self.source_sums;
    }

    /// The one pass of every spectral update:
    /// w_m ← w_m · g_m · scale + c · e_m, returning S = Σ w, T = Σ w t,
    /// A = Σ w s, B = Σ w f of the new spectrum (four lanes of partial sums,
    /// a fixed order: deterministic), and rescaling w if S left
    /// [1/RESCALE, RESCALE]. Runs the same arithmetic in 256-bit registers
    /// where the CPU has AVX2 (no FMA contraction: results are bitwise the
    /// same either way).
    #[inline]
    fn fused_update(&self, p: &mut Packet, g: &[f64], scale: f64, e: &[f64], c: f64) {
        #[cfg(target_arch = "x86_64")]
        {
            if self.avx2 {
                // SAFETY: AVX2 support was detected at run time in `from_setup`.
                unsafe { fused_update_avx2(self, p, g, scale, e, c) };
                return;
            }
        }
        fused_update_body(self, p, g, scale, e, c);
    }

    /// Draws bin k ∝ w_k · x_k where Σ_k w_k x_k = total: a scan in chunks
    /// of four bins (one dependent add per chunk), resolved inside the chunk
    /// where the running sum passes u · total. Rounding can leave the target
    /// unreached: then the last bin with w_k x_k > 0 is taken.
    #[inline]
    fn pick_bin(w: &[f64], x: &[f64], total: f64, u: f64) -> usize {
        let target = u * total;
        let n = w.len().min(x.len());
        let n4 = n / 4 * 4;
        let mut acc = 0.0;
        let mut i = 0;
        while i < n4 {
            let v = [
                w[i] * x[i],
                w[i + 1] * x[i + 1],
                w[i + 2] * x[i + 2],
                w[i + 3] * x[i + 3],
            ];
            let c = (v[0] + v[1]) + (v[2] + v[3]);
            if acc + c > target {
                let mut a = acc;
                for (j, vj) in v.iter().enumerate() {
                    a += vj;
                    if a > target && *vj > 0.0 {
                        return i + j;
                    }
                }
            }
            acc += c;
            i += 4;
        }
        for k in n4..n {
            let v = w[k] * x[k];
            acc += v;
            if acc > target && v > 0.0 {
                return k;
            }
        }
        (0..n).rev().find(|&k| w[k] * x[k] > 0.0).unwrap_or(0)
    }

    /// Draws component c ∝ x[c * n + k] among the components.
    #[inline]
    fn pick_component(&self, x: &[f64], k: usize, u: f64) -> usize {
        if self.n_comp == 1 {
            return 0;
        }
        let n = self.n;
        let total: f64 = (0..self.n_comp).map(|c| x[c * n + k]).sum();
        let target = u * total;
        let mut acc = 0.0;
        let mut last = 0;
        for c in 0..self.n_comp {
            let v = x[c * n + k];
            if v > 0.0 {
                acc += v;
                last = c;
                if acc > target {
                    return c;
                }
            }
        }
        last
    }

    /// The binder index the packet sees; at a dispersive interface the packet
    /// first collapses to one bin drawn ∝ w.
    #[inline]
    fn poly_index(&self, p: &mut Packet, rng: &mut Rng) -> f64 {
        if !self.dispersive {
            return self.cap_index[0];
        }
        let j = match p.one_hot {
            Some(j) => j,
            None => {
                let j = Self::pick_bin(&p.w, &self.ones, p.s, rng.uniform());
                p.w.fill(0.0);
                p.w[j] = 1.0;
                p.one_hot = Some(j);
                (p.s, p.t, p.a, p.b) = (1.0, self.t_k[j], self.s_k[j], self.f_k[j]);
                j
            }
        };
        self.cap_index[j]
    }

    /// Real collision of a poly packet at a tentative collision already
    /// accepted as real: roulette, direction, new spectrum (physics §2.3 2–5).
    /// Returns the new direction, or None if the packet was absorbed.
    #[inline]
    fn poly_real_collision(
        &self,
        p: &mut Packet,
        dir: DVec3,
        rng: &mut Rng,
        out: &mut BatchTally,
    ) -> Option<DVec3> {
        let n = self.n;
        let (a, b) = (p.a, p.b);
        // 2. survival (A + B)/T by roulette.
        if rng.uniform() * p.t >= a + b {
            return None;
        }
        // 4 (draw first). The excitation row kk ∝ w_k f_k and its component.
        let (fc, kk) = match (b > 0.0, self.fixed_row) {
            (false, _) => (0, 0),
            // Every excitation row is the same (Kasha): no draw needed.
            (true, Some(row)) => row,
            (true, None) => {
                let kk = Self::pick_bin(&p.w, &self.f_k, b, rng.uniform());
                (self.pick_component(&self.f_ck, kk, rng.uniform()), kk)
            }
        };
        // 3. direction from the mixture of lobes.
        let new_dir = if rng.uniform() * (a + b) < b {
            out.count_event(EventKind::Fluoresce);
            isotropic_direction(rng)
        } else {
            out.count_event(EventKind::Scatter);
            let (c, k) = if self.shared_phase {
                // One component, one phase function for all bins: the bin
                // drawn would not change the direction.
                (0, 0)
            } else {
                let k = Self::pick_bin(&p.w, &self.s_k, a, rng.uniform());
                (self.pick_component(&self.s_ck, k, rng.uniform()), k)
            };
            let cos = match self.banks[c].sample_cos_theta(k, rng) {
                Some(cos) => cos,
                None => self.poly_phases[c * n + k].sample_cos_theta(rng.uniform()),
            };
            deflect(dir, cos, rng)
        };
        let cos = dir.dot(new_dir).clamp(-1.0, 1.0);
        // 4. w'_m = w_m Σ_c s_cm p_cm(cos) + B E(m|kk)/4π, fused with the sums.
        let bq = b * INV_4PI;
        let shared = if self.n_comp == 1 {
            self.banks[0].shared_value(cos)
        } else {
            None
        };
        let e: &[f64] = if b > 0.0 {
            p.one_hot = None;
            let np = self.np;
            &self.fluor[fc]
                .as_ref()
                .expect("f > 0 only for fluorescing components")
                .emission_pad[kk * np..(kk + 1) * np]
        } else {
            &self.zeros
        };
        match shared {
            // One phase value for all bins: lobe_m = s_m · p.
            Some(pv) => self.fused_update(p, &self.s_k, pv, e, bq),
            None => {
                let mut lobe = std::mem::take(&mut p.lobe);
                lobe.fill(0.0);
                for c in 0..self.n_comp {
                    self.banks[c].eval_all(cos, &mut p.tmp[..n]);
                    let s_c = &self.s_ck[c * n..(c + 1) * n];
                    for m in 0..n {
                        lobe[m] += s_c[m] * p.tmp[m];
                    }
                }
                self.fused_update(p, &lobe, 1.0, e, bq);
                p.lobe = lobe;
            }
        }
        if p.s.is_nan() || p.s <= 0.0 {
            // Every bin's lobe vanished at s' (a phase table with exact zeros):
            // the sampled direction has density zero, which happens with
            // probability zero; count it as a loss rather than divide by 0.
            return None;
        }
        Some(new_dir)
    }

    /// A poly packet hits a Lambertian reflector of per-bin reflectance
    /// `refl` (uniform value `uniform`): survives with Σ w R / S by roulette.
    #[inline]
    fn poly_reflector(
        &self,
        p: &mut Packet,
        refl: &[f64],
        uniform: Option<f64>,
        rng: &mut Rng,
    ) -> bool {
        match uniform {
            Some(r) => rng.uniform() < r,
            None => {
                let s0 = p.s;
                self.fused_update(p, refl, 1.0, &self.zeros, 0.0);
                rng.uniform() * s0 < p.s
            }
        }
    }

    /// One polychromatic packet from the source to its bucket.
    fn trace_poly(&self, rng: &mut Rng, out: &mut BatchTally, p: &mut Packet) {
        let pos = self.source.sample_position(rng);
        let mut dir = self.source.sample_direction(rng);
        self.start_packet(p);
        let (mut region, mut pos) = self.start_region(pos, dir);
        let mut last_face = ExitFace::Bottom;
        let mut top_exit = DVec3::ZERO;
        let mut events: u64 = 0;
        let n_bins = self.n;
        let escape = |out: &mut BatchTally, p: &Packet, face: ExitFace, top: DVec3, d: DVec3| {
            out.record_escape(
                face,
                top,
                d,
                Carried::Spectrum {
                    spectrum: &p.w[..n_bins],
                    weight: 1.0 / p.s,
                },
            );
        };
        loop {
            if events > self.max_events {
                out.record_end(Bucket::Truncated);
                return;
            }
            match region {
                Region::Cap => {
                    let dist = if self.mu_bar > 0.0 {
                        -rng.uniform_open0().ln() / self.mu_bar
                    } else {
                        f64::INFINITY
                    };
                    if let Some(hit) = self.cap.exit(pos, dir, dist) {
                        events += 1;
                        out.count_event(EventKind::Interface);
                        if let Some(floor) = self.floor_under(&hit) {
                            let survived = match (floor, &self.substrate) {
                                (FloorContact::Substrate, Some(sub)) => {
                                    let ok =
                                        self.poly_reflector(p, sub, self.substrate_uniform, rng);
                                    if !ok {
                                        out.record_end(Bucket::AbsorbedSubstrate);
                                    }
                                    ok
                                }
                                _ => {
                                    let ok = self.poly_reflector(
                                        p,
                                        &self.die_refl,
                                        self.die_uniform,
                                        rng,
                                    );
                                    if !ok {
                                        out.record_end(Bucket::AbsorbedDie);
                                    }
                                    ok
                                }
                            };
                            if !survived {
                                return;
                            }
                            dir = cosine_hemisphere_up(rng);
                            pos = self.cap.restart_origin(hit.point, hit.normal, dir);
                            continue;
                        }
                        let n1 = self.poly_index(p, rng);
                        match fresnel::interact(dir, hit.normal, n1, 1.0, rng.uniform()) {
                            Interaction::Reflected(d) => dir = d,
                            Interaction::Refracted(d) => {
                                dir = d;
                                region = Region::Air;
                                last_face = Self::face_of(&hit);
                                if last_face == ExitFace::Top {
                                    top_exit = hit.point;
                                }
                            }
                        }
                        pos = self.cap.restart_origin(hit.point, hit.normal, dir);
                        continue;
                    }
                    if !dist.is_finite() {
                        out.record_end(Bucket::Truncated);
                        return;
                    }
                    pos += dist * dir;
                    // 1. real with probability T/S, else null (reweight).
                    if rng.uniform() * p.s < p.t {
                        events += 1;
                        match self.poly_real_collision(p, dir, rng, out) {
                            Some(d) => dir = d,
                            None => {
                                out.record_end(Bucket::AbsorbedMedium);
                                return;
                            }
                        }
                    } else {
                        self.fused_update(p, &self.one_minus_t, 1.0, &self.zeros, 0.0);
                    }
                }
                Region::Air => {
                    let t_plane = if dir.z < 0.0 {
                        -pos.z / dir.z
                    } else {
                        f64::INFINITY
                    };
                    if let Some(hit) = self.cap.entry(pos, dir, t_plane) {
                        if hit.normal.dot(dir) > 0.0 {
                            // Leaving without having entered: the photon is in
                            // fact inside (a safety net: a start inside a cap on
                            // the floor is decided by `start_region`).
                            region = Region::Cap;
                            continue;
                        }
                        events += 1;
                        out.count_event(EventKind::Interface);
                        let n2 = self.poly_index(p, rng);
                        match fresnel::interact(dir, hit.normal, 1.0, n2, rng.uniform()) {
                            Interaction::Reflected(d) => dir = d,
                            Interaction::Refracted(d) => {
                                dir = d;
                                region = Region::Cap;
                            }
                        }
                        pos = self.cap.restart_origin(hit.point, hit.normal, dir);
                        continue;
                    }
                    if !t_plane.is_finite() {
                        escape(out, p, last_face, top_exit, dir);
                        return;
                    }
                    let q = DVec3::new(pos.x + t_plane * dir.x, pos.y + t_plane * dir.y, 0.0);
                    let survived = if self.in_die(q) {
                        let ok = self.poly_reflector(p, &self.die_refl, self.die_uniform, rng);
                        if !ok {
                            out.record_end(Bucket::AbsorbedDie);
                        }
                        ok
                    } else if let Some(sub) = &self.substrate {
                        let ok = self.poly_reflector(p, sub, self.substrate_uniform, rng);
                        if !ok {
                            out.record_end(Bucket::AbsorbedSubstrate);
                        }
                        ok
                    } else {
                        escape(out, p, last_face, top_exit, dir);
                        return;
                    };
                    events += 1;
                    out.count_event(EventKind::Interface);
                    if !survived {
                        return;
                    }
                    pos = q;
                    dir = cosine_hemisphere_up(rng);
                }
            }
        }
    }
}

/// See [`Transport::fused_update`].
/// w_m ← w_m · g_m · scale + c · e_m, returning S = Σ w, T = Σ w t,
/// A = Σ w s, B = Σ w f of the new spectrum (four lanes of partial sums,
/// a fixed order: deterministic), and rescaling w if S left
/// [1/RESCALE, RESCALE].
#[inline(always)]
fn fused_update_body(tr: &Transport, p: &mut Packet, g: &[f64], scale: f64, e: &[f64], c: f64) {
    let np = tr.np;
    let (mut s4, mut t4, mut a4, mut b4) = ([0.0f64; 4], [0.0f64; 4], [0.0f64; 4], [0.0f64; 4]);
    let chunks = p.w[..np]
        .chunks_exact_mut(4)
        .zip(g[..np].chunks_exact(4))
        .zip(e[..np].chunks_exact(4))
        .zip(tr.t_k[..np].chunks_exact(4))
        .zip(tr.s_k[..np].chunks_exact(4))
        .zip(tr.f_k[..np].chunks_exact(4));
    for (((((w, g), e), tk), sk), fk) in chunks {
        for l in 0..4 {
            let x = w[l] * g[l] * scale + c * e[l];
            w[l] = x;
            s4[l] += x;
            t4[l] += x * tk[l];
            a4[l] += x * sk[l];
            b4[l] += x * fk[l];
        }
    }
    finish_sums(p, s4, t4, a4, b4);
}

/// [`fused_update_body`] in AVX2 registers: lane l of each accumulator sums
/// bins 4j + l exactly as the scalar body does, and each product is formed in
/// the same order (no FMA), so the results are bitwise identical.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn fused_update_avx2(
    tr: &Transport,
    p: &mut Packet,
    g: &[f64],
    scale: f64,
    e: &[f64],
    c: f64,
) {
    use std::arch::x86_64::*;
    let np = tr.np;
    assert!(p.w.len() >= np && g.len() >= np && e.len() >= np && tr.t_k.len() >= np);
    assert!(tr.s_k.len() >= np && tr.f_k.len() >= np);
    let (w, g, e) = (p.w.as_mut_ptr(), g.as_ptr(), e.as_ptr());
    let (tk, sk, fk) = (tr.t_k.as_ptr(), tr.s_k.as_ptr(), tr.f_k.as_ptr());
    let (vs, vc) = (_mm256_set1_pd(scale), _mm256_set1_pd(c));
    let (mut s4, mut t4, mut a4, mut b4) = (
        _mm256_setzero_pd(),
        _mm256_setzero_pd(),
        _mm256_setzero_pd(),
        _mm256_setzero_pd(),
    );
    let mut i = 0;
    while i < np {
        // SAFETY: i + 4 ≤ np ≤ every slice's length (asserted above).
        let x = _mm256_add_pd(
            _mm256_mul_pd(
                _mm256_mul_pd(_mm256_loadu_pd(w.add(i)), _mm256_loadu_pd(g.add(i))),
                vs,
            ),
            _mm256_mul_pd(vc, _mm256_loadu_pd(e.add(i))),
        );
        _mm256_storeu_pd(w.add(i), x);
        s4 = _mm256_add_pd(s4, x);
        t4 = _mm256_add_pd(t4, _mm256_mul_pd(x, _mm256_loadu_pd(tk.add(i))));
        a4 = _mm256_add_pd(a4, _mm256_mul_pd(x, _mm256_loadu_pd(sk.add(i))));
        b4 = _mm256_add_pd(b4, _mm256_mul_pd(x, _mm256_loadu_pd(fk.add(i))));
        i += 4;
    }
    let lanes = |v: __m256d| {
        let mut out = [0.0f64; 4];
        _mm256_storeu_pd(out.as_mut_ptr(), v);
        out
    };
    finish_sums(p, lanes(s4), lanes(t4), lanes(a4), lanes(b4));
}

/// Adds the four lanes of each sum in a fixed order and rescales w if S left
/// [1/RESCALE, RESCALE] (only the ratio w/S matters).
#[inline(always)]
fn finish_sums(p: &mut Packet, s4: [f64; 4], t4: [f64; 4], a4: [f64; 4], b4: [f64; 4]) {
    let sum4 = |v: [f64; 4]| (v[0] + v[1]) + (v[2] + v[3]);
    p.s = sum4(s4);
    p.t = sum4(t4);
    p.a = sum4(a4);
    p.b = sum4(b4);
    if !(p.s > 1.0 / RESCALE && p.s < RESCALE) && p.s > 0.0 {
        let r = 1.0 / p.s;
        p.w.iter_mut().for_each(|x| *x *= r);
        p.s = 1.0;
        p.t *= r;
        p.a *= r;
        p.b *= r;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::reference_like_setup;

    fn packet(n: usize) -> Packet {
        Packet {
            w: vec![0.0; n],
            lobe: vec![0.0; n],
            tmp: vec![0.0; n],
            s: 0.0,
            t: 0.0,
            a: 0.0,
            b: 0.0,
            one_hot: None,
        }
    }

    /// The AVX2 pass must give bitwise the same spectrum and sums as the
    /// scalar one (tallies are reproducible whichever the CPU runs).
    #[test]
    fn avx2_pass_is_bitwise_the_scalar_pass() {
        let t = Transport::from_setup(reference_like_setup(0.12)).unwrap();
        if !t.avx2 {
            // A counted skip (listed at the end of `make test`), not a pass.
            testkit::skip(
                "trace::transport::avx2_pass_is_bitwise_the_scalar_pass",
                "this CPU has no AVX2, so the AVX2 pass cannot be compared",
            );
            return;
        }
        let mut rng = Rng::for_batch(9, 0);
        let (mut p1, mut p2) = (packet(t.np), packet(t.np));
        for _ in 0..50 {
            for k in 0..t.n {
                p1.w[k] = rng.uniform() * 1e-3;
            }
            p2.w.copy_from_slice(&p1.w);
            let e = &t.fluor[0].as_ref().unwrap().emission_pad[20 * t.np..21 * t.np];
            let (scale, c) = (rng.uniform(), rng.uniform());
            fused_update_body(&t, &mut p1, &t.s_k, scale, e, c);
            unsafe { fused_update_avx2(&t, &mut p2, &t.s_k, scale, e, c) };
            assert_eq!(p1.w, p2.w);
            assert_eq!((p1.s, p1.t, p1.a, p1.b), (p2.s, p2.t, p2.a, p2.b));
        }
    }

    /// Drawing a bin ∝ w_k x_k: chi-square over the bins.
    #[test]
    fn pick_bin_follows_its_weights() {
        let n = 13;
        let w: Vec<f64> = (0..n)
            .map(|k| if k == 4 { 0.0 } else { 1.0 + k as f64 })
            .collect();
        let x: Vec<f64> = (0..n).map(|k| 0.5 + (k % 3) as f64).collect();
        let total: f64 = w.iter().zip(&x).map(|(a, b)| a * b).sum();
        let mut rng = Rng::for_batch(12, 0);
        let m = 200_000;
        let mut counts = vec![0u32; n];
        for _ in 0..m {
            counts[Transport::pick_bin(&w, &x, total, rng.uniform())] += 1;
        }
        assert_eq!(counts[4], 0, "an empty bin is never drawn");
        let chi2: f64 = (0..n)
            .filter(|&k| k != 4)
            .map(|k| {
                let e = w[k] * x[k] / total * m as f64;
                (counts[k] as f64 - e).powi(2) / e
            })
            .sum();
        // 11 degrees of freedom: the 0.9999 quantile is 37.4.
        assert!(chi2 < 37.4, "chi2 = {chi2}, {counts:?}");
        assert_eq!(Transport::pick_bin(&w, &x, total, 0.999_999_999_999), n - 1);
    }
}
