//! The primary source on the die (physics §2.2): where a photon starts, in
//! which direction, and at which wavelength.
//!
//! - Face (`source.faces`, a box die only): the top face with probability
//!   `top`, else the four side faces (one uniform draw; none when the die
//!   emits from its top only, so a flat die's photons draw what they always
//!   drew).
//! - Position on the top face: uniform over the emitting area at the die's
//!   top z = t (0 for the flat die) — a `square` w × d
//!   (x = (u − ½) w, y = (v − ½) d), a `disk` of radius r (ρ = r √u,
//!   uniform azimuth), or the `point` at the origin.
//! - Position on the sides: uniform over their area — a point s uniform on
//!   the footprint's perimeter 2 (w + d) picks the face ∝ its length (the
//!   ±x faces of length d first, then the ±y faces of length w) and the
//!   place along it, z = t v.
//! - Direction: on the top, `lambertian`, pdf cos θ / π over the upper
//!   hemisphere (Malley's method), or `collimated` along +z; on a side,
//!   Lambertian about the face's outward normal.
//! - Wavelength: `optics.source_photon_pdf` P_k (photon number per bin,
//!   Σ P_k = 1). A mono photon takes bin k with Σ_{j<k} P_j ≤ ξ < Σ_{j≤k} P_j
//!   (inverse CDF); a poly packet starts with the whole P as its spectrum.

use geometry::DVec3;

use crate::kernels::{
    cosine_hemisphere_about, cosine_hemisphere_up, uniform_azimuth, DiscreteAlias,
};
use crate::rng::Rng;
use crate::setup::{DieModel, Emission, EmissionFaces, SourceModel, SourceShape};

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
    /// Height of the emitting top face, mm (the die's thickness; 0 flat).
    top_z_mm: f64,
    /// The box die's side emission, when it has a share.
    sides: Option<SideEmission>,
}

/// The four side faces of a box die as an emitter.
#[derive(Debug, Clone, Copy)]
struct SideEmission {
    /// Probability of the top face.
    top_share: f64,
    /// Die half width (x) and half depth (y), mm.
    half_mm: [f64; 2],
    /// Die height, mm.
    thickness_mm: f64,
}

impl SideEmission {
    /// A point uniform over the four side faces and a Lambertian direction
    /// about that face's outward normal.
    #[inline]
    fn sample(&self, rng: &mut Rng) -> (DVec3, DVec3) {
        let [hw, hd] = self.half_mm;
        let (w, d) = (2.0 * hw, 2.0 * hd);
        let s = rng.uniform() * 2.0 * (w + d);
        let z = rng.uniform() * self.thickness_mm;
        let along = |s: f64, half: f64| (s - half).clamp(-half, half);
        let (p, n) = if s < d {
            (DVec3::new(hw, along(s, hd), z), DVec3::X)
        } else if s < 2.0 * d {
            (DVec3::new(-hw, along(s - d, hd), z), DVec3::NEG_X)
        } else if s < 2.0 * d + w {
            (DVec3::new(along(s - 2.0 * d, hw), hd, z), DVec3::Y)
        } else {
            (DVec3::new(along(s - 2.0 * d - w, hw), -hd, z), DVec3::NEG_Y)
        };
        (p, cosine_hemisphere_about(n, rng))
    }
}

impl SourceSampler {
    /// `photon_pdf` must be non-negative and finite with a positive sum
    /// (checked by the caller); it is normalised here. The source emits
    /// from `die`'s top face (z = 0 without a die or for a flat die) and,
    /// for a box die with `model.faces.sides > 0`, from its sides.
    pub fn new(model: &SourceModel, die: Option<&DieModel>, photon_pdf: &[f64]) -> Self {
        let total: f64 = photon_pdf.iter().sum();
        let pdf: Vec<f64> = photon_pdf.iter().map(|p| p / total).collect();
        let top_z_mm = die.map_or(0.0, |d| d.thickness_mm);
        let sides = match die {
            Some(d) if d.thickness_mm > 0.0 && model.faces.sides > 0.0 => Some(SideEmission {
                top_share: model.faces.top,
                half_mm: [0.5 * d.size_mm[0], 0.5 * d.size_mm[1]],
                thickness_mm: d.thickness_mm,
            }),
            _ => None,
        };
        Self {
            shape: model.shape,
            emission: model.emission,
            bins: DiscreteAlias::new(&pdf),
            pdf,
            top_z_mm,
            sides,
        }
    }

    /// A start point and direction: on the top face, or (by the face
    /// shares) on a side face of a box die.
    #[inline]
    pub fn sample_start(&self, rng: &mut Rng) -> (DVec3, DVec3) {
        if let Some(s) = &self.sides {
            if rng.uniform() >= s.top_share {
                return s.sample(rng);
            }
        }
        let p = self.sample_position(rng);
        (p, self.sample_direction(rng))
    }

    /// The normalised photon-number spectrum (a poly packet's start spectrum).
    pub fn photon_pdf(&self) -> &[f64] {
        &self.pdf
    }

    /// A start point on the die's top face (z = its thickness, 0 flat).
    #[inline]
    pub fn sample_position(&self, rng: &mut Rng) -> DVec3 {
        let z = self.top_z_mm;
        match self.shape {
            SourceShape::Square { width_mm, depth_mm } => DVec3::new(
                (rng.uniform() - 0.5) * width_mm,
                (rng.uniform() - 0.5) * depth_mm,
                z,
            ),
            SourceShape::Disk { radius_mm } => {
                let r = radius_mm * rng.uniform().sqrt();
                let (c, s) = uniform_azimuth(rng);
                DVec3::new(r * c, r * s, z)
            }
            SourceShape::Point => DVec3::new(0.0, 0.0, z),
        }
    }

    /// A start direction from the top face (upper hemisphere).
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
    EmissionFaces::new(model.faces.top, model.faces.sides)?;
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
            faces: EmissionFaces::TOP,
        }
    }

    #[test]
    fn bins_follow_the_pdf() {
        let pdf = [0.0, 0.1, 0.0, 0.6, 0.3];
        let s = SourceSampler::new(&model(SourceShape::Point), None, &pdf);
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
            None,
            &[1.0, 1.0],
        );
        let disk = SourceSampler::new(
            &model(SourceShape::Disk { radius_mm: 0.5 }),
            None,
            &[1.0, 1.0],
        );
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
