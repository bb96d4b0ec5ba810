//! The spot-and-angle blocks (section `SPOTBLKS`): what the standard errors
//! of the spot figures (`spot.*`) and of the polar-angle table
//! (`angular.csv`) need, kept per **block** of batches so the section stays
//! small whatever the photon count.
//!
//! Batch `b` belongs to block `b mod B` (B fixed when the tally is made), so
//! a block is a deterministic function of the batch index alone: shards of a
//! run (batches `b mod N = I`) and a continued run fill the same blocks with
//! the same integer sums, and a merge is the run that did them all, byte for
//! byte. Per block it keeps, in fixed point ([`crate::to_fixed`], each
//! batch's value rounded once, then integer sums):
//! - the image channel: per pixel `Σ_k ŵ_I[k] · s_p[k]`, `s_p` the batch's
//!   image row of pixel p (photon numbers per grid bin);
//! - per polar-angle bin a and projection q: `Σ_k ŵ_q[k] · s_a[k]`, `s_a` the
//!   batch's angular row of bin a;
//! - the photons launched and the batches added.
//!
//! The writer chooses the projections (stokes' choice, docs/reference.md:
//! photons, radiant W, CIE X, Y, Z, and the image channel Y); each is stored
//! as a scale `u_q` times a weight vector `ŵ_q` with max 1, so the fixed
//! point holds at most the photon count per entry (the totals' own bound)
//! and the value of a sum is `u_q` × the stored number.
//!
//! Nothing is accumulated per photon: [`SpotBlocks::add_batch`] projects the
//! batch's image rows (only the touched pixels) and angular rows when the
//! batch is added to the tally.
//!
//! # Format
//! Payload words (u64; f64 as IEEE-754 bits):
//!
//! | words | content |
//! |---|---|
//! | 1 | `B`, blocks (2 … [`MAX_SPOT_BLOCKS`]) |
//! | 1 | `P`, pixels per side (the layout's) |
//! | 1 | `A`, polar-angle bins (the layout's) |
//! | 1 | `Q`, projections (1 … 16) |
//! | 1 | `I`, the projection of the image channel (< Q) |
//! | Q | f64 scales `u_q` (finite, > 0) |
//! | Q · n | f64 weights `ŵ_q[k]` (in [0, 1]), q-major |
//! | B | photons launched per block |
//! | B | batches per block |
//! | B · P² | image channel, fixed point, index `g · P² + (iy · P + ix)` |
//! | B · A · Q | angular projections, fixed point, index `(g · A + a) · Q + q` |
//!
//! `n` is the tally's grid bins (`layout.n_bins`). Size: 8 · (5 + Q(n + 1)
//! + B(2 + P² + A·Q)) bytes, 2.1 MB for 16 blocks at 128 × 128 pixels.

use crate::batch::BatchTally;
use crate::error::TallyFileError;
use crate::section::{TallySection, Words};
use crate::total::{check_values, to_fixed, TallyError, TallyHeader};

/// The most blocks a section may have.
pub const MAX_SPOT_BLOCKS: usize = 256;
/// The most projections a section may have.
const MAX_PROJECTIONS: usize = 16;

/// The `SPOTBLKS` section: per block of batches, the image channel and the
/// angular projections (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct SpotBlocks {
    /// `B`, blocks: batch b is in block b mod B.
    pub blocks: usize,
    /// `P`, pixels per side of the image.
    pub pixels: usize,
    /// `A`, polar-angle bins.
    pub angle_bins: usize,
    /// `I`, the projection the image channel uses.
    pub image_projection: usize,
    /// `u_q`: the value of a stored sum of projection q is `u_q` × it.
    pub scales: Vec<f64>,
    /// `ŵ_q[k]`, each vector's maximum 1 (or all 0).
    pub weights: Vec<Vec<f64>>,
    /// Photons launched per block.
    pub photons: Vec<u64>,
    /// Batches added per block.
    pub batches: Vec<u64>,
    /// `B · P²`, fixed point.
    pub image: Vec<u64>,
    /// `B · A · Q`, fixed point.
    pub angular: Vec<u64>,
}

impl SpotBlocks {
    /// An empty section of `blocks` blocks for a tally of `header`'s layout,
    /// with the projection `weights` (one value per grid bin each, finite,
    /// ≥ 0) and the image channel `image_projection`.
    pub fn new(
        blocks: usize,
        header: &TallyHeader,
        weights: &[Vec<f64>],
        image_projection: usize,
    ) -> Result<Self, String> {
        let l = &header.layout;
        if !(2..=MAX_SPOT_BLOCKS).contains(&blocks) {
            return Err(format!(
                "{blocks} spot blocks: give 2 … {MAX_SPOT_BLOCKS} (16 is a good choice)"
            ));
        }
        if weights.is_empty() || weights.len() > MAX_PROJECTIONS {
            return Err(format!(
                "{} projections (1 … {MAX_PROJECTIONS})",
                weights.len()
            ));
        }
        if image_projection >= weights.len() {
            return Err("the image channel is not one of the projections".into());
        }
        if weights.iter().any(|w| w.len() != l.n_bins) {
            return Err("a projection does not have one weight per grid bin".into());
        }
        if weights
            .iter()
            .flatten()
            .any(|w| !(w.is_finite() && *w >= 0.0))
        {
            return Err("a projection weight is not a finite number ≥ 0".into());
        }
        let mut scales = Vec::with_capacity(weights.len());
        let mut unit = Vec::with_capacity(weights.len());
        for w in weights {
            let max = w.iter().cloned().fold(0.0, f64::max);
            let u = if max > 0.0 { max } else { 1.0 };
            scales.push(u);
            unit.push(w.iter().map(|v| (v / u).min(1.0)).collect());
        }
        Self::from_parts(
            blocks,
            l.pixels,
            l.angle_bins,
            image_projection,
            scales,
            unit,
        )
    }

    fn from_parts(
        blocks: usize,
        pixels: usize,
        angle_bins: usize,
        image_projection: usize,
        scales: Vec<f64>,
        weights: Vec<Vec<f64>>,
    ) -> Result<Self, String> {
        let q = weights.len();
        let image_len = pixels
            .checked_mul(pixels)
            .and_then(|p2| p2.checked_mul(blocks))
            .filter(|&v| v <= 1 << 28)
            .ok_or_else(|| format!("{blocks} blocks of {pixels}² pixels are too many"))?;
        Ok(Self {
            blocks,
            pixels,
            angle_bins,
            image_projection,
            scales,
            weights,
            photons: vec![0; blocks],
            batches: vec![0; blocks],
            image: vec![0; image_len],
            angular: vec![0; blocks * angle_bins * q],
        })
    }

    /// Projections `Q`.
    pub fn projections(&self) -> usize {
        self.weights.len()
    }

    /// The block of batch `index`.
    pub fn block_of(&self, index: u64) -> usize {
        (index % self.blocks as u64) as usize
    }

    /// The image channel of block `g` (`P²`, fixed point; value = stored ×
    /// `scales[image_projection]`).
    pub fn block_image(&self, g: usize) -> &[u64] {
        let p2 = self.pixels * self.pixels;
        &self.image[g * p2..(g + 1) * p2]
    }

    /// The angular projections of block `g` (`A · Q`, index `a · Q + q`,
    /// fixed point; value = stored × `scales[q]`).
    pub fn block_angular(&self, g: usize) -> &[u64] {
        let aq = self.angle_bins * self.projections();
        &self.angular[g * aq..(g + 1) * aq]
    }

    /// Adds batch `index` of tally batch `b` into its block (checked like
    /// the rest of the batch; every stored sum is at most the photon count).
    pub(crate) fn add_batch(&mut self, index: u64, b: &BatchTally) -> Result<(), TallyError> {
        let l = &b.layout;
        if l.pixels != self.pixels
            || l.angle_bins != self.angle_bins
            || self.weights.iter().any(|w| w.len() != l.n_bins)
        {
            return Err(TallyError::BadBatch {
                batch: index,
                what: "its image or angle bins are not those of the spot blocks".into(),
            });
        }
        let n = l.n_bins;
        let g = self.block_of(index);
        let q = self.projections();
        let mut pixel_values = Vec::new();
        let wi = &self.weights[self.image_projection];
        for (p, row) in b.touched_image_rows() {
            pixel_values.push((p, row.iter().zip(wi).map(|(s, w)| s * w).sum::<f64>()));
        }
        let mut angle_values = vec![0.0; self.angle_bins * q];
        for (a, row) in b.angular.chunks_exact(n).enumerate() {
            for (qi, w) in self.weights.iter().enumerate() {
                angle_values[a * q + qi] = row.iter().zip(w).map(|(s, w)| s * w).sum();
            }
        }
        let image_only: Vec<f64> = pixel_values.iter().map(|v| v.1).collect();
        check_values(index, "spot block image", &image_only)?;
        check_values(index, "spot block angular", &angle_values)?;
        let p2 = self.pixels * self.pixels;
        for (p, v) in pixel_values {
            self.image[g * p2 + p] += to_fixed(v);
        }
        let aq = self.angle_bins * q;
        for (d, v) in self.angular[g * aq..(g + 1) * aq]
            .iter_mut()
            .zip(&angle_values)
        {
            *d += to_fixed(*v);
        }
        self.photons[g] += b.photons;
        self.batches[g] += 1;
        Ok(())
    }
}

impl TallySection for SpotBlocks {
    const TAG: [u8; 8] = *b"SPOTBLKS";

    fn encode(&self, out: &mut Vec<u64>) {
        out.push(self.blocks as u64);
        out.push(self.pixels as u64);
        out.push(self.angle_bins as u64);
        out.push(self.projections() as u64);
        out.push(self.image_projection as u64);
        out.extend(self.scales.iter().map(|v| v.to_bits()));
        for w in &self.weights {
            out.extend(w.iter().map(|v| v.to_bits()));
        }
        out.extend_from_slice(&self.photons);
        out.extend_from_slice(&self.batches);
        out.extend_from_slice(&self.image);
        out.extend_from_slice(&self.angular);
    }

    fn decode(w: &mut Words<'_>, header: &TallyHeader) -> Result<Self, TallyFileError> {
        let l = &header.layout;
        let blocks = w.u64()? as usize;
        let pixels = w.u64()? as usize;
        let angle_bins = w.u64()? as usize;
        let q = w.u64()? as usize;
        let image_projection = w.u64()? as usize;
        if !(2..=MAX_SPOT_BLOCKS).contains(&blocks) {
            return Err(w.corrupt(format!("{blocks} blocks (2 … {MAX_SPOT_BLOCKS} allowed)")));
        }
        if pixels != l.pixels || angle_bins != l.angle_bins {
            return Err(w.corrupt(format!(
                "its {pixels} pixels and {angle_bins} angle bins are not the layout's {} and {}",
                l.pixels, l.angle_bins
            )));
        }
        if !(1..=MAX_PROJECTIONS).contains(&q) || image_projection >= q {
            return Err(w.corrupt(format!(
                "{q} projections with the image channel {image_projection} are out of range"
            )));
        }
        let scales = w.f64s(q)?;
        if scales.iter().any(|&u| !(u > 0.0)) {
            return Err(w.corrupt("a projection scale is not positive"));
        }
        let mut weights = Vec::with_capacity(q);
        for _ in 0..q {
            let v = w.f64s(l.n_bins)?;
            if v.iter().any(|x| !(0.0..=1.0).contains(x)) {
                return Err(w.corrupt("a projection weight is outside [0, 1]"));
            }
            weights.push(v);
        }
        let mut s = Self::from_parts(
            blocks,
            pixels,
            angle_bins,
            image_projection,
            scales,
            weights,
        )
        .map_err(|e| w.corrupt(e))?;
        s.photons = w.take(blocks)?.to_vec();
        s.batches = w.take(blocks)?.to_vec();
        let (li, la) = (s.image.len(), s.angular.len());
        s.image = w.take(li)?.to_vec();
        s.angular = w.take(la)?.to_vec();
        if s.batches
            .iter()
            .zip(&s.photons)
            .any(|(&b, &p)| b == 0 && p > 0)
        {
            return Err(w.corrupt("a block holds photons but no batch"));
        }
        Ok(s)
    }

    fn merge(&mut self, other: &Self) -> Result<(), TallyError> {
        if self.blocks != other.blocks
            || self.pixels != other.pixels
            || self.angle_bins != other.angle_bins
            || self.image_projection != other.image_projection
            || self.scales != other.scales
            || self.weights != other.weights
        {
            return Err(TallyError::HeaderMismatch(format!(
                "spot blocks ({} and {} blocks, or other projections): trace both with the same --spot-blocks",
                self.blocks, other.blocks
            )));
        }
        let overflow = || TallyError::HeaderMismatch("spot blocks: a sum overflows".into());
        for (d, s) in [
            (&mut self.photons, &other.photons),
            (&mut self.batches, &other.batches),
            (&mut self.image, &other.image),
            (&mut self.angular, &other.angular),
        ] {
            for (a, b) in d.iter_mut().zip(s) {
                *a = a.checked_add(*b).ok_or_else(overflow)?;
            }
        }
        Ok(())
    }
}
