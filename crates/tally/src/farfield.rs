//! The far-field tally (section `FARFIELD`): every escaping photon binned by
//! its final direction over the whole sphere, θ from +z, φ around z, with the
//! whole spectrum per bin in the totals and a few projections of it per batch
//! for standard errors by batch means.
//!
//! A direction (x, y, z) falls in θ bin ⌊acos(z)/π · T⌋ and φ bin
//! ⌊φ/2π · P⌋ with φ = atan2(y, x) taken in [0, 2π) (both clamped to their
//! last bin). `P = 1` folds φ: the bin is then the whole ring of θ (for a
//! rotationally symmetric package). Angle bin `j = it · P + ip`.
//!
//! The per-batch record keeps, per angle bin j and projection q,
//! `Σ_k w_q[k] · s_j[k]` where `s_j` is the batch's spectrum of bin j
//! (photon numbers per grid bin) and `w_q` the q-th weight vector of the
//! section, chosen by the writer (stokes' choice is in docs/reference.md:
//! photons, radiant W, CIE X, Y, Z).
//!
//! # Format
//! Payload words (u64; f64 as IEEE-754 bits):
//!
//! | words | content |
//! |---|---|
//! | 1 | `T`, θ bins over [0°, 180°] |
//! | 1 | `P`, φ bins over [0°, 360°) (1 = folded) |
//! | 1 | `Q`, projections |
//! | Q · n | f64 weights `w_q[k]`, q-major |
//! | T · P · n | u64 totals, fixed point 2^32 ([`crate::to_fixed`]), index `j · n + k` |
//! | 1 | `R`, batch records |
//! | R · (1 + T·P·Q) | per record: u64 `batch_index` (strictly increasing), then f64 sums, index `j · Q + q` |
//!
//! `n` is the tally's grid bins (`layout.n_bins`).

use glam::DVec3;

use crate::batch::Carried;
use crate::error::TallyFileError;
use crate::section::{TallySection, Words};
use crate::total::{add_fixed, check_values, TallyError, TallyHeader};

/// The most θ or φ bins of a far-field (a 0.25° grid).
pub const MAX_FARFIELD_BINS: usize = 1440;

/// The run's far-field: its binning, projection weights, totals and per-batch records.
#[derive(Debug, Clone, PartialEq)]
pub struct FarField {
    /// `T`, polar bins over θ ∈ [0°, 180°] from +z (1 … [`MAX_FARFIELD_BINS`]).
    pub theta_bins: usize,
    /// `P`, azimuth bins over φ ∈ [0°, 360°); 1 folds φ into rings of θ.
    pub phi_bins: usize,
    /// `Q` weight vectors over the grid bins.
    pub weights: Vec<Vec<f64>>,
    /// `T·P·n` fixed-point totals (index `j · n + k`).
    pub spectra: Vec<u64>,
    /// Per-batch projections, in increasing batch index.
    pub batches: Vec<FarFieldBatchRecord>,
}

/// One batch's projections (`T·P·Q`, index `j · Q + q`).
#[derive(Debug, Clone, PartialEq)]
pub struct FarFieldBatchRecord {
    /// The batch's index (strictly increasing over the records).
    pub batch_index: u64,
    /// `Σ_k w_q[k] · s_j[k]` of the batch, index `j · Q + q`.
    pub sums: Vec<f64>,
}

/// What one batch accumulates of the far-field (f64 spectra per angle bin).
#[derive(Debug, Clone, PartialEq)]
pub struct BatchFarField {
    theta_bins: usize,
    phi_bins: usize,
    n_bins: usize,
    /// `T·P·n`, index `j · n + k`.
    pub spectra: Vec<f64>,
}

impl FarField {
    /// An empty far-field of `theta_bins × phi_bins` on a grid of `n_bins`
    /// bins, with projection `weights` (each of length `n_bins`).
    pub fn new(
        theta_bins: usize,
        phi_bins: usize,
        n_bins: usize,
        weights: Vec<Vec<f64>>,
    ) -> Result<Self, String> {
        if !(1..=MAX_FARFIELD_BINS).contains(&theta_bins)
            || !(1..=MAX_FARFIELD_BINS).contains(&phi_bins)
        {
            return Err(format!(
                "far-field bins {theta_bins} × {phi_bins}: each must be 1 … {MAX_FARFIELD_BINS}"
            ));
        }
        if weights.iter().any(|w| w.len() != n_bins) {
            return Err("a far-field projection does not have one weight per grid bin".into());
        }
        if weights.iter().flatten().any(|w| !w.is_finite()) {
            return Err("a far-field projection weight is not finite".into());
        }
        Ok(Self {
            theta_bins,
            phi_bins,
            weights,
            spectra: vec![0; theta_bins * phi_bins * n_bins],
            batches: Vec::new(),
        })
    }

    /// Angle bins `T·P`.
    pub fn angle_bins(&self) -> usize {
        self.theta_bins * self.phi_bins
    }

    /// Whether φ is folded (one bin around z).
    pub fn folded(&self) -> bool {
        self.phi_bins == 1
    }

    /// The batch part of this far-field, empty.
    pub fn new_batch(&self) -> BatchFarField {
        let n = self.spectra.len() / self.angle_bins();
        BatchFarField {
            theta_bins: self.theta_bins,
            phi_bins: self.phi_bins,
            n_bins: n,
            spectra: vec![0.0; self.spectra.len()],
        }
    }

    /// Adds batch `index` (checked: same binning, finite non-negative values).
    pub(crate) fn add_batch(&mut self, index: u64, b: &BatchFarField) -> Result<(), TallyError> {
        if b.theta_bins != self.theta_bins
            || b.phi_bins != self.phi_bins
            || b.spectra.len() != self.spectra.len()
        {
            return Err(TallyError::BadBatch {
                batch: index,
                what: "its far-field binning is not the tally's".into(),
            });
        }
        check_values(index, "farfield", &b.spectra)?;
        let n = b.n_bins;
        let q = self.weights.len();
        let mut sums = vec![0.0; self.angle_bins() * q];
        for (j, s) in b.spectra.chunks_exact(n).enumerate() {
            if s.iter().all(|&v| v == 0.0) {
                continue;
            }
            for (qi, w) in self.weights.iter().enumerate() {
                sums[j * q + qi] = s.iter().zip(w).map(|(a, b)| a * b).sum();
            }
        }
        add_fixed(&mut self.spectra, &b.spectra);
        let pos = self.batches.partition_point(|r| r.batch_index < index);
        self.batches.insert(
            pos,
            FarFieldBatchRecord {
                batch_index: index,
                sums,
            },
        );
        Ok(())
    }
}

impl TallySection for FarField {
    const TAG: [u8; 8] = *b"FARFIELD";

    fn encode(&self, out: &mut Vec<u64>) {
        out.push(self.theta_bins as u64);
        out.push(self.phi_bins as u64);
        out.push(self.weights.len() as u64);
        for w in &self.weights {
            out.extend(w.iter().map(|v| v.to_bits()));
        }
        out.extend_from_slice(&self.spectra);
        out.push(self.batches.len() as u64);
        for r in &self.batches {
            out.push(r.batch_index);
            out.extend(r.sums.iter().map(|v| v.to_bits()));
        }
    }

    fn decode(w: &mut Words<'_>, header: &TallyHeader) -> Result<Self, TallyFileError> {
        let n = header.layout.n_bins;
        let theta_bins = w.u64()? as usize;
        let phi_bins = w.u64()? as usize;
        let q = w.u64()? as usize;
        if !(1..=MAX_FARFIELD_BINS).contains(&theta_bins)
            || !(1..=MAX_FARFIELD_BINS).contains(&phi_bins)
            || q > 64
        {
            return Err(w.corrupt(format!(
                "{theta_bins} θ × {phi_bins} φ bins and {q} projections are out of range"
            )));
        }
        let mut weights = Vec::with_capacity(q);
        for _ in 0..q {
            weights.push(w.f64s(n)?);
        }
        let mut ff = FarField::new(theta_bins, phi_bins, n, weights).map_err(|e| w.corrupt(e))?;
        let len = ff.spectra.len();
        ff.spectra = w.take(len)?.to_vec();
        let records = w.u64()? as usize;
        let per = ff.angle_bins() * q;
        if records > w.remaining() / (1 + per) {
            return Err(w.corrupt(format!("{records} batch records do not fit its payload")));
        }
        for i in 0..records {
            let batch_index = w.u64()?;
            if i > 0 && batch_index <= ff.batches[i - 1].batch_index {
                return Err(w.corrupt("its batch records are not in increasing batch order"));
            }
            let sums = w.f64s(per)?;
            ff.batches.push(FarFieldBatchRecord { batch_index, sums });
        }
        Ok(ff)
    }

    fn merge(&mut self, other: &Self) -> Result<(), TallyError> {
        if self.theta_bins != other.theta_bins
            || self.phi_bins != other.phi_bins
            || self.weights != other.weights
            || self.spectra.len() != other.spectra.len()
        {
            return Err(TallyError::HeaderMismatch(
                "far-field binning or projections".into(),
            ));
        }
        for (d, s) in self.spectra.iter_mut().zip(&other.spectra) {
            *d += *s;
        }
        self.batches.extend(other.batches.iter().cloned());
        self.batches.sort_by_key(|r| r.batch_index);
        Ok(())
    }
}

/// The θ bin ⌊acos(z)/π · T⌋ (clamped to T − 1) of a unit direction with
/// z component `z`, for `theta_bins` = T bins over [0°, 180°].
#[inline]
pub fn theta_bin(z: f64, theta_bins: usize) -> usize {
    ((z.clamp(-1.0, 1.0).acos() / std::f64::consts::PI * theta_bins as f64) as usize)
        .min(theta_bins - 1)
}

impl BatchFarField {
    /// Zero everything, keeping the allocation.
    pub fn clear(&mut self) {
        self.spectra.fill(0.0);
    }

    /// The angle bin `it · P + ip` of a unit direction.
    #[inline]
    pub fn angle_bin(&self, d: DVec3) -> usize {
        use std::f64::consts::PI;
        let it = theta_bin(d.z, self.theta_bins);
        if self.phi_bins == 1 {
            return it;
        }
        let p = self.phi_bins;
        let mut phi = d.y.atan2(d.x);
        if phi < 0.0 {
            phi += 2.0 * PI;
        }
        let ip = ((phi / (2.0 * PI) * p as f64) as usize).min(p - 1);
        it * p + ip
    }

    /// Adds an escape in direction `d`.
    #[inline]
    pub fn record(&mut self, d: DVec3, carried: Carried<'_>) {
        let n = self.n_bins;
        let j = self.angle_bin(d);
        match carried {
            Carried::Bin { bin, weight } => self.spectra[j * n + bin] += weight,
            Carried::Spectrum { spectrum, weight } => {
                for (a, s) in self.spectra[j * n..(j + 1) * n].iter_mut().zip(spectrum) {
                    *a += weight * s;
                }
            }
        }
    }
}
