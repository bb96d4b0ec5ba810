//! Guided searches ([`Guide`]) and the tabulated phase function with guides
//! for sampling and evaluation ([`GuidedTable`]), behind [`FastPhase`]: a
//! phase function prepared for the inner loop, bit for bit the medium
//! crate's.

use medium::PhaseFunction;

/// An index into a sorted array by cells of a monotone map of the key:
/// `find(key)` returns exactly `x.partition_point(|&v| v <= key)`, searching
/// only the part of `x` between the partition points of the key's cell
/// bounds (a few entries instead of a binary search over thousands).
#[derive(Debug, Clone)]
pub struct Guide {
    /// Cell bounds in key space, `cells + 1` increasing values.
    bounds: Vec<f64>,
    /// `pp[j] = x.partition_point(|&v| v <= bounds[j])`.
    pp: Vec<u32>,
    map: KeyMap,
}

/// The monotone map from a key to [0, 1] that spreads the entries evenly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum KeyMap {
    /// Probabilities u ∈ [0, 1].
    Unit,
    /// cos θ ∈ [−1, 1] mapped by 1 − sin(θ/2) = 1 − √((1 − μ)/2), which is
    /// nearly uniform in θ near the forward peak where Mie tables are dense.
    ForwardPeak,
}

impl KeyMap {
    #[inline]
    fn key_to_unit(self, key: f64) -> f64 {
        match self {
            KeyMap::Unit => key,
            KeyMap::ForwardPeak => 1.0 - (0.5 * (1.0 - key)).max(0.0).sqrt(),
        }
    }
    fn unit_to_key(self, v: f64) -> f64 {
        match self {
            KeyMap::Unit => v,
            KeyMap::ForwardPeak => {
                let s = 1.0 - v;
                1.0 - 2.0 * s * s
            }
        }
    }
}

impl Guide {
    /// A guide over `x` (sorted, increasing) with `cells` cells of equal width under `map`.
    pub fn new(x: &[f64], cells: usize, map: KeyMap) -> Self {
        let mut bounds: Vec<f64> = (0..=cells)
            .map(|j| map.unit_to_key(j as f64 / cells as f64))
            .collect();
        bounds[0] = f64::NEG_INFINITY;
        bounds[cells] = f64::INFINITY;
        let pp = bounds
            .iter()
            .map(|&b| x.partition_point(|&v| v <= b) as u32)
            .collect();
        Self { bounds, pp, map }
    }

    /// `x.partition_point(|&v| v <= key)` for the `x` the guide was built on.
    #[inline]
    pub fn find(&self, x: &[f64], key: f64) -> usize {
        let cells = self.bounds.len() - 1;
        let mut j = ((self.map.key_to_unit(key) * cells as f64) as usize).min(cells - 1);
        // Exactness: move to the cell whose bounds hold the key.
        while j > 0 && key < self.bounds[j] {
            j -= 1;
        }
        while j + 1 < cells && key >= self.bounds[j + 1] {
            j += 1;
        }
        let (lo, hi) = (self.pp[j] as usize, self.pp[j + 1] as usize);
        lo + x[lo..hi].partition_point(|&v| v <= key)
    }
}

/// A tabulated phase function with guides for its CDF (sampling) and its
/// nodes (evaluation): the same piecewise-linear density and the same
/// inversion formula as [`medium::phase::TabulatedPhase`], bit for bit.
#[derive(Debug, Clone)]
pub struct GuidedTable {
    /// The tabulated phase function itself.
    pub table: medium::phase::TabulatedPhase,
    by_u: Guide,
    by_mu: Guide,
}

impl GuidedTable {
    /// The table with guides over its CDF and its cos θ nodes (16 to 4096 cells).
    pub fn new(table: &medium::phase::TabulatedPhase) -> Self {
        let cells = table.cos_theta().len().clamp(16, 4096);
        let by_u = Guide::new(&table.cdf(), cells, KeyMap::Unit);
        let by_mu = Guide::new(&table.cos_theta(), cells, KeyMap::ForwardPeak);
        Self {
            table: table.clone(),
            by_u,
            by_mu,
        }
    }

    /// Same as `TabulatedPhase::sample_cos_theta`.
    #[inline]
    pub fn sample_cos_theta(&self, u: f64) -> f64 {
        let t = &self.table;
        let n = t.cdf().len();
        let i = self.by_u.find(&t.cdf(), u).clamp(1, n - 1) - 1;
        t.sample_in_interval(i, u)
    }

    /// Same as `TabulatedPhase::pdf`.
    #[inline]
    pub fn pdf(&self, cos_theta: f64) -> f64 {
        let t = &self.table;
        let n = t.cos_theta().len();
        let i = self.by_mu.find(&t.cos_theta(), cos_theta).clamp(1, n - 1) - 1;
        t.pdf_in_interval(i, cos_theta)
    }
}

/// A phase function prepared for the inner loop: tabulated ones get guides
/// (mono samples from [`PhaseSamplers`] instead).
///
/// [`PhaseSamplers`]: super::PhaseSamplers
#[derive(Debug, Clone)]
pub enum FastPhase {
    /// An analytic phase function (isotropic, Henyey–Greenstein), used as is.
    Plain(PhaseFunction),
    /// A tabulated phase function with its guides.
    Guided(Box<GuidedTable>),
}

impl FastPhase {
    /// Prepares `p`: tabulated ones get guides, others are kept as they are.
    pub fn new(p: &PhaseFunction) -> Self {
        match p {
            PhaseFunction::Tabulated(t) => FastPhase::Guided(Box::new(GuidedTable::new(t))),
            other => FastPhase::Plain(other.clone()),
        }
    }

    /// Samples cos θ from one uniform number u ∈ [0, 1), exactly as
    /// [`PhaseFunction::sample_cos_theta`].
    #[inline]
    pub fn sample_cos_theta(&self, u: f64) -> f64 {
        match self {
            FastPhase::Plain(p) => p.sample_cos_theta(u),
            FastPhase::Guided(g) => g.sample_cos_theta(u),
        }
    }

    /// p(cos θ) per steradian, exactly as [`PhaseFunction::pdf`].
    #[inline]
    pub fn pdf(&self, cos_theta: f64) -> f64 {
        match self {
            FastPhase::Plain(p) => p.pdf(cos_theta),
            FastPhase::Guided(g) => g.pdf(cos_theta),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;
    use medium::phase::TabulatedPhase;

    #[test]
    fn guided_tables_match_the_medium_tables_bit_for_bit() {
        // A forward-peaked table with dense nodes near μ = 1 (HG g = 0.9 on an
        // adaptive grid, as the Mie tables are built).
        let hg = PhaseFunction::HenyeyGreenstein { g: 0.9 };
        let t = TabulatedPhase::adaptive(|m| hg.pdf(m), 150.0).unwrap();
        let g = GuidedTable::new(&t);
        let direct = PhaseFunction::Tabulated(t.clone());
        let mut rng = Rng::for_batch(31, 0);
        for _ in 0..200_000 {
            let u = rng.uniform();
            assert_eq!(
                g.sample_cos_theta(u).to_bits(),
                direct.sample_cos_theta(u).to_bits(),
                "u = {u}"
            );
            let mu = 1.0 - 2.0 * rng.uniform().powi(4);
            assert_eq!(g.pdf(mu).to_bits(), direct.pdf(mu).to_bits(), "μ = {mu}");
        }
        for &x in &[
            -1.0,
            1.0,
            0.0,
            t.cos_theta()[5],
            t.cos_theta()[t.cos_theta().len() - 2],
        ] {
            assert_eq!(g.pdf(x).to_bits(), direct.pdf(x).to_bits());
        }
        for &u in &[0.0, t.cdf()[3], 0.999_999_999] {
            assert_eq!(
                g.sample_cos_theta(u).to_bits(),
                direct.sample_cos_theta(u).to_bits()
            );
        }
    }
}
