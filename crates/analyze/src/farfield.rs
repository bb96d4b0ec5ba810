//! The far-field of a tally (its `FARFIELD` section): intensity and colour
//! per (θ, φ) bin over the whole sphere, the colour-over-angle rings and the
//! `angle.*` metrics, each with its standard error by batch means.
//!
//! # Projections
//! stokes' trace stores per batch and angle bin the projections of
//! [`PROJECTIONS`] (weights from [`projection_weights`]): photon number,
//! radiant power Φ = Σ_k n_k · P_in · (hc/λ_k)/⟨E⟩ in W, and CIE X, Y, Z
//! of that power (X = Σ_k Φ_k x̄_k, bin-averaged CMFs), each per launched
//! photon once divided by the photons launched.
//!
//! # Intensity
//! The die centre is the photometric centre and the distance → ∞, so a bin
//! of solid angle Ω = Δφ · (cos θ_min − cos θ_max) holding power Φ has
//! intensity I = Φ/Ω in W/sr and I_v = K_m · Y/Ω in cd (K_m = 683.002 lm/W).
//!
//! # Colour over angle
//! Rings of θ (all φ): u′v′ of each ring's XYZ; the rings with at least 10 %
//! of the peak ring intensity are *included*; their summed XYZ is the
//! flux-weighted mean colour (u′v′)₀ and Duv₀. Δu′v′(θ) = |u′v′(θ) −
//! (u′v′)₀|; `angle.delta_uv_max` is its maximum over included rings,
//! `angle.duv_max` the largest |Duv(θ) − Duv₀| over them.
//!
//! # Standard errors
//! Batch means over the groups of [`crate::stats`], with the delta method for
//! every ratio (x, y, u′v′, CCT, Duv); the included set and the ring of a
//! maximum are taken from the estimate and held fixed.

use spectra::WavelengthGrid;
use tally::{FarField, Tally, TallyHeader};

use crate::cie::{self, Colorimetry, KM_LM_PER_W};
use crate::stats::{Groups, DEFAULT_GROUPS};
use crate::AnalyzeError;

/// The projections a stokes far-field keeps per batch, in order.
pub const PROJECTIONS: [&str; 5] = ["photons", "radiant_w", "X", "Y", "Z"];
pub(crate) const Q: usize = PROJECTIONS.len();

/// ⟨E⟩ = Σ_k pdf_k · hc/λ_k, J: the source's mean photon energy.
pub fn mean_source_photon_energy_j(h: &TallyHeader) -> Result<f64, AnalyzeError> {
    let mean_e: f64 = h
        .source_photon_pdf
        .iter()
        .zip(&h.grid_nm)
        .map(|(p, &l)| p * cie::photon_energy_j(l))
        .sum();
    if !(mean_e > 0.0) || !(h.power_in_w >= 0.0) {
        return Err(AnalyzeError::BadTally(
            "source photon pdf or power is not positive".into(),
        ));
    }
    Ok(mean_e)
}

/// Watts carried by one photon per launched photon in each grid bin:
/// P_in · (hc/λ_k)/⟨E⟩ (module docs of [`crate::metrics`]).
pub fn watts_per_photon_fraction(h: &TallyHeader) -> Result<Vec<f64>, AnalyzeError> {
    let mean_e = mean_source_photon_energy_j(h)?;
    Ok(h.grid_nm
        .iter()
        .map(|&l| cie::photon_energy_j(l) / mean_e * h.power_in_w)
        .collect())
}

/// The weights of [`PROJECTIONS`] for a tally of header `h` (what the trace
/// stores in the far-field section).
pub fn projection_weights(h: &TallyHeader) -> Result<Vec<Vec<f64>>, AnalyzeError> {
    let w = watts_per_photon_fraction(h)?;
    let grid = WavelengthGrid::from_centers(h.grid_nm.clone())
        .map_err(|e| AnalyzeError::BadTally(e.to_string()))?;
    let col = Colorimetry::new(&grid);
    let times = |c: &[f64]| -> Vec<f64> { c.iter().zip(&w).map(|(a, b)| a * b).collect() };
    Ok(vec![
        vec![1.0; w.len()],
        w.clone(),
        times(col.x_bar()),
        times(col.y_bar()),
        times(col.z_bar()),
    ])
}

/// The values of a far-field bin (and of a ring), in `farfield.csv` order.
pub const BIN_VALUES: [&str; 7] = [
    "intensity_w_sr",
    "intensity_cd",
    "x",
    "y",
    "u_prime",
    "v_prime",
    "cct_k",
];

/// One (θ, φ) bin: [`BIN_VALUES`] and their standard errors.
#[derive(Debug, Clone)]
pub struct FarFieldBin {
    /// Lower polar edge (°, from +z).
    pub theta_min_deg: f64,
    /// Upper polar edge (°).
    pub theta_max_deg: f64,
    /// Lower azimuth edge (°, in [0, 360)).
    pub phi_min_deg: f64,
    /// Upper azimuth edge (°).
    pub phi_max_deg: f64,
    /// The bin's values, in [`BIN_VALUES`] order (intensity in W/sr and cd).
    pub values: [f64; 7],
    /// Standard errors of `values`.
    pub stderrs: [f64; 7],
}

/// The values of a colour-over-angle ring, in `color_over_angle.csv` order.
pub const RING_VALUES: [&str; 7] = [
    "delta_uv",
    "intensity_w_sr",
    "intensity_cd",
    "u_prime",
    "v_prime",
    "cct_k",
    "duv",
];

/// One θ ring (all φ).
#[derive(Debug, Clone)]
pub struct ColorRing {
    /// Lower polar edge (°, from +z).
    pub theta_min_deg: f64,
    /// Upper polar edge (°).
    pub theta_max_deg: f64,
    /// At least 10 % of the peak ring intensity.
    pub included: bool,
    /// The ring's values, in [`RING_VALUES`] order.
    pub values: [f64; 7],
    /// Standard errors of `values`.
    pub stderrs: [f64; 7],
}

/// The far-field analysis of a tally.
#[derive(Debug, Clone)]
pub struct FarFieldAnalysis {
    /// `T`, polar bins over [0°, 180°].
    pub theta_bins: usize,
    /// `P`, azimuth bins over [0°, 360°) (1 = folded into rings).
    pub phi_bins: usize,
    /// `theta_bins × phi_bins` bins, θ-major.
    pub bins: Vec<FarFieldBin>,
    /// The θ rings, in increasing θ (colour over angle).
    pub rings: Vec<ColorRing>,
    /// [delta_uv_max, duv_max] and their standard errors.
    pub angle: [f64; 2],
    /// Standard errors of `angle`.
    pub angle_stderr: [f64; 2],
    /// All far-field light: radiant W and lumens.
    pub radiant_w: f64,
    /// Luminous flux (lm) of all far-field light.
    pub luminous_lm: f64,
}

/// [x, y, u′, v′] of a tristimulus triple.
pub(crate) fn chroma(x: f64, y: f64, z: f64) -> [f64; 4] {
    let s = x + y + z;
    let d = x + 15.0 * y + 3.0 * z;
    [x / s, y / s, 4.0 * x / d, 9.0 * y / d]
}

/// (CCT, Duv) by Ohno 2013, NaN both where undefined.
pub(crate) fn cct_duv(u: f64, v: f64) -> (f64, f64) {
    cie::cct_duv_ohno(u, v).unwrap_or((f64::NAN, f64::NAN))
}

/// Analyses the far-field section of `tally`, None when it has none.
pub fn analyze_farfield(tally: &Tally) -> Result<Option<FarFieldAnalysis>, AnalyzeError> {
    let Some(ff) = &tally.sections.farfield else {
        return Ok(None);
    };
    let bad = |m: &str| AnalyzeError::BadTally(format!("far-field: {m}"));
    if ff.weights.len() != Q {
        return Err(bad("it does not hold stokes' five projections"));
    }
    if ff.batches.len() != tally.batches.len()
        || ff
            .batches
            .iter()
            .zip(&tally.batches)
            .any(|(f, b)| f.batch_index != b.batch_index)
    {
        return Err(bad("its batch records are not the tally's batches"));
    }
    let (t, p) = (ff.theta_bins, ff.phi_bins);
    let nj = t * p;
    if ff.batches.iter().any(|r| r.sums.len() != nj * Q) {
        return Err(bad("a batch record does not fit its binning"));
    }
    let items: Vec<(u64, &[f64])> = tally
        .batches
        .iter()
        .zip(&ff.batches)
        .map(|(b, r)| (b.photons, r.sums.as_slice()))
        .collect();
    let groups = Groups::from_items(
        &items,
        DEFAULT_GROUPS,
        |i| i.0,
        |i, out| out.extend_from_slice(i.1),
    );
    let mean = projected_totals(ff, tally.totals.photons as f64);

    let dphi = 2.0 * std::f64::consts::PI / p as f64;
    let edge = |i: usize| (i as f64 * 180.0 / t as f64).to_radians().cos();
    let omega: Vec<f64> = (0..t).map(|it| dphi * (edge(it) - edge(it + 1))).collect();

    // --- bins ---
    let bin_vals = |s: &[f64], out: &mut [f64]| {
        for j in 0..nj {
            let o = &s[j * Q..(j + 1) * Q];
            let om = omega[j / p];
            let c = chroma(o[2], o[3], o[4]);
            let (cct, _) = cct_duv(c[2], c[3]);
            out[j * 7..(j + 1) * 7].copy_from_slice(&[
                o[1] / om,
                KM_LM_PER_W * o[3] / om,
                c[0],
                c[1],
                c[2],
                c[3],
                cct,
            ]);
        }
    };
    let mut bv = vec![0.0; nj * 7];
    bin_vals(&mean, &mut bv);
    let be = groups.delta_stderrs(nj * 7, bin_vals);
    let bins = (0..nj)
        .map(|j| {
            let (it, ip) = (j / p, j % p);
            FarFieldBin {
                theta_min_deg: it as f64 * 180.0 / t as f64,
                theta_max_deg: (it + 1) as f64 * 180.0 / t as f64,
                phi_min_deg: ip as f64 * 360.0 / p as f64,
                phi_max_deg: (ip + 1) as f64 * 360.0 / p as f64,
                values: bv[j * 7..(j + 1) * 7].try_into().unwrap(),
                stderrs: be[j * 7..(j + 1) * 7].try_into().unwrap(),
            }
        })
        .collect();

    // --- rings ---
    let ring_sums = |s: &[f64]| -> Vec<[f64; Q]> {
        (0..t)
            .map(|it| {
                let mut r = [0.0; Q];
                for ip in 0..p {
                    let o = &s[(it * p + ip) * Q..(it * p + ip + 1) * Q];
                    for q in 0..Q {
                        r[q] += o[q];
                    }
                }
                r
            })
            .collect()
    };
    let rs = ring_sums(&mean);
    let ring_omega = ring_solid_angles(t, p);
    let included = rings_included(&rs, &ring_omega);
    let ring_vals = |s: &[f64], out: &mut [f64]| {
        ring_values(&ring_sums(s), &ring_omega, &included, out);
    };
    let mut rv = vec![0.0; t * 7 + 2];
    ring_vals(&mean, &mut rv);
    let re = groups.delta_stderrs(t * 7 + 2, ring_vals);
    let rings = (0..t)
        .map(|it| ColorRing {
            theta_min_deg: it as f64 * 180.0 / t as f64,
            theta_max_deg: (it + 1) as f64 * 180.0 / t as f64,
            included: included[it],
            values: rv[it * 7..(it + 1) * 7].try_into().unwrap(),
            stderrs: re[it * 7..(it + 1) * 7].try_into().unwrap(),
        })
        .collect();
    let radiant_w = rs.iter().map(|r| r[1]).sum();
    let luminous_lm = KM_LM_PER_W * rs.iter().map(|r| r[3]).sum::<f64>();
    Ok(Some(FarFieldAnalysis {
        theta_bins: t,
        phi_bins: p,
        bins,
        rings,
        angle: [rv[t * 7], rv[t * 7 + 1]],
        angle_stderr: [re[t * 7], re[t * 7 + 1]],
        radiant_w,
        luminous_lm,
    }))
}

/// The solid angles (sr) of the T θ rings over [0°, 180°] (each all φ),
/// as the sum of `p` azimuth bins (the same floating-point sum for every
/// caller with the same p).
pub(crate) fn ring_solid_angles(t: usize, p: usize) -> Vec<f64> {
    let dphi = 2.0 * std::f64::consts::PI / p as f64;
    let edge = |i: usize| (i as f64 * 180.0 / t as f64).to_radians().cos();
    (0..t)
        .map(|it| dphi * (edge(it) - edge(it + 1)) * p as f64)
        .collect()
}

/// Which rings count for the colour over angle: intensity ≥ 10 % of the
/// peak ring's (from the rings' projection sums `r`, [`PROJECTIONS`] order).
pub(crate) fn rings_included(r: &[[f64; Q]], ring_omega: &[f64]) -> Vec<bool> {
    let peak = r
        .iter()
        .zip(ring_omega)
        .map(|(o, om)| o[1] / om)
        .fold(0.0, f64::max);
    r.iter()
        .zip(ring_omega)
        .map(|(o, om)| peak > 0.0 && o[1] / om >= 0.1 * peak)
        .collect()
}

/// The colour-over-angle values of the rings from their projection sums
/// `r` ([`PROJECTIONS`] order, per launched photon): [`RING_VALUES`] per
/// ring into `out[t·7 …]`, then the largest Δu′v′ and Duv spread over the
/// `included` rings at `out[T·7]` and `out[T·7 + 1]` (T·7 + 2 values).
pub(crate) fn ring_values(r: &[[f64; Q]], ring_omega: &[f64], included: &[bool], out: &mut [f64]) {
    let t = r.len();
    let mut sum = [0.0; 3];
    for it in (0..t).filter(|&it| included[it]) {
        for c in 0..3 {
            sum[c] += r[it][2 + c];
        }
    }
    let c0 = chroma(sum[0], sum[1], sum[2]);
    let (_, duv0) = cct_duv(c0[2], c0[3]);
    let (mut du_max, mut duv_max) = (0.0f64, 0.0f64);
    for it in 0..t {
        let o = &r[it];
        let c = chroma(o[2], o[3], o[4]);
        let (cct, duv) = cct_duv(c[2], c[3]);
        let du = ((c[2] - c0[2]).powi(2) + (c[3] - c0[3]).powi(2)).sqrt();
        if included[it] {
            du_max = du_max.max(du);
            duv_max = duv_max.max((duv - duv0).abs());
        }
        out[it * 7..(it + 1) * 7].copy_from_slice(&[
            du,
            o[1] / ring_omega[it],
            KM_LM_PER_W * o[3] / ring_omega[it],
            c[2],
            c[3],
            cct,
            duv,
        ]);
    }
    out[t * 7] = du_max;
    out[t * 7 + 1] = duv_max;
}

/// The projections of the far-field's fixed-point totals per launched
/// photon (index `j · Q + q`).
fn projected_totals(ff: &FarField, photons: f64) -> Vec<f64> {
    let nj = ff.angle_bins();
    let n = ff.spectra.len() / nj;
    let mut out = vec![0.0; nj * Q];
    for (j, s) in ff.spectra.chunks_exact(n).enumerate() {
        for (q, w) in ff.weights.iter().enumerate() {
            out[j * Q + q] = s
                .iter()
                .zip(w)
                .map(|(&v, w)| tally::from_fixed(v) * w)
                .sum::<f64>()
                / photons;
        }
    }
    out
}
