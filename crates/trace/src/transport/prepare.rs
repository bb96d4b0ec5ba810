//! [`Transport::from_setup`]: checks a [`TransportSetup`] against its grid
//! and flattens it into the per-bin arrays the walks read, one named step
//! at a time (the shape of the run, the surfaces, each component, the mono
//! event table, the poly majorant tables, the Kasha shortcut).

use geometry::DVec3;
use medium::table::resample_to_common_nodes;
use medium::{ComponentOptics, Fluorescence, OpticalData, PhaseFunction};

use crate::cap::CapGeometry;
use crate::kernels::{DiscreteAlias, FastPhase, PhaseBank, PhaseSamplers};
use crate::setup::{DieModel, SourceModel, TransportSetup};
use crate::source::{self, SourceSampler};
use crate::tally::TallyLayout;
use crate::TraceError;

use super::spectral_pass::detect_avx2;
use super::{FluorBins, Transport, Wall, MAX_COEFFICIENT_PER_MM};

fn invalid<T>(m: String) -> Result<T, TraceError> {
    Err(TraceError::InvalidSetup(m))
}

/// `v` has one value per bin (`n`), each finite, non-negative and at most `max`.
fn check_bins(name: &str, v: &[f64], n: usize, max: Option<f64>) -> Result<(), TraceError> {
    if v.len() != n {
        return invalid(format!(
            "{name} has {} values but the wavelength grid has {n} bins; re-run `stokes spectra` for this scene",
            v.len()
        ));
    }
    for (k, x) in v.iter().enumerate() {
        if !x.is_finite() || *x < 0.0 || max.is_some_and(|m| *x > m) {
            let range = match max {
                Some(m) => format!("finite and in [0, {m}]"),
                None => "finite and non-negative".to_string(),
            };
            return invalid(format!("{name}[{k}] = {x} must be {range}"));
        }
    }
    Ok(())
}

/// The value every entry of `v` has, if they all have the same.
fn uniform_value(v: &[f64]) -> Option<f64> {
    let first = *v.first()?;
    v.iter().all(|&x| x == first).then_some(first)
}

/// `v` zero-padded to `np` bins.
fn padded(v: &[f64], np: usize) -> Vec<f64> {
    let mut p = v.to_vec();
    p.resize(np, 0.0);
    p
}

/// The tally layout, the event limit, the source, the cap and the die.
fn check_run_shape(
    layout: &TallyLayout,
    max_events: u64,
    source_model: &SourceModel,
    cap: &CapGeometry,
    die: &Option<DieModel>,
    n: usize,
) -> Result<(), TraceError> {
    if layout.n_bins != n {
        return invalid(format!(
            "tally layout has {} bins but the grid has {n}",
            layout.n_bins
        ));
    }
    if layout.pixels == 0 || layout.angle_bins == 0 {
        return invalid("tally pixels and angle_bins must be at least 1".into());
    }
    if !layout
        .image_half_extent_mm
        .iter()
        .all(|h| h.is_finite() && *h > 0.0)
    {
        return invalid(format!(
            "tally image half extents must be positive (got {:?})",
            layout.image_half_extent_mm
        ));
    }
    if max_events == 0 {
        return invalid("max_events must be at least 1".into());
    }
    source::validate_model(source_model).map_err(TraceError::InvalidSetup)?;
    cap.validate().map_err(TraceError::InvalidSetup)?;
    if let Some(d) = die {
        if !d.size_mm.iter().all(|s| s.is_finite() && *s > 0.0) {
            return invalid(format!(
                "die size_mm must be positive (got {:?})",
                d.size_mm
            ));
        }
    }
    Ok(())
}

/// The source spectrum, the die and substrate reflectances, the binder's
/// index and absorption.
fn check_surfaces(optics: &OpticalData, n: usize) -> Result<(), TraceError> {
    check_bins("source_photon_pdf", &optics.source_photon_pdf, n, None)?;
    if optics.source_photon_pdf.iter().sum::<f64>() <= 0.0 {
        return invalid(
            "the source spectrum has no photons on the grid: move the grid or the source spectrum"
                .into(),
        );
    }
    check_bins("die_reflectance", &optics.die_reflectance, n, Some(1.0))?;
    if let Some(s) = &optics.substrate_reflectance {
        check_bins("substrate_reflectance", s, n, Some(1.0))?;
    }
    check_bins("cap_index", &optics.cap_index, n, None)?;
    if optics.cap_index.iter().any(|&x| x < 1e-3) {
        return invalid("cap_index must be positive in every bin".into());
    }
    check_bins(
        "cap_absorption_per_mm",
        &optics.cap_absorption_per_mm,
        n,
        Some(MAX_COEFFICIENT_PER_MM),
    )
}

/// The reflector wall: the exact cone, or the BVH of its mesh's
/// `reflector_wall` triangles when the model carries one; its reflectance
/// on the grid; and whether the cap's side lies on it (the cap must stand
/// inside the cup).
fn prepare_wall(
    r: crate::setup::ReflectorModel,
    cap: &CapGeometry,
    n: usize,
    np: usize,
) -> Result<Wall, TraceError> {
    check_bins("reflector reflectance", &r.reflectance, n, Some(1.0))?;
    let cup = geometry::Cup::new(r.cup.bottom_radius_mm, r.cup.top_radius_mm, r.cup.height_mm)
        .map_err(|e| TraceError::InvalidSetup(e.to_string()))?;
    let cap_on_wall = match (cap.exact_cap(), cap) {
        (Some(c), _) => cup
            .check_cap(&c)
            .map_err(|e| TraceError::InvalidSetup(e.to_string()))?,
        // A mesh cap: its side lies on the wall when its bounds are
        // the filling frustum's (the same check on the exact shape
        // the mesh renders was made by the caller).
        (None, CapGeometry::Body(b)) => {
            let (lo, hi) = b.bounds();
            let tol = 1e-6 * cup.top_radius_mm.max(cup.bottom_radius_mm);
            lo.z.abs() <= tol && (hi.x - cup.radius_at(hi.z).max(cup.bottom_radius_mm)).abs() <= tol
        }
        (None, _) => return invalid("a reflector cup needs a cap of finite size".into()),
    };
    let cup = match &r.wall_mesh {
        None => geometry::CupWall::Cone(cup),
        Some(m) => geometry::CupWall::from_mesh(cup, m)
            .map_err(|e| TraceError::InvalidSetup(format!("the reflector wall: {e}")))?,
    };
    Ok(Wall {
        cup,
        finish: r.finish,
        refl: padded(&r.reflectance, np),
        refl_uniform: uniform_value(&r.reflectance),
        cap_on_wall,
    })
}

/// The box die the walk meets, (in the binder, under the air), checked
/// against the cap, the cup and the source's face shares: a box die sits in
/// the binder when the cap's base is on the floor (gap 0), else under the
/// air gap; a flat die (or none) gives neither, so the walk of today's
/// scenes never asks.
fn prepare_die_box(
    die: &Option<DieModel>,
    cap: &CapGeometry,
    source: &SourceModel,
    reflector: Option<&crate::setup::ReflectorModel>,
) -> Result<(Option<geometry::Die>, Option<geometry::Die>), TraceError> {
    source
        .faces
        .check_die(die.as_ref())
        .map_err(TraceError::InvalidSetup)?;
    let Some(model) = die else {
        return Ok((None, None));
    };
    let d = model.die().map_err(TraceError::InvalidSetup)?;
    if let Some(r) = reflector {
        d.check_in_cup(&r.cup)
            .map_err(|e| TraceError::InvalidSetup(e.to_string()))?;
    }
    if !d.is_box() {
        return Ok((None, None));
    }
    match (cap.exact_cap(), cap) {
        (_, CapGeometry::Unbounded) => {
            return invalid("a box die needs a cap of finite size".into());
        }
        (Some(c), _) => d
            .check_in_cap(&c)
            .map_err(|e| TraceError::InvalidSetup(e.to_string()))?,
        // A mesh or the slab: the die's corners inside it (in the binder),
        // or its top under the cap's bottom (under the gap).
        (None, _) => {
            let (lo, hi) = d.body_bounds_mm();
            let inset = 1e-9 * hi.x.max(hi.y).max(hi.z);
            let fits = if cap.sits_on_floor() {
                [lo.z + inset, hi.z].iter().all(|&z| {
                    [(lo.x, lo.y), (lo.x, hi.y), (hi.x, lo.y), (hi.x, hi.y)]
                        .iter()
                        .all(|&(x, y)| cap.contains(DVec3::new(x, y, z)))
                })
            } else {
                hi.z < cap.bottom_z_mm()
            };
            if !fits {
                return invalid(format!(
                    "the box die (die.size_mm = {:?}, die.thickness_mm = {}) does not fit in the \
                     binder of the cap or under its gap: give a smaller die or a larger cap",
                    d.size_mm, d.thickness_mm
                ));
            }
        }
    }
    Ok(if cap.sits_on_floor() {
        (Some(d), None)
    } else {
        (None, Some(d))
    })
}

/// One component flattened: its coefficients, what poly samples and
/// evaluates, and its fluorescence.
struct ComponentBins {
    mu_s: Vec<f64>,
    mu_a: Vec<f64>,
    poly_phases: Vec<FastPhase>,
    bank: PhaseBank,
    fluor: Option<FluorBins>,
}

/// Checks one component and flattens it.
fn prepare_component(
    comp: &ComponentOptics,
    optics: &OpticalData,
    n: usize,
) -> Result<ComponentBins, TraceError> {
    let l = &comp.label;
    let mu_s = comp.extinction.mu_s_per_mm();
    let mu_a = comp.extinction.mu_a_per_mm();
    check_bins(
        &format!("{l}: scattering coefficient"),
        &mu_s,
        n,
        Some(MAX_COEFFICIENT_PER_MM),
    )?;
    check_bins(
        &format!("{l}: absorption coefficient"),
        &mu_a,
        n,
        Some(MAX_COEFFICIENT_PER_MM),
    )?;
    check_phases(l, &comp.phase, n)?;
    let (poly_phases, bank) = poly_phase_tables(&comp.phase);
    let fluor = match &comp.fluorescence {
        None => None,
        Some(f) => Some(fluorescence_bins(l, f, &mu_a, optics, n)?),
    };
    Ok(ComponentBins {
        mu_s,
        mu_a,
        poly_phases,
        bank,
        fluor,
    })
}

/// One phase function per bin, each usable (a table is valid by
/// construction: `medium::phase::TabulatedPhase` checks its invariants).
fn check_phases(l: &str, phase: &[PhaseFunction], n: usize) -> Result<(), TraceError> {
    if phase.len() != n {
        return invalid(format!("{l}: {} phase functions for {n} bins", phase.len()));
    }
    for (k, p) in phase.iter().enumerate() {
        if let PhaseFunction::HenyeyGreenstein { g } = p {
            if !(g.is_finite() && g.abs() < 1.0) {
                return invalid(format!(
                    "{l}: Henyey–Greenstein g = {g} in bin {k} must be in (−1, 1)"
                ));
            }
        }
    }
    Ok(())
}

/// What poly samples and evaluates for one component: its per-bin tables
/// on one common node set where they have different nodes, else the
/// functions as they are.
fn poly_phase_tables(phase: &[PhaseFunction]) -> (Vec<FastPhase>, PhaseBank) {
    match resample_to_common_nodes(phase) {
        Some(common) => (
            common.iter().map(FastPhase::new).collect(),
            PhaseBank::new(&common),
        ),
        None => (
            phase.iter().map(FastPhase::new).collect(),
            PhaseBank::new(phase),
        ),
    }
}

/// A component's yields (clamped to 1) and emission rows (normalised where
/// used), as mono's alias tables and poly's padded rows.
fn fluorescence_bins(
    l: &str,
    f: &Fluorescence,
    mu_a: &[f64],
    optics: &OpticalData,
    n: usize,
) -> Result<FluorBins, TraceError> {
    // Yields computed as row integrals may exceed 1 by rounding:
    // accept 1 + 1e-6 and clamp.
    check_bins(
        &format!("{l}: quantum_yield"),
        &f.quantum_yield,
        n,
        Some(1.0 + 1e-6),
    )?;
    let qy: Vec<f64> = f.quantum_yield.iter().map(|q| q.min(1.0)).collect();
    check_bins(&format!("{l}: emission_pdf"), &f.emission_pdf, n * n, None).map_err(|_| {
        TraceError::InvalidSetup(format!(
            "{l}: emission_pdf must hold {n} × {n} finite non-negative values (got {})",
            f.emission_pdf.len()
        ))
    })?;
    let mut pdf = f.emission_pdf.clone();
    for k in 0..n {
        let row = &mut pdf[k * n..(k + 1) * n];
        let sum: f64 = row.iter().sum();
        let used = qy[k] > 0.0 && mu_a[k] > 0.0;
        if used && (sum.is_nan() || (sum - 1.0).abs() >= 1e-6) {
            return invalid(format!(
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
    Ok(FluorBins {
        qy,
        emission_rows: (0..n)
            .map(|k| DiscreteAlias::new(&pdf[k * n..(k + 1) * n]))
            .collect(),
        emission_pad: pad,
    })
}

/// μ_t(k) = μ_a,binder(k) + Σ_c (μ_s,c(k) + μ_a,c(k)).
fn attenuation(binder: &[f64], comps: &[ComponentBins], n: usize) -> Vec<f64> {
    let mut mu_t = binder.to_vec();
    for c in comps {
        for k in 0..n {
            mu_t[k] += c.mu_s[k] + c.mu_a[k];
        }
    }
    mu_t
}

/// Mono's event table: row k holds the cumulative probabilities of
/// (scatter c = 0…C−1, absorb c = 0…C−1, binder), stride 2C + 1.
fn mono_event_cdf(mu_t: &[f64], comps: &[ComponentBins], n: usize) -> Vec<f64> {
    let n_comp = comps.len();
    let stride = 2 * n_comp + 1;
    let mut cdf = vec![1.0; n * stride];
    for k in 0..n {
        if mu_t[k] <= 0.0 {
            continue;
        }
        let mut acc = 0.0;
        for (c, comp) in comps.iter().enumerate() {
            acc += comp.mu_s[k];
            cdf[k * stride + c] = acc / mu_t[k];
        }
        for (c, comp) in comps.iter().enumerate() {
            acc += comp.mu_a[k];
            cdf[k * stride + n_comp + c] = acc / mu_t[k];
        }
        cdf[k * stride + 2 * n_comp] = 1.0;
    }
    cdf
}

/// Poly's coefficients relative to the majorant μ̄ = max_k μ_t(k).
struct MajorantTables {
    mu_bar: f64,
    /// t_k, s_k, f_k, padded to `np`.
    t_k: Vec<f64>,
    s_k: Vec<f64>,
    f_k: Vec<f64>,
    /// `[c * n + k]`.
    s_ck: Vec<f64>,
    f_ck: Vec<f64>,
}

fn majorant_tables(mu_t: &[f64], comps: &[ComponentBins], n: usize, np: usize) -> MajorantTables {
    let n_comp = comps.len();
    let mu_bar = mu_t.iter().cloned().fold(0.0, f64::max);
    let inv = if mu_bar > 0.0 { 1.0 / mu_bar } else { 0.0 };
    let t_k: Vec<f64> = mu_t.iter().map(|m| (m * inv).min(1.0)).collect();
    let mut s_ck = vec![0.0; n_comp * n];
    let mut f_ck = vec![0.0; n_comp * n];
    for (c, comp) in comps.iter().enumerate() {
        for k in 0..n {
            s_ck[c * n + k] = comp.mu_s[k] * inv;
            if let Some(fb) = &comp.fluor {
                f_ck[c * n + k] = comp.mu_a[k] * fb.qy[k] * inv;
            }
        }
    }
    let s_k: Vec<f64> = (0..n)
        .map(|k| (0..n_comp).map(|c| s_ck[c * n + k]).sum())
        .collect();
    let f_k: Vec<f64> = (0..n)
        .map(|k| (0..n_comp).map(|c| f_ck[c * n + k]).sum())
        .collect();
    MajorantTables {
        mu_bar,
        t_k: padded(&t_k, np),
        s_k: padded(&s_k, np),
        f_k: padded(&f_k, np),
        s_ck,
        f_ck,
    }
}

/// (component, row) when one component fluoresces and all its used
/// emission rows are equal (Kasha's rule): the excitation draw is skipped.
fn fixed_emission_row(
    f_ck: &[f64],
    fluor: &[Option<FluorBins>],
    n: usize,
    np: usize,
) -> Option<(usize, usize)> {
    let fl: Vec<usize> = (0..fluor.len())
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
}

impl Transport {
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
            reflector,
        } = setup;
        let n = optics.grid.len();
        check_run_shape(&layout, max_events, &source_model, &cap, &die, n)?;
        check_surfaces(&optics, n)?;
        let comps = optics
            .components
            .iter()
            .map(|comp| prepare_component(comp, &optics, n))
            .collect::<Result<Vec<_>, _>>()?;
        let n_comp = comps.len();

        let mu_t = attenuation(&optics.cap_absorption_per_mm, &comps, n);
        let mono_cdf = mono_event_cdf(&mu_t, &comps, n);
        // The poly arrays are padded with zeros to a multiple of four bins,
        // so the spectral pass runs in whole 4-lane chunks.
        let np = n.div_ceil(4) * 4;
        let MajorantTables {
            mu_bar,
            t_k,
            s_k,
            f_k,
            s_ck,
            f_ck,
        } = majorant_tables(&mu_t, &comps, n, np);

        let mut poly_phases = Vec::with_capacity(n_comp * n);
        let mut banks = Vec::with_capacity(n_comp);
        let mut fluor = Vec::with_capacity(n_comp);
        for c in comps {
            poly_phases.extend(c.poly_phases);
            banks.push(c.bank);
            fluor.push(c.fluor);
        }
        let shared_phase = n_comp == 1 && matches!(banks[0], PhaseBank::Shared(_));
        let fixed_row = fixed_emission_row(&f_ck, &fluor, n, np);

        let cap_index = optics.cap_index.clone();
        let dispersive = uniform_value(&cap_index).is_none();
        let die_refl = padded(&optics.die_reflectance, np);
        let die_uniform = uniform_value(&optics.die_reflectance);
        let substrate = optics
            .substrate_reflectance
            .as_deref()
            .map(|s| padded(s, np));
        let substrate_uniform = optics
            .substrate_reflectance
            .as_deref()
            .and_then(uniform_value);
        let (die_box_in_binder, die_box_in_air) =
            prepare_die_box(&die, &cap, &source_model, reflector.as_ref())?;
        let source = SourceSampler::new(&source_model, die.as_ref(), &optics.source_photon_pdf);
        let one_minus_t = padded(&t_k[..n].iter().map(|t| 1.0 - t).collect::<Vec<_>>(), np);
        let sp = source.photon_pdf();
        let dotp = |x: &[f64]| sp.iter().zip(x).map(|(a, b)| a * b).sum::<f64>();
        let source_sums = (sp.iter().sum::<f64>(), dotp(&t_k), dotp(&s_k), dotp(&f_k));
        let cap_on_floor = cap.sits_on_floor();
        let wall = match reflector {
            None => None,
            Some(r) => Some(prepare_wall(r, &cap, n, np)?),
        };
        let mono_phases = PhaseSamplers::new(optics.components.iter().flat_map(|c| &c.phase))
            .map_err(|e| TraceError::InvalidSetup(e.to_string()))?;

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
            mono_phases,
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
            reweight: None,
            wall,
            die_box_in_binder,
            die_box_in_air,
            optics,
        })
    }
}
