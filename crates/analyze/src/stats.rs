//! Standard errors: binomial for photon counts, batch means with the delta
//! method for ratio estimators of spectra (colour, d, CCT …).
//!
//! # Batch means for a function of a mean spectrum
//! A tally keeps, per batch b, the photon count n_b and the summed spectra
//! S_b (photon numbers per bin). Consecutive batches are pooled into G groups
//! (G = min(B, [`DEFAULT_GROUPS`]); we want G ≥ 20 so the variance estimate
//! itself has ≲ 16 % relative error). The estimate of a quantity is f(s̄) with
//! s̄ = Σ S_g / N, N = Σ n_g (a ratio estimator, since n_g may differ). Its
//! variance by the delta method on the group means (e.g. Cochran, *Sampling
//! Techniques*, 3rd ed., §6.3, ratio estimators):
//!
//! Var f(s̄) ≈ G/(G−1) · Σ_g (∇f · δ_g)²,   δ_g = (S_g − n_g s̄)/N,
//!
//! where the directional derivatives ∇f · δ_g are taken by central
//! differences (step h = 10⁻³ along δ_g), so any f works — a linear map such
//! as s → XYZ is differentiated exactly, d or CCT to O(h²).

use tally::BatchSummary;

/// Target number of groups of batches for batch means.
pub const DEFAULT_GROUPS: usize = 32;

/// Binomial standard error of a fraction p of n independent photons.
pub fn binomial_stderr(p: f64, n: f64) -> f64 {
    if n <= 0.0 {
        return f64::NAN;
    }
    (p * (1.0 - p) / n).max(0.0).sqrt()
}

/// Batch records pooled into groups: per group the photon count and a summed
/// vector (whatever [`Groups::from_batches`]'s selector concatenates).
#[derive(Debug, Clone)]
pub struct Groups {
    /// Photons launched in each group.
    pub photons: Vec<f64>,
    /// Summed vector S_g of each group (all groups the same length).
    pub sums: Vec<Vec<f64>>,
}

impl Groups {
    /// Pools batches (in the given order, which is batch order in a tally)
    /// into `min(batches, target)` groups of consecutive batches, as equal in
    /// size as possible. `select` writes the vector of one batch into the
    /// buffer (same length for every batch).
    pub fn from_batches(
        batches: &[BatchSummary],
        target: usize,
        select: impl Fn(&BatchSummary, &mut Vec<f64>),
    ) -> Self {
        Self::from_items(batches, target, |b| b.photons, select)
    }

    /// [`Groups::from_batches`] over any per-batch records (in batch
    /// order): `photons` gives a record's photon count, `select` its vector.
    pub fn from_items<T>(
        items: &[T],
        target: usize,
        photons_of: impl Fn(&T) -> u64,
        select: impl Fn(&T, &mut Vec<f64>),
    ) -> Self {
        let b = items.len();
        let g = target.min(b).max(1);
        let mut photons = vec![0.0; g];
        let mut sums: Vec<Vec<f64>> = vec![Vec::new(); g];
        let mut buf = Vec::new();
        for (i, item) in items.iter().enumerate() {
            let gi = if b == 0 { 0 } else { i * g / b };
            buf.clear();
            select(item, &mut buf);
            photons[gi] += photons_of(item) as f64;
            let s = &mut sums[gi];
            if s.is_empty() {
                s.resize(buf.len(), 0.0);
            }
            for (a, v) in s.iter_mut().zip(&buf) {
                *a += v;
            }
        }
        if b == 0 {
            return Self {
                photons: Vec::new(),
                sums: Vec::new(),
            };
        }
        Self { photons, sums }
    }

    /// Number of groups.
    pub fn len(&self) -> usize {
        self.photons.len()
    }

    /// Whether there are no groups (no batches).
    pub fn is_empty(&self) -> bool {
        self.photons.is_empty()
    }

    /// s̄ = Σ S_g / Σ n_g.
    pub fn mean(&self) -> Vec<f64> {
        let n: f64 = self.photons.iter().sum();
        let len = self.sums.first().map_or(0, Vec::len);
        let mut m = vec![0.0; len];
        for s in &self.sums {
            for (a, v) in m.iter_mut().zip(s) {
                *a += v / n;
            }
        }
        m
    }

    /// Standard error of f(s̄) by batch means and the delta method (module
    /// docs). NaN with fewer than two groups or when f is not finite near s̄.
    pub fn delta_stderr(&self, f: impl Fn(&[f64]) -> f64) -> f64 {
        self.delta_stderrs(1, |s, out| out[0] = f(s))[0]
    }

    /// [`Groups::delta_stderr`] for `m` functions at once: `f(s, out)` fills `out[..m]`.
    pub fn delta_stderrs(&self, m: usize, f: impl Fn(&[f64], &mut [f64])) -> Vec<f64> {
        let g = self.len();
        if g < 2 {
            return vec![f64::NAN; m];
        }
        let n: f64 = self.photons.iter().sum();
        let mean = self.mean();
        let h = 1e-3;
        let mut acc = vec![0.0; m];
        let mut plus = vec![0.0; mean.len()];
        let mut minus = vec![0.0; mean.len()];
        let (mut fp, mut fm) = (vec![0.0; m], vec![0.0; m]);
        for gi in 0..g {
            for k in 0..mean.len() {
                let delta = (self.sums[gi][k] - self.photons[gi] * mean[k]) / n;
                plus[k] = mean[k] + h * delta;
                minus[k] = mean[k] - h * delta;
            }
            f(&plus, &mut fp);
            f(&minus, &mut fm);
            for j in 0..m {
                let d = (fp[j] - fm[j]) / (2.0 * h);
                acc[j] += d * d;
            }
        }
        let c = g as f64 / (g as f64 - 1.0);
        acc.into_iter().map(|a| (c * a).sqrt()).collect()
    }
}

impl Groups {
    /// Standard errors of `m` functions of s̄ by the delete-one-group
    /// jackknife over the groups: with s̄_(g) = (Σ S − S_g)/(N − n_g) the mean
    /// without group g, Var f ≈ (G − 1)/G · Σ_g (f(s̄_(g)) − f̄_(·))², f̄_(·)
    /// the mean of the G leave-one-out values (Efron & Tibshirani, *An
    /// Introduction to the Bootstrap*, §11.2). For a linear f and equal
    /// groups it equals [`Groups::delta_stderrs`]; unlike the delta method's
    /// infinitesimal steps it perturbs s̄ by a whole group's weight, so it
    /// stays right for functions that are only piecewise smooth at fine
    /// scale (CIE 13.3's rounded daylight coefficients, the Planck/daylight
    /// switch of a colour-rendering reference). NaN with fewer than two
    /// groups or where f is not finite for some s̄_(g).
    pub fn jackknife_stderrs(&self, m: usize, f: impl Fn(&[f64], &mut [f64])) -> Vec<f64> {
        let g = self.len();
        if g < 2 {
            return vec![f64::NAN; m];
        }
        let n: f64 = self.photons.iter().sum();
        let len = self.sums[0].len();
        let mut total = vec![0.0; len];
        for s in &self.sums {
            for (t, v) in total.iter_mut().zip(s) {
                *t += v;
            }
        }
        let mut loo = vec![0.0; len];
        let mut values = vec![vec![0.0; m]; g];
        for gi in 0..g {
            let rest = n - self.photons[gi];
            for k in 0..len {
                loo[k] = (total[k] - self.sums[gi][k]) / rest;
            }
            f(&loo, &mut values[gi]);
        }
        let gf = g as f64;
        (0..m)
            .map(|j| {
                let mean = values.iter().map(|v| v[j]).sum::<f64>() / gf;
                let ss: f64 = values.iter().map(|v| (v[j] - mean).powi(2)).sum();
                ((gf - 1.0) / gf * ss).sqrt()
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn batch(i: u64, photons: u64, top: Vec<f64>) -> BatchSummary {
        let n = top.len();
        BatchSummary {
            batch_index: i,
            photons,
            buckets: [0; 7],
            events: [0; 3],
            face_spectra: [top, vec![0.0; n], vec![0.0; n]],
            center_spectrum: vec![0.0; n],
        }
    }

    /// For a linear f and equal groups, the delta method is the textbook
    /// standard error of a mean of group means.
    #[test]
    fn delta_method_equals_standard_error_of_the_mean_for_linear_f() {
        let vals = [3.0, 5.0, 4.0, 6.0, 2.0, 4.5, 5.5, 3.5];
        let batches: Vec<_> = vals
            .iter()
            .enumerate()
            .map(|(i, &v)| batch(i as u64, 10, vec![v * 10.0]))
            .collect();
        let g = Groups::from_batches(&batches, 32, |b, out| {
            out.extend_from_slice(&b.face_spectra[0])
        });
        assert_eq!(g.len(), 8);
        let se = g.delta_stderr(|s| 2.0 * s[0]);
        let mean = vals.iter().sum::<f64>() / 8.0;
        let var = vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / 7.0;
        let expect = 2.0 * (var / 8.0).sqrt();
        assert!((se - expect).abs() < 1e-12 * expect, "{se} vs {expect}");
    }

    /// For a linear f and equal groups the jackknife is the delta method.
    #[test]
    fn jackknife_equals_the_delta_method_for_linear_f() {
        let vals = [3.0, 5.0, 4.0, 6.0, 2.0, 4.5, 5.5, 3.5];
        let batches: Vec<_> = vals
            .iter()
            .enumerate()
            .map(|(i, &v)| batch(i as u64, 10, vec![v * 10.0]))
            .collect();
        let g = Groups::from_batches(&batches, 32, |b, out| {
            out.extend_from_slice(&b.face_spectra[0])
        });
        let jack = g.jackknife_stderrs(1, |s, out| out[0] = 2.0 * s[0] + 1.0)[0];
        let delta = g.delta_stderr(|s| 2.0 * s[0] + 1.0);
        assert!((jack - delta).abs() < 1e-12 * delta, "{jack} vs {delta}");
    }

    #[test]
    fn grouping_pools_consecutive_batches() {
        let batches: Vec<_> = (0..100).map(|i| batch(i, 1, vec![i as f64])).collect();
        let g = Groups::from_batches(&batches, 32, |b, out| {
            out.extend_from_slice(&b.face_spectra[0])
        });
        assert_eq!(g.len(), 32);
        assert_eq!(g.photons.iter().sum::<f64>(), 100.0);
        assert!((g.mean()[0] - 49.5).abs() < 1e-12);
        assert!(g.photons.iter().all(|&p| p == 3.0 || p == 4.0));
    }

    #[test]
    fn binomial() {
        assert!((binomial_stderr(0.5, 100.0) - 0.05).abs() < 1e-15);
    }
}
