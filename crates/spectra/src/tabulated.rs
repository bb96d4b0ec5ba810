//! Tabulated spectra and their exact resampling by bin integration (physics §2.1).
//!
//! A [`Tabulated`] spectrum is the piecewise-linear interpolant f(λ) through
//! its samples (λ_j, f_j), zero outside [λ_0, λ_{m−1}]. Its value on bin i of
//! a [`WavelengthGrid`] is the bin average
//!
//! f̄_i = (1/Δλ_i) ∫_{e_i}^{e_{i+1}} f(λ) dλ,
//!
//! computed exactly: the cumulative integral F(λ) of a piecewise-linear
//! function is piecewise quadratic and known in closed form, so
//! f̄_i = (F(e_{i+1}) − F(e_i)) / Δλ_i. Because the bin integrals telescope,
//! Σ_i f̄_i Δλ_i = F(λ_max) − F(λ_min): the integral over the grid is
//! preserved to rounding, and a narrow line lands entirely in the bin that
//! contains it.

use crate::{SpectraError, WavelengthGrid};

/// A spectrum given at sample wavelengths, linearly interpolated between
/// them and zero outside them.
#[derive(Debug, Clone, PartialEq)]
pub struct Tabulated {
    lambda_nm: Vec<f64>,
    values: Vec<f64>,
    /// Cumulative integral F(λ_j) = ∫_{λ_0}^{λ_j} f dλ at each knot.
    cumulative: Vec<f64>,
}

impl Tabulated {
    /// At least two samples, wavelengths finite, positive and strictly
    /// increasing, values finite.
    pub fn new(lambda_nm: Vec<f64>, values: Vec<f64>) -> Result<Self, SpectraError> {
        if lambda_nm.len() != values.len() {
            return Err(SpectraError::InvalidSpectrum(format!(
                "{} wavelengths but {} values",
                lambda_nm.len(),
                values.len()
            )));
        }
        if lambda_nm.len() < 2 {
            return Err(SpectraError::InvalidSpectrum(format!(
                "a tabulated spectrum needs at least two samples (got {})",
                lambda_nm.len()
            )));
        }
        for (j, (&l, &v)) in lambda_nm.iter().zip(&values).enumerate() {
            if !(l.is_finite() && l > 0.0) {
                return Err(SpectraError::InvalidSpectrum(format!(
                    "wavelength {l} at sample {j} is not a finite positive number"
                )));
            }
            if !v.is_finite() {
                return Err(SpectraError::InvalidSpectrum(format!(
                    "value {v} at sample {j} is not finite"
                )));
            }
            if j > 0 && l <= lambda_nm[j - 1] {
                return Err(SpectraError::InvalidSpectrum(format!(
                    "wavelengths must strictly increase: {l} at sample {j} follows {}",
                    lambda_nm[j - 1]
                )));
            }
        }
        let mut cumulative = Vec::with_capacity(values.len());
        let mut acc = 0.0;
        cumulative.push(0.0);
        for j in 1..values.len() {
            acc += 0.5 * (values[j - 1] + values[j]) * (lambda_nm[j] - lambda_nm[j - 1]);
            cumulative.push(acc);
        }
        Ok(Self {
            lambda_nm,
            values,
            cumulative,
        })
    }

    /// Sample wavelengths in nm.
    pub fn lambda_nm(&self) -> &[f64] {
        &self.lambda_nm
    }

    /// Sample values.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// First sample wavelength.
    pub fn min_nm(&self) -> f64 {
        self.lambda_nm[0]
    }

    /// Last sample wavelength.
    pub fn max_nm(&self) -> f64 {
        self.lambda_nm[self.lambda_nm.len() - 1]
    }

    /// True if the samples span [lo_nm, hi_nm] (to 1e-9 nm).
    pub fn covers(&self, lo_nm: f64, hi_nm: f64) -> bool {
        self.min_nm() <= lo_nm + 1e-9 && self.max_nm() >= hi_nm - 1e-9
    }

    /// The interpolant f(λ): linear between samples, 0 outside.
    pub fn value_at(&self, lambda_nm: f64) -> f64 {
        let l = &self.lambda_nm;
        if !(lambda_nm >= l[0] && lambda_nm <= l[l.len() - 1]) {
            return 0.0;
        }
        let j = l.partition_point(|&x| x <= lambda_nm).clamp(1, l.len() - 1);
        let t = (lambda_nm - l[j - 1]) / (l[j] - l[j - 1]);
        self.values[j - 1] + t * (self.values[j] - self.values[j - 1])
    }

    /// F(λ) = ∫_{λ_0}^{λ} f dλ′ (exact; constant outside the samples).
    pub fn cumulative_at(&self, lambda_nm: f64) -> f64 {
        let l = &self.lambda_nm;
        let n = l.len();
        if lambda_nm <= l[0] {
            return 0.0;
        }
        if lambda_nm >= l[n - 1] {
            return self.cumulative[n - 1];
        }
        let j = l.partition_point(|&x| x <= lambda_nm).clamp(1, n - 1);
        let h = lambda_nm - l[j - 1];
        let slope = (self.values[j] - self.values[j - 1]) / (l[j] - l[j - 1]);
        self.cumulative[j - 1] + h * (self.values[j - 1] + 0.5 * slope * h)
    }

    /// ∫_a^b f dλ of the interpolant (zero outside the samples), a ≤ b.
    pub fn integral(&self, a_nm: f64, b_nm: f64) -> f64 {
        self.cumulative_at(b_nm) - self.cumulative_at(a_nm)
    }

    /// Bin averages on `grid` (zero outside the samples): see the module doc.
    pub fn bin_averages(&self, grid: &WavelengthGrid) -> Vec<f64> {
        let e = grid.edges_nm();
        let f: Vec<f64> = e.iter().map(|&x| self.cumulative_at(x)).collect();
        e.windows(2)
            .zip(f.windows(2))
            .map(|(e, f)| (f[1] - f[0]) / (e[1] - e[0]))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resampling_preserves_the_integral_on_random_grids() {
        let mut r = testkit::SplitMix64(7);
        for _case in 0..200 {
            // random piecewise-linear spectrum over [300, 900]
            let m = 2 + (r.next_f64() * 300.0) as usize;
            let mut l = vec![300.0];
            for _ in 1..m {
                let last = *l.last().unwrap();
                l.push(last + 0.01 + r.next_f64() * 600.0 / m as f64 * 2.0);
            }
            let v: Vec<f64> = (0..m).map(|_| r.next_f64() * 10.0).collect();
            let t = Tabulated::new(l.clone(), v).unwrap();
            // random grid strictly inside or overlapping the data
            let n = 2 + (r.next_f64() * 200.0) as usize;
            let lo = 250.0 + r.next_f64() * 200.0;
            let mut c = vec![lo];
            for _ in 1..n {
                let last = *c.last().unwrap();
                c.push(last + 0.05 + r.next_f64() * 10.0);
            }
            let g = WavelengthGrid::from_centers(c).unwrap();
            let avg = t.bin_averages(&g);
            let sum: f64 = avg.iter().zip(g.bin_widths_nm()).map(|(a, w)| a * w).sum();
            let exact = t.integral(g.min_nm(), g.max_nm());
            // and the same integral by brute force over the data segments
            let brute = brute_integral(&t, g.min_nm(), g.max_nm());
            let scale = exact.abs().max(1e-300);
            assert!(
                (sum - exact).abs() <= 1e-9 * scale,
                "sum {sum} vs exact {exact}"
            );
            assert!(
                (brute - exact).abs() <= 1e-9 * scale.max(1e-12),
                "brute {brute} vs exact {exact}"
            );
        }
    }

    /// Trapezoid over the knots clipped to [a, b] (exact for a piecewise-linear function).
    fn brute_integral(t: &Tabulated, a: f64, b: f64) -> f64 {
        let mut pts: Vec<f64> = t
            .lambda_nm()
            .iter()
            .copied()
            .filter(|&x| x > a && x < b)
            .collect();
        pts.insert(0, a);
        pts.push(b);
        let mut s = 0.0;
        for w in pts.windows(2) {
            // value_at is zero outside the data, but the interpolant jumps at the ends:
            // use the midpoint rule on each sub-segment, exact for linear pieces.
            let mid = 0.5 * (w[0] + w[1]);
            s += t.value_at(mid) * (w[1] - w[0]);
        }
        s
    }

    #[test]
    fn a_one_nm_line_lands_in_its_five_nm_bin() {
        // triangle 1 nm wide (FWHM 0.5 nm) at 451.3 nm, area 0.5
        let t = Tabulated::new(vec![450.8, 451.3, 451.8], vec![0.0, 1.0, 0.0]).unwrap();
        let g = WavelengthGrid::uniform(380.0, 780.0, 5.0).unwrap();
        let avg = t.bin_averages(&g);
        let w = g.bin_widths_nm();
        let bin = g.bin_of(451.3).unwrap();
        assert_eq!(bin, 14);
        assert!((avg[bin] * w[bin] - 0.5).abs() < 1e-12);
        for (i, a) in avg.iter().enumerate() {
            if i != bin {
                assert_eq!(*a, 0.0, "bin {i}");
            }
        }
        // a point-sampled resampler would have seen zero at 450 and 455
        assert_eq!(t.value_at(450.0), 0.0);
        assert_eq!(t.value_at(455.0), 0.0);
    }

    #[test]
    fn bin_average_of_a_linear_function_is_its_centre_value() {
        let t = Tabulated::new(vec![300.0, 900.0], vec![0.0, 600.0]).unwrap();
        let g = WavelengthGrid::from_centers(vec![400.0, 410.0, 430.0, 431.0]).unwrap();
        let avg = t.bin_averages(&g);
        let e = g.edges_nm();
        for i in 0..g.len() {
            let mid = 0.5 * (e[i] + e[i + 1]) - 300.0;
            assert!((avg[i] - mid).abs() < 1e-9, "{i}: {} vs {mid}", avg[i]);
        }
    }
}
