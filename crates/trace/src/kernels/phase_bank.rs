//! [`PhaseBank`]: a component's phase function evaluated in every
//! wavelength bin at one cos θ (what a poly real collision needs, physics
//! §2.3 step 4), and sampled per bin where poly samples its lobe.

use medium::table::invert_linear_piece;
use medium::PhaseFunction;

use super::alias::{alias_slots, AliasSlot, TWO_32};
use super::guided::{FastPhase, Guide, KeyMap};
use crate::rng::Rng;

const INV_4PI: f64 = 1.0 / (4.0 * std::f64::consts::PI);

/// How a component's phase function is evaluated in all bins at one cos θ.
/// Chosen once per scene from the per-bin phase functions.
#[derive(Debug, Clone)]
pub enum PhaseBank {
    /// Every bin has the same phase function: one evaluation serves all.
    Shared(FastPhase),
    /// Henyey–Greenstein with a per-bin g: p = (1−g²)/(4π (1+g²−2gμ)^{3/2}).
    Hg {
        /// Asymmetry parameter g of each bin (0 for an isotropic bin).
        g: Vec<f64>,
        /// (1 − g²)/(4π) of each bin.
        norm: Vec<f64>,
        /// 1 + g² of each bin.
        g2p1: Vec<f64>,
        /// 2g of each bin.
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
        /// The common cos θ nodes, increasing.
        nodes: Vec<f64>,
        /// Guided search over `nodes`.
        guide: Guide,
        /// Bins rounded up to a multiple of 4: the row length of `pdf`.
        stride: usize,
        /// p per steradian, node-major: `pdf[i * stride + k]` is bin k at node i (zero-padded).
        pdf: Vec<f64>,
        /// Per-bin alias tables over the node intervals: bin k's at `k * (m − 1)`.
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
            let same_nodes = phases.iter().all(
                |p| matches!(p, PhaseFunction::Tabulated(t) if t.cos_theta() == t0.cos_theta()),
            );
            if same_nodes {
                let m = t0.cos_theta().len();
                let stride = phases.len().div_ceil(4) * 4;
                let mut pdf = vec![0.0; m * stride];
                for (k, p) in phases.iter().enumerate() {
                    if let PhaseFunction::Tabulated(t) = p {
                        for (i, v) in t.pdf_values().iter().enumerate() {
                            pdf[i * stride + k] = *v;
                        }
                    }
                }
                let mut alias = Vec::with_capacity(phases.len() * (m - 1));
                for p in phases {
                    if let PhaseFunction::Tabulated(t) = p {
                        alias.extend(alias_slots(&t.cos_theta(), &t.pdf_values()));
                    }
                }
                return PhaseBank::TabulatedShared {
                    guide: Guide::new(&t0.cos_theta(), m.clamp(16, 4096), KeyMap::ForwardPeak),
                    nodes: t0.cos_theta().to_vec(),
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
    /// ([`medium::table::invert_linear_piece`], as
    /// `TabulatedPhase::sample_cos_theta` does), reading p_i,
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
                let v = rng.uniform();
                Some(invert_linear_piece(c0, c1, p0, p1, v * 0.5 * (p0 + p1)).clamp(-1.0, 1.0))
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
pub(super) mod tests {
    use super::*;
    use medium::phase::TabulatedPhase;
    use medium::table::resample_to_common_nodes;

    /// Forward-peaked, rippled tables on different adaptive node sets (as
    /// per-bin Mie tables are): HG g_k times (1 + 0.3 cos(x_k θ)), for
    /// g_k = 0.8 + 0.015 k and x_k = 40 + 7 k, k = 0 … 8.
    pub(in crate::kernels) fn rippled_tables() -> Vec<PhaseFunction> {
        let rippled = |k: f64| {
            let (hg, x) = (
                PhaseFunction::HenyeyGreenstein { g: 0.8 + 0.015 * k },
                40.0 + 7.0 * k,
            );
            let f = |mu: f64| hg.pdf(mu) * (1.0 + 0.3 * (x * mu.clamp(-1.0, 1.0).acos()).cos());
            PhaseFunction::Tabulated(TabulatedPhase::adaptive(f, x).unwrap())
        };
        (0..9).map(|k| rippled(k as f64)).collect()
    }

    pub(in crate::kernels) fn table(p: &PhaseFunction) -> &TabulatedPhase {
        match p {
            PhaseFunction::Tabulated(t) => t,
            _ => panic!("not a table"),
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
            let values = vec![0.05, 0.07 * s, 0.1, 0.3 / s];
            PhaseFunction::Tabulated(TabulatedPhase::from_nodes(nodes.clone(), values).unwrap())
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

    /// The node-major bank evaluates resampled tables exactly.
    #[test]
    fn bank_evaluates_resampled_tables() {
        let res = resample_to_common_nodes(&rippled_tables()).expect("different nodes: resampled");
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
    }

    #[test]
    fn alias_sampler_draws_the_evaluated_density() {
        let res = resample_to_common_nodes(&rippled_tables()).unwrap();
        let bank = PhaseBank::new(&res);
        let mut rng = Rng::for_batch(42, 0);
        let n = 200_000;
        for k in [0, 4, 8] {
            let t = table(&res[k]);
            let mut cells = [0u64; 20];
            for _ in 0..n {
                let mu = bank.sample_cos_theta(k, &mut rng).unwrap();
                assert!((-1.0..=1.0).contains(&mu));
                cells[((t.cdf_at(mu) * 20.0) as usize).min(19)] += 1;
            }
            testkit::chi2_counts(&cells, &[n as f64 / 20.0; 20])
                .assert_passes(&format!("bin {k}, cells of equal probability"), 1e-4);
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
}
