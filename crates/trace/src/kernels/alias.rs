//! Walker alias tables (Vose 1991, "A linear algorithm for generating
//! random numbers with a given distribution", IEEE TSE 17(9)): discrete
//! draws in O(1) without a data-dependent branch.

use crate::rng::Rng;

/// One slot of a Walker alias table (8 bytes: eight slots per cache line):
/// keep the slot's own interval if the fractional part of u·m is below
/// `threshold` · 2⁻³², else take `alias`. The fixed-point threshold moves at
/// most 2⁻³³ of each slot's 1/m share of probability between the slot's two
/// intervals, so the distribution drawn differs from the exact one by a
/// total variation below 2⁻³³ ≈ 1.2e-10 (far below any Monte Carlo error).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AliasSlot {
    /// Keep this slot's own index if the low 32 random bits are below it (fixed point value/2³²).
    pub threshold: u32,
    /// The index drawn otherwise.
    pub alias: u32,
}

/// 2³² as f64 (fixed-point scale of [`AliasSlot::threshold`]).
pub(super) const TWO_32: f64 = 4_294_967_296.0;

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
    /// The alias table of `weights` (non-negative, finite).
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

#[cfg(test)]
mod tests {
    use super::*;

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
