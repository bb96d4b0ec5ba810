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
//! A **box die** (`die.thickness_mm` t > 0) is the opaque box
//! |x| ≤ w/2, |y| ≤ d/2, 0 ≤ z ≤ t; every face is that Lambertian reflector
//! (cosine lobe about the face's outward normal). It stands in the binder
//! when the cap sits on the floor (a flight in the cap meets it first, with
//! no interface) and under the air gap otherwise (a flight in the air meets
//! it before the wall and the floor); a flat die's scenes never test it. The
//! source then emits from its top face at z = t and, by `source.faces`,
//! from its sides ([`crate::source`]).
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
//!   ([`medium::table::resample_to_common_nodes`]: deviation ≤ 1e-3 of the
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
//!
//! # Code map
//! - `walk`: the one walk over the geometry, generic over the carrier
//!   (a `Carrier` trait: cap exit, floor contact, Fresnel, air, cap entry,
//!   die/substrate/escape).
//! - `mono`: the mono photon as a carrier, its collisions drawn ahead.
//! - `poly`: the poly packet as a carrier: spectral tracking, real
//!   collisions, roulette at reflectors, dispersive collapse.
//! - `spectral_pass`: the fused spectral update, scalar and AVX2.
//! - `reweight`: what a mono photon carries for the reweighted tallies of a
//!   curve ([`Transport::with_reweight`]).
//! - `prepare`: [`Transport::from_setup`], validation and flattening in
//!   named steps.

mod mono;
mod poly;
mod prepare;
mod reweight;
mod spectral_pass;
mod walk;

use medium::OpticalData;

use crate::cap::CapGeometry;
use crate::kernels::{DiscreteAlias, FastPhase, PhaseBank, PhaseSamplers};
use crate::rng::Rng;
use crate::setup::{DieModel, SourceModel, TraceScene};
use crate::source::SourceSampler;
use crate::tally::{BatchTally, TallyLayout};
use crate::{Mode, TraceError};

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
    /// ([`medium::table::resample_to_common_nodes`]).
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
    /// Reweighting to other volume fractions (mono), when asked for.
    reweight: Option<reweight::ReweightSetup>,
    /// The reflector cup's wall, when the scene has one.
    wall: Option<Wall>,
    /// A box die standing in the binder (the cap's base on the floor): a
    /// flight in the cap meets it before the cap's surface.
    die_box_in_binder: Option<geometry::Die>,
    /// A box die under the air gap: a flight in the air meets it before the
    /// floor.
    die_box_in_air: Option<geometry::Die>,
}

/// The reflector wall as the walk reads it.
#[derive(Debug, Clone)]
struct Wall {
    /// The wall as traced: the exact cone, or the BVH of its triangles.
    cup: geometry::CupWall,
    finish: crate::setup::WallFinish,
    /// R_wall(k), padded to `np` bins.
    refl: Vec<f64>,
    refl_uniform: Option<f64>,
    /// The cap's side lies on the wall (a frustum filling the cup): a hit
    /// on it from inside is a wall bounce, not an interface.
    cap_on_wall: bool,
}

/// Largest attenuation coefficient a scene may have, 1/mm: a mean free path
/// of 10 nm, far below any wavelength. Above it, transport is meaningless
/// and the null collisions of a poly packet would never end.
pub const MAX_COEFFICIENT_PER_MM: f64 = 1e5;

impl Transport {
    /// Prepares a scene whose cap is a [`geometry::Body`].
    pub fn new(scene: TraceScene) -> Result<Self, TraceError> {
        Self::from_setup(scene.into())
    }

    /// The optical data the transport was built from.
    pub fn optics(&self) -> &OpticalData {
        &self.optics
    }

    /// The tally shape this transport records into.
    pub fn tally_layout(&self) -> &TallyLayout {
        &self.layout
    }

    /// The source the transport was built with.
    pub fn source_model(&self) -> &SourceModel {
        &self.source_model
    }

    /// Last-resort path limit, events; paths cut by it land in `truncated`.
    pub fn max_events(&self) -> u64 {
        self.max_events
    }

    /// The poly majorant μ̄ = max_k μ_t(k), 1/mm.
    pub fn majorant_per_mm(&self) -> f64 {
        self.mu_bar
    }

    /// Whether the scene has a reflector cup (its tally then needs the
    /// `REFLECTR` section, [`tally::ReflectorAbsorbed`]).
    pub fn has_reflector(&self) -> bool {
        self.wall.is_some()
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
        if self.wall.is_some() && out.sections.reflector_absorbed.is_none() {
            // A tally without the reflector section refuses this batch
            // when it is added (rather than losing the wall's photons).
            out.sections.reflector_absorbed = Some(0);
        }
        match mode {
            Mode::Mono => self.trace_mono_batch(rng, photons, out),
            Mode::Poly => self.trace_poly_batch(rng, photons, out),
        }
        out.photons += photons;
    }
}
