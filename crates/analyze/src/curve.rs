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
use tally::reweight::{reweight_from_fixed, Reweight, ReweightParts};
use tally::{Tally, N_BUCKETS};

use crate::farfield::Q;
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
    /// their weights αₖ (summing to 1; all 1 for the parts of a mixture).
    pub mix: Vec<(usize, f64)>,
    /// The values the scene's extra parts give ([`Curve::extra_names`]):
    /// `absorbed.reflector` with a reflector cup, then, with a far-field,
    /// [`crate::farfield::RING_VALUES`] per θ ring and the largest Δu′v′
    /// and Duv spread over the included rings.
    pub extra: Vec<f64>,
    /// Standard errors of `extra`.
    pub extra_stderr: Vec<f64>,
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
    /// Σ w and Σ w² per factor (over all its photons and buckets).
    sum_w: Vec<f64>,
    sum_w2: Vec<f64>,
    /// When the run is one anchor of a per-photon mixture: the anchors'
    /// volume fractions cₖ, their photon shares and this run's index.
    pub anchors: Option<RunAnchors>,
    /// What its reweighted tallies keep beyond buckets and spectra.
    parts: ReweightParts,
    /// The far-field's azimuth bins (for its rings' solid angles), 1 without.
    phi_bins: usize,
}

/// The anchors of a run that is one of a per-photon mixture ([`tally::reweight::Mixture`]).
#[derive(Debug, Clone, PartialEq)]
pub struct RunAnchors {
    /// The anchors' volume fractions cₖ = aₖ c₀, increasing.
    pub volume_fractions: Vec<f64>,
    /// Their photon shares πₖ.
    pub shares: Vec<f64>,
    /// This run's anchor.
    pub own: usize,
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
    /// The reflector's bucket in the runs' entries.
    reflector: bool,
    /// The far-field's θ bins and the rings' solid angles (sr), when the runs have them.
    rings: Option<(usize, Vec<f64>)>,
    /// Per point, which rings count for its colour over angle (from its
    /// own estimate, held fixed for the errors).
    included: Vec<Vec<bool>>,
}

/// Values of one point from its mixed entry vector `v` ([top | center | buckets]).
fn values_of(scale: &ColourScale, n: usize, v: &[f64], o: &mut [f64]) {
    let v = &v[..2 * n + N_BUCKETS];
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
    let e = r.parts.extra_per_factor();
    let phi_bins = match (&r.parts.rings, &tally.sections.farfield) {
        (None, _) => 1,
        (Some(rings), Some(ff))
            if rings.theta_bins == ff.theta_bins
                && rings.weights == ff.weights
                && rings.weights.len() == crate::farfield::PROJECTIONS.len() =>
        {
            ff.phi_bins
        }
        (Some(_), _) => {
            return Err(bad(
                "its reweighted far-field rings do not match its far-field section".into(),
            ))
        }
    };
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
                fx(&rec.extra[j * e..(j + 1) * e], out);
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
    let mut mean = Vec::with_capacity(s * (2 * n + N_BUCKETS + e));
    let mut ess = Vec::with_capacity(s);
    let (mut sums_w, mut sums_w2) = (Vec::with_capacity(s), Vec::with_capacity(s));
    for j in 0..s {
        mean.extend(f(&r.face_spectra[j * 3 * n..j * 3 * n + n]));
        mean.extend(f(&r.center_spectrum[j * n..(j + 1) * n]));
        mean.extend(f(&r.buckets[j * N_BUCKETS..(j + 1) * N_BUCKETS]));
        mean.extend(f(&r.extra[j * e..(j + 1) * e]));
        // Every photon ends in one bucket: the seven, or the reflector's.
        let sum_w: f64 = r.buckets[j * N_BUCKETS..(j + 1) * N_BUCKETS]
            .iter()
            .chain(r.parts.reflector.then(|| &r.extra[j * e]))
            .map(|&x| reweight_from_fixed(x))
            .sum();
        let sum_w2 = reweight_from_fixed(r.sum_w2[j]);
        sums_w.push(sum_w);
        sums_w2.push(sum_w2);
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
        sum_w: sums_w,
        sum_w2: sums_w2,
        anchors: r.parts.mixture.as_ref().map(|m| RunAnchors {
            volume_fractions: m.anchors.iter().map(|a| a * c0).collect(),
            shares: m.shares.clone(),
            own: m.own(),
        }),
        parts: r.parts.clone(),
        phi_bins,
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
    let mixture = check_mixture(&runs)?;
    if let Some(i) = runs.iter().position(|r| {
        r.parts.reflector != runs[0].parts.reflector
            || r.parts.rings != runs[0].parts.rings
            || r.phi_bins != runs[0].phi_bins
    }) {
        return Err(bad(format!(
            "run {} and run 1 differ in what their reweighted tallies keep (the reflector's \
             bucket, the far-field rings): trace the runs of one curve with one scene and one stokes",
            i + 1
        )));
    }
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
    if mixture {
        check_mixture_points(&runs, &terms, &at)?;
    }
    for t in &mut terms {
        if mixture {
            // Every run holds its part of the point: the parts add up.
            t.iter_mut().for_each(|e| e.2 = 1.0);
            continue;
        }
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
    let rings = runs[0].parts.rings.as_ref().map(|r| {
        (
            r.theta_bins,
            crate::farfield::ring_solid_angles(r.theta_bins, runs[0].phi_bins),
        )
    });
    let mut c = Curve {
        base_volume_fraction: runs[0].base_volume_fraction,
        photons: runs.iter().map(|r| r.photons).sum(),
        points: Vec::new(),
        reflector: runs[0].parts.reflector,
        rings,
        runs,
        terms,
        n_bins: n,
        scale,
        included: Vec::new(),
    };
    let per = c.per();
    let means: Vec<&[f64]> = c.runs.iter().map(|r| r.mean.as_slice()).collect();
    if let Some((t, omega)) = &c.rings {
        c.included = (0..c.terms.len())
            .map(|p| crate::farfield::rings_included(&c.ring_sums(&c.mixed(&means, p), *t), omega))
            .collect();
    }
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
                buckets: v[N_VALUES..N_VALUES + N_BUCKETS]
                    .try_into()
                    .expect("N_BUCKETS"),
                buckets_stderr: e[N_VALUES..N_VALUES + N_BUCKETS]
                    .try_into()
                    .expect("N_BUCKETS"),
                ess: if mixture {
                    mixture_ess(&c.runs, t)
                } else {
                    t.iter().map(|&(k, j, _)| c.runs[k].ess[j]).sum()
                },
                mix: t.iter().map(|&(k, _, a)| (k, a)).collect(),
                extra: v[N_VALUES + N_BUCKETS..].to_vec(),
                extra_stderr: e[N_VALUES + N_BUCKETS..].to_vec(),
            }
        })
        .collect();
    Ok(c)
}

/// Whether the runs are the anchors of one per-photon mixture (true), or
/// each alone (false); refused when they are neither: some anchors of a
/// mixture and some not, anchors that differ, an anchor without its run
/// or with two.
fn check_mixture(runs: &[CurveRun]) -> Result<bool, AnalyzeError> {
    let Some(first) = runs.iter().position(|r| r.anchors.is_some()) else {
        return Ok(false);
    };
    let a0 = runs[first].anchors.as_ref().expect("some");
    let list = |a: &RunAnchors| {
        a.volume_fractions
            .iter()
            .map(|c| format!("{:.6}", c).trim_end_matches('0').to_string())
            .collect::<Vec<_>>()
            .join(",")
    };
    let same = |x: f64, y: f64| (x - y).abs() <= SAME_POINT_RTOL * x.abs().max(y.abs());
    let mut run_of = vec![None; a0.volume_fractions.len()];
    for (i, r) in runs.iter().enumerate() {
        let Some(a) = &r.anchors else {
            return Err(bad(format!(
                "run {} is one anchor of a curve combined per photon (--reweight-anchors {}) and \
                 run {} is not: combine the anchors' runs of one mixture, or runs without \
                 --reweight-anchors, not both",
                first + 1,
                list(a0),
                i + 1
            )));
        };
        if a.volume_fractions.len() != a0.volume_fractions.len()
            || !a
                .volume_fractions
                .iter()
                .zip(&a0.volume_fractions)
                .all(|(x, y)| same(*x, *y))
            || !a.shares.iter().zip(&a0.shares).all(|(x, y)| same(*x, *y))
        {
            return Err(bad(format!(
                "run {} was traced with --reweight-anchors {} and run {} with {}: the runs \
                 of one curve must share their anchors",
                first + 1,
                list(a0),
                i + 1,
                list(a)
            )));
        }
        if let Some(j) = run_of[a.own] {
            return Err(bad(format!(
                "runs {} and {} both trace the anchor {}: give one run per anchor (a longer \
                 run, or shards merged with `stokes merge`, for more photons)",
                j + 1,
                i + 1,
                a0.volume_fractions[a.own]
            )));
        }
        run_of[a.own] = Some(i);
    }
    if let Some(k) = run_of.iter().position(Option::is_none) {
        return Err(bad(format!(
            "the anchor {} (of --reweight-anchors {}) has no run: every anchor's run holds \
             a part of every point, so the curve needs all {} (trace it with --concentration {} \
             and the same --reweight-anchors)",
            a0.volume_fractions[k],
            list(a0),
            a0.volume_fractions.len(),
            a0.volume_fractions[k]
        )));
    }
    Ok(true)
}

/// With a mixture every point must be in every run (each run holds a part of it).
fn check_mixture_points(
    runs: &[CurveRun],
    terms: &[Vec<(usize, usize, f64)>],
    at: &[f64],
) -> Result<(), AnalyzeError> {
    for (t, c) in terms.iter().zip(at) {
        let mut seen = vec![0usize; runs.len()];
        t.iter().for_each(|&(k, _, _)| seen[k] += 1);
        if let Some(k) = seen.iter().position(|&m| m != 1) {
            return Err(bad(format!(
                "the point {:.4} % is {} of run {} (at {}): the anchors' runs of one mixture \
                 must reweight to the same volume fractions (give run k --reweight \
                 A/cₖ..B/cₖ:N for the curve A … B, with factors written to 16 digits)",
                100.0 * c,
                if seen[k] == 0 {
                    "not a point"
                } else {
                    "twice a point"
                },
                k + 1,
                runs[k].base_volume_fraction
            )));
        }
    }
    Ok(())
}

/// Kish ESS of a mixture's point (the sum of its runs' parts, each run's
/// photons weighted 1/Nₖ): (Σₖ Σw/Nₖ)² / Σₖ Σw²/Nₖ².
fn mixture_ess(runs: &[CurveRun], t: &[(usize, usize, f64)]) -> f64 {
    let (mut s1, mut s2) = (0.0, 0.0);
    for &(k, j, _) in t {
        let n = runs[k].photons as f64;
        s1 += runs[k].sum_w[j] / n;
        s2 += runs[k].sum_w2[j] / (n * n);
    }
    if s2 > 0.0 {
        s1 * s1 / s2
    } else {
        0.0
    }
}

/// d of linear-sRGB channels (the objective of the optimum).
pub fn d_of_rgb(v: &[f64]) -> f64 {
    crate::cie::deviation_from_white([v[0], v[1], v[2]])
}

impl Curve {
    /// The names of [`CurvePoint::extra`] (curve.csv's columns for the
    /// reflector's bucket and the angle summary; the rings go to
    /// curve_angle.csv): `bucket.absorbed.reflector`, then per θ ring t
    /// `ring<t>.<value>`, then `angle.delta_uv_max`, `angle.duv_max`.
    pub fn extra_names(&self) -> Vec<String> {
        let mut v = Vec::new();
        if self.reflector {
            v.push("bucket.absorbed.reflector".to_string());
        }
        if let Some((t, _)) = &self.rings {
            for it in 0..*t {
                for name in crate::farfield::RING_VALUES {
                    v.push(format!("ring{it}.{name}"));
                }
            }
            v.push("angle.delta_uv_max".into());
            v.push("angle.duv_max".into());
        }
        v
    }

    /// Index in [`CurvePoint::extra`] of the first ring's first value
    /// (after the reflector's bucket, when there is one).
    pub fn ring_extra_offset(&self) -> usize {
        usize::from(self.reflector)
    }

    /// The far-field's θ bins of [`CurvePoint::extra`]'s rings, if any.
    pub fn ring_count(&self) -> Option<usize> {
        self.rings.as_ref().map(|r| r.0)
    }

    /// Whether θ ring `it` counts in point `p`'s colour over angle.
    pub fn ring_included(&self, p: usize, it: usize) -> bool {
        self.included
            .get(p)
            .and_then(|v| v.get(it))
            .copied()
            .unwrap_or(false)
    }

    /// Values per point: N_VALUES, the 7 buckets, then the extras.
    fn per(&self) -> usize {
        N_VALUES
            + N_BUCKETS
            + usize::from(self.reflector)
            + self.rings.as_ref().map_or(0, |(t, _)| t * 7 + 2)
    }

    /// The runs' entries of point `p` mixed with its α ([top | center | buckets | extra]).
    fn mixed(&self, means: &[&[f64]], p: usize) -> Vec<f64> {
        let stride = means[0].len() / self.runs[0].scales.len();
        let mut v = vec![0.0; stride];
        for &(k, j, a) in &self.terms[p] {
            for (x, y) in v.iter_mut().zip(&means[k][j * stride..(j + 1) * stride]) {
                *x += a * y;
            }
        }
        v
    }

    /// The rings' projection sums in a mixed entry vector.
    fn ring_sums(&self, v: &[f64], t: usize) -> Vec<[f64; Q]> {
        let o = 2 * self.n_bins + N_BUCKETS + self.ring_extra_offset();
        (0..t)
            .map(|it| {
                v[o + it * Q..o + (it + 1) * Q]
                    .try_into()
                    .expect("the far-field's projections")
            })
            .collect()
    }

    /// Values, buckets and extras of every point ([`Self::per`] each) from the runs' entry means.
    fn values(&self, means: &[&[f64]]) -> Vec<f64> {
        let n = self.n_bins;
        let per = self.per();
        let mut out = vec![0.0; self.terms.len() * per];
        for p in 0..self.terms.len() {
            let v = self.mixed(means, p);
            let o = &mut out[p * per..(p + 1) * per];
            values_of(&self.scale, n, &v, o);
            let mut k = N_VALUES + N_BUCKETS;
            if self.reflector {
                o[k] = v[2 * n + N_BUCKETS];
                k += 1;
            }
            if let Some((t, omega)) = &self.rings {
                let r = self.ring_sums(&v, *t);
                crate::farfield::ring_values(
                    &r,
                    omega,
                    &self.included[p],
                    &mut o[k..k + t * 7 + 2],
                );
            }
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
        let per = self.per();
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
            .flat_map(|p| p.values.iter().chain(&p.buckets).chain(&p.extra).copied())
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
