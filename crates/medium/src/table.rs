//! Operations on piecewise-linear tables: the exact inversion of one linear
//! piece of a density (the sampling primitive of every tabulated phase
//! sampler, here and in the transport), and the resampling of per-bin phase
//! tables onto one common node set.

use crate::phase::{PhaseFunction, TabulatedPhase};

/// The point x ∈ [x0, x1] of a linear density p0 → p1 on [x0, x1] where
/// the mass from x0 reaches `mass` (in units of the interval's width:
/// ∫_{x0}^{x} p = mass · (x1 − x0)). With t = (x − x0)/h the mass is
/// p0 t + (p1 − p0) t²/2, and its cancellation-free root is
/// t = 2 mass / (p0 + √(p0² + 2 (p1 − p0) mass)), clamped to [0, 1]
/// (t = 1/2 where the density is zero at both ends).
#[inline(always)]
pub fn invert_linear_piece(x0: f64, x1: f64, p0: f64, p1: f64, mass: f64) -> f64 {
    let h = x1 - x0;
    let disc = (p0 * p0 + 2.0 * (p1 - p0) * mass).max(0.0);
    let den = p0 + disc.sqrt();
    let t = if den > 0.0 { 2.0 * mass / den } else { 0.5 };
    x0 + t.clamp(0.0, 1.0) * h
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
/// all bins with one search (the transport's node-major phase bank).
///
/// # Why the estimator stays unbiased
/// The poly update divides (through the spectrum's normaliser S′ = Σ w′,
/// see `trace::transport`) by the mixture density Σ_k P_k p_k(s′) evaluated with
/// the *same* p_k that builds w′. That division is exact only if the
/// direction really was drawn from that mixture, i.e. if every bin's lobe is
/// sampled from the very density that is evaluated for every bin — keeping
/// the exact per-bin tables for sampling while evaluating resampled ones
/// would bias the result by the (small) resampling error in every collision.
/// So in poly the resampled tables *replace* the originals for both
/// sampling and evaluation: each is a `TabulatedPhase::from_nodes` table
/// (the exact piecewise-linear interpolant of its node values, exactly
/// normalised), evaluated by `trace::kernels::PhaseBank::eval_all` and sampled by
/// `PhaseBank::sample_cos_theta` (alias table over the same intervals,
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
/// (`TabulatedPhase::adaptive_batch`), so this adds no error
/// of a new order; `resampling_keeps_the_tables` checks the L1 distance and
/// the g of every bin.
///
/// Returns `None` when there is nothing to do (not all bins tabulated, or
/// all on the same nodes already).
pub fn resample_to_common_nodes(phases: &[PhaseFunction]) -> Option<Vec<PhaseFunction>> {
    let tabs: Vec<&TabulatedPhase> = phases
        .iter()
        .map(|p| match p {
            PhaseFunction::Tabulated(t) => Some(t),
            _ => None,
        })
        .collect::<Option<Vec<_>>>()?;
    let first = tabs.first()?;
    if tabs.iter().all(|t| t.cos_theta() == first.cos_theta()) {
        return None;
    }
    let finest = tabs.iter().max_by_key(|t| t.cos_theta().len())?;
    let mut nodes = finest.cos_theta().to_vec();
    let two_pi = 2.0 * std::f64::consts::PI;
    for _level in 0..30 {
        let mut split = vec![false; nodes.len() - 1];
        for t in &tabs {
            let vals = values_at(t, &nodes);
            let (x, p) = (&t.cos_theta(), &t.pdf_values());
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
            TabulatedPhase::from_nodes(nodes.clone(), values_at(t, &nodes))
                .ok()
                .map(PhaseFunction::Tabulated)
        })
        .collect()
}

/// The piecewise-linear table `t` at the increasing points `xs` (the same
/// interval choice and weight as `TabulatedPhase::pdf`, by a merged walk).
fn values_at(t: &TabulatedPhase, xs: &[f64]) -> Vec<f64> {
    let (c, p) = (&t.cos_theta(), &t.pdf_values());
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The inversion is the exact inverse of the piece's mass, at both ends
    /// and inside, for rising, falling, flat and one-sided pieces.
    #[test]
    fn linear_piece_inversion_inverts_its_mass() {
        for &(p0, p1) in &[(1.0, 3.0), (3.0, 1.0), (2.0, 2.0), (0.0, 5.0), (4.0, 0.0)] {
            let (x0, x1) = (-0.25, 0.75);
            let total = 0.5 * (p0 + p1);
            // (Mass 0 where p0 = 0 is any point of zero density: the root
            // form answers the midpoint rule below, a draw of probability 0.)
            let first = if p0 == 0.0 { 1 } else { 0 };
            for j in first..=20 {
                let v = j as f64 / 20.0;
                let x = invert_linear_piece(x0, x1, p0, p1, v * total);
                let t = (x - x0) / (x1 - x0);
                let m = p0 * t + 0.5 * (p1 - p0) * t * t;
                assert!((m - v * total).abs() < 1e-12, "p {p0}→{p1}, v {v}: x {x}");
            }
        }
        assert_eq!(invert_linear_piece(0.0, 1.0, 0.0, 0.0, 0.0), 0.5);
    }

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
    /// originals (L1 distance over the sphere, g), share one node set, and a
    /// second pass finds nothing to do.
    #[test]
    fn resampling_keeps_the_tables() {
        let orig = rippled_tables();
        assert!(table(&orig[0]).cos_theta() != table(&orig[1]).cos_theta());
        let res = resample_to_common_nodes(&orig).expect("different nodes: resampled");
        let nodes = table(&res[0]).cos_theta();
        for (a, b) in orig.iter().zip(&res) {
            let (a, b) = (table(a), table(b));
            assert_eq!(b.cos_theta(), nodes);
            // |a − b| is piecewise linear on the union of both node sets.
            let mut xs: Vec<f64> = a.cos_theta().iter().chain(nodes).cloned().collect();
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
            assert!((a.g() - b.g()).abs() < 1e-4, "g {} vs {}", a.g(), b.g());
        }
        assert!(resample_to_common_nodes(&res).is_none(), "already common");
    }
}
