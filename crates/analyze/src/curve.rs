//! The concentration curve of a reweighted tally (docs/physics.md
//! "Reweighting"): for each scale factor s of its `REWEIGHT` section, the
//! point c = s·c₀ with the central zone's R, G, B, d, the top face's x, y,
//! CCT, Duv and luminous flux, the weighted buckets, each with its standard
//! error, and the effective sample size; and the optimum of d on it. Several
//! reweighted runs of one scene at different c₀ combine into one curve
//! ([`combined_curve`], "Combining runs" below).
//!
//! # Estimates and errors
//! At factor s every tally entry is Σ_i w_i(s) q_i / N over the N launched
//! photons (unbiased for the run at s·c₀), and every colour number is the
//! same function of those spectra as in `metrics.json`
//! ([`crate::metrics`]'s colour scale). Standard errors by batch means with
//! the delta method over the records of the section (blocks of consecutive
//! batches), exactly as for a plain tally ([`crate::stats`]): they grow away from s = 1 as the
//! weights spread. The effective sample size is ESS(s) = (Σ w)² / Σ w²
//! (Kish), N at s = 1.
//!
//! # Combining runs
//! Runs k = 1 … K at c₀ₖ estimate the same concentration c where their
//! grids s·c₀ₖ share it (equal to 1e-9 relative). Each run's estimate F̂ₖ(c)
//! of every tally entry is unbiased, so any mixture Σₖ αₖ F̂ₖ with
//! Σₖ αₖ = 1 is too; the curve uses one α per point for every entry (the
//! spectra stay one consistent spectrum), αₖ ∝ ESSₖ(c), the runs' effective
//! sample sizes there. For a quantity that does not vary along the paths
//! Var F̂ₖ ≈ 1/ESSₖ, so these are the inverse-variance weights, the
//! tally-level form of the balance heuristic (each run counts as many
//! photons as it effectively has at c): a run far from c, whose weights
//! spread, hardly counts. The αₖ are estimated from the runs themselves
//! (Σ w, Σ w²); that makes the mixture's bias O(1/N), far below its O(1/√N)
//! error. The runs are independent, so the variance of every value is the
//! sum over runs of its batch-means delta-method variance in that run's
//! entries (the α held fixed), and the optimum's jackknife variance the sum
//! of the runs' jackknife variances. The combined ESS is Σₖ ESSₖ(c).
//! Runs whose grids share no points just lay their points side by side.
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
//! ([`Groups::jackknife_stderrs`]), summed over the runs.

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

/// Relative tolerance within which two runs' points are the same concentration.
pub const SAME_POINT_RTOL: f64 = 1e-9;

/// One point of the curve.
#[derive(Debug, Clone, PartialEq)]
pub struct CurvePoint {
    /// The scale factor s of the tally's volume fraction (NaN for a point
    /// of several runs).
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
    /// Kish effective sample size (Σ w)² / Σ w² (summed over the runs).
    pub ess: f64,
    /// The runs (indices into [`Curve::runs`]) this point mixes, with
    /// their weights αₖ (summing to 1).
    pub mix: Vec<(usize, f64)>,
}

/// One reweighted run of a curve.
#[derive(Debug, Clone)]
pub struct CurveRun {
    /// Its traced volume fraction c₀.
    pub base_volume_fraction: f64,
    /// Photons launched in it.
    pub photons: u64,
    /// Its scale factors.
    pub scales: Vec<f64>,
    /// Per factor j: [top (n) | center (n) | buckets (7)], exact totals / N.
    mean: Vec<f64>,
    /// Per group of batches, the same layout (sums).
    groups: Groups,
    /// Kish ESS per factor.
    ess: Vec<f64>,
}

/// The curve of one or more reweighted tallies, and what its optimum needs.
#[derive(Debug, Clone)]
pub struct Curve {
    /// The traced volume fraction c₀ of the first run.
    pub base_volume_fraction: f64,
    /// Photons launched in all runs.
    pub photons: u64,
    /// The points in increasing volume fraction.
    pub points: Vec<CurvePoint>,
    /// The runs, in the order given.
    pub runs: Vec<CurveRun>,
    /// Per point: (run, factor j, αₖ).
    terms: Vec<Vec<(usize, usize, f64)>>,
    n_bins: usize,
    scale: std::sync::Arc<ColourScale>,
}

/// Values of one point from its mixed entry vector `v` ([top | center | buckets]).
fn values_of(scale: &ColourScale, n: usize, v: &[f64], o: &mut [f64]) {
    let mut c = [0.0; 5];
    let mut t = [0.0; N_TOP];
    scale.center_values(&v[n..2 * n], &mut c);
    scale.top_values(&v[..n], &mut t);
    o[..4].copy_from_slice(&[c[0], c[1], c[2], c[4]]);
    o[4] = t[3];
    o[5] = t[4];
    o[6] = t[7];
    o[7] = t[8];
    o[8] = t[10];
    o[N_VALUES..N_VALUES + N_BUCKETS].copy_from_slice(&v[2 * n..]);
}

fn bad(m: String) -> AnalyzeError {
    AnalyzeError::BadTally(m)
}

/// One run of `tally` (which must have a `REWEIGHT` section and a volume fraction).
fn curve_run(tally: &Tally) -> Result<CurveRun, AnalyzeError> {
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
    // Photons per record: the batches of its block.
    let k = r.block_batches;
    let mut photons_of = vec![0u64; r.records.len()];
    for b in &tally.batches {
        let q = b.batch_index / k;
        match r.records.binary_search_by_key(&q, |x| x.block) {
            Ok(p) => photons_of[p] += b.photons,
            Err(_) => {
                return Err(bad(format!(
                    "its reweighted records have no block for batch {}",
                    b.batch_index
                )))
            }
        }
    }
    if r.n_bins != n || photons_of.contains(&0) {
        return Err(bad("its reweighted records do not match its batches".into()));
    }
    let s = r.scales.len();
    let records: Vec<(u64, &tally::reweight::ReweightRecord)> =
        photons_of.into_iter().zip(&r.records).collect();
    let fx = |v: &[u64], out: &mut Vec<f64>| out.extend(v.iter().map(|&x| reweight_from_fixed(x)));
    let groups = Groups::from_items(
        &records,
        DEFAULT_GROUPS,
        |(p, _)| *p,
        |(_, rec), out| {
            for j in 0..s {
                fx(&rec.top_spectrum[j * n..(j + 1) * n], out);
                fx(&rec.center_spectrum[j * n..(j + 1) * n], out);
                fx(&rec.buckets[j * N_BUCKETS..(j + 1) * N_BUCKETS], out);
            }
        },
    );
    // The estimate from the exact (fixed-point) totals.
    let np = photons as f64;
    let f = |v: &[u64]| {
        v.iter()
            .map(|&x| reweight_from_fixed(x) / np)
            .collect::<Vec<_>>()
    };
    let mut mean = Vec::with_capacity(s * (2 * n + N_BUCKETS));
    let mut ess = Vec::with_capacity(s);
    for j in 0..s {
        mean.extend(f(&r.face_spectra[j * 3 * n..j * 3 * n + n]));
        mean.extend(f(&r.center_spectrum[j * n..(j + 1) * n]));
        mean.extend(f(&r.buckets[j * N_BUCKETS..(j + 1) * N_BUCKETS]));
        let sum_w: f64 = r.buckets[j * N_BUCKETS..(j + 1) * N_BUCKETS]
            .iter()
            .map(|&x| reweight_from_fixed(x))
            .sum();
        let sum_w2 = reweight_from_fixed(r.sum_w2[j]);
        ess.push(if sum_w2 > 0.0 {
            sum_w * sum_w / sum_w2
        } else {
            0.0
        });
    }
    Ok(CurveRun {
        base_volume_fraction: c0,
        photons,
        scales: r.scales.clone(),
        mean,
        groups,
        ess,
    })
}

/// The curve of `tally` (which must have a `REWEIGHT` section and a volume
/// fraction).
pub fn curve(tally: &Tally) -> Result<Curve, AnalyzeError> {
    combined_curve(&[tally])
}

/// Why the tallies `a` and `b` cannot share a curve (None when they can):
/// one scene traced at different volume fractions.
fn incompatible(a: &Tally, b: &Tally) -> Option<&'static str> {
    let (x, y) = (&a.header, &b.header);
    if x.scene_name != y.scene_name {
        Some("scene name")
    } else if x.mode != y.mode {
        Some("transport mode")
    } else if x.grid_nm != y.grid_nm {
        Some("wavelength grid")
    } else if x.layout != y.layout {
        Some("tally layout (bins, faces, image, central zone)")
    } else if x.power_in_w != y.power_in_w || x.source_photon_pdf != y.source_photon_pdf {
        Some("source")
    } else {
        None
    }
}

/// One curve from reweighted runs of one scene at several volume fractions
/// (module docs, "Combining runs"). With one tally it is that tally's curve.
pub fn combined_curve(tallies: &[&Tally]) -> Result<Curve, AnalyzeError> {
    let first = *tallies
        .first()
        .ok_or_else(|| bad("no tallies to make a curve of".into()))?;
    for (i, t) in tallies.iter().enumerate().skip(1) {
        if let Some(what) = incompatible(first, t) {
            return Err(bad(format!(
                "run {} differs from run 1 in its {what}: the runs of one curve must be one \
                 scene traced at different volume fractions",
                i + 1
            )));
        }
    }
    let runs = tallies
        .iter()
        .enumerate()
        .map(|(i, t)| {
            curve_run(t).map_err(|e| match e {
                AnalyzeError::BadTally(m) if tallies.len() > 1 => {
                    bad(format!("run {}: {m}", i + 1))
                }
                e => e,
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let h = &first.header;
    let n = h.layout.n_bins;
    let grid = WavelengthGrid::from_centers(h.grid_nm.clone()).map_err(|e| bad(e.to_string()))?;
    let scale = std::sync::Arc::new(ColourScale::new(h, &grid)?);
    // Every (c, run, j), grouped into points of equal c.
    let mut all: Vec<(f64, usize, usize)> = runs
        .iter()
        .enumerate()
        .flat_map(|(k, r)| {
            r.scales
                .iter()
                .enumerate()
                .map(move |(j, s)| (s * r.base_volume_fraction, k, j))
        })
        .collect();
    all.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut terms: Vec<Vec<(usize, usize, f64)>> = Vec::new();
    let mut at: Vec<f64> = Vec::new();
    for (c, k, j) in all {
        match at.last() {
            Some(&c1) if (c - c1).abs() <= SAME_POINT_RTOL * c.abs().max(c1.abs()) => {
                terms.last_mut().expect("a point").push((k, j, 0.0))
            }
            _ => {
                at.push(c);
                terms.push(vec![(k, j, 0.0)]);
            }
        }
    }
    for t in &mut terms {
        let total: f64 = t.iter().map(|&(k, j, _)| runs[k].ess[j]).sum();
        let m = t.len() as f64;
        for e in t.iter_mut() {
            e.2 = if total > 0.0 {
                runs[e.0].ess[e.1] / total
            } else {
                1.0 / m
            };
        }
    }
    let mut c = Curve {
        base_volume_fraction: runs[0].base_volume_fraction,
        photons: runs.iter().map(|r| r.photons).sum(),
        points: Vec::new(),
        runs,
        terms,
        n_bins: n,
        scale,
    };
    let per = N_VALUES + N_BUCKETS;
    let means: Vec<&[f64]> = c.runs.iter().map(|r| r.mean.as_slice()).collect();
    let vals = c.values(&means);
    let errs = c.summed_over_runs(|g, k| {
        g.delta_stderrs(c.terms.len() * per, |x, out| {
            let mut ms = means.clone();
            ms[k] = x;
            out.copy_from_slice(&c.values(&ms));
        })
    });
    c.points = c
        .terms
        .iter()
        .enumerate()
        .map(|(p, t)| {
            let v = &vals[p * per..(p + 1) * per];
            let e = &errs[p * per..(p + 1) * per];
            let (k0, j0, _) = t[0];
            CurvePoint {
                scale: if t.len() == 1 {
                    c.runs[k0].scales[j0]
                } else {
                    f64::NAN
                },
                volume_fraction: if t.len() == 1 {
                    c.runs[k0].scales[j0] * c.runs[k0].base_volume_fraction
                } else {
                    at[p]
                },
                values: v[..N_VALUES].try_into().expect("N_VALUES"),
                stderrs: e[..N_VALUES].try_into().expect("N_VALUES"),
                buckets: v[N_VALUES..].try_into().expect("N_BUCKETS"),
                buckets_stderr: e[N_VALUES..].try_into().expect("N_BUCKETS"),
                ess: t.iter().map(|&(k, j, _)| c.runs[k].ess[j]).sum(),
                mix: t.iter().map(|&(k, _, a)| (k, a)).collect(),
            }
        })
        .collect();
    Ok(c)
}

/// d of linear-sRGB channels (the objective of the optimum).
pub fn d_of_rgb(v: &[f64]) -> f64 {
    crate::cie::deviation_from_white([v[0], v[1], v[2]])
}

impl Curve {
    /// Values and buckets of every point (N_VALUES + 7 each) from the runs' entry means.
    fn values(&self, means: &[&[f64]]) -> Vec<f64> {
        let n = self.n_bins;
        let stride = 2 * n + N_BUCKETS;
        let per = N_VALUES + N_BUCKETS;
        let mut out = vec![0.0; self.terms.len() * per];
        let mut v = vec![0.0; stride];
        for (p, t) in self.terms.iter().enumerate() {
            v.fill(0.0);
            for &(k, j, a) in t {
                for (x, y) in v.iter_mut().zip(&means[k][j * stride..(j + 1) * stride]) {
                    *x += a * y;
                }
            }
            values_of(&self.scale, n, &v, &mut out[p * per..(p + 1) * per]);
        }
        out
    }

    /// √(Σₖ σₖ²) of the standard errors σₖ = `f(groups of run k, k)` of each run.
    fn summed_over_runs(&self, f: impl Fn(&Groups, usize) -> Vec<f64>) -> Vec<f64> {
        let mut acc: Vec<f64> = Vec::new();
        for (k, r) in self.runs.iter().enumerate() {
            let e = f(&r.groups, k);
            if acc.is_empty() {
                acc = vec![0.0; e.len()];
            }
            for (a, x) in acc.iter_mut().zip(e) {
                *a += x * x;
            }
        }
        acc.into_iter().map(f64::sqrt).collect()
    }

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
    /// groups (summed over the runs). The fit's bootstrap is not run
    /// (`bootstrap_samples` 0).
    pub fn optimum(&self) -> Result<Optimum, AnalyzeError> {
        let vals: Vec<f64> = self
            .points
            .iter()
            .flat_map(|p| p.values.iter().chain(&p.buckets).copied())
            .collect();
        let mut o = Self::optimum_of(&self.samples_of(&vals))?;
        let means: Vec<&[f64]> = self.runs.iter().map(|r| r.mean.as_slice()).collect();
        let jk = self.summed_over_runs(|g, k| {
            g.jackknife_stderrs(2, |m, out| {
                let mut ms = means.clone();
                ms[k] = m;
                match Self::optimum_of(&self.samples_of(&self.values(&ms))) {
                    Ok(q) => {
                        out[0] = q.x_opt;
                        out[1] = q.y_opt;
                    }
                    Err(_) => out[..2].fill(f64::NAN),
                }
            })
        });
        o.x_opt_stderr = jk[0];
        o.y_opt_stderr = jk[1];
        o.x_opt_bootstrap_sd = f64::NAN;
        o.x_opt_p16 = f64::NAN;
        o.x_opt_p84 = f64::NAN;
        Ok(o)
    }
}
