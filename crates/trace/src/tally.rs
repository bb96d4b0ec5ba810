//! Tallies: what a trace accumulates, per batch (f64) and in total (fixed point).
//!
//! # Layout
//! All spectral arrays are indexed by grid bin k (0 … n_bins−1) and hold
//! **photon numbers** (the source launches photons of weight 1; a poly packet
//! contributes weight × its normalised spectrum). Analysis divides by the
//! number of launched photons to get "photons per launched photon".
//! - `face_spectra[f][k]`: f = 0 top, 1 side, 2 bottom (the cap face the photon
//!   last left before escaping for good).
//! - `center_spectrum[k]`: photons leaving the top face inside the central zone
//!   (`central_zone_mm` = full widths [x, y], centred on the axis).
//! - `image[(iy · pixels + ix) · n_bins + k]`: top-face exits on a
//!   pixels × pixels grid over [−hx, hx] × [−hy, hy] (`image_half_extent_mm`),
//!   ix along +x, iy along +y (row 0 at y = −hy).
//! - `angular[a · n_bins + k]`: every escaping photon by the polar angle θ of
//!   its direction against +z, `angle_bins` uniform bins over [0°, 180°].
//! - `buckets[b]`: count of photons ending in bucket b (see [`Bucket`]).
//! - `events[e]`: scatter, fluoresce, interface (see [`EventKind`]).
//!
//! In the [`Tally`] totals the spectral arrays are u64 fixed point with scale
//! 2^32 (value = stored / 2^32): integer addition is associative, so the sum
//! of batches is bitwise the same in any order or grouping.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Where a photon's story ends (physics §2.6). The order is the file order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[repr(u8)]
pub enum Bucket {
    ExitTop = 0,
    ExitSide = 1,
    ExitBottom = 2,
    AbsorbedDie = 3,
    AbsorbedSubstrate = 4,
    AbsorbedMedium = 5,
    Truncated = 6,
}

pub const N_BUCKETS: usize = 7;

impl Bucket {
    pub const ALL: [Bucket; N_BUCKETS] = [
        Bucket::ExitTop,
        Bucket::ExitSide,
        Bucket::ExitBottom,
        Bucket::AbsorbedDie,
        Bucket::AbsorbedSubstrate,
        Bucket::AbsorbedMedium,
        Bucket::Truncated,
    ];

    /// The `metrics.json` key of the bucket (docs/reference.md).
    pub fn key(self) -> &'static str {
        match self {
            Bucket::ExitTop => "exit.top",
            Bucket::ExitSide => "exit.side",
            Bucket::ExitBottom => "exit.bottom",
            Bucket::AbsorbedDie => "absorbed.die",
            Bucket::AbsorbedSubstrate => "absorbed.substrate",
            Bucket::AbsorbedMedium => "absorbed.medium",
            Bucket::Truncated => "truncated",
        }
    }
}

/// The cap face a photon last left.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[repr(u8)]
pub enum ExitFace {
    Top = 0,
    Side = 1,
    Bottom = 2,
}

impl ExitFace {
    pub fn bucket(self) -> Bucket {
        match self {
            ExitFace::Top => Bucket::ExitTop,
            ExitFace::Side => Bucket::ExitSide,
            ExitFace::Bottom => Bucket::ExitBottom,
        }
    }
}

/// Counted transport events.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[repr(u8)]
pub enum EventKind {
    Scatter = 0,
    Fluoresce = 1,
    Interface = 2,
}

pub const N_EVENTS: usize = 3;

/// Shape of a tally (fixed for a scene).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TallyLayout {
    pub n_bins: usize,
    pub pixels: usize,
    pub angle_bins: usize,
    /// Full widths of the central zone on the top face, mm.
    pub central_zone_mm: [f64; 2],
    /// Half extents of the top-face image, mm.
    pub image_half_extent_mm: [f64; 2],
}

/// The spectral content a photon carries when it is tallied.
#[derive(Debug, Clone, Copy)]
pub enum Carried<'a> {
    /// A mono photon: `weight` photons in bin `bin`.
    Bin { bin: usize, weight: f64 },
    /// A poly packet: `weight` × `spectrum[k]` photons in bin k.
    Spectrum { spectrum: &'a [f64], weight: f64 },
}

/// What one batch accumulated (one thread, sequential, f64).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BatchTally {
    pub layout: TallyLayout,
    pub photons: u64,
    pub buckets: [u64; N_BUCKETS],
    pub events: [u64; N_EVENTS],
    pub face_spectra: [Vec<f64>; 3],
    pub center_spectrum: Vec<f64>,
    /// `pixels² × n_bins`, pixel-major; written only through
    /// [`Self::image_row_mut`], which keeps the list of touched pixels.
    image: Vec<f64>,
    pub angular: Vec<f64>,
    /// Pixels with a nonzero row this batch, in first-touch order.
    touched_pixels: Vec<u32>,
    /// `pixel_touched[p]`: p is in `touched_pixels`.
    pixel_touched: Vec<bool>,
    /// cos(jπ/A) for j = 1 … A−1: the polar-angle bin edges.
    angle_edges_cos: Vec<f64>,
}

impl BatchTally {
    pub fn new(layout: TallyLayout) -> Self {
        let n = layout.n_bins;
        Self {
            photons: 0,
            buckets: [0; N_BUCKETS],
            events: [0; N_EVENTS],
            face_spectra: [vec![0.0; n], vec![0.0; n], vec![0.0; n]],
            center_spectrum: vec![0.0; n],
            image: vec![0.0; layout.pixels * layout.pixels * n],
            angular: vec![0.0; layout.angle_bins * n],
            touched_pixels: Vec::new(),
            pixel_touched: vec![false; layout.pixels * layout.pixels],
            angle_edges_cos: (1..layout.angle_bins)
                .map(|j| (j as f64 * std::f64::consts::PI / layout.angle_bins as f64).cos())
                .collect(),
            layout,
        }
    }

    /// The top-face image, `pixels² × n_bins` (pixel-major).
    pub fn image(&self) -> &[f64] {
        &self.image
    }

    /// Pixel `pixel`'s spectrum row of the image, for adding to. A batch
    /// touches a few thousand of the 16 384 pixels (a mono photon one bin of
    /// one), so the batch remembers which: clearing, checking and adding
    /// the image into the run's total then cost per touched pixel, not per
    /// pixel × bin of the whole image (which took a sixth of a mono run).
    #[inline]
    pub fn image_row_mut(&mut self, pixel: usize) -> &mut [f64] {
        if !self.pixel_touched[pixel] {
            self.pixel_touched[pixel] = true;
            self.touched_pixels.push(pixel as u32);
        }
        let n = self.layout.n_bins;
        &mut self.image[pixel * n..(pixel + 1) * n]
    }

    /// The pixels touched this batch with their rows, in first-touch order
    /// (a fixed order for a batch: its random stream decides it).
    pub fn touched_image_rows(&self) -> impl Iterator<Item = (usize, &[f64])> + '_ {
        let n = self.layout.n_bins;
        self.touched_pixels.iter().map(move |&p| {
            let p = p as usize;
            (p, &self.image[p * n..(p + 1) * n])
        })
    }

    /// Zero everything, keeping the allocation.
    pub fn clear(&mut self) {
        self.photons = 0;
        self.buckets = [0; N_BUCKETS];
        self.events = [0; N_EVENTS];
        for f in &mut self.face_spectra {
            f.fill(0.0);
        }
        self.center_spectrum.fill(0.0);
        let n = self.layout.n_bins;
        for &p in &self.touched_pixels {
            let p = p as usize;
            self.image[p * n..(p + 1) * n].fill(0.0);
            self.pixel_touched[p] = false;
        }
        self.touched_pixels.clear();
        self.angular.fill(0.0);
    }

    #[inline]
    pub fn count_event(&mut self, kind: EventKind) {
        self.events[kind as usize] += 1;
    }

    /// A photon ended in a bucket that is not an escape (absorbed, truncated).
    #[inline]
    pub fn record_end(&mut self, bucket: Bucket) {
        self.buckets[bucket as usize] += 1;
    }

    /// A photon escaped for good. `face` is the cap face it last left,
    /// `top_exit_point` where it left the top face (only for `ExitFace::Top`),
    /// `direction` its final unit direction.
    pub fn record_escape(&mut self, face: ExitFace, top_exit_point: DVec3, direction: DVec3, carried: Carried<'_>) {
        self.buckets[face.bucket() as usize] += 1;
        let n = self.layout.n_bins;
        // θ = acos(z) in bin a = ⌊θ/π · A⌋: the number of bin edges
        // cos(jπ/A), j = 1 … A−1, above z (no acos, no branch).
        let angle_bin = self
            .angle_edges_cos
            .iter()
            .filter(|&&c| direction.z < c)
            .count();
        let pixel = if face == ExitFace::Top { self.pixel_of(top_exit_point) } else { None };
        let in_center = face == ExitFace::Top
            && top_exit_point.x.abs() <= 0.5 * self.layout.central_zone_mm[0]
            && top_exit_point.y.abs() <= 0.5 * self.layout.central_zone_mm[1];
        let f = face as usize;
        match carried {
            Carried::Bin { bin, weight } => {
                self.face_spectra[f][bin] += weight;
                self.angular[angle_bin * n + bin] += weight;
                if let Some(p) = pixel {
                    self.image_row_mut(p)[bin] += weight;
                }
                if in_center {
                    self.center_spectrum[bin] += weight;
                }
            }
            Carried::Spectrum { spectrum, weight } => {
                debug_assert_eq!(spectrum.len(), n);
                add_scaled(&mut self.face_spectra[f], spectrum, weight);
                add_scaled(&mut self.angular[angle_bin * n..(angle_bin + 1) * n], spectrum, weight);
                if let Some(p) = pixel {
                    add_scaled(self.image_row_mut(p), spectrum, weight);
                }
                if in_center {
                    add_scaled(&mut self.center_spectrum, spectrum, weight);
                }
            }
        }
    }

    /// Asks the CPU to fetch the image entry (pixel of `p`, bin `bin`) that
    /// a mono photon leaving the top face at `p` will add to when it
    /// escapes: a hint (the 10 MB image is mostly not in cache, and the
    /// photon has a step or two to go).
    #[inline]
    pub fn prefetch_top_exit(&self, p: DVec3, bin: usize) {
        if let Some(px) = self.pixel_of(p) {
            let n = self.layout.n_bins;
            crate::kernels::prefetch(&self.image[px * n + bin..]);
        }
    }

    /// Pixel index (iy · pixels + ix) of a top-face point, None outside the image.
    pub fn pixel_of(&self, p: DVec3) -> Option<usize> {
        let [hx, hy] = self.layout.image_half_extent_mm;
        let px = self.layout.pixels as f64;
        let u = (p.x + hx) / (2.0 * hx) * px;
        let v = (p.y + hy) / (2.0 * hy) * px;
        if !(u >= 0.0 && v >= 0.0 && u < px && v < px) {
            return None;
        }
        Some(v as usize * self.layout.pixels + u as usize)
    }
}

#[inline]
fn add_scaled(dst: &mut [f64], src: &[f64], w: f64) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d += w * s;
    }
}

/// Fixed-point scale of [`Tally`] totals: stored = round(value × 2^32).
pub const FIXED_SCALE: f64 = 4_294_967_296.0;

#[inline]
pub fn to_fixed(x: f64) -> u64 {
    debug_assert!(x >= 0.0 && x.is_finite());
    (x * FIXED_SCALE).round() as u64
}

#[inline]
pub fn from_fixed(v: u64) -> f64 {
    v as f64 / FIXED_SCALE
}

/// The per-batch record kept in a tally for standard errors by batch means.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BatchSummary {
    pub batch_index: u64,
    pub photons: u64,
    pub buckets: [u64; N_BUCKETS],
    pub events: [u64; N_EVENTS],
    /// f = 0 top, 1 side, 2 bottom; photon numbers per bin.
    pub face_spectra: [Vec<f64>; 3],
    pub center_spectrum: Vec<f64>,
}

/// Totals of all batches added so far, in fixed point (see module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TallyTotals {
    pub photons: u64,
    pub buckets: [u64; N_BUCKETS],
    pub events: [u64; N_EVENTS],
    pub face_spectra: [Vec<u64>; 3],
    pub center_spectrum: Vec<u64>,
    pub image: Vec<u64>,
    pub angular: Vec<u64>,
}

impl TallyTotals {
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

fn add_fixed(dst: &mut [u64], src: &[f64]) {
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
    pub scene_name: String,
    pub seed: u64,
    pub mode: crate::Mode,
    /// Photons per batch (the last batch of a run may hold fewer).
    pub batch_photons: u64,
    /// Grid bin centres, nm.
    pub grid_nm: Vec<f64>,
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tally {
    pub header: TallyHeader,
    pub totals: TallyTotals,
    pub batches: Vec<BatchSummary>,
}

/// Why a batch or a tally cannot be added to a [`Tally`].
#[derive(Debug, thiserror::Error)]
pub enum TallyError {
    #[error("batch {0} is already in the tally")]
    DuplicateBatch(u64),
    #[error("batch {batch}: {what}")]
    BadBatch { batch: u64, what: String },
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
            return Some(format!("mode ({} vs {})", self.mode.as_str(), other.mode.as_str()));
        }
        if self.batch_photons != other.batch_photons {
            return Some(format!("photons per batch ({} vs {})", self.batch_photons, other.batch_photons));
        }
        if self.producer != other.producer {
            return Some(format!("producer ({} vs {})", self.producer, other.producer));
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

fn check_values(batch: u64, name: &str, v: &[f64]) -> Result<(), TallyError> {
    check_values_at(batch, name, 0, v)
}

/// [`check_values`] of `v`, the part of array `name` that starts at `offset`.
fn check_values_at(batch: u64, name: &str, offset: usize, v: &[f64]) -> Result<(), TallyError> {
    // Fixed point holds values up to 2^32 per entry and batch.
    // Written so that NaN fails the test.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| !(**x >= 0.0 && **x < 4.0e9)) {
        let i = offset + i;
        return Err(TallyError::BadBatch { batch, what: format!("{name}[{i}] = {x} (must be finite, ≥ 0)") });
    }
    Ok(())
}

impl Tally {
    /// An empty tally (no batches yet).
    pub fn new(header: TallyHeader) -> Self {
        let totals = TallyTotals::new(&header.layout);
        Self { header, totals, batches: Vec::new() }
    }

    /// Photons in the tally.
    pub fn photons(&self) -> u64 {
        self.totals.photons
    }

    /// Whether batch `b` is in the tally.
    pub fn has_batch(&self, b: u64) -> bool {
        self.batches.binary_search_by_key(&b, |s| s.batch_index).is_ok()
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
            return Err(TallyError::BadBatch { batch: index, what: "its layout is not the tally's".into() });
        }
        let ended: u64 = b.buckets.iter().sum();
        if ended != b.photons {
            return Err(TallyError::BadBatch {
                batch: index,
                what: format!("{} photons launched but {ended} counted in the buckets", b.photons),
            });
        }
        for (f, s) in b.face_spectra.iter().enumerate() {
            check_values(index, ["face_spectra.top", "face_spectra.side", "face_spectra.bottom"][f], s)?;
        }
        check_values(index, "center_spectrum", &b.center_spectrum)?;
        let n = b.layout.n_bins;
        for (p, row) in b.touched_image_rows() {
            check_values_at(index, "image", p * n, row)?;
        }
        check_values(index, "angular", &b.angular)?;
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
        self.totals.add_totals(&other.totals);
        self.batches.extend(other.batches.iter().cloned());
        self.batches.sort_by_key(|b| b.batch_index);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn layout() -> TallyLayout {
        TallyLayout {
            n_bins: 3,
            pixels: 8,
            angle_bins: 18,
            central_zone_mm: [1.0, 1.0],
            image_half_extent_mm: [1.0, 1.0],
        }
    }

    /// The polar-angle bin of an escape is ⌊acos(z)/π · A⌋ (edges counted,
    /// not acos), and an image pixel's row is what the batch adds and clears.
    #[test]
    fn escapes_land_in_their_angle_bin_and_pixel() {
        let mut t = BatchTally::new(layout());
        let mut rng = Rng::for_batch(9, 0);
        for _ in 0..20_000 {
            let z = 2.0 * rng.uniform() - 1.0;
            let s = (1.0 - z * z).sqrt();
            let dir = DVec3::new(s, 0.0, z);
            let expect = ((z.acos() / std::f64::consts::PI * 18.0) as usize).min(17);
            t.clear();
            t.record_escape(ExitFace::Side, DVec3::ZERO, dir, Carried::Bin { bin: 1, weight: 1.0 });
            let got = (0..18).find(|a| t.angular[a * 3 + 1] == 1.0).unwrap();
            assert_eq!(got, expect, "z = {z}");
        }
        for (z, a) in [(1.0, 0), (-1.0, 17), (0.0, 9)] {
            t.clear();
            t.record_escape(ExitFace::Side, DVec3::ZERO, DVec3::new(0.0, 0.0, z), Carried::Bin { bin: 0, weight: 1.0 });
            assert_eq!(t.angular[a * 3], 1.0, "z = {z}");
        }
        // A top escape at (0.3, −0.6) mm: pixel (5, 1) of 8 × 8 over ±1 mm.
        t.clear();
        let p = DVec3::new(0.3, -0.6, 0.25);
        t.record_escape(ExitFace::Top, p, DVec3::Z, Carried::Bin { bin: 2, weight: 1.0 });
        t.record_escape(ExitFace::Top, p, DVec3::Z, Carried::Bin { bin: 2, weight: 1.0 });
        let px = 8 + 5;
        assert_eq!(t.image()[px * 3 + 2], 2.0);
        assert_eq!(t.image().iter().sum::<f64>(), 2.0);
        let rows: Vec<usize> = t.touched_image_rows().map(|(p, _)| p).collect();
        assert_eq!(rows, vec![px]);
        t.clear();
        assert!(t.image().iter().all(|&v| v == 0.0));
        assert_eq!(t.touched_image_rows().count(), 0);
    }
}
