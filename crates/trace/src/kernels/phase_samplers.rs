//! [`PhaseSamplers`]: mono's compact samplers of every (component, bin)
//! phase function, a draw split in two ([`PhaseSamplers::begin`],
//! [`PhaseSamplers::finish`]) so its table lookups overlap the flight.

use medium::PhaseFunction;

use crate::rng::Rng;

/// The phase functions of every (component, bin) slot, prepared for mono
/// sampling in one flat, compact structure: per slot a small header, and for
/// tabulated slots a cutpoint guide and packed 12-byte node records in two
/// shared arrays.
///
/// # Why compact
/// A mono run on a Mie scene is bound by the memory latency of these
/// lookups: the white-LED tables have 2 500–4 300 nodes in each of 81 bins,
/// and 90 % of the draws of one bin spread over about a quarter of its
/// nodes, so with 24–40-byte records the tables of the bins in use do not
/// fit the 2 MB L2 cache. A draw here reads the slot header (hot), one
/// 2-byte guide entry (G = one cell per node, read uniformly) and one or two
/// node records (read in proportion to probability): the two loads that
/// can miss are the only dependent ones, and the whole set is 14 bytes a
/// node.
///
/// # What is drawn
/// A node record holds ν = 1 − μ as f32 (relative precision 6e-8, so the
/// forward-peak nodes, ν ~ 1e-6, keep their spacing), p as f32, and the
/// cumulative probability as a 32-bit fixed-point fraction (2⁻³² units).
/// The sampler draws *exactly* the density these define: interval i with
/// probability (F_{i+1} − F_i)·2⁻³², within it the linear density through
/// (μ_i, p_i), (μ_{i+1}, p_{i+1}), inverted exactly
/// ([`medium::table::invert_linear_piece`]). That density is the table's to about 1e-7
/// (rounding of the nodes and values; `compact_samplers_match_the_table`
/// bounds its total-variation distance), four orders below the table's own
/// accuracy (0.2 %), and far below any Monte Carlo error.
///
/// The interval search is the cutpoint method (Chen & Asau 1974, "On
/// generating random variates from an empirical distribution", AIIE Trans.
/// 6(2)): `guide[j]` is the interval holding the fraction j/G, and the
/// interval of u is it or, rarely, one found by a short scan (kept out of
/// line, so the common path has no mispredicted loop). Henyey–Greenstein
/// and isotropic slots use the closed-form inverse of
/// `PhaseFunction::sample_cos_theta`.
#[derive(Debug, Clone)]
pub struct PhaseSamplers {
    slots: Vec<SamplerSlot>,
    guide: Vec<u16>,
    nodes: Vec<CompactNode>,
}

/// A draw from [`PhaseSamplers`] between [`PhaseSamplers::begin`] and
/// [`PhaseSamplers::finish`].
#[derive(Debug, Clone, Copy)]
pub struct PendingDraw {
    /// The guide's interval (index into the shared node array), or
    /// `u32::MAX` for a closed-form slot, whose cos θ is `pair`'s bits.
    node: u32,
    /// The slot's last interval.
    last: u32,
    key: u32,
    coin: u32,
    pair: u64,
}

impl PendingDraw {
    /// A placeholder for a collision that is not a scattering (finishes to 0).
    pub const NONE: PendingDraw = PendingDraw {
        node: u32::MAX,
        last: 0,
        key: 0,
        coin: 0,
        pair: 0,
    };
}

/// Asks the CPU to bring the cache lines of `records[0]` and `records[1]`
/// (12-byte records straddle lines) into cache; no effect elsewhere.
#[inline(always)]
pub(crate) fn prefetch<T>(records: &[T]) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        let p = records.as_ptr() as *const i8;
        // SAFETY: prefetching is a hint that never faults; both addresses
        // lie within (or one record past) the slice.
        unsafe {
            _mm_prefetch::<_MM_HINT_T0>(p);
            _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(2 * std::mem::size_of::<T>() - 1));
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = records;
}

/// One node of a compact table (12 bytes).
#[derive(Debug, Clone, Copy, PartialEq)]
struct CompactNode {
    /// F_i · 2³², F the cumulative probability at the node; the last node
    /// (F = 1) wraps to 0, so that `F_{i+1} − F_i` by wrapping subtraction
    /// is exact for every interval.
    cdf_fixed: u32,
    /// 1 − μ_i.
    one_minus_mu: f32,
    /// p(μ_i) per steradian (only ratios within an interval matter).
    pdf: f32,
}

/// Guide cells per table node.
const GUIDE_CELLS_PER_NODE: usize = 1;
const TWO_32_F64: f64 = 4_294_967_296.0;

#[derive(Debug, Clone, Copy)]
struct SamplerSlot {
    /// Cutpoint cells G (0: a closed-form slot).
    cells: u32,
    guide_offset: u32,
    node_offset: u32,
    /// Index of the last interval (nodes − 2).
    last_interval: u32,
    /// A closed-form slot's Henyey–Greenstein g (0: isotropic).
    hg_g: f64,
}

/// Why a phase function cannot be prepared for mono sampling.
#[derive(Debug, Clone, PartialEq)]
pub enum SamplerError {
    /// More nodes than the 16-bit guide can index.
    TooManyNodes(usize),
}

impl std::fmt::Display for SamplerError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SamplerError::TooManyNodes(n) => write!(
                f,
                "a tabulated phase function has {n} nodes; mono sampling supports up to 65 536"
            ),
        }
    }
}

impl PhaseSamplers {
    /// The samplers of `phases`, slot i for the i-th function.
    pub fn new<'a>(
        phases: impl IntoIterator<Item = &'a PhaseFunction>,
    ) -> Result<Self, SamplerError> {
        let mut out = Self {
            slots: Vec::new(),
            guide: Vec::new(),
            nodes: Vec::new(),
        };
        for p in phases {
            let slot = match p {
                PhaseFunction::Isotropic => Self::closed_slot(0.0),
                PhaseFunction::HenyeyGreenstein { g } => Self::closed_slot(*g),
                PhaseFunction::Tabulated(t) => out.push_table(t)?,
            };
            out.slots.push(slot);
        }
        Ok(out)
    }

    fn push_table(
        &mut self,
        t: &medium::phase::TabulatedPhase,
    ) -> Result<SamplerSlot, SamplerError> {
        let n = t.cdf().len();
        if n > usize::from(u16::MAX) + 1 {
            return Err(SamplerError::TooManyNodes(n));
        }
        let total = t.cdf()[n - 1];
        // F_i in 2⁻³² units, monotone; interior nodes stay below 2³².
        let fixed: Vec<u64> = (0..n)
            .map(|i| {
                if i == n - 1 {
                    1u64 << 32
                } else {
                    ((t.cdf()[i] / total * TWO_32_F64).round() as u64).min((1u64 << 32) - 1)
                }
            })
            .collect();
        let cells = (GUIDE_CELLS_PER_NODE * n).max(16);
        let slot = SamplerSlot {
            cells: cells as u32,
            guide_offset: self.guide.len() as u32,
            node_offset: self.nodes.len() as u32,
            last_interval: (n - 2) as u32,
            hg_g: 0.0,
        };
        // guide[j]: the interval holding every u whose fixed-point value is
        // at least ⌈j·2³²/G⌉ (the smallest value that maps to cell j).
        self.guide.extend((0..=cells).map(|j| {
            let key = ((j as u64) << 32).div_ceil(cells as u64);
            (fixed.partition_point(|&c| c <= key).clamp(1, n - 1) - 1) as u16
        }));
        self.nodes.extend((0..n).map(|i| CompactNode {
            cdf_fixed: fixed[i] as u32,
            one_minus_mu: (1.0 - t.cos_theta()[i]) as f32,
            pdf: t.pdf_values()[i] as f32,
        }));
        Ok(slot)
    }

    fn closed_slot(hg_g: f64) -> SamplerSlot {
        SamplerSlot {
            cells: 0,
            guide_offset: 0,
            node_offset: 0,
            last_interval: 0,
            hg_g,
        }
    }

    /// cos θ drawn from slot `slot`'s phase function: [`Self::begin`] then
    /// [`Self::finish`].
    #[inline(always)]
    pub fn sample_cos_theta(&self, slot: usize, rng: &mut Rng) -> f64 {
        let d = self.begin(slot, rng);
        self.finish(&d)
    }

    /// The first half of a draw from slot `slot`: all its random numbers,
    /// and for a tabulated slot the guide's interval, whose node records it
    /// asks the CPU to fetch into cache ahead (a prefetch, which does not
    /// wait). Mono calls this a flight ahead of the collision that needs the
    /// angle, so the records are in cache by then.
    ///
    /// Tabulated slots use two 64-bit draws: the high half of the first
    /// picks the interval (by its fixed-point cumulative probability), the
    /// low half is the coin of the mixture below, the second gives two
    /// 32-bit uniforms a, b. A linear density on [0, 1] with end values p₀,
    /// p₁ is the mixture p₀/(p₀+p₁) · 2(1 − t) + p₁/(p₀+p₁) · 2t, and
    /// min(a, b) has density 2(1 − t), max(a, b) density 2t: an exact draw
    /// without the square root and the two divisions of the inverse CDF,
    /// which would sit on the critical path of every collision.
    #[inline(always)]
    pub fn begin(&self, slot: usize, rng: &mut Rng) -> PendingDraw {
        let s = self.slots[slot];
        if s.cells == 0 {
            // g = 0 is the isotropic case of the same closed form.
            let cos = PhaseFunction::HenyeyGreenstein { g: s.hg_g }.sample_cos_theta(rng.uniform());
            return PendingDraw {
                node: u32::MAX,
                last: 0,
                key: 0,
                coin: 0,
                pair: cos.to_bits(),
            };
        }
        let r1 = rng.next_u64();
        let pair = rng.next_u64();
        let key = (r1 >> 32) as u32;
        let j = ((u64::from(key) * u64::from(s.cells)) >> 32) as usize;
        let node = s.node_offset + u32::from(self.guide[s.guide_offset as usize + j]);
        prefetch(&self.nodes[node as usize..]);
        PendingDraw {
            node,
            last: s.node_offset + s.last_interval,
            key,
            coin: r1 as u32,
            pair,
        }
    }

    /// The second half of a draw: cos θ.
    #[inline(always)]
    pub fn finish(&self, d: &PendingDraw) -> f64 {
        if d.node == u32::MAX {
            return f64::from_bits(d.pair);
        }
        let nodes = &self.nodes;
        let (last, key) = (d.last as usize, d.key);
        let mut i = d.node as usize;
        // One step without a branch (a cell often holds one node boundary:
        // an unpredictable branch there would flush the work the CPU has
        // run ahead), then a scan for the rare cell that holds more.
        i += usize::from(i < last && nodes[i + 1].cdf_fixed <= key);
        if i < last && nodes[i + 1].cdf_fixed <= key {
            i = Self::scan(nodes, last, i, key);
        }
        let (n0, n1) = (nodes[i], nodes[i + 1]);
        let (p0, p1) = (f64::from(n0.pdf), f64::from(n1.pdf));
        let coin = f64::from(d.coin);
        let (a, b) = (f64::from((d.pair >> 32) as u32), f64::from(d.pair as u32));
        // The coin is a fair 50:50 guess for the branch predictor, so the
        // choice is arithmetic: lo + [coin] (hi − lo), exact on integers.
        let (lo, hi) = (a.min(b), a.max(b));
        let up = f64::from(u8::from(coin * (p0 + p1) < p1 * TWO_32_F64));
        let t = (lo + up * (hi - lo)) * (1.0 / TWO_32_F64);
        let (nu0, nu1) = (f64::from(n0.one_minus_mu), f64::from(n1.one_minus_mu));
        // μ increases along the table, so ν = 1 − μ decreases.
        (1.0 - (nu0 + t * (nu1 - nu0))).clamp(-1.0, 1.0)
    }

    /// F_{i+1} − F_i in 2⁻³² units. A wrapped difference of 0 is 2³²: only
    /// the last interval of a table whose whole mass it holds (an interior
    /// interval of zero mass is never drawn).
    #[inline]
    fn mass_fixed(a: CompactNode, b: CompactNode) -> f64 {
        (u64::from(b.cdf_fixed.wrapping_sub(a.cdf_fixed).wrapping_sub(1)) + 1) as f64
    }

    /// The interval of `key` when it lies past the guide's: scan forward.
    #[cold]
    #[inline(never)]
    fn scan(nodes: &[CompactNode], last: usize, mut i: usize, key: u32) -> usize {
        while i < last && nodes[i + 1].cdf_fixed <= key {
            i += 1;
        }
        i
    }

    /// The probability of interval `i` of slot `slot`'s table and its ends
    /// (μ_i, p_i), (μ_{i+1}, p_{i+1}): the density [`Self::sample_cos_theta`]
    /// draws. `None` for a closed-form slot or past the last interval.
    pub fn interval(&self, slot: usize, i: usize) -> Option<(f64, [f64; 2], [f64; 2])> {
        let s = self.slots.get(slot)?;
        if s.cells == 0 || i > s.last_interval as usize {
            return None;
        }
        let nodes = &self.nodes[s.node_offset as usize..];
        let (a, b) = (nodes[i], nodes[i + 1]);
        let mass = Self::mass_fixed(a, b) / TWO_32_F64;
        let end = |n: CompactNode| [1.0 - f64::from(n.one_minus_mu), f64::from(n.pdf)];
        Some((mass, end(a), end(b)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernels::alias::TWO_32;
    use crate::kernels::phase_bank::tests::{rippled_tables, table};

    #[test]
    fn compact_samplers_match_the_table() {
        let tabs: Vec<PhaseFunction> = rippled_tables().into_iter().step_by(4).collect();
        let mut slots = tabs.clone();
        slots.push(PhaseFunction::HenyeyGreenstein { g: 0.6 });
        let s = PhaseSamplers::new(&slots).unwrap();
        for (k, p) in tabs.iter().enumerate() {
            let t = table(p);
            let mut tv = 0.0;
            for i in 0..t.cos_theta().len() - 1 {
                let (mass, [m0, q0], [m1, q1]) = s.interval(k, i).unwrap();
                let exact = t.cdf()[i + 1] - t.cdf()[i];
                assert!((mass - exact).abs() <= 1.0 / TWO_32, "bin {k} interval {i}");
                assert!(
                    (m0 - t.cos_theta()[i]).abs() <= 1e-7 * (1.0 - t.cos_theta()[i]).max(1e-300)
                );
                assert!(
                    (m1 - t.cos_theta()[i + 1]).abs()
                        <= 1e-7 * (1.0 - t.cos_theta()[i + 1]).max(1e-300) + 1e-300
                );
                assert!(
                    (q0 - t.pdf_values()[i]).abs() <= 1e-7 * t.pdf_values()[i]
                        && (q1 - t.pdf_values()[i + 1]).abs() <= 1e-7 * t.pdf_values()[i + 1]
                );
                // Within the interval both densities are linear with the
                // same mass; their shapes differ by the f32 rounding of the
                // end values: a TV bound of the relative error of the ratio.
                tv += (mass - exact).abs() + exact * 2e-7;
            }
            assert!(tv < 1e-5, "bin {k}: TV bound {tv}");
            assert!(s.interval(k, t.cos_theta().len() - 1).is_none());

            let mut rng = Rng::for_batch(43, k as u64);
            let n = 200_000;
            let mut cells = [0u64; 20];
            let mut fwd = 0u32;
            for _ in 0..n {
                let mu = s.sample_cos_theta(k, &mut rng);
                assert!((-1.0..=1.0).contains(&mu));
                cells[((t.cdf_at(mu) * 20.0) as usize).min(19)] += 1;
                fwd += (mu > 0.995) as u32;
            }
            testkit::chi2_counts(&cells, &[n as f64 / 20.0; 20])
                .assert_passes(&format!("bin {k}, cells of equal probability"), 1e-4);
            let q = 1.0 - t.cdf_at(0.995);
            let sigma = (n as f64 * q * (1.0 - q)).sqrt();
            assert!(
                (fwd as f64 - n as f64 * q).abs() < 4.0 * sigma,
                "bin {k}: {fwd} vs {}",
                n as f64 * q
            );
        }
        // The closed-form slot draws Henyey–Greenstein: its mean cosine.
        let hg = tabs.len();
        assert!(s.interval(hg, 0).is_none());
        let mut rng = Rng::for_batch(44, 0);
        let n = 200_000;
        let mean: f64 = (0..n)
            .map(|_| s.sample_cos_theta(hg, &mut rng))
            .sum::<f64>()
            / n as f64;
        // Var(μ) ≤ 1: 4σ of the mean is below 4/√n.
        assert!(
            (mean - 0.6).abs() < 4.0 / (n as f64).sqrt(),
            "HG mean {mean}"
        );
    }

    #[test]
    fn compact_samplers_handle_degenerate_tables() {
        let two = PhaseFunction::Tabulated(
            medium::phase::TabulatedPhase::from_nodes(vec![-1.0, 1.0], vec![1.0, 3.0]).unwrap(),
        );
        let holes = PhaseFunction::Tabulated(
            medium::phase::TabulatedPhase::from_nodes(
                vec![-1.0, -0.5, 0.0, 0.5, 1.0],
                vec![0.0, 0.0, 0.0, 1.0, 1.0],
            )
            .unwrap(),
        );
        let s = PhaseSamplers::new(&[two, holes]).unwrap();
        assert_eq!(s.interval(0, 0).unwrap().0, 1.0);
        let mut rng = Rng::for_batch(45, 0);
        let n = 100_000;
        // p ∝ 1 + (μ + 1): mean of μ is 1/6 for the density (2 + μ)/4.
        let mean: f64 = (0..n).map(|_| s.sample_cos_theta(0, &mut rng)).sum::<f64>() / n as f64;
        assert!(
            (mean - 1.0 / 6.0).abs() < 4.0 * (1.0 / n as f64).sqrt(),
            "{mean}"
        );
        for _ in 0..n {
            assert!(s.sample_cos_theta(1, &mut rng) >= 0.0);
        }
    }
}
