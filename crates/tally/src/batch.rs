//! What one batch of photons accumulates ([`BatchTally`], f64, one thread,
//! sequential), the layout it shares with the totals, and where a photon's
//! story ends ([`Bucket`], [`ExitFace`], [`EventKind`]).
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
//! In the [`crate::Tally`] totals the spectral arrays are u64 fixed point with scale
//! 2^32 (value = stored / 2^32): integer addition is associative, so the sum
//! of batches is bitwise the same in any order or grouping.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::section::BatchSections;

/// Where a photon's story ends (physics §2.6). The order is the file order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[repr(u8)]
pub enum Bucket {
    /// Escaped through the cap's top face.
    ExitTop = 0,
    /// Escaped through the cap's side.
    ExitSide = 1,
    /// Escaped through the cap's bottom (or lost downward, or never entered the cap).
    ExitBottom = 2,
    /// Absorbed by the die top (1 − R_die).
    AbsorbedDie = 3,
    /// Absorbed by the substrate plane around the die.
    AbsorbedSubstrate = 4,
    /// Absorbed in the cap: binder absorption, non-fluorescent absorption, 1 − QY.
    AbsorbedMedium = 5,
    /// Ended by the event limit (a counted last resort; normally none).
    Truncated = 6,
    /// Absorbed by the wall of a reflector cup. Not one of the seven fixed
    /// buckets of every record ([`Bucket::ALL`]): a tally of a scene with a
    /// reflector counts it in its `REFLECTR` section ([`crate::reflector`]).
    AbsorbedReflector = 7,
}

/// Number of [`Bucket`]s: the length of every `buckets` array.
pub const N_BUCKETS: usize = 7;

impl Bucket {
    /// Every bucket, in file order (= numeric value).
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
            Bucket::AbsorbedReflector => "absorbed.reflector",
        }
    }
}

/// The cap face a photon last left.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[repr(u8)]
pub enum ExitFace {
    /// The cap's top face (f = 0).
    Top = 0,
    /// The cap's side (f = 1).
    Side = 1,
    /// The cap's bottom face (f = 2).
    Bottom = 2,
}

impl ExitFace {
    /// The escape bucket of this face.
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
    /// An elastic scattering.
    Scatter = 0,
    /// An absorption re-emitted by fluorescence.
    Fluoresce = 1,
    /// A Fresnel interface met, or a bounce off the die or the substrate.
    Interface = 2,
}

/// Number of [`EventKind`]s: the length of every `events` array.
pub const N_EVENTS: usize = 3;

/// Shape of a tally (fixed for a scene).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TallyLayout {
    /// Wavelength bins of the grid (the length of every spectrum row).
    pub n_bins: usize,
    /// Pixels along each side of the square top-face image.
    pub pixels: usize,
    /// Polar-angle bins, uniform over [0°, 180°] against +z.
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
    Bin {
        /// Grid bin of the photon's wavelength.
        bin: usize,
        /// Photon weight (photons).
        weight: f64,
    },
    /// A poly packet: `weight` × `spectrum[k]` photons in bin k.
    Spectrum {
        /// The packet's spectrum w_k over the grid bins (any scale, one value per bin).
        spectrum: &'a [f64],
        /// Factor on every `spectrum[k]`: the poly transport passes 1/Σ_k w_k, so
        /// a packet is one photon.
        weight: f64,
    },
}

/// What one batch accumulated (one thread, sequential, f64).
#[derive(Debug, Clone, PartialEq)]
pub struct BatchTally {
    /// The shape of every array below.
    pub layout: TallyLayout,
    /// Photons launched in this batch.
    pub photons: u64,
    /// Photons ended in each [`Bucket`]; sums to `photons` when the batch is done.
    pub buckets: [u64; N_BUCKETS],
    /// Count of each [`EventKind`].
    pub events: [u64; N_EVENTS],
    /// Escaped photons per bin by the cap face last left: f = 0 top, 1 side, 2 bottom.
    pub face_spectra: [Vec<f64>; 3],
    /// Photons per bin leaving the top face inside the central zone.
    pub center_spectrum: Vec<f64>,
    /// `pixels² × n_bins`, pixel-major; written only through
    /// [`Self::image_row_mut`], which keeps the list of touched pixels.
    image: Vec<f64>,
    /// Escaped photons by polar angle, `angle_bins × n_bins` (angle-major).
    pub angular: Vec<f64>,
    /// The batch's part of the tally's optional sections.
    pub sections: BatchSections,
    /// Pixels with a nonzero row this batch, in first-touch order.
    touched_pixels: Vec<u32>,
    /// `pixel_touched[p]`: p is in `touched_pixels`.
    pixel_touched: Vec<bool>,
    /// cos(jπ/A) for j = 1 … A−1: the polar-angle bin edges.
    angle_edges_cos: Vec<f64>,
}

impl BatchTally {
    /// An empty batch of this layout.
    pub fn new(layout: TallyLayout) -> Self {
        Self::with_sections(layout, BatchSections::default())
    }

    /// A batch tally for `tally`: its layout and the batch part of its
    /// optional sections (e.g. a far-field).
    pub fn for_tally(tally: &crate::Tally) -> Self {
        Self::with_sections(tally.header.layout.clone(), tally.sections.new_batch())
    }

    /// A batch tally of `layout` with the given (empty) section parts.
    pub fn with_sections(layout: TallyLayout, sections: BatchSections) -> Self {
        let n = layout.n_bins;
        Self {
            photons: 0,
            buckets: [0; N_BUCKETS],
            events: [0; N_EVENTS],
            face_spectra: [vec![0.0; n], vec![0.0; n], vec![0.0; n]],
            center_spectrum: vec![0.0; n],
            image: vec![0.0; layout.pixels * layout.pixels * n],
            angular: vec![0.0; layout.angle_bins * n],
            sections,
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
        self.sections.clear();
    }

    /// Counts one transport event.
    #[inline]
    pub fn count_event(&mut self, kind: EventKind) {
        self.events[kind as usize] += 1;
    }

    /// A photon ended in a bucket that is not an escape (absorbed, truncated).
    #[inline]
    pub fn record_end(&mut self, bucket: Bucket) {
        if bucket == Bucket::AbsorbedReflector {
            *self
                .sections
                .reflector_absorbed
                .as_mut()
                .expect("a reflector absorption in a tally without a reflector section") += 1;
            return;
        }
        self.buckets[bucket as usize] += 1;
    }

    /// A photon escaped for good. `face` is the cap face it last left,
    /// `top_exit_point` where it left the top face (only for `ExitFace::Top`),
    /// `direction` its final unit direction.
    pub fn record_escape(
        &mut self,
        face: ExitFace,
        top_exit_point: DVec3,
        direction: DVec3,
        carried: Carried<'_>,
    ) {
        self.buckets[face.bucket() as usize] += 1;
        let n = self.layout.n_bins;
        // θ = acos(z) in bin a = ⌊θ/π · A⌋: the number of bin edges
        // cos(jπ/A), j = 1 … A−1, above z (no acos, no branch).
        let angle_bin = self
            .angle_edges_cos
            .iter()
            .filter(|&&c| direction.z < c)
            .count();
        let pixel = if face == ExitFace::Top {
            self.pixel_of(top_exit_point)
        } else {
            None
        };
        let in_center = self.in_center(face, top_exit_point);
        let f = face as usize;
        self.sections.record_escape(direction, carried);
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
                add_scaled(
                    &mut self.angular[angle_bin * n..(angle_bin + 1) * n],
                    spectrum,
                    weight,
                );
                if let Some(p) = pixel {
                    add_scaled(self.image_row_mut(p), spectrum, weight);
                }
                if in_center {
                    add_scaled(&mut self.center_spectrum, spectrum, weight);
                }
            }
        }
    }

    /// Whether an escape through `face` at `top_exit_point` (used for the
    /// top face only) counts in the central zone.
    #[inline]
    pub fn in_center(&self, face: ExitFace, top_exit_point: DVec3) -> bool {
        face == ExitFace::Top
            && top_exit_point.x.abs() <= 0.5 * self.layout.central_zone_mm[0]
            && top_exit_point.y.abs() <= 0.5 * self.layout.central_zone_mm[1]
    }

    /// Asks the CPU to fetch the image entry (pixel of `p`, bin `bin`) that
    /// a mono photon leaving the top face at `p` will add to when it
    /// escapes: a hint (the 10 MB image is mostly not in cache, and the
    /// photon has a step or two to go).
    #[inline]
    pub fn prefetch_top_exit(&self, p: DVec3, bin: usize) {
        if let Some(px) = self.pixel_of(p) {
            let n = self.layout.n_bins;
            prefetch(&self.image[px * n + bin..]);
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

/// A cache hint for the first entry of `entries` (and the next): the x86-64
/// prefetch instruction, nothing elsewhere. Never faults, changes no value.
#[inline]
fn prefetch(entries: &[f64]) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        let p = entries.as_ptr() as *const i8;
        // SAFETY: prefetching is a hint that never faults; both addresses
        // lie within (or one entry past) the slice.
        unsafe {
            _mm_prefetch::<_MM_HINT_T0>(p);
            _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(2 * std::mem::size_of::<f64>() - 1));
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = entries;
}

#[inline]
fn add_scaled(dst: &mut [f64], src: &[f64], w: f64) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d += w * s;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use testkit::SplitMix64;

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
        let mut rng = SplitMix64(9);
        for _ in 0..20_000 {
            let z = 2.0 * rng.next_f64() - 1.0;
            let s = (1.0 - z * z).sqrt();
            let dir = DVec3::new(s, 0.0, z);
            let expect = ((z.acos() / std::f64::consts::PI * 18.0) as usize).min(17);
            t.clear();
            t.record_escape(
                ExitFace::Side,
                DVec3::ZERO,
                dir,
                Carried::Bin {
                    bin: 1,
                    weight: 1.0,
                },
            );
            let got = (0..18).find(|a| t.angular[a * 3 + 1] == 1.0).unwrap();
            assert_eq!(got, expect, "z = {z}");
        }
        for (z, a) in [(1.0, 0), (-1.0, 17), (0.0, 9)] {
            t.clear();
            t.record_escape(
                ExitFace::Side,
                DVec3::ZERO,
                DVec3::new(0.0, 0.0, z),
                Carried::Bin {
                    bin: 0,
                    weight: 1.0,
                },
            );
            assert_eq!(t.angular[a * 3], 1.0, "z = {z}");
        }
        // A top escape at (0.3, −0.6) mm: pixel (5, 1) of 8 × 8 over ±1 mm.
        t.clear();
        let p = DVec3::new(0.3, -0.6, 0.25);
        t.record_escape(
            ExitFace::Top,
            p,
            DVec3::Z,
            Carried::Bin {
                bin: 2,
                weight: 1.0,
            },
        );
        t.record_escape(
            ExitFace::Top,
            p,
            DVec3::Z,
            Carried::Bin {
                bin: 2,
                weight: 1.0,
            },
        );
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
