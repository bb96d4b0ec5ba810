//! The run's tally: the totals of every batch in u64 fixed point
//! ([`TallyTotals`], associative, so the sum is bitwise the same in any order
//! or grouping), the per-batch records kept for standard errors by batch
//! means ([`BatchSummary`]), the header that makes a tally self-describing
//! ([`TallyHeader`]), and the limits of what a tally can hold.

use serde::{Deserialize, Serialize};

use crate::batch::{BatchTally, TallyLayout, N_BUCKETS, N_EVENTS};
use crate::section::Sections;
use crate::Mode;

/// The most photons a tally can hold: its totals are u64 fixed point with
/// scale 2^32 ([`FIXED_SCALE`]), so one entry holds at most
/// 2^32 ≈ 4.29e9 photon weights; a photon adds at most 1 to an entry, so
/// 4e9 photons can never overflow (with room for the rounding of every batch).
pub const MAX_PHOTONS: u64 = 4_000_000_000;
/// The most batches a tally can hold (each keeps a record of `12 + 4 n`
/// words for standard errors; a million is ~13 GB of records at 400 bins).
pub const MAX_BATCHES: u64 = 1_000_000;

/// Batches of a run of `photons` photons: ceil(photons / batch_photons).
pub fn n_batches(photons: u64, batch_photons: u64) -> u64 {
    photons.div_ceil(batch_photons.max(1))
}

/// Fixed-point scale of [`Tally`] totals: stored = round(value × 2^32).
pub const FIXED_SCALE: f64 = 4_294_967_296.0;

/// Fixed point of a non-negative finite value: round(x × 2^32).
#[inline]
pub fn to_fixed(x: f64) -> u64 {
    debug_assert!(x >= 0.0 && x.is_finite());
    (x * FIXED_SCALE).round() as u64
}

/// The value of a fixed-point entry: v / 2^32.
#[inline]
pub fn from_fixed(v: u64) -> f64 {
    v as f64 / FIXED_SCALE
}

/// The per-batch record kept in a tally for standard errors by batch means.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BatchSummary {
    /// The batch's index in the run (it names the batch's random stream).
    pub batch_index: u64,
    /// Photons launched in the batch.
    pub photons: u64,
    /// Photons ended in each [`crate::Bucket`].
    pub buckets: [u64; N_BUCKETS],
    /// Count of each [`crate::EventKind`].
    pub events: [u64; N_EVENTS],
    /// f = 0 top, 1 side, 2 bottom; photon numbers per bin.
    pub face_spectra: [Vec<f64>; 3],
    /// Photons per bin leaving the top face inside the central zone.
    pub center_spectrum: Vec<f64>,
}

/// Totals of all batches added so far, in fixed point (see module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TallyTotals {
    /// Photons launched in all batches.
    pub photons: u64,
    /// Photons ended in each [`crate::Bucket`].
    pub buckets: [u64; N_BUCKETS],
    /// Count of each [`crate::EventKind`].
    pub events: [u64; N_EVENTS],
    /// Escaped photons per bin by cap face (f = 0 top, 1 side, 2 bottom), fixed point value/2³².
    pub face_spectra: [Vec<u64>; 3],
    /// Central-zone top-face photons per bin, fixed point value/2³².
    pub center_spectrum: Vec<u64>,
    /// Top-face image, `pixels² × n_bins` pixel-major, fixed point value/2³².
    pub image: Vec<u64>,
    /// Escaped photons by polar angle, `angle_bins × n_bins`, fixed point value/2³².
    pub angular: Vec<u64>,
}

impl TallyTotals {
    /// Zero totals of this layout.
    pub fn new(layout: &TallyLayout) -> Self {
        let n = layout.n_bins;
        Self {
            photons: 0,
            buckets: [0; N_BUCKETS],
            events: [0; N_EVENTS],
            face_spectra: [vec![0; n], vec![0; n], vec![0; n]],
            center_spectrum: vec![0; n],
            image: vec![0; layout.pixels * layout.pixels * n],
            angular: vec![0; layout.angle_bins * n],
        }
    }

    /// Adds one batch (exact integer arithmetic).
    pub fn add_batch(&mut self, b: &BatchTally) {
        self.photons += b.photons;
        for i in 0..N_BUCKETS {
            self.buckets[i] += b.buckets[i];
        }
        for i in 0..N_EVENTS {
            self.events[i] += b.events[i];
        }
        for f in 0..3 {
            add_fixed(&mut self.face_spectra[f], &b.face_spectra[f]);
        }
        add_fixed(&mut self.center_spectrum, &b.center_spectrum);
        let n = b.layout.n_bins;
        for (p, row) in b.touched_image_rows() {
            add_fixed(&mut self.image[p * n..(p + 1) * n], row);
        }
        add_fixed(&mut self.angular, &b.angular);
    }

    /// Adds another total (for `merge`).
    pub fn add_totals(&mut self, o: &TallyTotals) {
        self.photons += o.photons;
        for i in 0..N_BUCKETS {
            self.buckets[i] += o.buckets[i];
        }
        for i in 0..N_EVENTS {
            self.events[i] += o.events[i];
        }
        for f in 0..3 {
            add_u64(&mut self.face_spectra[f], &o.face_spectra[f]);
        }
        add_u64(&mut self.center_spectrum, &o.center_spectrum);
        add_u64(&mut self.image, &o.image);
        add_u64(&mut self.angular, &o.angular);
    }
}

pub(crate) fn add_fixed(dst: &mut [u64], src: &[f64]) {
    for (d, s) in dst.iter_mut().zip(src) {
        // Most image entries of a batch are 0 (to_fixed(0) = 0): skip them.
        if *s != 0.0 {
            *d += to_fixed(*s);
        }
    }
}

fn add_u64(dst: &mut [u64], src: &[u64]) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d += *s;
    }
}

impl BatchSummary {
    /// The record of batch `batch_index`.
    pub fn of(batch_index: u64, b: &BatchTally) -> Self {
        Self {
            batch_index,
            photons: b.photons,
            buckets: b.buckets,
            events: b.events,
            face_spectra: b.face_spectra.clone(),
            center_spectrum: b.center_spectrum.clone(),
        }
    }
}

/// Everything a tally file holds besides the arrays: enough for `analyze` to
/// work from the tally alone (docs/reference.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TallyHeader {
    /// Hash of the resolved scene and optical data (SHA-256).
    pub scene_hash: [u8; 32],
    /// The scene's `name`.
    pub scene_name: String,
    /// The run's seed: with a batch index it decides the batch's random stream.
    pub seed: u64,
    /// The transport mode the photons were traced in.
    pub mode: Mode,
    /// Photons per batch (the last batch of a run may hold fewer).
    pub batch_photons: u64,
    /// Grid bin centres, nm.
    pub grid_nm: Vec<f64>,
    /// The shape of the arrays.
    pub layout: TallyLayout,
    /// Optical power of the source, W.
    pub power_in_w: f64,
    /// Source photon-number distribution over the bins (sums to 1).
    pub source_photon_pdf: Vec<f64>,
    /// Parameter values a sweep varies, for reports (e.g. volume fraction).
    pub volume_fraction: Option<f64>,
    /// `stokes` version that wrote the file.
    pub producer: String,
}

/// A whole tally: header, fixed-point totals and per-batch summaries in batch order.
#[derive(Debug, Clone, PartialEq)]
pub struct Tally {
    /// What was traced and how.
    pub header: TallyHeader,
    /// Sums over all batches.
    pub totals: TallyTotals,
    /// One record per batch, by increasing batch index.
    pub batches: Vec<BatchSummary>,
    /// The optional parts (none unless the run asked for them).
    pub sections: Sections,
}

/// Why a batch or a tally cannot be added to a [`Tally`].
#[derive(Debug, thiserror::Error)]
pub enum TallyError {
    /// A batch with this index was added before.
    #[error("batch {0} is already in the tally")]
    DuplicateBatch(u64),
    #[error("batch {batch}: {what}")]
    /// A batch that fails the checks of [`Tally::add_batch`].
    BadBatch {
        /// The batch index.
        batch: u64,
        /// What is wrong with it.
        what: String,
    },
    /// The headers of two tallies to merge differ; the message names the field and both values.
    #[error("the tallies differ in {0}")]
    HeaderMismatch(String),
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

impl TallyHeader {
    /// The scene hash as lowercase hex.
    pub fn scene_hash_hex(&self) -> String {
        hex(&self.scene_hash)
    }

    /// The first field in which two headers differ, named with both values,
    /// or None if they describe the same run (same scene, seed, mode, batch
    /// size, grid, layout, source and producer).
    pub fn mismatch(&self, other: &TallyHeader) -> Option<String> {
        let short = |h: &[u8; 32]| hex(&h[..8]);
        if self.scene_hash != other.scene_hash {
            return Some(format!(
                "scene hash ({}… vs {}…: another scene, other overrides or other .spectra/.ply data)",
                short(&self.scene_hash),
                short(&other.scene_hash)
            ));
        }
        if self.seed != other.seed {
            return Some(format!("seed ({} vs {})", self.seed, other.seed));
        }
        if self.mode != other.mode {
            return Some(format!(
                "mode ({} vs {})",
                self.mode.as_str(),
                other.mode.as_str()
            ));
        }
        if self.batch_photons != other.batch_photons {
            return Some(format!(
                "photons per batch ({} vs {})",
                self.batch_photons, other.batch_photons
            ));
        }
        if self.producer != other.producer {
            return Some(format!(
                "producer ({} vs {})",
                self.producer, other.producer
            ));
        }
        if self.layout != other.layout || self.grid_nm != other.grid_nm {
            return Some("grid or tally layout".into());
        }
        if self.scene_name != other.scene_name
            || self.power_in_w.to_bits() != other.power_in_w.to_bits()
            || self.source_photon_pdf != other.source_photon_pdf
            || self.volume_fraction.map(f64::to_bits) != other.volume_fraction.map(f64::to_bits)
        {
            return Some("scene name, source or volume fraction".into());
        }
        None
    }
}

pub(crate) fn check_values(batch: u64, name: &str, v: &[f64]) -> Result<(), TallyError> {
    check_values_at(batch, name, 0, v)
}

/// [`check_values`] of `v`, the part of array `name` that starts at `offset`.
fn check_values_at(batch: u64, name: &str, offset: usize, v: &[f64]) -> Result<(), TallyError> {
    // Fixed point holds values up to 2^32 per entry and batch.
    // Written so that NaN fails the test.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    if let Some((i, x)) = v
        .iter()
        .enumerate()
        .find(|(_, x)| !(**x >= 0.0 && **x < 4.0e9))
    {
        let i = offset + i;
        return Err(TallyError::BadBatch {
            batch,
            what: format!("{name}[{i}] = {x} (must be finite, ≥ 0)"),
        });
    }
    Ok(())
}

impl Tally {
    /// An empty tally (no batches yet).
    pub fn new(header: TallyHeader) -> Self {
        let totals = TallyTotals::new(&header.layout);
        Self {
            header,
            totals,
            batches: Vec::new(),
            sections: Sections::default(),
        }
    }

    /// Photons in the tally.
    pub fn photons(&self) -> u64 {
        self.totals.photons
    }

    /// Whether batch `b` is in the tally.
    pub fn has_batch(&self, b: u64) -> bool {
        self.batches
            .binary_search_by_key(&b, |s| s.batch_index)
            .is_ok()
    }

    /// Batch indices held, increasing.
    pub fn batch_indices(&self) -> Vec<u64> {
        self.batches.iter().map(|s| s.batch_index).collect()
    }

    /// Adds batch `index` after checking it: the layout matches, every value
    /// is finite and non-negative, and its photons all ended in one bucket
    /// each (physics §2.6). Totals are exact integer sums, so the result does
    /// not depend on the order batches are added in.
    pub fn add_batch(&mut self, index: u64, b: &BatchTally) -> Result<(), TallyError> {
        let pos = match self.batches.binary_search_by_key(&index, |s| s.batch_index) {
            Ok(_) => return Err(TallyError::DuplicateBatch(index)),
            Err(pos) => pos,
        };
        if b.layout != self.header.layout {
            return Err(TallyError::BadBatch {
                batch: index,
                what: "its layout is not the tally's".into(),
            });
        }
        let ended: u64 = b.buckets.iter().sum::<u64>() + b.sections.reflector_absorbed.unwrap_or(0);
        if ended != b.photons {
            return Err(TallyError::BadBatch {
                batch: index,
                what: format!(
                    "{} photons launched but {ended} counted in the buckets",
                    b.photons
                ),
            });
        }
        for (f, s) in b.face_spectra.iter().enumerate() {
            check_values(
                index,
                [
                    "face_spectra.top",
                    "face_spectra.side",
                    "face_spectra.bottom",
                ][f],
                s,
            )?;
        }
        check_values(index, "center_spectrum", &b.center_spectrum)?;
        let n = b.layout.n_bins;
        for (p, row) in b.touched_image_rows() {
            check_values_at(index, "image", p * n, row)?;
        }
        check_values(index, "angular", &b.angular)?;
        self.sections.add_batch(index, b)?;
        self.totals.add_batch(b);
        self.batches.insert(pos, BatchSummary::of(index, b));
        Ok(())
    }

    /// Adds the batches of another tally of the same run (same header,
    /// disjoint batches). The result is the tally a single run over the union
    /// of batches would have written, bit for bit.
    pub fn merge(&mut self, other: &Tally) -> Result<(), TallyError> {
        if let Some(what) = self.header.mismatch(&other.header) {
            return Err(TallyError::HeaderMismatch(what));
        }
        if let Some(b) = other.batches.iter().find(|b| self.has_batch(b.batch_index)) {
            return Err(TallyError::DuplicateBatch(b.batch_index));
        }
        self.sections.merge(&other.sections)?;
        self.totals.add_totals(&other.totals);
        self.batches.extend(other.batches.iter().cloned());
        self.batches.sort_by_key(|b| b.batch_index);
        Ok(())
    }
}
