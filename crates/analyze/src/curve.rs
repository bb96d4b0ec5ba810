//! The concentration curve of a reweighted tally (docs/physics.md
//! "Reweighting"): for each scale factor s of its `REWEIGHT` section, the
//! point c = s·c₀ with the central zone's R, G, B, d, the top face's x, y,
//! CCT, Duv and luminous flux, the weighted buckets, each with its standard
//! error, and the effective sample size; and the optimum of d on it.
//!
//! # Estimates and errors
//! At factor s every tally entry is Σ_i w_i(s) q_i / N over the N launched
//! photons (unbiased for the run at s·c₀), and every colour number is the
//! same function of those spectra as in `metrics.json`
//! ([`crate::metrics`]'s colour scale). Standard errors by batch means with
//! the delta method over the per-batch records of the section, exactly as
//! for a plain tally ([`crate::stats`]): they grow away from s = 1 as the
//! weights spread. The effective sample size is ESS(s) = (Σ w)² / Σ w²
//! (Kish), N at s = 1.
//!
//! # The optimum
//! d is a norm (V-shaped at its minimum), so the optimum is found from the
//! smooth R, G, B: [`crate::fit::fit_channels_minimum`] fits each channel
//! against c by weighted parabolas over the points around the smallest d
//! and minimises d of the fits. The points of one run share its photons
//! (they are strongly correlated), so the fit's own delta method and
//! bootstrap, which assume independent points, are not used for the error:
//! `x_opt_stderr` and `y_opt_stderr` are the delete-one-group jackknife of
//! the whole estimator (curve → fits → minimum) over the batch groups
//! ([`Groups::jackknife_stderrs`]).

use spectra::WavelengthGrid;
use tally::reweight::{reweight_from_fixed, Reweight};
use tally::{Tally, N_BUCKETS};

use crate::fit::{fit_channels_minimum, ChannelSample, Optimum};
use crate::metrics::{ColourScale, N_TOP};
use crate::stats::{Groups, DEFAULT_GROUPS};
use crate::AnalyzeError;

/// The columns of `curve.csv`, each followed by its `_stderr` column.
pub const CURVE_COLUMNS: [&str; 11] = [
    "volume_fraction",
    "R",
    "G",
    "B",
    "d",
    "x",
    "y",
    "cct_k",
    "duv",
    "luminous_lm",
    "ess",
];

/// Number of values of a point: R, G, B, d, x, y, CCT, Duv, lm.
pub const N_VALUES: usize = 9;

/// Half-width (in points) of the window of the channel fits around the
/// smallest d.
pub const OPTIMUM_HALF_WINDOW: usize = 4;

/// One point of the curve.
#[derive(Debug, Clone, PartialEq)]
pub struct CurvePoint {
    /// The scale factor s of the tally's volume fraction.
    pub scale: f64,
    /// The volume fraction this point estimates, s · c₀.
    pub volume_fraction: f64,
    /// R, G, B, d (central zone), x, y, CCT (K), Duv, luminous flux (lm) of the top face.
    pub values: [f64; N_VALUES],
    /// Standard errors of `values` (batch means, delta method), same order.
    pub stderrs: [f64; N_VALUES],
    /// Fractions of launched photons per bucket (file order).
    pub buckets: [f64; N_BUCKETS],
    /// Standard errors of `buckets`.
    pub buckets_stderr: [f64; N_BUCKETS],
    /// Kish effective sample size (Σ w)² / Σ w².
    pub ess: f64,
}

/// The curve of a reweighted tally, and what its optimum needs.
#[derive(Debug, Clone)]
pub struct Curve {
    /// The traced volume fraction c₀ (every point is a reweighting of it).
    pub base_volume_fraction: f64,
    /// Photons launched in the trace (shared by every point).
    pub photons: u64,
    /// The points, one per scale factor, in increasing s.
    pub points: Vec<CurvePoint>,
    /// Per group of batches: per factor j, [top (n) | center (n) | buckets (7)].
    groups: Groups,
    n_bins: usize,
    scale: std::sync::Arc<ColourScale>,
}

/// Values of every point from the mean vector (layout of [`Curve`]'s groups).
fn point_values(scale: &ColourScale, n: usize, s: usize, mean: &[f64], out: &mut [f64]) {
    let stride = 2 * n + N_BUCKETS;
    let per = N_VALUES + N_BUCKETS;
    let mut c = [0.0; 5];
    let mut t = [0.0; N_TOP];
    for j in 0..s {
        let v = &mean[j * stride..(j + 1) * stride];
        scale.center_values(&v[n..2 * n], &mut c);
        scale.top_values(&v[..n], &mut t);
        let o = &mut out[j * per..(j + 1) * per];
        o[..4].copy_from_slice(&[c[0], c[1], c[2], c[4]]);
        o[4] = t[3];
        o[5] = t[4];
        o[6] = t[7];
        o[7] = t[8];
        o[8] = t[10];
        o[N_VALUES..].copy_from_slice(&v[2 * n..]);
    }
}

/// The curve of `tally` (which must have a `REWEIGHT` section and a volume
/// fraction).
pub fn curve(tally: &Tally) -> Result<Curve, AnalyzeError> {
    let bad = |m: String| AnalyzeError::BadTally(m);
    let r: &Reweight = tally.sections.reweight.as_ref().ok_or_else(|| {
        bad("it has no reweighted tallies: trace it with `--reweight A..B:N` (mono)".into())
    })?;
    let h = &tally.header;
    let c0 = h.volume_fraction.ok_or_else(|| {
        bad("it records no volume fraction, so its scale factors have no concentration".into())
    })?;
    let n = h.layout.n_bins;
    let photons = tally.totals.photons;
    if photons == 0 {
        return Err(bad("it holds no photons".into()));
    }
    if r.n_bins != n
        || r.batches.len() != tally.batches.len()
        || r.batches
            .iter()
            .zip(&tally.batches)
            .any(|(a, b)| a.batch_index != b.batch_index)
    {
        return Err(bad(
            "its reweighted batch records do not match its batches".into()
        ));
    }
    let grid = WavelengthGrid::from_centers(h.grid_nm.clone()).map_err(|e| bad(e.to_string()))?;
    let scale = std::sync::Arc::new(ColourScale::new(h, &grid)?);
    let s = r.scales.len();
    let stride = 2 * n + N_BUCKETS;
    let records: Vec<(u64, &tally::reweight::ReweightRecord)> = tally
        .batches
        .iter()
        .map(|b| b.photons)
        .zip(&r.batches)
        .collect();
    let groups = Groups::from_items(
        &records,
        DEFAULT_GROUPS,
        |(p, _)| *p,
        |(_, rec), out| {
            for j in 0..s {
                out.extend_from_slice(&rec.top_spectrum[j * n..(j + 1) * n]);
                out.extend_from_slice(&rec.center_spectrum[j * n..(j + 1) * n]);
                out.extend_from_slice(&rec.buckets[j * N_BUCKETS..(j + 1) * N_BUCKETS]);
            }
        },
    );
    // The estimate from the exact (fixed-point) totals.
    let np = photons as f64;
    let mut full = Vec::with_capacity(s * stride);
    for j in 0..s {
        let f = |v: &[u64]| {
            v.iter()
                .map(|&x| reweight_from_fixed(x) / np)
                .collect::<Vec<_>>()
        };
        full.extend(f(&r.face_spectra[j * 3 * n..j * 3 * n + n]));
        full.extend(f(&r.center_spectrum[j * n..(j + 1) * n]));
        full.extend(f(&r.buckets[j * N_BUCKETS..(j + 1) * N_BUCKETS]));
    }
    let per = N_VALUES + N_BUCKETS;
    let mut vals = vec![0.0; s * per];
    point_values(&scale, n, s, &full, &mut vals);
    let errs = groups.delta_stderrs(s * per, |m, out| point_values(&scale, n, s, m, out));
    let points = (0..s)
        .map(|j| {
            let v = &vals[j * per..(j + 1) * per];
            let e = &errs[j * per..(j + 1) * per];
            let sum_w: f64 = r.buckets[j * N_BUCKETS..(j + 1) * N_BUCKETS]
                .iter()
                .map(|&x| reweight_from_fixed(x))
                .sum();
            let sum_w2 = reweight_from_fixed(r.sum_w2[j]);
            CurvePoint {
                scale: r.scales[j],
                volume_fraction: r.scales[j] * c0,
                values: v[..N_VALUES].try_into().expect("N_VALUES"),
                stderrs: e[..N_VALUES].try_into().expect("N_VALUES"),
                buckets: v[N_VALUES..].try_into().expect("N_BUCKETS"),
                buckets_stderr: e[N_VALUES..].try_into().expect("N_BUCKETS"),
                ess: if sum_w2 > 0.0 {
                    sum_w * sum_w / sum_w2
                } else {
                    0.0
                },
            }
        })
        .collect();
    Ok(Curve {
        base_volume_fraction: c0,
        photons,
        points,
        groups,
        n_bins: n,
        scale,
    })
}

/// d of linear-sRGB channels (the objective of the optimum).
pub fn d_of_rgb(v: &[f64]) -> f64 {
    crate::cie::deviation_from_white([v[0], v[1], v[2]])
}

impl Curve {
    /// The smooth-fit optimum of d over volume fraction from channel
    /// samples (x = volume fraction, R, G, B with their σ as weights).
    fn optimum_of(samples: &[ChannelSample]) -> Result<Optimum, AnalyzeError> {
        fit_channels_minimum(
            samples,
            &["center.R", "center.G", "center.B"],
            &d_of_rgb,
            OPTIMUM_HALF_WINDOW,
            0,
            20261219,
        )
    }

    fn samples_of(&self, vals: &[f64]) -> Vec<ChannelSample> {
        let per = N_VALUES + N_BUCKETS;
        self.points
            .iter()
            .enumerate()
            .map(|(j, p)| ChannelSample {
                x: p.volume_fraction,
                values: vals[j * per..j * per + 3].to_vec(),
                sigmas: p.stderrs[..3].to_vec(),
            })
            .collect()
    }

    /// The optimum of d on the curve (module docs): the minimum of d of the
    /// R, G, B fits, its standard error by the jackknife over the batch
    /// groups. The fit's bootstrap is not run (`bootstrap_samples` 0).
    pub fn optimum(&self) -> Result<Optimum, AnalyzeError> {
        let per = N_VALUES + N_BUCKETS;
        let s = self.points.len();
        let vals: Vec<f64> = self
            .points
            .iter()
            .flat_map(|p| p.values.iter().chain(&p.buckets).copied())
            .collect();
        let mut o = Self::optimum_of(&self.samples_of(&vals))?;
        let (n, scale) = (self.n_bins, &self.scale);
        let jk = self.groups.jackknife_stderrs(2, |m, out| {
            let mut v = vec![0.0; s * per];
            point_values(scale, n, s, m, &mut v);
            match Self::optimum_of(&self.samples_of(&v)) {
                Ok(q) => {
                    out[0] = q.x_opt;
                    out[1] = q.y_opt;
                }
                Err(_) => out[..2].fill(f64::NAN),
            }
        });
        o.x_opt_stderr = jk[0];
        o.y_opt_stderr = jk[1];
        o.x_opt_bootstrap_sd = f64::NAN;
        o.x_opt_p16 = f64::NAN;
        o.x_opt_p84 = f64::NAN;
        Ok(o)
    }
}
