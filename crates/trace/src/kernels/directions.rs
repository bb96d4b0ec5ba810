//! Directions: uniform azimuths, isotropic and cosine-weighted directions,
//! and deflection by a polar angle about a direction.

use geometry::DVec3;

use crate::rng::Rng;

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

/// A cosine-weighted direction in the hemisphere around the unit vector `n`
/// (pdf cos θ/π about n): [`cosine_hemisphere_up`] turned onto n's basis.
/// The Lambertian lobe of every tilted diffuse surface (the reflector's
/// wall, a box die's faces).
#[inline]
pub fn cosine_hemisphere_about(n: DVec3, rng: &mut Rng) -> DVec3 {
    let l = cosine_hemisphere_up(rng);
    let (b1, b2) = orthonormal_basis(n);
    l.x * b1 + l.y * b2 + l.z * n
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn azimuth_is_uniform_and_unit() {
        let mut rng = Rng::for_batch(5, 0);
        let n = 200_000;
        let mut bins = [0u64; 8];
        for _ in 0..n {
            let (c, s) = uniform_azimuth(&mut rng);
            assert!((c * c + s * s - 1.0).abs() < 1e-12);
            let phi = s.atan2(c).rem_euclid(2.0 * std::f64::consts::PI);
            bins[((phi / (2.0 * std::f64::consts::PI) * 8.0) as usize).min(7)] += 1;
        }
        testkit::chi2_counts(&bins, &[n as f64 / 8.0; 8]).assert_passes("azimuth octants", 1e-4);
    }

    #[test]
    fn cosine_hemisphere_matches_its_pdf() {
        // cos θ of a Lambertian direction: P(cos θ ≤ μ) = μ²; chi-square over 10 bins of μ².
        let mut rng = Rng::for_batch(6, 0);
        let n = 200_000;
        let mut bins = [0u64; 10];
        for _ in 0..n {
            let d = cosine_hemisphere_up(&mut rng);
            assert!(d.z >= 0.0 && (d.length() - 1.0).abs() < 1e-12);
            bins[((d.z * d.z * 10.0) as usize).min(9)] += 1;
        }
        testkit::chi2_counts(&bins, &[n as f64 / 10.0; 10])
            .assert_passes("Lambertian cos² θ", 1e-4);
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
}
