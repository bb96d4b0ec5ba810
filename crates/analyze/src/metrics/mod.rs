//! A tally → every number of `metrics.json` (docs/reference.md), the per-face spectra,
//! the colour-over-angle table and the top-face images, each headline
//! number with its standard error.
//!
//! # Absolute scales
//! The tally counts photons per launched photon. Radiant power follows from
//! the source's photon rate Ṅ = P_in / ⟨E⟩, ⟨E⟩ = Σ_k pdf_k · hc/λ_k (the
//! source photon distribution and power of the tally header): a bin holding
//! n_k photons per launched photon carries Φ_k = n_k · P_in · (hc/λ_k) / ⟨E⟩
//! watts.
//! - `top.*`: XYZ of the power leaving the top face, X = Σ_k Φ_k x̄_k with Φ
//!   in W (so `luminous_lm` = K_m · Y, `radiant_w` = Σ Φ_k).
//! - `center.{R,G,B}`: linear sRGB (IEC 61966-2-1 matrix) of the XYZ of the
//!   central zone's **mean radiant exitance per watt of source power**,
//!   M_k = Φ_k / (P_in · A_zone) in W·mm⁻² per W: X = Σ_k M_k x̄_k etc.
//!   Source-normalised, so concentrations (and sources of other power) compare
//!   on one absolute scale; d and the chromaticity do not depend on it.
//! - `center.d` = √Σ(c − W)² / W, W = (R + G + B)/3 (physics §3, finding 4).
//!
//! # Standard errors
//! Buckets: binomial, √(p(1−p)/N). Everything computed from a spectrum: batch
//! means over ≥ 20 groups of batches with the delta method ([`crate::stats`]);
//! `stderr_groups` in the output says how many groups were used (fewer than
//! 20 only when the tally has fewer batches). Ra, R9, Rf and Rg use the
//! same groups with the delete-one-group jackknife
//! ([`crate::stats::Groups::jackknife_stderrs`]): CIE 13.3 rounds its
//! daylight coefficients, so the delta method's fine steps would see steps
//! (measured: SEs 30–40 % too large against replicates). Spot-shape measures and the
//! angular table have errors only when the tally has spot blocks
//! (`--spot-blocks`): the delete-one-block jackknife of [`crate::spot_errors`].

mod colour;
mod document;

pub(crate) use colour::{ColourScale, N_TOP};

pub(crate) use document::{nan, nullable_f64};
pub use document::{
    Angle, AngularRow, Bin, Buckets, Center, Events, Metrics, Power, Top, Total, METRICS_FORMAT,
};

use spectra::WavelengthGrid;
use tally::{from_fixed, Bucket, Tally, N_BUCKETS};

use crate::cie::{self, Colorimetry, Xyz};
use crate::image::{spot_shape, TopImage};
use crate::stats::{binomial_stderr, Groups, DEFAULT_GROUPS};
use crate::AnalyzeError;

/// Everything `stokes analyze` writes.
#[derive(Debug, Clone)]
pub struct Analysis {
    /// The `metrics.json` document.
    pub metrics: Metrics,
    /// Bin centres and widths, nm.
    pub wavelengths_nm: Vec<f64>,
    /// Bin widths Δλ_k, nm (the end bins are half bins).
    pub bin_widths_nm: Vec<f64>,
    /// Photons per nm per launched photon leaving the top, side, bottom faces.
    pub face_spectra_per_nm: [Vec<f64>; 3],
    /// Photons per nm per launched photon leaving the central zone.
    pub center_spectrum_per_nm: Vec<f64>,
    /// The colour-over-angle table, one row per polar-angle bin.
    pub angular: Vec<AngularRow>,
    /// The top-face images.
    pub image: TopImage,
    /// The far-field, when the tally has one.
    pub farfield: Option<crate::farfield::FarFieldAnalysis>,
}

/// [Ra, R9, Rf, Rg] of a spectral power distribution (power per bin), NaN
/// each where the method is undefined for it (no CCT: far from the locus).
/// The same `spectra::color` functions as `stokes color`.
pub fn colour_quality(grid: &WavelengthGrid, power_per_bin: &[f64]) -> [f64; 4] {
    let (ra, r9) = cie::color_rendering_index(grid, power_per_bin)
        .map_or((f64::NAN, f64::NAN), |c| (c.ra, c.r[8]));
    let (rf, rg) = cie::tm30(grid, power_per_bin).map_or((f64::NAN, f64::NAN), |t| (t.rf, t.rg));
    [ra, r9, rf, rg]
}

fn nan_if_err(r: Result<(f64, f64), String>) -> (f64, f64) {
    r.unwrap_or((f64::NAN, f64::NAN))
}

/// Analyses a tally. `elapsed_s` comes from the sidecar, when there is one.
pub fn analyze(tally: &Tally, elapsed_s: Option<f64>) -> Result<Analysis, AnalyzeError> {
    let h = &tally.header;
    let t = &tally.totals;
    let n = h.layout.n_bins;
    let bad = |m: String| Err(AnalyzeError::BadTally(m));
    if h.grid_nm.len() != n || h.source_photon_pdf.len() != n {
        return bad(format!(
            "grid has {} wavelengths and source pdf {}, layout says {n} bins",
            h.grid_nm.len(),
            h.source_photon_pdf.len()
        ));
    }
    if t.photons == 0 {
        return bad("it holds no photons: run `stokes trace` first".into());
    }
    let p = h.layout.pixels;
    let a = h.layout.angle_bins;
    if t.center_spectrum.len() != n
        || t.face_spectra.iter().any(|f| f.len() != n)
        || t.image.len() != p * p * n
        || t.angular.len() != a * n
    {
        return bad("array lengths do not match its layout".into());
    }
    if h.batch_photons == 0 && !tally.batches.is_empty() {
        return bad("batch_photons is 0".into());
    }
    let grid = WavelengthGrid::from_centers(h.grid_nm.clone())
        .map_err(|e| AnalyzeError::BadTally(e.to_string()))?;
    let widths = grid.bin_widths_nm();
    let scale = ColourScale::new(h, &grid)?;
    let col = &scale.col;
    let n_photons = t.photons as f64;
    let mean_e = scale.mean_photon_energy_j;
    let frac = |v: &[u64]| -> Vec<f64> { v.iter().map(|&x| from_fixed(x) / n_photons).collect() };

    // --- buckets (binomial) ---
    let bf: Vec<f64> = t.buckets.iter().map(|&b| b as f64 / n_photons).collect();
    let be: Vec<f64> = bf.iter().map(|&f| binomial_stderr(f, n_photons)).collect();
    let bi = |b: Bucket| b as usize;
    // The reflector's bucket lives in its section (scenes with a cup).
    let reflector_fraction = tally.sections.extra_ended_total() as f64 / n_photons;
    let buckets = Buckets {
        exit_top: bf[bi(Bucket::ExitTop)],
        exit_top_stderr: be[bi(Bucket::ExitTop)],
        exit_side: bf[bi(Bucket::ExitSide)],
        exit_side_stderr: be[bi(Bucket::ExitSide)],
        exit_bottom: bf[bi(Bucket::ExitBottom)],
        exit_bottom_stderr: be[bi(Bucket::ExitBottom)],
        absorbed_die: bf[bi(Bucket::AbsorbedDie)],
        absorbed_die_stderr: be[bi(Bucket::AbsorbedDie)],
        absorbed_substrate: bf[bi(Bucket::AbsorbedSubstrate)],
        absorbed_substrate_stderr: be[bi(Bucket::AbsorbedSubstrate)],
        absorbed_medium: bf[bi(Bucket::AbsorbedMedium)],
        absorbed_medium_stderr: be[bi(Bucket::AbsorbedMedium)],
        absorbed_reflector: reflector_fraction,
        absorbed_reflector_stderr: binomial_stderr(reflector_fraction, n_photons),
        truncated: bf[bi(Bucket::Truncated)],
        truncated_stderr: be[bi(Bucket::Truncated)],
        sum: bf.iter().sum::<f64>() + reflector_fraction,
    };
    debug_assert_eq!(bf.len(), N_BUCKETS);

    // --- per-batch groups: [top | side | bottom | center] photon numbers ---
    let groups = Groups::from_batches(&tally.batches, DEFAULT_GROUPS, |b, out| {
        for f in &b.face_spectra {
            out.extend_from_slice(f);
        }
        out.extend_from_slice(&b.center_spectrum);
    });
    let consistent = groups.sums.iter().all(|s| s.len() == 4 * n);
    if !consistent {
        return bad("batch records do not have the layout's bin count".into());
    }
    let mut full = Vec::with_capacity(4 * n);
    for f in &t.face_spectra {
        full.extend(frac(f));
    }
    full.extend(frac(&t.center_spectrum));

    // --- center ---
    let zone = h.layout.central_zone_mm;
    let center_xyz = |s: &[f64]| scale.center_xyz(&s[3 * n..4 * n]);
    let center_vals = |s: &[f64], out: &mut [f64]| scale.center_values(&s[3 * n..4 * n], out);
    let mut cv = [0.0; 5];
    center_vals(&full, &mut cv);
    let ce = groups.delta_stderrs(5, center_vals);
    let cxyz = center_xyz(&full);
    let (cx, cy) = cxyz.chromaticity_xy();
    let center = Center {
        unit: "linear sRGB of the XYZ (X = sum M*xbar) of the zone's mean exitance M in W/mm^2 per W of source power".into(),
        zone_mm: zone,
        X: cxyz.x,
        Y: cxyz.y,
        Z: cxyz.z,
        R: cv[0],
        R_stderr: ce[0],
        G: cv[1],
        G_stderr: ce[1],
        B: cv[2],
        B_stderr: ce[2],
        W: cv[3],
        W_stderr: ce[3],
        d: cv[4],
        d_stderr: ce[4],
        x: cx,
        y: cy,
        photon_fraction: full[3 * n..].iter().sum(),
    };

    // --- top ---
    let power_of = |s: &[f64]| scale.power_of(s);
    let top_vals = |s: &[f64], out: &mut [f64]| scale.top_values(&s[..n], out);
    let mut tv = [0.0; 11];
    top_vals(&full, &mut tv);
    let te = groups.delta_stderrs(11, top_vals);
    // Colour quality of the top face: batch means with the jackknife (the
    // indices are only piecewise smooth at the delta method's fine steps).
    let quality_vals = |s: &[f64], out: &mut [f64]| {
        out[..4].copy_from_slice(&colour_quality(&grid, &power_of(&s[..n])));
    };
    let mut qv = [0.0; 4];
    quality_vals(&full, &mut qv);
    let qe = groups.jackknife_stderrs(4, quality_vals);
    // --- bin: ANSI C78.377-2017 quadrangle and steps of the top face ---
    let bin = spectra::color::ansi_c78377_steps(tv[7], tv[8]).map(|(near, steps)| {
        let steps_of = |s: &[f64], out: &mut [f64]| {
            let mut v = [0.0; 11];
            top_vals(s, &mut v);
            out[0] = near.steps(v[7], v[8]);
        };
        let se = groups.jackknife_stderrs(1, steps_of);
        Bin {
            ansi: spectra::color::ansi_c78377_bin(tv[3], tv[4])
                .map_or("outside", |q| q.name)
                .to_string(),
            nearest: near.name.to_string(),
            sdcm: steps,
            sdcm_stderr: se[0],
        }
    });
    let top = Top {
        X: tv[0],
        X_stderr: te[0],
        Y: tv[1],
        Y_stderr: te[1],
        Z: tv[2],
        Z_stderr: te[2],
        x: tv[3],
        x_stderr: te[3],
        y: tv[4],
        y_stderr: te[4],
        u_prime: tv[5],
        u_prime_stderr: te[5],
        v_prime: tv[6],
        v_prime_stderr: te[6],
        cct_k: tv[7],
        cct_k_stderr: te[7],
        duv: tv[8],
        duv_stderr: te[8],
        radiant_w: tv[9],
        radiant_w_stderr: te[9],
        luminous_lm: tv[10],
        luminous_lm_stderr: te[10],
        ler_lm_per_w: tv[10] / tv[9],
        ra: qv[0],
        ra_stderr: qe[0],
        r9: qv[1],
        r9_stderr: qe[1],
        tm30_rf: qv[2],
        tm30_rf_stderr: qe[2],
        tm30_rg: qv[3],
        tm30_rg_stderr: qe[3],
    };

    // --- power ---
    let out_of = |s: &[f64]| {
        power_of(&s[..3 * n].chunks(n).fold(vec![0.0; n], |mut acc, c| {
            for (a, v) in acc.iter_mut().zip(c) {
                *a += v;
            }
            acc
        }))
        .iter()
        .sum::<f64>()
    };
    let out_w = out_of(&full);
    let total_light = total_of(&groups, &full, n, &power_of, &col);
    let escaped = buckets.exit_top + buckets.exit_side + buckets.exit_bottom;
    let power = Power {
        in_w: h.power_in_w,
        out_w,
        out_w_stderr: groups.delta_stderr(out_of),
        stokes_loss_w: h.power_in_w * escaped - out_w,
        efficiency: out_w / h.power_in_w,
        mean_source_photon_energy_j: mean_e,
    };

    let ev = t.events;
    let total = ev.iter().sum::<u64>();
    let events = Events {
        scatter: ev[0],
        fluoresce: ev[1],
        interface: ev[2],
        total,
        per_photon: total as f64 / n_photons,
    };

    // --- angular ---
    let forward: Vec<f64> = {
        let mut acc = vec![0.0; n];
        for ai in 0..a {
            let th_max = (ai + 1) as f64 * 180.0 / a as f64;
            if th_max <= 90.0 + 1e-9 {
                for k in 0..n {
                    acc[k] += from_fixed(t.angular[ai * n + k]) / n_photons;
                }
            }
        }
        power_of(&acc)
    };
    let (fu, fv) = col.xyz(&forward).uv_prime();
    let angular = (0..a)
        .map(|ai| {
            let s = frac(&t.angular[ai * n..(ai + 1) * n]);
            let pw = power_of(&s);
            let c = col.xyz(&pw);
            let (x, y) = c.chromaticity_xy();
            let (u, v) = c.uv_prime();
            let (cct, duv) = nan_if_err(cie::cct_duv_ohno(u, v));
            AngularRow {
                theta_min_deg: ai as f64 * 180.0 / a as f64,
                theta_max_deg: (ai + 1) as f64 * 180.0 / a as f64,
                power_w: pw.iter().sum(),
                x,
                y,
                u_prime: u,
                v_prime: v,
                cct_k: cct,
                duv,
                delta_uv_prime: ((u - fu).powi(2) + (v - fv).powi(2)).sqrt(),
                stderr: None,
            }
        })
        .collect::<Vec<_>>();

    // --- image ---
    let image = top_image(tally, &grid, &widths, &col, &scale.w_per_photon_fraction);
    let mut spot = spot_shape(&image);
    let mut angular = angular;
    let block_errors = crate::spot_errors::spot_angular_errors(tally, &image)?;
    if let Some(e) = &block_errors {
        spot.set_stderrs(e.spot);
        for (row, se) in angular.iter_mut().zip(&e.angular) {
            row.stderr = Some(*se);
        }
    }

    let per_nm = |s: &[f64]| -> Vec<f64> { s.iter().zip(&widths).map(|(v, w)| v / w).collect() };
    let face_spectra_per_nm = [
        per_nm(&full[..n]),
        per_nm(&full[n..2 * n]),
        per_nm(&full[2 * n..3 * n]),
    ];
    let center_spectrum_per_nm = per_nm(&full[3 * n..]);

    let farfield = crate::farfield::analyze_farfield(tally)?;
    let metrics = Metrics {
        format: METRICS_FORMAT.into(),
        scene: h.scene_name.clone(),
        scene_hash: h.scene_hash.iter().map(|b| format!("{b:02x}")).collect(),
        producer: h.producer.clone(),
        seed: h.seed,
        photons: t.photons,
        mode: h.mode.as_str().to_string(),
        volume_fraction: h.volume_fraction,
        batches: tally.batches.len(),
        stderr_groups: groups.len(),
        buckets,
        center,
        top,
        power,
        events,
        spot,
        total: Some(total_light),
        angle: farfield.as_ref().map(|f| Angle {
            delta_uv_max: f.angle[0],
            delta_uv_max_stderr: f.angle_stderr[0],
            duv_max: f.angle[1],
            duv_max_stderr: f.angle_stderr[1],
        }),
        bin,
        elapsed_s,
        scene_params: None,
    };
    Ok(Analysis {
        metrics,
        wavelengths_nm: h.grid_nm.clone(),
        bin_widths_nm: widths,
        face_spectra_per_nm,
        center_spectrum_per_nm,
        angular,
        image,
        farfield,
    })
}

/// `total.*`: the colour and power of the light of all three faces (the
/// first `3n` entries of the group vectors), with batch-means errors.
fn total_of(
    groups: &Groups,
    full: &[f64],
    n: usize,
    power_of: &dyn Fn(&[f64]) -> Vec<f64>,
    col: &Colorimetry,
) -> Total {
    let vals = |s: &[f64], out: &mut [f64]| {
        let mut faces = vec![0.0; n];
        for c in s[..3 * n].chunks(n) {
            for (a, v) in faces.iter_mut().zip(c) {
                *a += v;
            }
        }
        let pw = power_of(&faces);
        let c = col.xyz(&pw);
        let (x, y) = c.chromaticity_xy();
        let (u, v) = c.uv_prime();
        let (cct, duv) = nan_if_err(cie::cct_duv_ohno(u, v));
        out[..6].copy_from_slice(&[pw.iter().sum(), cie::KM_LM_PER_W * c.y, x, y, cct, duv]);
    };
    let mut v = [0.0; 6];
    vals(full, &mut v);
    let e = groups.delta_stderrs(6, vals);
    Total {
        radiant_w: v[0],
        radiant_w_stderr: e[0],
        luminous_lm: v[1],
        luminous_lm_stderr: e[1],
        x: v[2],
        x_stderr: e[2],
        y: v[3],
        y_stderr: e[3],
        cct_k: v[4],
        cct_k_stderr: e[4],
        duv: v[5],
        duv_stderr: e[5],
    }
}

fn top_image(
    tally: &Tally,
    grid: &WavelengthGrid,
    widths: &[f64],
    col: &Colorimetry,
    w_per: &[f64],
) -> TopImage {
    let h = &tally.header;
    let n = grid.len();
    let p = h.layout.pixels;
    let n_photons = tally.totals.photons as f64;
    let mut img = TopImage {
        pixels: p,
        half_extent_mm: h.layout.image_half_extent_mm,
        wavelengths_nm: h.grid_nm.clone(),
        spectral: vec![0.0; p * p * n],
        xyz: vec![[0.0; 3]; p * p],
        rgb: vec![[0.0; 3]; p * p],
    };
    let area_m2 = img.pixel_area_mm2() * 1e-6;
    let mut power = vec![0.0; n];
    for px in 0..p * p {
        for k in 0..n {
            let phi = from_fixed(tally.totals.image[px * n + k]) / n_photons * w_per[k];
            power[k] = phi / (area_m2 * std::f64::consts::PI);
            img.spectral[px * n + k] = (power[k] / widths[k]) as f32;
        }
        let c = col.xyz(&power);
        let xyz = Xyz {
            x: cie::KM_LM_PER_W * c.x,
            y: cie::KM_LM_PER_W * c.y,
            z: cie::KM_LM_PER_W * c.z,
        };
        img.xyz[px] = [xyz.x, xyz.y, xyz.z];
        img.rgb[px] = cie::linear_srgb_from_xyz(xyz);
    }
    img
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::SyntheticLed;

    fn d_of_spectrum(grid: &[f64], photons_per_bin: &[f64]) -> f64 {
        let g = WavelengthGrid::from_centers(grid.to_vec()).unwrap();
        let col = Colorimetry::new(&g);
        let p: Vec<f64> = photons_per_bin
            .iter()
            .zip(grid)
            .map(|(n, &l)| n * cie::photon_energy_j(l))
            .collect();
        cie::deviation_from_white(cie::linear_srgb_from_xyz(col.xyz(&p)))
    }

    #[test]
    fn buckets_balance_and_match_their_probabilities() {
        let led = SyntheticLed::default();
        let a = analyze(&led.tally(), Some(1.5)).unwrap();
        let b = &a.metrics.buckets;
        assert!((b.sum - 1.0).abs() < 1e-12);
        for (got, se, want) in [
            (b.exit_top, b.exit_top_stderr, 0.5),
            (b.exit_side, b.exit_side_stderr, 0.2),
            (b.absorbed_die, b.absorbed_die_stderr, 0.15),
            (b.absorbed_medium, b.absorbed_medium_stderr, 0.1),
        ] {
            assert!((got - want).abs() < 4.0 * se, "{got} ± {se} vs {want}");
        }
        assert_eq!(a.metrics.elapsed_s, Some(1.5));
        assert_eq!(a.metrics.photons, 200_000);
        assert_eq!(a.metrics.stderr_groups, 32);
    }

    /// d of the central zone against d of the model's exact spectrum, within
    /// 4 standard errors; and the stderr itself against the spread of
    /// independent replicates.
    #[test]
    fn d_and_its_standard_error_are_right() {
        let base = SyntheticLed {
            photons: 40_000,
            batch_photons: 1_000,
            pixels: 8,
            ..Default::default()
        };
        let truth = d_of_spectrum(
            &base.tally().header.grid_nm,
            &base.expected_spectrum_per_bin(),
        );
        let reps = 120;
        let mut ds = Vec::new();
        let mut ses = Vec::new();
        for r in 0..reps {
            let t = SyntheticLed {
                seed: 1000 + r,
                ..base.clone()
            }
            .tally();
            let m = analyze(&t, None).unwrap().metrics;
            ds.push(m.center.d);
            ses.push(m.center.d_stderr);
        }
        let mean = ds.iter().sum::<f64>() / reps as f64;
        let sd = (ds.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (reps - 1) as f64).sqrt();
        let mean_se = ses.iter().sum::<f64>() / reps as f64;
        // The replicate SD has ~6.5 % relative error (1/√(2·119)); batch-means
        // SEs with 32 groups scatter ~12 % each but average out: allow 20 %.
        assert!(
            (mean_se / sd - 1.0).abs() < 0.2,
            "batch-means SE {mean_se} vs replicate SD {sd}"
        );
        // Unbiased (ratio-estimator bias is O(1/N)): mean of 120 replicates within 4 SE of the mean.
        assert!(
            (mean - truth).abs() < 4.0 * sd / (reps as f64).sqrt(),
            "mean d {mean} vs exact {truth} (sd {sd})"
        );
    }

    /// Ra, R9, Rf, Rg of the top face against those of the model's exact
    /// spectrum, and their batch-means standard errors against the spread of
    /// independent replicates (as for d above).
    #[test]
    fn colour_quality_and_its_standard_errors_are_right() {
        let base = SyntheticLed {
            photons: 40_000,
            batch_photons: 1_000,
            pixels: 4,
            ..Default::default()
        };
        let t0 = base.tally();
        let grid = WavelengthGrid::from_centers(t0.header.grid_nm.clone()).unwrap();
        let mean_e: f64 = t0
            .header
            .source_photon_pdf
            .iter()
            .zip(&t0.header.grid_nm)
            .map(|(p, &l)| p * cie::photon_energy_j(l))
            .sum();
        // The model's top spectrum as power (any scale: the indices are scale-free).
        let exact: Vec<f64> = base
            .expected_spectrum_per_bin()
            .iter()
            .zip(&t0.header.grid_nm)
            .map(|(n, &l)| n * cie::photon_energy_j(l) / mean_e)
            .collect();
        let truth = colour_quality(&grid, &exact);
        assert!(truth.iter().all(|v| v.is_finite()), "{truth:?}");
        let reps = 60;
        let mut vals = vec![Vec::new(); 4];
        let mut ses = vec![Vec::new(); 4];
        for r in 0..reps {
            let t = SyntheticLed {
                seed: 2000 + r,
                ..base.clone()
            }
            .tally();
            let top = analyze(&t, None).unwrap().metrics.top;
            for (j, (v, e)) in [
                (top.ra, top.ra_stderr),
                (top.r9, top.r9_stderr),
                (top.tm30_rf, top.tm30_rf_stderr),
                (top.tm30_rg, top.tm30_rg_stderr),
            ]
            .into_iter()
            .enumerate()
            {
                vals[j].push(v);
                ses[j].push(e);
            }
        }
        for j in 0..4 {
            let n = reps as f64;
            let mean = vals[j].iter().sum::<f64>() / n;
            let sd = (vals[j].iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
            let mean_se = ses[j].iter().sum::<f64>() / n;
            // Replicate SD: ~9 % relative error (1/√(2·59)); mean of 60 SEs: a few %.
            assert!(
                (mean_se / sd - 1.0).abs() < 0.3,
                "index {j}: batch-means SE {mean_se} vs replicate SD {sd}"
            );
            // The indices are smooth functions of the spectrum: bias O(1/N).
            assert!(
                (mean - truth[j]).abs() < 4.0 * sd / n.sqrt(),
                "index {j}: mean {mean} vs exact {} (sd {sd})",
                truth[j]
            );
        }
    }

    #[test]
    fn power_follows_photon_energy() {
        // Everything leaves the top at the blue band: out = in × top fraction × ⟨E_top⟩/⟨E_src⟩ = 0.5 W exactly in expectation.
        let led = SyntheticLed {
            blue_fraction: 1.0,
            ..Default::default()
        };
        let a = analyze(&led.tally(), None).unwrap();
        let p = &a.metrics.power;
        let escaped = 0.75;
        assert!(
            (p.out_w - escaped).abs() < 4.0 * p.out_w_stderr.max(1e-3),
            "{p:?}"
        );
        assert!(
            p.stokes_loss_w.abs() < 4.0 * p.out_w_stderr.max(1e-3),
            "{p:?}"
        );
        assert!(
            (a.metrics.top.radiant_w - 0.5).abs() < 5.0 * a.metrics.top.radiant_w_stderr,
            "{:?}",
            a.metrics.top
        );
        // Spectra per nm integrate back to the photon fractions.
        let top: f64 = a.face_spectra_per_nm[0]
            .iter()
            .zip(&a.bin_widths_nm)
            .map(|(s, w)| s * w)
            .sum();
        assert!((top - a.metrics.buckets.exit_top).abs() < 1e-9);
    }

    #[test]
    fn spot_shape_tells_square_from_round() {
        let sq = analyze(
            &SyntheticLed {
                square_weight: 1.0,
                pixels: 64,
                ..Default::default()
            }
            .tally(),
            None,
        )
        .unwrap();
        let round = analyze(
            &SyntheticLed {
                square_weight: 0.0,
                pixels: 64,
                ..Default::default()
            }
            .tally(),
            None,
        )
        .unwrap();
        assert_eq!(sq.metrics.spot.shape, "square", "{:?}", sq.metrics.spot);
        assert_eq!(
            round.metrics.spot.shape, "round",
            "{:?}",
            round.metrics.spot
        );
        assert!(sq.metrics.spot.kurtosis_ratio > 1.25 && round.metrics.spot.kurtosis_ratio < 1.08);
    }

    #[test]
    fn damaged_tallies_are_refused() {
        let mut t = SyntheticLed {
            photons: 2_000,
            batch_photons: 500,
            pixels: 4,
            ..Default::default()
        }
        .tally();
        t.totals.image.pop();
        assert!(matches!(analyze(&t, None), Err(AnalyzeError::BadTally(_))));
        let mut t = SyntheticLed {
            photons: 0,
            batch_photons: 500,
            pixels: 4,
            ..Default::default()
        }
        .tally();
        t.totals.photons = 0;
        let e = analyze(&t, None).unwrap_err().to_string();
        assert!(e.contains("no photons"), "{e}");
    }
}
