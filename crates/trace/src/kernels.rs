//! Small sampling kernels of the transport's inner loop: directions
//! (isotropic, cosine, deflection by a phase function), and the evaluation of
//! a component's phase function in every wavelength bin at once (what a poly
//! real collision needs, physics §2.3 step 4).
//!
//! All samplers take their random numbers from [`Rng`] and use no
//! trigonometric calls: azimuths come from a rejection-sampled point of the
//! unit disk (cos φ = (a² − b²)/r², sin φ = 2ab/r²), which is exact.

use geometry::DVec3;
use medium::PhaseFunction;

use crate::rng::Rng;

const INV_4PI: f64 = 1.0 / (4.0 * std::f64::consts::PI);

/// (cos φ, sin φ) of a uniform azimuth φ ∈ [0, 2π).
///
/// (a, b) uniform in the unit disk has angle θ uniform; the doubled angle
/// 2θ = φ is uniform too, and cos 2θ = (a² − b²)/r², sin 2θ = 2ab/r².
#[inline]
pub fn uniform_azimuth(rng: &mut Rng) -> (f64, f64) {
    loop {
        let a = 2.0 * rng.uniform() - 1.0;
        let b = 2.0 * rng.uniform() - 1.0;
        let r2 = a * a + b * b;
        if r2 <= 1.0 && r2 > 1e-300 {
            let inv = 1.0 / r2;
            return ((a * a - b * b) * inv, 2.0 * a * b * inv);
        }
    }
}

/// A uniform direction on the unit sphere (pdf 1/4π per steradian).
#[inline]
pub fn isotropic_direction(rng: &mut Rng) -> DVec3 {
    let z = 1.0 - 2.0 * rng.uniform();
    let s = (1.0 - z * z).max(0.0).sqrt();
    let (c, sn) = uniform_azimuth(rng);
    DVec3::new(s * c, s * sn, z)
}

/// A cosine-weighted direction in the hemisphere around +z (pdf cos θ/π):
/// Malley's method, cos² θ = 1 − u.
#[inline]
pub fn cosine_hemisphere_up(rng: &mut Rng) -> DVec3 {
    let u = rng.uniform();
    let s = u.sqrt();
    let z = (1.0 - u).max(0.0).sqrt();
    let (c, sn) = uniform_azimuth(rng);
    DVec3::new(s * c, s * sn, z)
}

/// An orthonormal basis (b1, b2) completing the unit vector n
/// (Duff et al. 2017, "Building an orthonormal basis, revisited", JCGT 6(1)).
#[inline]
pub fn orthonormal_basis(n: DVec3) -> (DVec3, DVec3) {
    let sign = 1.0f64.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        DVec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        DVec3::new(b, sign + n.y * n.y * a, -n.y),
    )
}

/// The direction deflected from `dir` by polar angle cos θ and a uniform azimuth.
#[inline(always)]
pub fn deflect(dir: DVec3, cos_theta: f64, rng: &mut Rng) -> DVec3 {
    let (c, s) = uniform_azimuth(rng);
    let sin_theta = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
    let (b1, b2) = orthonormal_basis(dir);
    let d = sin_theta * (c * b1 + s * b2) + cos_theta * dir;
    // Renormalise against the slow drift of repeated rotations: |d|² = 1 + ε
    // with ε of rounding size, and (3 − |d|²)/2 = 1/|d| + O(ε²).
    d * (1.5 - 0.5 * d.length_squared())
}

/// How a component's phase function is evaluated in all bins at one cos θ.
/// Chosen once per scene from the per-bin phase functions.
#[derive(Debug, Clone)]
pub enum PhaseBank {
    /// Every bin has the same phase function: one evaluation serves all.
    Shared(FastPhase),
    /// Henyey–Greenstein with a per-bin g: p = (1−g²)/(4π (1+g²−2gμ)^{3/2}).
    Hg {
        g: Vec<f64>,
        norm: Vec<f64>,
        g2p1: Vec<f64>,
        two_g: Vec<f64>,
    },
    /// Tabulated in every bin on one common set of cos θ nodes: one guided
    /// search for the node interval and one lerp weight serve all bins, in a
    /// single contiguous (vectorisable) pass. Stored node-major:
    /// `pdf[i * stride + k]` is bin k at node i (`stride` = bins rounded up
    /// to a multiple of 4, zero-padded), so the two rows an evaluation reads
    /// are adjacent runs of memory.
    ///
    /// It also samples: `alias[k * (m − 1) ..]` is bin k's Walker alias table
    /// over its m − 1 intervals (see [`PhaseBank::sample_cos_theta`]).
    TabulatedShared {
        nodes: Vec<f64>,
        guide: Guide,
        stride: usize,
        pdf: Vec<f64>,
        alias: Vec<AliasSlot>,
    },
    /// Anything else: evaluated bin by bin (tabulated ones through guides).
    PerBin(Vec<FastPhase>),
}

impl PhaseBank {
    /// Picks the cheapest exact evaluation strategy for `phases` (one per bin).
    pub fn new(phases: &[PhaseFunction]) -> Self {
        let first = &phases[0];
        if phases.iter().all(|p| p == first) {
            return PhaseBank::Shared(FastPhase::new(first));
        }
        if phases.iter().all(|p| {
            matches!(
                p,
                PhaseFunction::HenyeyGreenstein { .. } | PhaseFunction::Isotropic
            )
        }) {
            let g: Vec<f64> = phases
                .iter()
                .map(|p| match p {
                    PhaseFunction::HenyeyGreenstein { g } => *g,
                    _ => 0.0,
                })
                .collect();
            return PhaseBank::Hg {
                norm: g.iter().map(|g| INV_4PI * (1.0 - g * g)).collect(),
                g2p1: g.iter().map(|g| 1.0 + g * g).collect(),
                two_g: g.iter().map(|g| 2.0 * g).collect(),
                g,
            };
        }
        if let PhaseFunction::Tabulated(t0) = first {
            let same_nodes = phases
                .iter()
                .all(|p| matches!(p, PhaseFunction::Tabulated(t) if t.cos_theta == t0.cos_theta));
            if same_nodes {
                let m = t0.cos_theta.len();
                let stride = phases.len().div_ceil(4) * 4;
                let mut pdf = vec![0.0; m * stride];
                for (k, p) in phases.iter().enumerate() {
                    if let PhaseFunction::Tabulated(t) = p {
                        for (i, v) in t.pdf.iter().enumerate() {
                            pdf[i * stride + k] = *v;
                        }
                    }
                }
                let mut alias = Vec::with_capacity(phases.len() * (m - 1));
                for p in phases {
                    if let PhaseFunction::Tabulated(t) = p {
                        alias.extend(alias_slots(&t.cos_theta, &t.pdf));
                    }
                }
                return PhaseBank::TabulatedShared {
                    guide: Guide::new(&t0.cos_theta, m.clamp(16, 4096), KeyMap::ForwardPeak),
                    nodes: t0.cos_theta.clone(),
                    stride,
                    pdf,
                    alias,
                };
            }
        }
        PhaseBank::PerBin(phases.iter().map(FastPhase::new).collect())
    }

    /// The single value every bin shares, if the function is the same in all bins.
    #[inline]
    pub fn shared_value(&self, cos_theta: f64) -> Option<f64> {
        match self {
            PhaseBank::Shared(p) => Some(p.pdf(cos_theta)),
            _ => None,
        }
    }

    /// For [`PhaseBank::TabulatedShared`], cos θ drawn from bin k's
    /// table in O(1): the interval i by Walker's alias method (Vose 1991,
    /// "A linear algorithm for generating random numbers with a given
    /// distribution", IEEE TSE 17(9)) over the interval probabilities
    /// P_i = 2π h_i (p_i + p_{i+1})/2 (one slot, one cache line), then the
    /// position in the interval by inverting the linear density exactly
    /// (the same root as `TabulatedPhase::sample_cos_theta`), reading p_i,
    /// p_{i+1} from the node-major rows that [`Self::eval_all`] reads next.
    /// So the density drawn is exactly the piecewise-linear one `eval_all`
    /// evaluates (to rounding). `None` for the other banks.
    #[inline]
    pub fn sample_cos_theta(&self, k: usize, rng: &mut Rng) -> Option<f64> {
        match self {
            PhaseBank::TabulatedShared {
                nodes,
                stride,
                pdf,
                alias,
                ..
            } => {
                let m1 = nodes.len() - 1;
                let slots = &alias[k * m1..(k + 1) * m1];
                let x = rng.uniform() * m1 as f64;
                let j = (x as usize).min(m1 - 1);
                let slot = slots[j];
                let i = if (x - j as f64) * TWO_32 < slot.threshold as f64 {
                    j
                } else {
                    slot.alias as usize
                };
                let (c0, c1) = (nodes[i], nodes[i + 1]);
                let (p0, p1) = (pdf[i * stride + k], pdf[(i + 1) * stride + k]);
                Some(invert_linear(c0, c1, p0, p1, rng.uniform()))
            }
            _ => None,
        }
    }

    /// Writes p_k(cos θ) per steradian for every bin k into `out`.
    pub fn eval_all(&self, cos_theta: f64, out: &mut [f64]) {
        match self {
            PhaseBank::Shared(p) => out.fill(p.pdf(cos_theta)),
            PhaseBank::Hg {
                norm, g2p1, two_g, ..
            } => {
                for (((o, nrm), a), b) in out.iter_mut().zip(norm).zip(g2p1).zip(two_g) {
                    let d = a - b * cos_theta;
                    *o = nrm / (d * d.sqrt());
                }
            }
            PhaseBank::TabulatedShared {
                nodes,
                guide,
                stride,
                pdf,
                ..
            } => {
                // The same interval and weight as `TabulatedPhase::pdf`.
                let m = nodes.len();
                let i = guide.find(nodes, cos_theta).clamp(1, m - 1) - 1;
                let t = ((cos_theta - nodes[i]) / (nodes[i + 1] - nodes[i])).clamp(0.0, 1.0);
                let row0 = &pdf[i * stride..(i + 1) * stride];
                let row1 = &pdf[(i + 1) * stride..(i + 2) * stride];
                for ((o, a), b) in out.iter_mut().zip(row0).zip(row1) {
                    *o = a + t * (b - a);
                }
            }
            PhaseBank::PerBin(ps) => {
                for (o, p) in out.iter_mut().zip(ps) {
                    *o = p.pdf(cos_theta);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use medium::phase::TabulatedPhase;

    #[test]
    fn azimuth_is_uniform_and_unit() {
        let mut rng = Rng::for_batch(5, 0);
        let n = 200_000;
        let mut bins = [0u32; 8];
        for _ in 0..n {
            let (c, s) = uniform_azimuth(&mut rng);
            assert!((c * c + s * s - 1.0).abs() < 1e-12);
            let phi = s.atan2(c).rem_euclid(2.0 * std::f64::consts::PI);
            bins[((phi / (2.0 * std::f64::consts::PI) * 8.0) as usize).min(7)] += 1;
        }
        // Chi-square with 7 degrees of freedom: the 0.9999 quantile is 29.9.
        let e = n as f64 / 8.0;
        let chi2: f64 = bins.iter().map(|&o| (o as f64 - e).powi(2) / e).sum();
        assert!(chi2 < 29.9, "chi2 = {chi2}, bins {bins:?}");
    }

    #[test]
    fn cosine_hemisphere_matches_its_pdf() {
        // cos θ of a Lambertian direction: P(cos θ ≤ μ) = μ²; chi-square over 10 bins of μ².
        let mut rng = Rng::for_batch(6, 0);
        let n = 200_000;
        let mut bins = [0u32; 10];
        for _ in 0..n {
            let d = cosine_hemisphere_up(&mut rng);
            assert!(d.z >= 0.0 && (d.length() - 1.0).abs() < 1e-12);
            bins[((d.z * d.z * 10.0) as usize).min(9)] += 1;
        }
        let e = n as f64 / 10.0;
        let chi2: f64 = bins.iter().map(|&o| (o as f64 - e).powi(2) / e).sum();
        // 9 degrees of freedom, 0.9999 quantile 33.7.
        assert!(chi2 < 33.7, "chi2 = {chi2}");
    }

    #[test]
    fn deflection_keeps_the_angle() {
        let mut rng = Rng::for_batch(7, 0);
        for &d in &[
            DVec3::Z,
            DVec3::NEG_Z,
            DVec3::new(0.3, -0.4, 0.866_025_403_784_438_6).normalize(),
            DVec3::X,
        ] {
            let (b1, b2) = orthonormal_basis(d);
            assert!(b1.dot(d).abs() < 1e-12 && b2.dot(d).abs() < 1e-12 && b1.dot(b2).abs() < 1e-12);
            for &mu in &[0.9, 0.0, -0.7] {
                let o = deflect(d, mu, &mut rng);
                assert!((o.dot(d) - mu).abs() < 1e-12 && (o.length() - 1.0).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn phase_banks_agree_with_direct_evaluation() {
        let hg: Vec<PhaseFunction> = (0..5)
            .map(|k| PhaseFunction::HenyeyGreenstein {
                g: 0.1 + 0.2 * k as f64,
            })
            .collect();
        let bank = PhaseBank::new(&hg);
        assert!(matches!(bank, PhaseBank::Hg { .. }));
        let mut out = vec![0.0; 5];
        for &mu in &[-1.0, -0.3, 0.2, 0.99, 1.0] {
            bank.eval_all(mu, &mut out);
            for k in 0..5 {
                assert!((out[k] - hg[k].pdf(mu)).abs() < 1e-12 * hg[k].pdf(mu));
            }
        }
        let nodes = vec![-1.0, 0.0, 0.5, 1.0];
        let tab = |s: f64| {
            PhaseFunction::Tabulated(TabulatedPhase {
                cos_theta: nodes.clone(),
                pdf: vec![0.05 * s, 0.07 * s, 0.1 * s, 0.3 * s],
                cdf: vec![0.0, 0.3, 0.6, 1.0],
                g: 0.2,
            })
        };
        let tabs = vec![tab(1.0), tab(1.1), tab(0.9)];
        let bank = PhaseBank::new(&tabs);
        assert!(matches!(bank, PhaseBank::TabulatedShared { .. }));
        let mut out = vec![0.0; 3];
        for &mu in &[-1.0, -0.5, 0.25, 0.75, 1.0] {
            bank.eval_all(mu, &mut out);
            for k in 0..3 {
                assert!((out[k] - tabs[k].pdf(mu)).abs() < 1e-14);
            }
        }
        let same = vec![PhaseFunction::HenyeyGreenstein { g: 0.85 }; 4];
        assert!(PhaseBank::new(&same).shared_value(0.3).is_some());
    }
}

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
    pub table: medium::phase::TabulatedPhase,
    by_u: Guide,
    by_mu: Guide,
}

impl GuidedTable {
    pub fn new(table: &medium::phase::TabulatedPhase) -> Self {
        let cells = table.cos_theta.len().clamp(16, 4096);
        let by_u = Guide::new(&table.cdf, cells, KeyMap::Unit);
        let by_mu = Guide::new(&table.cos_theta, cells, KeyMap::ForwardPeak);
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
        let n = t.cdf.len();
        let i = self.by_u.find(&t.cdf, u).clamp(1, n - 1) - 1;
        let (c0, c1) = (t.cos_theta[i], t.cos_theta[i + 1]);
        let (p0, p1) = (t.pdf[i], t.pdf[i + 1]);
        let h = c1 - c0;
        let target = ((u - t.cdf[i]) / (2.0 * std::f64::consts::PI * h)).max(0.0);
        let disc = (p0 * p0 + 2.0 * (p1 - p0) * target).max(0.0);
        let den = p0 + disc.sqrt();
        let tt = if den > 0.0 { 2.0 * target / den } else { 0.5 };
        (c0 + tt.clamp(0.0, 1.0) * h).clamp(-1.0, 1.0)
    }

    /// Same as `TabulatedPhase::pdf`.
    #[inline]
    pub fn pdf(&self, cos_theta: f64) -> f64 {
        let t = &self.table;
        let n = t.cos_theta.len();
        let i = self.by_mu.find(&t.cos_theta, cos_theta).clamp(1, n - 1) - 1;
        let (c0, c1) = (t.cos_theta[i], t.cos_theta[i + 1]);
        let tt = ((cos_theta - c0) / (c1 - c0)).clamp(0.0, 1.0);
        t.pdf[i] + tt * (t.pdf[i + 1] - t.pdf[i])
    }
}

/// A phase function prepared for the inner loop: tabulated ones get guides
/// (mono samples from [`PhaseSamplers`] instead).
#[derive(Debug, Clone)]
pub enum FastPhase {
    Plain(PhaseFunction),
    Guided(Box<GuidedTable>),
}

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
/// ([`invert_linear`]). That density is the table's to about 1e-7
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
        let n = t.cdf.len();
        if n > usize::from(u16::MAX) + 1 {
            return Err(SamplerError::TooManyNodes(n));
        }
        let total = t.cdf[n - 1];
        // F_i in 2⁻³² units, monotone; interior nodes stay below 2³².
        let fixed: Vec<u64> = (0..n)
            .map(|i| {
                if i == n - 1 {
                    1u64 << 32
                } else {
                    ((t.cdf[i] / total * TWO_32_F64).round() as u64).min((1u64 << 32) - 1)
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
            one_minus_mu: (1.0 - t.cos_theta[i]) as f32,
            pdf: t.pdf[i] as f32,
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

impl FastPhase {
    pub fn new(p: &PhaseFunction) -> Self {
        match p {
            PhaseFunction::Tabulated(t) => FastPhase::Guided(Box::new(GuidedTable::new(t))),
            other => FastPhase::Plain(other.clone()),
        }
    }

    #[inline]
    pub fn sample_cos_theta(&self, u: f64) -> f64 {
        match self {
            FastPhase::Plain(p) => p.sample_cos_theta(u),
            FastPhase::Guided(g) => g.sample_cos_theta(u),
        }
    }

    #[inline]
    pub fn pdf(&self, cos_theta: f64) -> f64 {
        match self {
            FastPhase::Plain(p) => p.pdf(cos_theta),
            FastPhase::Guided(g) => g.pdf(cos_theta),
        }
    }
}

#[cfg(test)]
mod guide_tests {
    use super::*;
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
            t.cos_theta[5],
            t.cos_theta[t.cos_theta.len() - 2],
        ] {
            assert_eq!(g.pdf(x).to_bits(), direct.pdf(x).to_bits());
        }
        for &u in &[0.0, t.cdf[3], 0.999_999_999] {
            assert_eq!(
                g.sample_cos_theta(u).to_bits(),
                direct.sample_cos_theta(u).to_bits()
            );
        }
    }
}

/// Largest relative deviation of a resampled table from the original
/// piecewise-linear table that [`resample_to_common_nodes`] accepts
/// (wherever the interval also carries a probability error above
/// [`RESAMPLE_PROB_TOL`]).
pub const RESAMPLE_REL_TOL: f64 = 1e-3;
/// Probability 2π h |Δp| below which an interval's deviation is ignored.
pub const RESAMPLE_PROB_TOL: f64 = 1e-8;
/// Node budget of a common node set (refinement stops there).
pub const RESAMPLE_MAX_NODES: usize = 100_000;

/// Per-bin tabulated phase functions with *different* node sets, resampled
/// onto one common cos θ node set, so that a poly real collision evaluates
/// all bins with one search ([`PhaseBank::TabulatedShared`]).
///
/// # Why the estimator stays unbiased
/// The poly update divides (through the spectrum's normaliser S′ = Σ w′,
/// see `transport`) by the mixture density Σ_k P_k p_k(s′) evaluated with
/// the *same* p_k that builds w′. That division is exact only if the
/// direction really was drawn from that mixture, i.e. if every bin's lobe is
/// sampled from the very density that is evaluated for every bin — keeping
/// the exact per-bin tables for sampling while evaluating resampled ones
/// would bias the result by the (small) resampling error in every collision.
/// So in poly the resampled tables *replace* the originals for both
/// sampling and evaluation: each is a `TabulatedPhase::from_nodes` table
/// (the exact piecewise-linear interpolant of its node values, exactly
/// normalised), evaluated by [`PhaseBank::eval_all`] and sampled by
/// [`PhaseBank::sample_cos_theta`] (alias table over the same intervals,
/// exact inverse of the same linear pieces). (The other unbiased option —
/// sample the exact per-bin tables and evaluate them exactly — needs the
/// exact density of *every* bin at s′, i.e. the 81 searches this avoids.)
/// Mono samples the original tables (faster there: they are smaller); the
/// modes' phase functions then differ by the resampling error below, which
/// `transport_modes` cannot resolve at 4σ.
///
/// # What is approximated
/// The resampled table of bin k takes the original table's values at the
/// common nodes (then renormalises). Starting from the nodes of the finest
/// bin, every interval in which *some* bin's original table (at its own
/// nodes inside the interval, where the deviation of two piecewise-linear
/// functions peaks) departs from the interpolant by more than
/// [`RESAMPLE_REL_TOL`] of its value, with a probability error above
/// [`RESAMPLE_PROB_TOL`], is bisected in θ, until none does (or the node
/// budget is spent). The Mie tables themselves are accurate to 2e-3
/// (`medium::phase::TabulatedPhase::adaptive_batch`), so this adds no error
/// of a new order; `resampling_keeps_the_tables` checks the L1 distance and
/// the g of every bin.
///
/// Returns `None` when there is nothing to do (not all bins tabulated, or
/// all on the same nodes already).
pub fn resample_to_common_nodes(phases: &[PhaseFunction]) -> Option<Vec<PhaseFunction>> {
    let tabs: Vec<&medium::phase::TabulatedPhase> = phases
        .iter()
        .map(|p| match p {
            PhaseFunction::Tabulated(t) => Some(t),
            _ => None,
        })
        .collect::<Option<Vec<_>>>()?;
    let first = tabs.first()?;
    if tabs.iter().all(|t| t.cos_theta == first.cos_theta) {
        return None;
    }
    let finest = tabs.iter().max_by_key(|t| t.cos_theta.len())?;
    let mut nodes = finest.cos_theta.clone();
    let two_pi = 2.0 * std::f64::consts::PI;
    for _level in 0..30 {
        let mut split = vec![false; nodes.len() - 1];
        for t in &tabs {
            let vals = values_at(t, &nodes);
            let (x, p) = (&t.cos_theta, &t.pdf);
            let mut j = 0;
            for i in 0..nodes.len() - 1 {
                let (a, b) = (nodes[i], nodes[i + 1]);
                while j < x.len() && x[j] <= a {
                    j += 1;
                }
                if split[i] {
                    continue;
                }
                let h = b - a;
                let mut jj = j;
                while jj < x.len() && x[jj] < b {
                    let lin = vals[i] + (vals[i + 1] - vals[i]) * (x[jj] - a) / h;
                    let err = (p[jj] - lin).abs();
                    if err > RESAMPLE_REL_TOL * p[jj].max(lin)
                        && two_pi * h * err > RESAMPLE_PROB_TOL
                    {
                        split[i] = true;
                        break;
                    }
                    jj += 1;
                }
            }
        }
        let count = split.iter().filter(|&&s| s).count();
        if count == 0 || nodes.len() + count > RESAMPLE_MAX_NODES {
            break;
        }
        let mut next = Vec::with_capacity(nodes.len() + count);
        for i in 0..nodes.len() - 1 {
            next.push(nodes[i]);
            if split[i] {
                let (ta, tb) = (
                    nodes[i].clamp(-1.0, 1.0).acos(),
                    nodes[i + 1].clamp(-1.0, 1.0).acos(),
                );
                let mid = (0.5 * (ta + tb)).cos();
                if mid > nodes[i] && mid < nodes[i + 1] {
                    next.push(mid);
                }
            }
        }
        next.push(nodes[nodes.len() - 1]);
        if next.len() == nodes.len() {
            break;
        }
        nodes = next;
    }
    tabs.iter()
        .map(|t| {
            medium::phase::TabulatedPhase::from_nodes(nodes.clone(), values_at(t, &nodes))
                .ok()
                .map(PhaseFunction::Tabulated)
        })
        .collect()
}

/// The piecewise-linear table `t` at the increasing points `xs` (the same
/// interval choice and weight as `TabulatedPhase::pdf`, by a merged walk).
fn values_at(t: &medium::phase::TabulatedPhase, xs: &[f64]) -> Vec<f64> {
    let (c, p) = (&t.cos_theta, &t.pdf);
    let n = c.len();
    let mut j = 0;
    xs.iter()
        .map(|&x| {
            while j + 2 < n && c[j + 1] <= x {
                j += 1;
            }
            let w = ((x - c[j]) / (c[j + 1] - c[j])).clamp(0.0, 1.0);
            p[j] + w * (p[j + 1] - p[j])
        })
        .collect()
}

/// One slot of a Walker alias table (8 bytes: eight slots per cache line):
/// keep the slot's own interval if the fractional part of u·m is below
/// `threshold` · 2⁻³², else take `alias`. The fixed-point threshold moves at
/// most 2⁻³³ of each slot's 1/m share of probability between the slot's two
/// intervals, so the distribution drawn differs from the exact one by a
/// total variation below 2⁻³³ ≈ 1.2e-10 (far below any Monte Carlo error).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AliasSlot {
    pub threshold: u32,
    pub alias: u32,
}

/// 2³² as f64 (fixed-point scale of [`AliasSlot::threshold`]).
const TWO_32: f64 = 4_294_967_296.0;

/// The alias table (Vose 1991) of the intervals of a piecewise-linear
/// density with nodes `x` and values `p`: interval i has probability
/// ∝ (x_{i+1} − x_i)(p_i + p_{i+1}) (the exact integral of the linear pdf).
pub fn alias_slots(x: &[f64], p: &[f64]) -> Vec<AliasSlot> {
    let m = x.len() - 1;
    let mass: Vec<f64> = (0..m)
        .map(|i| (x[i + 1] - x[i]) * (p[i] + p[i + 1]))
        .collect();
    discrete_alias(&mass)
}

/// A discrete distribution ∝ `weights` (non-negative, finite) drawn in O(1)
/// and without a data-dependent branch: Walker's alias method (Vose 1991),
/// the slot from the high 32 bits of one 64-bit random number, the choice
/// within it from the low 32 ([`DiscreteAlias::draw`]). Entries of weight 0
/// are never drawn; all-zero weights give the uniform distribution (a row
/// that is never used).
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteAlias {
    slots: Vec<AliasSlot>,
}

impl DiscreteAlias {
    pub fn new(weights: &[f64]) -> Self {
        Self {
            slots: discrete_alias(weights),
        }
    }

    /// An index drawn ∝ the weights.
    #[inline(always)]
    pub fn draw(&self, rng: &mut Rng) -> usize {
        draw_alias(&self.slots, rng.next_u64())
    }
}

/// Index drawn from alias `slots` with the 64 random bits `r`.
#[inline(always)]
pub fn draw_alias(slots: &[AliasSlot], r: u64) -> usize {
    let m = slots.len() as u64;
    let j = (((r >> 32) * m) >> 32) as usize;
    let s = slots[j];
    if (r as u32) < s.threshold {
        j
    } else {
        s.alias as usize
    }
}

/// The alias slots of a discrete distribution ∝ `mass`.
pub fn discrete_alias(mass: &[f64]) -> Vec<AliasSlot> {
    let m = mass.len();
    let total: f64 = mass.iter().sum();
    if !(total > 0.0) {
        return (0..m)
            .map(|i| AliasSlot {
                threshold: u32::MAX,
                alias: i as u32,
            })
            .collect();
    }
    let mut q: Vec<f64> = mass.iter().map(|v| v * m as f64 / total).collect();
    // A threshold of 1 (u32::MAX + 1) is stored as the slot aliasing itself.
    let mut slots: Vec<AliasSlot> = (0..m)
        .map(|i| AliasSlot {
            threshold: u32::MAX,
            alias: i as u32,
        })
        .collect();
    let (mut small, mut large): (Vec<usize>, Vec<usize>) = (0..m).partition(|&i| q[i] < 1.0);
    while let (Some(&s), Some(&l)) = (small.last(), large.last()) {
        small.pop();
        slots[s] = AliasSlot {
            threshold: (q[s].max(0.0) * TWO_32).round().min(u32::MAX as f64) as u32,
            alias: l as u32,
        };
        q[l] = (q[l] + q[s]) - 1.0;
        if q[l] < 1.0 {
            large.pop();
            small.push(l);
        }
    }
    // Whatever is left holds (to rounding) probability exactly one slot.
    slots
}

/// cos θ at fraction v of the probability of the interval [c0, c1] of a
/// linear density p0 → p1: with T = v (p0 + p1)/2 the root of
/// p0 t + (p1 − p0) t²/2 = T is t = 2T / (p0 + √(p0² + 2 (p1 − p0) T)).
#[inline]
pub fn invert_linear(c0: f64, c1: f64, p0: f64, p1: f64, v: f64) -> f64 {
    let h = c1 - c0;
    let target = v * 0.5 * (p0 + p1);
    let disc = (p0 * p0 + 2.0 * (p1 - p0) * target).max(0.0);
    let den = p0 + disc.sqrt();
    let t = if den > 0.0 { 2.0 * target / den } else { 0.5 };
    (c0 + t.clamp(0.0, 1.0) * h).clamp(-1.0, 1.0)
}

#[cfg(test)]
mod common_node_tests {
    use super::*;
    use medium::phase::TabulatedPhase;

    /// Forward-peaked, rippled tables on different adaptive node sets (as
    /// per-bin Mie tables are): HG g_k times (1 + 0.3 cos(x_k θ)).
    fn rippled_tables() -> Vec<PhaseFunction> {
        (0..9)
            .map(|k| {
                let g = 0.8 + 0.015 * k as f64;
                let x = 40.0 + 7.0 * k as f64;
                let hg = PhaseFunction::HenyeyGreenstein { g };
                PhaseFunction::Tabulated(
                    TabulatedPhase::adaptive(
                        |mu| hg.pdf(mu) * (1.0 + 0.3 * (x * mu.clamp(-1.0, 1.0).acos()).cos()),
                        x,
                    )
                    .unwrap(),
                )
            })
            .collect()
    }

    fn table(p: &PhaseFunction) -> &TabulatedPhase {
        match p {
            PhaseFunction::Tabulated(t) => t,
            _ => panic!("not a table"),
        }
    }

    /// The resampled tables stay within the stated tolerance of the
    /// originals (L1 distance over the sphere, g), share one node set, and
    /// the node-major bank evaluates exactly them.
    #[test]
    fn resampling_keeps_the_tables() {
        let orig = rippled_tables();
        assert!(table(&orig[0]).cos_theta != table(&orig[1]).cos_theta);
        let res = resample_to_common_nodes(&orig).expect("different nodes: resampled");
        let nodes = &table(&res[0]).cos_theta;
        for (a, b) in orig.iter().zip(&res) {
            let (a, b) = (table(a), table(b));
            assert_eq!(&b.cos_theta, nodes);
            // |a − b| is piecewise linear on the union of both node sets.
            let mut xs: Vec<f64> = a.cos_theta.iter().chain(nodes).cloned().collect();
            xs.sort_by(|x, y| x.partial_cmp(y).unwrap());
            xs.dedup();
            let d: Vec<f64> = xs.iter().map(|&x| (a.pdf(x) - b.pdf(x)).abs()).collect();
            let l1: f64 = 2.0
                * std::f64::consts::PI
                * xs.windows(2)
                    .zip(d.windows(2))
                    .map(|(x, d)| 0.5 * (x[1] - x[0]) * (d[0] + d[1]))
                    .sum::<f64>();
            // Pointwise relative deviation ≤ 1e-3 where it matters bounds L1 by ~1e-3.
            assert!(l1 < 1e-3, "L1 = {l1}");
            assert!((a.g - b.g).abs() < 1e-4, "g {} vs {}", a.g, b.g);
        }
        let bank = PhaseBank::new(&res);
        assert!(matches!(bank, PhaseBank::TabulatedShared { .. }));
        let mut out = vec![0.0; res.len()];
        let mut rng = Rng::for_batch(41, 0);
        for _ in 0..20_000 {
            let mu = 1.0 - 2.0 * rng.uniform().powi(3);
            bank.eval_all(mu, &mut out);
            for (o, p) in out.iter().zip(&res) {
                assert!((o - p.pdf(mu)).abs() <= 1e-13 * p.pdf(mu), "μ = {mu}");
            }
        }
        assert!(resample_to_common_nodes(&res).is_none(), "already common");
    }

    /// The alias sampler of the bank draws the density the bank evaluates:
    /// chi-square over 20 cells of equal probability of each bin's table.
    #[test]
    fn alias_sampler_draws_the_evaluated_density() {
        let res = resample_to_common_nodes(&rippled_tables()).unwrap();
        let bank = PhaseBank::new(&res);
        let mut rng = Rng::for_batch(42, 0);
        let n = 200_000;
        for k in [0, 4, 8] {
            let t = table(&res[k]);
            let mut cells = [0u32; 20];
            for _ in 0..n {
                let mu = bank.sample_cos_theta(k, &mut rng).unwrap();
                assert!((-1.0..=1.0).contains(&mu));
                cells[((t.cdf_at(mu) * 20.0) as usize).min(19)] += 1;
            }
            let e = n as f64 / 20.0;
            let chi2: f64 = cells.iter().map(|&o| (o as f64 - e).powi(2) / e).sum();
            // 19 degrees of freedom: the 0.9999 quantile is 50.8.
            assert!(chi2 < 50.8, "bin {k}: chi2 = {chi2}, {cells:?}");
        }
        // The forward peak in detail: P(μ > 0.99) against the table.
        let t = table(&res[8]);
        let p = 1.0 - t.cdf_at(0.99);
        let hits = (0..n)
            .filter(|_| bank.sample_cos_theta(8, &mut rng).unwrap() > 0.99)
            .count() as f64;
        let sigma = (n as f64 * p * (1.0 - p)).sqrt();
        assert!(
            (hits - n as f64 * p).abs() < 4.0 * sigma,
            "{hits} vs {}",
            n as f64 * p
        );
    }

    /// The compact sampler of mono draws its table's density: its
    /// intervals carry the table's interval probabilities to the 2⁻³² of the
    /// fixed point, its end values the table's to f32 rounding (so its
    /// total-variation distance from the table is of order 1e-7); and
    /// draws follow it (chi-square over 20 cells of equal probability, the
    /// forward peak within 4σ).
    #[test]
    fn compact_samplers_match_the_table() {
        let tabs: Vec<PhaseFunction> = rippled_tables().into_iter().step_by(4).collect();
        let mut slots = tabs.clone();
        slots.push(PhaseFunction::HenyeyGreenstein { g: 0.6 });
        let s = PhaseSamplers::new(&slots).unwrap();
        for (k, p) in tabs.iter().enumerate() {
            let t = table(p);
            let mut tv = 0.0;
            for i in 0..t.cos_theta.len() - 1 {
                let (mass, [m0, q0], [m1, q1]) = s.interval(k, i).unwrap();
                let exact = t.cdf[i + 1] - t.cdf[i];
                assert!((mass - exact).abs() <= 1.0 / TWO_32, "bin {k} interval {i}");
                assert!((m0 - t.cos_theta[i]).abs() <= 1e-7 * (1.0 - t.cos_theta[i]).max(1e-300));
                assert!(
                    (m1 - t.cos_theta[i + 1]).abs()
                        <= 1e-7 * (1.0 - t.cos_theta[i + 1]).max(1e-300) + 1e-300
                );
                assert!(
                    (q0 - t.pdf[i]).abs() <= 1e-7 * t.pdf[i]
                        && (q1 - t.pdf[i + 1]).abs() <= 1e-7 * t.pdf[i + 1]
                );
                // Within the interval both densities are linear with the
                // same mass; their shapes differ by the f32 rounding of the
                // end values: a TV bound of the relative error of the ratio.
                tv += (mass - exact).abs() + exact * 2e-7;
            }
            assert!(tv < 1e-5, "bin {k}: TV bound {tv}");
            assert!(s.interval(k, t.cos_theta.len() - 1).is_none());

            let mut rng = Rng::for_batch(43, k as u64);
            let n = 200_000;
            let mut cells = [0u32; 20];
            let mut fwd = 0u32;
            for _ in 0..n {
                let mu = s.sample_cos_theta(k, &mut rng);
                assert!((-1.0..=1.0).contains(&mu));
                cells[((t.cdf_at(mu) * 20.0) as usize).min(19)] += 1;
                fwd += (mu > 0.995) as u32;
            }
            let e = n as f64 / 20.0;
            let chi2: f64 = cells.iter().map(|&o| (o as f64 - e).powi(2) / e).sum();
            // 19 degrees of freedom: the 0.9999 quantile is 50.8.
            assert!(chi2 < 50.8, "bin {k}: chi2 = {chi2}, {cells:?}");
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

    /// A table whose whole mass lies in its last interval, and one with
    /// zero-mass intervals, are drawn where their mass is.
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

    /// Alias tables reproduce their interval probabilities exactly (to the
    /// fixed-point threshold), zero-probability intervals included.
    #[test]
    fn alias_slots_carry_the_interval_masses() {
        let x = [-1.0, -0.5, 0.0, 0.2, 0.9, 1.0];
        let p = [0.0, 0.0, 0.3, 2.0, 0.1, 5.0];
        let slots = alias_slots(&x, &p);
        let m = slots.len();
        let mut got = vec![0.0; m];
        for (j, s) in slots.iter().enumerate() {
            let keep = s.threshold as f64 / TWO_32;
            got[j] += keep / m as f64;
            got[s.alias as usize] += (1.0 - keep) / m as f64;
        }
        let mass: Vec<f64> = (0..m)
            .map(|i| (x[i + 1] - x[i]) * (p[i] + p[i + 1]))
            .collect();
        let total: f64 = mass.iter().sum();
        for i in 0..m {
            assert!((got[i] - mass[i] / total).abs() < 1e-9, "{i}: {got:?}");
        }
        assert_eq!(got[0], 0.0);
    }
}
