//! Smooth dielectric interfaces: unpolarised Fresnel reflectance, Snell
//! refraction and total internal reflection (physics §2.4).
//!
//! For a ray going from index n1 into index n2 with cos θ_i (against the
//! normal on the incident side), Snell gives n1 sin θ_i = n2 sin θ_t, and the
//! Fresnel equations (Born & Wolf, *Principles of Optics*, §1.5.2) give
//!
//! R_s = ((n1 cos θ_i − n2 cos θ_t) / (n1 cos θ_i + n2 cos θ_t))²,
//! R_p = ((n1 cos θ_t − n2 cos θ_i) / (n1 cos θ_t + n2 cos θ_i))²,
//! R = (R_s + R_p) / 2 for unpolarised light, R = 1 past the critical angle.
//!
//! The transport chooses reflection with probability R and refraction with
//! 1 − R (an analog estimator of the split).

use geometry::DVec3;

/// The outcome of a photon meeting an interface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Interaction {
    /// Reflected, with the new unit direction.
    Reflected(DVec3),
    /// Refracted into the other medium, with the new unit direction.
    Refracted(DVec3),
}

/// Unpolarised Fresnel reflectance for cos θ_i ∈ [0, 1] going from n1 to n2.
/// Returns (R, cos θ_t); R = 1 and cos θ_t = 0 under total internal reflection.
#[inline]
pub fn reflectance(cos_i: f64, n1: f64, n2: f64) -> (f64, f64) {
    let eta = n1 / n2;
    let sin2_t = eta * eta * (1.0 - cos_i * cos_i).max(0.0);
    if sin2_t >= 1.0 {
        return (1.0, 0.0);
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    let rs = (n1 * cos_i - n2 * cos_t) / (n1 * cos_i + n2 * cos_t);
    let rp = (n1 * cos_t - n2 * cos_i) / (n1 * cos_t + n2 * cos_i);
    (0.5 * (rs * rs + rp * rp), cos_t)
}

/// Mirror reflection of `dir` about a surface with unit normal `n` (either side).
#[inline]
pub fn reflect(dir: DVec3, n: DVec3) -> DVec3 {
    dir - 2.0 * dir.dot(n) * n
}

/// A photon travelling along `dir` meets a surface with unit normal `normal`
/// (either orientation) going from index `n1` into `n2`; `u` ∈ [0, 1) chooses
/// reflection (u < R) or refraction.
#[inline]
pub fn interact(dir: DVec3, normal: DVec3, n1: f64, n2: f64, u: f64) -> Interaction {
    // Normal on the incident side (against dir).
    let d_dot_n = dir.dot(normal);
    let (nn, cos_i) = if d_dot_n < 0.0 {
        (normal, -d_dot_n)
    } else {
        (-normal, d_dot_n)
    };
    let cos_i = cos_i.min(1.0);
    if n1 == n2 {
        return Interaction::Refracted(dir);
    }
    let (r, cos_t) = reflectance(cos_i, n1, n2);
    if u < r {
        Interaction::Reflected((dir + 2.0 * cos_i * nn).normalize())
    } else {
        let eta = n1 / n2;
        Interaction::Refracted((eta * dir + (eta * cos_i - cos_t) * nn).normalize())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_incidence_and_symmetry() {
        // ((n-1)/(n+1))² = 0.04 for n = 1.5, both ways.
        let (r, ct) = reflectance(1.0, 1.0, 1.5);
        assert!((r - 0.04).abs() < 1e-15 && (ct - 1.0).abs() < 1e-15);
        let (r2, _) = reflectance(1.0, 1.5, 1.0);
        assert!((r2 - 0.04).abs() < 1e-15);
        // Reciprocity: R(θ_i, n1→n2) = R(θ_t, n2→n1).
        for &ci in &[0.9, 0.5, 0.2, 0.05] {
            let (ra, ct) = reflectance(ci, 1.0, 1.5);
            let (rb, ci2) = reflectance(ct, 1.5, 1.0);
            assert!((ra - rb).abs() < 1e-12 && (ci2 - ci).abs() < 1e-12);
        }
    }

    #[test]
    fn total_internal_reflection_past_critical_angle() {
        // Critical angle of 1.5 → 1: sin θ_c = 1/1.5.
        let cos_c = (1.0f64 - 1.0 / 2.25).sqrt();
        assert_eq!(reflectance(cos_c - 1e-6, 1.5, 1.0).0, 1.0);
        assert!(reflectance(cos_c + 1e-6, 1.5, 1.0).0 < 1.0);
    }

    #[test]
    fn hemispherical_reflectance_of_air_to_glass() {
        // ∫ R(μ) 2μ dμ over a Lambertian incidence ≈ 0.092 (the hemispherical average of the unpolarised Fresnel formula, computed independently by numerical quadrature).
        let n = 200_000;
        let mut s = 0.0;
        for i in 0..n {
            let mu = (i as f64 + 0.5) / n as f64;
            s += reflectance(mu, 1.0, 1.5).0 * 2.0 * mu / n as f64;
        }
        assert!((s - 0.092).abs() < 0.0005, "hemispherical R = {s}");
    }

    #[test]
    fn snell_directions() {
        let d = DVec3::new(0.6, 0.0, -0.8);
        let n = DVec3::Z;
        // u = 0.999999 > R: refracts; sin θ_t = 0.6 / 1.5.
        match interact(d, n, 1.0, 1.5, 0.999_999) {
            Interaction::Refracted(t) => {
                assert!((t.x - 0.4).abs() < 1e-12 && t.z < 0.0 && (t.length() - 1.0).abs() < 1e-12);
            }
            other => panic!("{other:?}"),
        }
        match interact(d, n, 1.0, 1.5, 0.0) {
            Interaction::Reflected(r) => assert!((r - DVec3::new(0.6, 0.0, 0.8)).length() < 1e-12),
            other => panic!("{other:?}"),
        }
        // Matched indices: straight through.
        assert_eq!(interact(d, -n, 1.0, 1.0, 0.0), Interaction::Refracted(d));
    }

    #[test]
    fn stochastic_choice_follows_r() {
        // Fraction of reflections at fixed angle equals R within 4σ.
        use crate::rng::Rng;
        let mut rng = Rng::for_batch(11, 0);
        let ci = 0.75f64.sqrt();
        let d = DVec3::new(0.5, 0.0, ci);
        let (r, _) = reflectance(ci, 1.5, 1.0);
        assert!(r > 0.05 && r < 0.5, "a partial reflection: R = {r}");
        let n = 200_000;
        let refl = (0..n)
            .filter(|_| {
                matches!(
                    interact(d, DVec3::Z, 1.5, 1.0, rng.uniform()),
                    Interaction::Reflected(_)
                )
            })
            .count() as f64
            / n as f64;
        let sigma = (r * (1.0 - r) / n as f64).sqrt();
        assert!((refl - r).abs() < 4.0 * sigma, "{refl} vs {r}");
    }
}
