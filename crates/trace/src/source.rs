//! The primary source on the die top (physics §2.2): where a photon starts, in
//! which direction, and at which wavelength.
//!
//! - Position: uniform over the emitting area at z = 0 — a `square`
//!   w × d (x = (u − ½) w, y = (v − ½) d), a `disk` of radius r
//!   (ρ = r √u, uniform azimuth), or the `point` at the origin.
//! - Direction: `lambertian`, pdf cos θ / π over the upper hemisphere
//!   (Malley's method), or `collimated` along +z.
//! - Wavelength: `optics.source_photon_pdf` P_k (photon number per bin,
//!   Σ P_k = 1). A mono photon takes bin k with Σ_{j<k} P_j ≤ ξ < Σ_{j≤k} P_j
//!   (inverse CDF); a poly packet starts with the whole P as its spectrum.

use geometry::DVec3;

use crate::kernels::{cosine_hemisphere_up, uniform_azimuth, DiscreteAlias};
use crate::rng::Rng;
use crate::setup::{Emission, SourceModel, SourceShape};

/// A source prepared for sampling.
#[derive(Debug, Clone)]
pub struct SourceSampler {
    /// The emitting area.
    pub shape: SourceShape,
    /// The angular distribution.
    pub emission: Emission,
    /// The photon pdf as an alias table (bins drawn in O(1), no branch).
    bins: DiscreteAlias,
    /// The normalised photon pdf (Σ = 1).
    pdf: Vec<f64>,
}

impl SourceSampler {
    /// `photon_pdf` must be non-negative and finite with a positive sum
    /// (checked by the caller); it is normalised here.
    pub fn new(model: &SourceModel, photon_pdf: &[f64]) -> Self {
        let total: f64 = photon_pdf.iter().sum();
        let pdf: Vec<f64> = photon_pdf.iter().map(|p| p / total).collect();
        Self {
            shape: model.shape,
            emission: model.emission,
            bins: DiscreteAlias::new(&pdf),
            pdf,
        }
    }

    /// The normalised photon-number spectrum (a poly packet's start spectrum).
    pub fn photon_pdf(&self) -> &[f64] {
        &self.pdf
    }

    /// A start point on the die top (z = 0).
    #[inline]
    pub fn sample_position(&self, rng: &mut Rng) -> DVec3 {
        match self.shape {
            SourceShape::Square { width_mm, depth_mm } => DVec3::new(
                (rng.uniform() - 0.5) * width_mm,
                (rng.uniform() - 0.5) * depth_mm,
                0.0,
            ),
            SourceShape::Disk { radius_mm } => {
                let r = radius_mm * rng.uniform().sqrt();
                let (c, s) = uniform_azimuth(rng);
                DVec3::new(r * c, r * s, 0.0)
            }
            SourceShape::Point => DVec3::ZERO,
        }
    }

    /// A start direction (upper hemisphere).
    #[inline]
    pub fn sample_direction(&self, rng: &mut Rng) -> DVec3 {
        match self.emission {
            Emission::Lambertian => cosine_hemisphere_up(rng),
            Emission::Collimated => DVec3::Z,
        }
    }

    /// A wavelength bin ∝ the photon pdf (empty bins never).
    #[inline]
    pub fn sample_bin(&self, rng: &mut Rng) -> usize {
        self.bins.draw(rng)
    }
}

/// Checks a source model's dimensions.
pub fn validate_model(model: &SourceModel) -> Result<(), String> {
    let ok = |v: f64| v.is_finite() && v > 0.0;
    match model.shape {
        SourceShape::Square { width_mm, depth_mm } if !(ok(width_mm) && ok(depth_mm)) => {
            return Err(format!(
                "source square size must be positive and finite (got {width_mm} × {depth_mm} mm)"
            ));
        }
        SourceShape::Disk { radius_mm } if !ok(radius_mm) => {
            return Err(format!(
                "source disk radius must be positive and finite (got {radius_mm} mm)"
            ));
        }
        _ => {}
    }
    if !(model.power_w.is_finite() && model.power_w >= 0.0) {
        return Err(format!(
            "source power_w must be finite and non-negative (got {})",
            model.power_w
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(shape: SourceShape) -> SourceModel {
        SourceModel {
            shape,
            emission: Emission::Lambertian,
            power_w: 1.0,
        }
    }

    #[test]
    fn bins_follow_the_pdf() {
        let pdf = [0.0, 0.1, 0.0, 0.6, 0.3];
        let s = SourceSampler::new(&model(SourceShape::Point), &pdf);
        let mut rng = Rng::for_batch(2, 0);
        let n = 200_000;
        let mut counts = [0u32; 5];
        for _ in 0..n {
            counts[s.sample_bin(&mut rng)] += 1;
        }
        assert_eq!(counts[0] + counts[2], 0, "empty bins are never drawn");
        // Chi-square over the 3 non-empty bins (2 dof): 0.9999 quantile 18.4.
        let chi2: f64 = [1, 3, 4]
            .iter()
            .map(|&k| {
                let e = pdf[k] * n as f64;
                (counts[k] as f64 - e).powi(2) / e
            })
            .sum();
        assert!(chi2 < 18.4, "chi2 {chi2}, {counts:?}");
    }

    #[test]
    fn positions_cover_the_shape_uniformly() {
        let mut rng = Rng::for_batch(3, 0);
        let sq = SourceSampler::new(
            &model(SourceShape::Square {
                width_mm: 2.0,
                depth_mm: 1.0,
            }),
            &[1.0, 1.0],
        );
        let disk = SourceSampler::new(&model(SourceShape::Disk { radius_mm: 0.5 }), &[1.0, 1.0]);
        let n = 100_000;
        let mut inner = 0;
        for _ in 0..n {
            let p = sq.sample_position(&mut rng);
            assert!(p.x.abs() <= 1.0 && p.y.abs() <= 0.5 && p.z == 0.0);
            let q = disk.sample_position(&mut rng);
            assert!(q.x * q.x + q.y * q.y <= 0.25 + 1e-12);
            if q.x * q.x + q.y * q.y <= 0.125 {
                inner += 1;
            }
        }
        // Half the area lies inside radius r/√2: binomial p = 0.5, allow 4σ.
        let f = inner as f64 / n as f64;
        assert!((f - 0.5).abs() < 4.0 * (0.25 / n as f64).sqrt(), "{f}");
    }

    #[test]
    fn bad_models_are_refused() {
        assert!(validate_model(&model(SourceShape::Square {
            width_mm: 0.0,
            depth_mm: 1.0
        }))
        .is_err());
        assert!(validate_model(&model(SourceShape::Disk {
            radius_mm: f64::NAN
        }))
        .is_err());
        assert!(validate_model(&model(SourceShape::Point)).is_ok());
    }
}
