//! The reweighted tallies of a curve (docs/physics.md
//! "Reweighting"): one trace at volume fraction c₀ estimates every
//! c = s·c₀ of a grid of scale factors s at once. A photon whose path had
//! n_p events of the scaled particle component (scatterings and
//! absorptions) and particle optical depth τ_p carries, for each s, the
//! weight w(s) = s^{n_p} · exp(−(s − 1) · τ_p) (the likelihood ratio of its
//! path), and each s gets the weighted buckets, face spectra and
//! central-zone spectrum, and, when the scene has them, the reflector's
//! bucket `absorbed.reflector` and the far-field's θ rings (its
//! projections, summed over φ) ([`ReweightParts`]); not the image.
//!
//! One run can also be one of K anchor runs of a curve combined per photon
//! by the balance heuristic of multiple importance sampling ([`Mixture`],
//! `--reweight-anchors`): a photon of the run at c₀ then carries
//! w(s) = p_{s c₀}(path) / Σₖ (πₖ/π₀) p_{aₖ c₀}(path) instead, with the
//! path densities relative to this run's
//! p_{a c₀}/p_{c₀} = a^{n_p} exp(−(a − 1) τ_p), aₖ = cₖ/c₀ the anchors'
//! factors and πₖ their shares of the photons. This run's own term is 1,
//! so w(s) never exceeds the plain weight; the run's tallies are then its
//! part of the combined estimate, and the curve is the sum of all the
//! anchors' parts (each divided by its own photon count), unbiased
//! whatever the runs' actual photon counts as long as every anchor's run
//! is in the sum.
//!
//! # Section `REWEIGHT`, payload (u64 words), version 2 or 3
//!
//! | words | content |
//! |---|---|
//! | 1 | [`VERSION_2`], or [`VERSION_3`] with any of [`ReweightParts`] (a version-1 payload starts with S ≤ [`MAX_SCALES`] instead) |
//! | 1 | S, the number of scale factors (1 … [`MAX_SCALES`]) |
//! | 1 | n, bins (must be the layout's) |
//! | S | the scale factors s_j (f64 bits, finite, ≥ 0, increasing) |
//! | version 3 only: 1 + 2 M | M, the anchors (0 = none, else 2 … [`MAX_ANCHORS`]); their factors aₖ = cₖ/c₀ (f64 bits, > 0, increasing, one of them exactly 1); their photon shares πₖ (f64 bits, > 0, summing to 1 within 1e-12) |
//! | version 3 only: 1 | F, 1 with the reflector's bucket, else 0 |
//! | version 3 only: 2 + Q n | T, the far-field's θ bins (0 = no rings); Q, its projections (0 when T = 0); the Q weight vectors over the bins (f64 bits, q-major) |
//! | 7 S | totals: weighted bucket counts, entry `j · 7 + b`, fixed point |
//! | 3 n S | totals: face spectra, entry `(j · 3 + f) · n + k`, fixed point |
//! | n S | totals: central-zone spectrum, entry `j · n + k`, fixed point |
//! | S | totals: Σ w², entry j, fixed point |
//! | E S | version 3 only: totals of the extra entries, `j · E + e`, fixed point: E = F + T Q, e = 0 the reflector's bucket (when F = 1), then the rings' projections `F + t · Q + q` (Σ w · w_q[bin] of the escapes whose final direction is in θ bin t) |
//! | 1 | K, batches per record (a power of two) |
//! | 1 | R, the number of records (≤ [`MAX_RECORDS`]) |
//! | R × (1 + S (7 + 2n + 1 + E)) | per record, in increasing block order: its block q (it sums the batches b with ⌊b / K⌋ = q), then, fixed point, its buckets (7 S), top-face spectrum (n S), central-zone spectrum (n S), Σ w² (S) and extra entries (E S, version 3), laid out as the totals |
//!
//! Fixed point here has scale 2^[`REWEIGHT_FIXED_BITS`] (not the tally's
//! 2^32): a weight can exceed 1 (far from s = 1 by orders of magnitude), so
//! the totals need more headroom; 2^−24 ≈ 6e−8 photon is the resolution,
//! far below one batch's statistical noise.
//!
//! The records are what the batch-means standard errors need, and no more:
//! the top-face and central-zone spectra and the buckets (not the side and
//! bottom spectra, which only the totals keep), summed over blocks of K
//! consecutive batches, K the smallest power of two with every batch index
//! below [`MAX_RECORDS`] · K. Analysis pools batches into at most 32 groups
//! anyway ([`MAX_RECORDS`] = 64 blocks are 33 … 64 of them once K > 1), so
//! nothing it uses is lost, and a record is S (2n + 8) words whatever the
//! photon count: at most 64 of them, 3.6 MB for 41 factors at 81 bins (a
//! per-batch record was 56 KB, 11 MB for a 200-batch tally). K depends only
//! on the largest batch index and the records are exact integer sums, so
//! shards merge into the bytes of one run in any order, and a continued
//! run coarsens its blocks as it grows.
//!
//! A section without any of [`ReweightParts`] is written as version 2 (its
//! bytes are those of a tally written before version 3 existed).
//!
//! In numpy (`w` the payload as `np.frombuffer(…, '<u8')`, version 3,
//! after the header words): the extra totals of factor j are
//! `w[o : o + E*S].reshape(S, E)[j] / 2**24`, the ring projections of θ bin
//! t `…[F + t*Q : F + (t+1)*Q]` (photons, W, X, Y, Z per launched photon ×
//! N, as the far-field's records).
//!
//! Version 1 (records per batch, f64 bits, no K and R words: a batch
//! count B, then per batch its index and the values) is still read, as
//! K = 1 records converted to fixed point and then coarsened; it is
//! written as version 2.

use crate::batch::{Bucket, ExitFace, N_BUCKETS};
use crate::error::TallyFileError;
use crate::section::{TallySection, Words};
use crate::total::{TallyError, TallyHeader};

/// Bits after the binary point of the section's fixed-point totals.
pub const REWEIGHT_FIXED_BITS: i32 = 24;
/// The most scale factors one tally can hold.
pub const MAX_SCALES: usize = 1001;

const SCALE: f64 = (1u64 << REWEIGHT_FIXED_BITS) as f64;
/// Largest value one batch entry may hold (the totals then have room for
/// a million such batches).
const MAX_BATCH_VALUE: f64 = 1.0e6 * 1.0e4;

fn to_fixed(x: f64) -> u64 {
    (x * SCALE).round() as u64
}

/// Value of a fixed-point total of this section.
pub fn reweight_from_fixed(v: u64) -> f64 {
    v as f64 / SCALE
}

/// The first payload word of a version-2 section (larger than any S).
pub const VERSION_2: u64 = 0x5257_0002;
/// The first payload word of a version-3 section (a version 2 with a [`Mixture`]).
pub const VERSION_3: u64 = 0x5257_0003;
/// The most anchor runs of one [`Mixture`].
pub const MAX_ANCHORS: usize = 64;
/// Relative tolerance within which a run's volume fraction is an anchor's.
pub const SAME_ANCHOR_RTOL: f64 = 1e-9;

/// The anchor runs of a curve combined per photon by the balance heuristic
/// (module docs): every run of the curve traces one anchor and tallies its
/// part of every point.
#[derive(Debug, Clone, PartialEq)]
pub struct Mixture {
    /// The anchors' volume fractions as factors aₖ = cₖ/c₀ of this run's
    /// c₀: > 0, strictly increasing, one of them exactly 1 (this run).
    pub anchors: Vec<f64>,
    /// Their shares πₖ of the photons of all the runs: > 0, summing to 1.
    pub shares: Vec<f64>,
}

impl Mixture {
    /// A checked mixture.
    pub fn new(anchors: Vec<f64>, shares: Vec<f64>) -> Result<Self, String> {
        let m = Self { anchors, shares };
        m.check()?;
        Ok(m)
    }

    /// Why the mixture is not usable.
    pub fn check(&self) -> Result<(), String> {
        let (a, p) = (&self.anchors, &self.shares);
        if a.len() < 2 || a.len() > MAX_ANCHORS || p.len() != a.len() {
            return Err(format!(
                "{} anchors with {} shares (2 … {MAX_ANCHORS} anchors, one share each)",
                a.len(),
                p.len()
            ));
        }
        if a.iter().any(|x| !(x.is_finite() && *x > 0.0)) {
            return Err("an anchor's volume fraction is not a finite number > 0".into());
        }
        if a.windows(2).any(|w| w[1] <= w[0]) {
            return Err("the anchors are not strictly increasing".into());
        }
        if !a.contains(&1.0) {
            return Err("the run's own volume fraction is not one of the anchors".into());
        }
        if p.iter().any(|x| !(x.is_finite() && *x > 0.0))
            || (p.iter().sum::<f64>() - 1.0).abs() > 1e-12
        {
            return Err("the anchors' photon shares are not > 0 with sum 1".into());
        }
        Ok(())
    }

    /// This run's index among the anchors (its factor is 1).
    pub fn own(&self) -> usize {
        self.anchors
            .iter()
            .position(|&a| a == 1.0)
            .expect("checked: one anchor is 1")
    }
}

/// Why anchor volume fractions (`--reweight-anchors`, `run.reweight_anchors`) are not usable.
pub fn check_anchor_fractions(a: &[f64]) -> Result<(), String> {
    let fix = "give two or more volume fractions > 0 in increasing order, e.g. \
               0.01,0.05,0.11,0.19";
    if a.len() < 2 || a.len() > MAX_ANCHORS {
        return Err(format!("{} anchors (2 … {}): {fix}", a.len(), MAX_ANCHORS));
    }
    if a.iter().any(|c| !(c.is_finite() && *c > 0.0 && *c < 1.0)) {
        return Err(format!(
            "an anchor is not a volume fraction in (0, 1): {fix}"
        ));
    }
    if a.windows(2)
        .any(|w| w[1] <= w[0] * (1.0 + SAME_ANCHOR_RTOL))
    {
        return Err(format!("the anchors are not strictly increasing: {fix}"));
    }
    Ok(())
}

/// The far-field's θ rings as the reweighted tallies keep them: per factor
/// and θ bin, the projections of the far-field section (summed over φ).
#[derive(Debug, Clone, PartialEq)]
pub struct RingProjections {
    /// T, θ bins over [0°, 180°] (the far-field's), 1 … [`crate::MAX_FARFIELD_BINS`].
    pub theta_bins: usize,
    /// The Q projection weight vectors over the grid bins (the far-field's).
    pub weights: Vec<Vec<f64>>,
}

/// What a reweighted tally keeps beyond its buckets and spectra.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ReweightParts {
    /// The anchor runs when this run is one of a per-photon mixture
    /// (`--reweight-anchors`).
    pub mixture: Option<Mixture>,
    /// The bucket `absorbed.reflector` per factor (a scene with a reflector cup).
    pub reflector: bool,
    /// The far-field's θ rings per factor (a scene with a far-field).
    pub rings: Option<RingProjections>,
}

impl ReweightParts {
    /// E, the extra entries per factor: the reflector's bucket, then T · Q ring projections.
    pub fn extra_per_factor(&self) -> usize {
        usize::from(self.reflector)
            + self
                .rings
                .as_ref()
                .map_or(0, |r| r.theta_bins * r.weights.len())
    }

    /// Index of the first ring projection among the extra entries.
    pub fn rings_offset(&self) -> usize {
        usize::from(self.reflector)
    }

    fn is_plain(&self) -> bool {
        self.mixture.is_none() && !self.reflector && self.rings.is_none()
    }

    /// Why the parts are not usable on a grid of `n_bins` bins.
    pub fn check(&self, n_bins: usize) -> Result<(), String> {
        if let Some(m) = &self.mixture {
            m.check()?;
        }
        if let Some(r) = &self.rings {
            if r.theta_bins == 0
                || r.theta_bins > crate::MAX_FARFIELD_BINS
                || r.weights.is_empty()
                || r.weights.len() > 16
                || r.weights
                    .iter()
                    .any(|w| w.len() != n_bins || w.iter().any(|x| !(x.is_finite() && *x >= 0.0)))
            {
                return Err(format!(
                    "{} θ bins with {} projections (1 … {} bins, 1 … 16 projections of {n_bins} finite weights ≥ 0)",
                    r.theta_bins,
                    r.weights.len(),
                    crate::MAX_FARFIELD_BINS
                ));
            }
        }
        Ok(())
    }
}

/// What a batch needs of a [`Mixture`] per photon: ln aₖ and ln(πₖ/π₀).
#[derive(Debug, Clone, PartialEq)]
struct MixtureTerms {
    anchors: Vec<f64>,
    ln_anchors: Vec<f64>,
    ln_share_ratios: Vec<f64>,
}

impl MixtureTerms {
    fn new(m: &Mixture) -> Self {
        let own = m.shares[m.own()];
        Self {
            anchors: m.anchors.clone(),
            ln_anchors: m.anchors.iter().map(|a| a.ln()).collect(),
            ln_share_ratios: m.shares.iter().map(|p| (p / own).ln()).collect(),
        }
    }

    /// ln Σₖ (πₖ/π₀) aₖ^{n_p} exp(−(aₖ − 1) τ_p) (≥ 0: this run's term is 1).
    #[inline]
    fn ln_denominator(&self, n_p: u32, tau_p: f64) -> f64 {
        let n = n_p as f64;
        let mut big = f64::NEG_INFINITY;
        let mut terms = [0.0f64; MAX_ANCHORS];
        for (k, t) in terms.iter_mut().enumerate().take(self.anchors.len()) {
            *t = self.ln_share_ratios[k] + n * self.ln_anchors[k] - (self.anchors[k] - 1.0) * tau_p;
            big = big.max(*t);
        }
        let sum: f64 = terms[..self.anchors.len()]
            .iter()
            .map(|t| (t - big).exp())
            .sum();
        big + sum.ln()
    }
}
/// The most records a section keeps (blocks of consecutive batches).
pub const MAX_RECORDS: u64 = 64;

/// One block's record of the reweighted tallies (fixed point, for batch means).
#[derive(Debug, Clone, PartialEq)]
pub struct ReweightRecord {
    /// The block q: the record sums the batches b with ⌊b / K⌋ = q.
    pub block: u64,
    /// `j · 7 + b`.
    pub buckets: Vec<u64>,
    /// `j · n + k`.
    pub top_spectrum: Vec<u64>,
    /// `j · n + k`.
    pub center_spectrum: Vec<u64>,
    /// Σ w², entry j.
    pub sum_w2: Vec<u64>,
    /// The extra entries ([`ReweightParts::extra_per_factor`]), `j · E + e`.
    pub extra: Vec<u64>,
}

impl ReweightRecord {
    fn add(&mut self, o: &Self) -> Result<(), TallyError> {
        add_u64(&mut self.buckets, &o.buckets)?;
        add_u64(&mut self.top_spectrum, &o.top_spectrum)?;
        add_u64(&mut self.center_spectrum, &o.center_spectrum)?;
        add_u64(&mut self.sum_w2, &o.sum_w2)?;
        add_u64(&mut self.extra, &o.extra)
    }
}

/// The `REWEIGHT` section of a tally: the scale factors and, per factor,
/// the weighted totals and the per-block records.
#[derive(Debug, Clone, PartialEq)]
pub struct Reweight {
    /// The scale factors s_j of the volume fraction (c = s·c₀): finite, ≥ 0, increasing, 1 … [`MAX_SCALES`] of them.
    pub scales: Vec<f64>,
    /// The grid's bin count `n` (must be the tally layout's).
    pub n_bins: usize,
    /// Fixed point, `j · 7 + b`.
    pub buckets: Vec<u64>,
    /// Fixed point, `(j · 3 + f) · n + k`.
    pub face_spectra: Vec<u64>,
    /// Fixed point, `j · n + k`.
    pub center_spectrum: Vec<u64>,
    /// Fixed point, Σ w² per j.
    pub sum_w2: Vec<u64>,
    /// K, batches per record: the smallest power of two with every batch
    /// index below [`MAX_RECORDS`] · K.
    pub block_batches: u64,
    /// In increasing block order.
    pub records: Vec<ReweightRecord>,
    /// What it keeps beyond buckets and spectra (version 3 when any).
    pub parts: ReweightParts,
    /// Fixed point, the extra entries `j · E + e` ([`ReweightParts`]).
    pub extra: Vec<u64>,
}

/// The K of a tally whose largest batch index is `max_index`.
fn block_batches_for(max_index: u64) -> u64 {
    let mut k = 1u64;
    while max_index / k >= MAX_RECORDS {
        k *= 2;
    }
    k
}

/// Why a grid of scale factors is not usable.
pub fn check_scales(scales: &[f64]) -> Result<(), String> {
    if scales.is_empty() || scales.len() > MAX_SCALES {
        return Err(format!(
            "{} scale factors (1 … {MAX_SCALES} allowed)",
            scales.len()
        ));
    }
    if scales.iter().any(|s| !(s.is_finite() && *s >= 0.0)) {
        return Err("a scale factor is not a finite number ≥ 0".into());
    }
    if scales.windows(2).any(|w| w[1] <= w[0]) {
        return Err("the scale factors are not strictly increasing".into());
    }
    Ok(())
}

/// The scale factors of `A..B:N` (`--reweight`, `run.reweight`): N
/// equally spaced factors from A to B, both included (N = 1: A = B).
pub fn parse_scale_grid(text: &str) -> Result<Vec<f64>, String> {
    let fix = "write A..B:N, e.g. 0.75..1.25:21 (scale factors of the first particle \
               component's volume fraction, N of them from A to B)";
    let (range, count) = text
        .split_once(':')
        .ok_or_else(|| format!("`{text}` has no `:N`: {fix}"))?;
    let (a, b) = range
        .split_once("..")
        .ok_or_else(|| format!("`{text}` has no `A..B`: {fix}"))?;
    let num = |v: &str| {
        v.trim()
            .parse::<f64>()
            .map_err(|_| format!("`{v}` in `{text}` is not a number: {fix}"))
    };
    let (a, b) = (num(a)?, num(b)?);
    let n: usize = count
        .trim()
        .parse()
        .map_err(|_| format!("`{count}` in `{text}` is not a whole number: {fix}"))?;
    let scales: Vec<f64> = match n {
        0 => Vec::new(),
        1 if a == b => vec![a],
        1 => return Err(format!("`{text}`: one factor needs A = B: {fix}")),
        _ => (0..n)
            .map(|i| a + (b - a) * i as f64 / (n - 1) as f64)
            .collect(),
    };
    check_scales(&scales).map_err(|e| format!("`{text}`: {e}: {fix}"))?;
    Ok(scales)
}

impl Reweight {
    /// An empty section for `scales` (checked by [`check_scales`]) and `n_bins`.
    pub fn new(scales: Vec<f64>, n_bins: usize) -> Self {
        let s = scales.len();
        Self {
            n_bins,
            buckets: vec![0; s * N_BUCKETS],
            face_spectra: vec![0; s * 3 * n_bins],
            center_spectrum: vec![0; s * n_bins],
            sum_w2: vec![0; s],
            block_batches: 1,
            records: Vec::new(),
            scales,
            parts: ReweightParts::default(),
            extra: Vec::new(),
        }
    }

    /// The same empty section keeping `parts` too (checked when the
    /// transport is set up, and when a file is read).
    pub fn with_parts(mut self, parts: ReweightParts) -> Self {
        self.extra = vec![0; self.scales.len() * parts.extra_per_factor()];
        self.parts = parts;
        self
    }

    /// Adds one batch's part, checked (same factors and bins, values
    /// finite, ≥ 0 and within the fixed-point range). The tally has
    /// checked that `index` is new.
    pub fn add_batch(&mut self, index: u64, b: &ReweightBatch) -> Result<(), TallyError> {
        let bad = |what: String| TallyError::BadBatch { batch: index, what };
        if b.scales != self.scales || b.n_bins != self.n_bins || b.parts != self.parts {
            return Err(bad(
                "its reweighting factors, anchors, reflector, far-field rings or bins are not the tally's".into()
            ));
        }
        for (name, v) in [
            ("reweight.buckets", &b.buckets),
            ("reweight.face_spectra", &b.face_spectra),
            ("reweight.center_spectrum", &b.center_spectrum),
            ("reweight.sum_w2", &b.sum_w2),
            ("reweight.extra", &b.extra),
        ] {
            #[allow(clippy::neg_cmp_op_on_partial_ord)]
            if let Some((i, x)) = v
                .iter()
                .enumerate()
                .find(|(_, x)| !(**x >= 0.0 && **x < MAX_BATCH_VALUE))
            {
                return Err(bad(format!(
                    "{name}[{i}] = {x} (must be finite, ≥ 0 and below {MAX_BATCH_VALUE:e}: \
                     a weight this large means a scale factor far outside what the run can reach)"
                )));
            }
        }
        let n = self.n_bins;
        let fixed = |v: &[f64]| v.iter().map(|x| to_fixed(*x)).collect::<Vec<u64>>();
        let top: Vec<f64> = (0..self.scales.len())
            .flat_map(|j| b.face_spectra[j * 3 * n..j * 3 * n + n].iter().copied())
            .collect();
        let rec = ReweightRecord {
            block: index,
            buckets: fixed(&b.buckets),
            top_spectrum: fixed(&top),
            center_spectrum: fixed(&b.center_spectrum),
            sum_w2: fixed(&b.sum_w2),
            extra: fixed(&b.extra),
        };
        // Coarsen the blocks when this index needs a larger K, then add.
        let k = self.block_batches.max(block_batches_for(index));
        let mut records = Vec::with_capacity(self.records.len() + 1);
        add_records(&mut records, k, &self.records, self.block_batches)?;
        add_records(&mut records, k, &[rec], 1)?;
        add_fixed(&mut self.buckets, &b.buckets, index)?;
        add_fixed(&mut self.face_spectra, &b.face_spectra, index)?;
        add_fixed(&mut self.center_spectrum, &b.center_spectrum, index)?;
        add_fixed(&mut self.sum_w2, &b.sum_w2, index)?;
        add_fixed(&mut self.extra, &b.extra, index)?;
        self.records = records;
        self.block_batches = k;
        Ok(())
    }

    fn record_words(&self) -> usize {
        1 + self.scales.len() * (N_BUCKETS + 2 * self.n_bins + 1 + self.parts.extra_per_factor())
    }
}

/// Adds `src`, records of blocks of `k_src` batches, into `dst` (records of
/// blocks of `k` batches, `k` a multiple of `k_src`), keeping block order.
fn add_records(
    dst: &mut Vec<ReweightRecord>,
    k: u64,
    src: &[ReweightRecord],
    k_src: u64,
) -> Result<(), TallyError> {
    for r in src {
        let block = r.block * k_src / k;
        match dst.binary_search_by_key(&block, |x| x.block) {
            Ok(p) => dst[p].add(r)?,
            Err(p) => {
                let mut r = r.clone();
                r.block = block;
                dst.insert(p, r);
            }
        }
    }
    Ok(())
}

fn add_fixed(dst: &mut [u64], src: &[f64], batch: u64) -> Result<(), TallyError> {
    for (d, s) in dst.iter_mut().zip(src) {
        *d = d
            .checked_add(to_fixed(*s))
            .ok_or_else(|| TallyError::BadBatch {
                batch,
                what: "the reweighted totals overflow (weights too large)".into(),
            })?;
    }
    Ok(())
}

fn add_u64(dst: &mut [u64], src: &[u64]) -> Result<(), TallyError> {
    for (d, s) in dst.iter_mut().zip(src) {
        *d = d.checked_add(*s).ok_or_else(|| {
            TallyError::HeaderMismatch("reweighted totals (they overflow when added)".into())
        })?;
    }
    Ok(())
}

fn put_f64s(out: &mut Vec<u64>, v: &[f64]) {
    out.extend(v.iter().map(|x| x.to_bits()));
}

impl TallySection for Reweight {
    const TAG: [u8; 8] = *b"REWEIGHT";

    fn encode(&self, out: &mut Vec<u64>) {
        let v3 = !self.parts.is_plain();
        out.push(if v3 { VERSION_3 } else { VERSION_2 });
        out.push(self.scales.len() as u64);
        out.push(self.n_bins as u64);
        put_f64s(out, &self.scales);
        if v3 {
            match &self.parts.mixture {
                Some(m) => {
                    out.push(m.anchors.len() as u64);
                    put_f64s(out, &m.anchors);
                    put_f64s(out, &m.shares);
                }
                None => out.push(0),
            }
            out.push(u64::from(self.parts.reflector));
            match &self.parts.rings {
                Some(r) => {
                    out.push(r.theta_bins as u64);
                    out.push(r.weights.len() as u64);
                    for w in &r.weights {
                        put_f64s(out, w);
                    }
                }
                None => out.extend_from_slice(&[0, 0]),
            }
        }
        out.extend_from_slice(&self.buckets);
        out.extend_from_slice(&self.face_spectra);
        out.extend_from_slice(&self.center_spectrum);
        out.extend_from_slice(&self.sum_w2);
        out.extend_from_slice(&self.extra);
        out.push(self.block_batches);
        out.push(self.records.len() as u64);
        for r in &self.records {
            out.push(r.block);
            out.extend_from_slice(&r.buckets);
            out.extend_from_slice(&r.top_spectrum);
            out.extend_from_slice(&r.center_spectrum);
            out.extend_from_slice(&r.sum_w2);
            out.extend_from_slice(&r.extra);
        }
    }

    fn decode(w: &mut Words<'_>, header: &TallyHeader) -> Result<Self, TallyFileError> {
        let first = w.u64()?;
        let v3 = first == VERSION_3;
        let v2 = first == VERSION_2 || v3;
        let s = if v2 { w.u64()? } else { first } as usize;
        let n = w.u64()? as usize;
        if n != header.layout.n_bins {
            return Err(w.corrupt(format!("{n} bins, the layout has {}", header.layout.n_bins)));
        }
        if s == 0 || s > MAX_SCALES {
            return Err(w.corrupt(format!("{s} scale factors")));
        }
        let scales = w.f64s(s)?;
        check_scales(&scales).map_err(|e| w.corrupt(e))?;
        let mut parts = ReweightParts::default();
        if v3 {
            let m = w.u64()? as usize;
            if m > MAX_ANCHORS {
                return Err(w.corrupt(format!("{m} anchors")));
            }
            if m > 0 {
                let anchors = w.f64s(m)?;
                let shares = w.f64s(m)?;
                parts.mixture = Some(Mixture::new(anchors, shares).map_err(|e| w.corrupt(e))?);
            }
            parts.reflector = match w.u64()? {
                0 => false,
                1 => true,
                f => return Err(w.corrupt(format!("reflector flag {f} (0 or 1)"))),
            };
            let (t, q) = (w.u64()? as usize, w.u64()? as usize);
            if t > crate::MAX_FARFIELD_BINS || q > 16 || (t == 0) != (q == 0) {
                return Err(w.corrupt(format!("{t} far-field rings with {q} projections")));
            }
            if t > 0 {
                let weights = (0..q).map(|_| w.f64s(n)).collect::<Result<Vec<_>, _>>()?;
                parts.rings = Some(RingProjections {
                    theta_bins: t,
                    weights,
                });
            }
            parts.check(n).map_err(|e| w.corrupt(e))?;
        }
        let e = parts.extra_per_factor();
        let mut r = Reweight::new(scales, n).with_parts(parts);
        r.buckets.copy_from_slice(w.take(s * N_BUCKETS)?);
        r.face_spectra.copy_from_slice(w.take(s * 3 * n)?);
        r.center_spectrum.copy_from_slice(w.take(s * n)?);
        r.sum_w2.copy_from_slice(w.take(s)?);
        r.extra.copy_from_slice(w.take(s * e)?);
        let k = if v2 { w.u64()? } else { 1 };
        if !k.is_power_of_two() {
            return Err(w.corrupt(format!("{k} batches per record (not a power of two)")));
        }
        let b = w.u64()? as usize;
        if b.checked_mul(r.record_words())
            .is_none_or(|x| x > w.remaining())
            || (v2 && b as u64 > MAX_RECORDS)
        {
            return Err(w.corrupt(format!("{b} records do not fit its payload")));
        }
        let mut records: Vec<ReweightRecord> = Vec::with_capacity(b);
        for _ in 0..b {
            let block = w.u64()?;
            if records.last().is_some_and(|l| l.block >= block) {
                return Err(w.corrupt("its records are not in increasing block order"));
            }
            let mut take = |m: usize| -> Result<Vec<u64>, TallyFileError> {
                if v2 {
                    Ok(w.take(m)?.to_vec())
                } else {
                    Ok(w.f64s(m)?.into_iter().map(to_fixed).collect())
                }
            };
            records.push(ReweightRecord {
                block,
                buckets: take(s * N_BUCKETS)?,
                top_spectrum: take(s * n)?,
                center_spectrum: take(s * n)?,
                sum_w2: take(s)?,
                extra: take(s * e)?,
            });
        }
        if v2 && records.last().is_some_and(|l| l.block >= MAX_RECORDS) {
            return Err(w.corrupt(format!(
                "a record of block ≥ {MAX_RECORDS} ({k} batches per record is too few)"
            )));
        }
        if v2 {
            r.records = records;
            r.block_batches = k;
        } else {
            // Version 1: one record per batch (K = 1); coarsen to the K of its largest index.
            let k = records.last().map_or(1, |l| block_batches_for(l.block));
            add_records(&mut r.records, k, &records, 1).map_err(|e| w.corrupt(e.to_string()))?;
            r.block_batches = k;
        }
        Ok(r)
    }

    fn merge(&mut self, other: &Self) -> Result<(), TallyError> {
        if self.scales != other.scales || self.n_bins != other.n_bins {
            return Err(TallyError::HeaderMismatch(
                "reweighting factors (`--reweight`)".into(),
            ));
        }
        if self.parts != other.parts {
            return Err(TallyError::HeaderMismatch(
                "reweighting anchors (`--reweight-anchors`), reflector or far-field rings".into(),
            ));
        }
        let k = self.block_batches.max(other.block_batches);
        let mut records = Vec::new();
        add_records(&mut records, k, &self.records, self.block_batches)?;
        add_records(&mut records, k, &other.records, other.block_batches)?;
        add_u64(&mut self.buckets, &other.buckets)?;
        add_u64(&mut self.face_spectra, &other.face_spectra)?;
        add_u64(&mut self.center_spectrum, &other.center_spectrum)?;
        add_u64(&mut self.sum_w2, &other.sum_w2)?;
        add_u64(&mut self.extra, &other.extra)?;
        self.records = records;
        self.block_batches = k;
        Ok(())
    }
}

/// Where a photon's story ended, as the reweighted tallies need it.
#[derive(Debug, Clone, Copy)]
pub enum PhotonEnd {
    /// Absorbed or truncated.
    Ended(Bucket),
    /// Escaped through `face` (in the central zone or not) in bin `bin`.
    Escaped {
        /// The face it left through.
        face: ExitFace,
        /// Whether it left the top face within the central zone.
        in_center: bool,
        /// Its grid bin.
        bin: usize,
        /// Its final direction's z component (the far-field's θ ring).
        direction_z: f64,
    },
}

/// What one batch accumulates for the reweighted tallies (f64), laid out
/// as [`Reweight`]'s totals.
#[derive(Debug, Clone, PartialEq)]
pub struct ReweightBatch {
    /// The scale factors s_j, as in [`Reweight::scales`].
    pub scales: Vec<f64>,
    /// The grid's bin count `n`.
    pub n_bins: usize,
    /// ln s_j (−∞ for s = 0).
    ln_scales: Vec<f64>,
    /// Weighted bucket counts, `j · 7 + b`.
    pub buckets: Vec<f64>,
    /// Weighted face spectra, `(j · 3 + f) · n + k`.
    pub face_spectra: Vec<f64>,
    /// Weighted central-zone spectrum, `j · n + k`.
    pub center_spectrum: Vec<f64>,
    /// Σ w² per factor j.
    pub sum_w2: Vec<f64>,
    /// The extra entries, `j · E + e` ([`ReweightParts`]).
    pub extra: Vec<f64>,
    /// What the section keeps beyond buckets and spectra.
    pub parts: ReweightParts,
    /// The mixture's per-photon terms, when the run is one of its anchors.
    mixture: Option<MixtureTerms>,
}

impl ReweightBatch {
    /// Empty accumulators for `scales` on a grid of `n_bins` bins, with
    /// `parts` (checked when the transport is set up).
    pub fn new(scales: &[f64], n_bins: usize, parts: &ReweightParts) -> Self {
        let s = scales.len();
        Self {
            mixture: parts.mixture.as_ref().map(MixtureTerms::new),
            extra: vec![0.0; s * parts.extra_per_factor()],
            parts: parts.clone(),
            scales: scales.to_vec(),
            n_bins,
            ln_scales: scales.iter().map(|s| s.ln()).collect(),
            buckets: vec![0.0; s * N_BUCKETS],
            face_spectra: vec![0.0; s * 3 * n_bins],
            center_spectrum: vec![0.0; s * n_bins],
            sum_w2: vec![0.0; s],
        }
    }

    /// Zero everything, keeping the allocations.
    pub fn clear(&mut self) {
        self.buckets.fill(0.0);
        self.face_spectra.fill(0.0);
        self.center_spectrum.fill(0.0);
        self.sum_w2.fill(0.0);
        self.extra.fill(0.0);
    }

    /// The weight w(s) = s^{n_p} · exp(−(s − 1) · τ_p) of a path with
    /// `n_p` particle events and particle optical depth `tau_p` at factor
    /// j, divided by the mixture's Σₖ (πₖ/π₀) aₖ^{n_p} exp(−(aₖ − 1) τ_p)
    /// when the run is one of its anchors (module docs).
    #[inline]
    pub fn weight(&self, j: usize, n_p: u32, tau_p: f64) -> f64 {
        let ln_d = self
            .mixture
            .as_ref()
            .map_or(0.0, |m| m.ln_denominator(n_p, tau_p));
        self.weight_over(j, n_p, tau_p, ln_d)
    }

    #[inline]
    fn weight_over(&self, j: usize, n_p: u32, tau_p: f64, ln_denominator: f64) -> f64 {
        let log_pow = if n_p == 0 {
            0.0
        } else {
            n_p as f64 * self.ln_scales[j]
        };
        (log_pow - (self.scales[j] - 1.0) * tau_p - ln_denominator).exp()
    }

    /// Adds one photon's story with its weight at every factor.
    #[inline]
    pub fn record(&mut self, n_p: u32, tau_p: f64, end: PhotonEnd) {
        let n = self.n_bins;
        let ln_d = self
            .mixture
            .as_ref()
            .map_or(0.0, |m| m.ln_denominator(n_p, tau_p));
        let e = self.extra.len() / self.scales.len();
        // Where the photon's extra entries go: the reflector's bucket, or
        // its θ ring's projections.
        // For an escape with rings: its θ ring's first extra entry and its
        // projections w_q[bin], looked up once for all factors.
        let mut proj = [0.0f64; 16];
        let ring = match (end, &self.parts.rings) {
            (
                PhotonEnd::Escaped {
                    direction_z, bin, ..
                },
                Some(r),
            ) => {
                for (p, wq) in proj.iter_mut().zip(&r.weights) {
                    *p = wq[bin];
                }
                let t = crate::farfield::theta_bin(direction_z, r.theta_bins);
                Some((
                    self.parts.rings_offset() + t * r.weights.len(),
                    r.weights.len(),
                ))
            }
            _ => None,
        };
        for j in 0..self.scales.len() {
            let w = self.weight_over(j, n_p, tau_p, ln_d);
            self.sum_w2[j] += w * w;
            match end {
                PhotonEnd::Ended(Bucket::AbsorbedReflector) => {
                    debug_assert!(
                        self.parts.reflector,
                        "a reflector absorption without its bucket"
                    );
                    self.extra[j * e] += w;
                }
                PhotonEnd::Ended(b) => self.buckets[j * N_BUCKETS + b as usize] += w,
                PhotonEnd::Escaped {
                    face,
                    in_center,
                    bin,
                    ..
                } => {
                    self.buckets[j * N_BUCKETS + face.bucket() as usize] += w;
                    self.face_spectra[(j * 3 + face as usize) * n + bin] += w;
                    if in_center {
                        self.center_spectrum[j * n + bin] += w;
                    }
                    if let Some((first, q_n)) = ring {
                        let o = j * e + first;
                        for (x, p) in self.extra[o..o + q_n].iter_mut().zip(&proj) {
                            *x += w * p;
                        }
                    }
                }
            }
        }
    }
}
