//! ANSI C78.377-2017 chromaticity bins of white solid-state light, and a
//! step count from the nearest nominal centre.
//!
//! # The standard's numbers
//!
//! [`NOMINAL`] is ANSI C78.377-2017 Table 1 ("Basic Nominal CCT
//! Specification"): for each nominal CCT, the target CCT with its tolerance
//! ΔT and the target Duv (the tolerance of Duv is ±0.006 for every nominal
//! CCT). The values were checked against an independent public
//! transcription of the table, and the test
//! `table_target_duv_follows_the_centre_line` checks every target Duv
//! against the standard's centre line, so a mistyped row fails.
//!
//! The centre line (the standard's flexible-CCT target Duv) is
//! Duv₀(T) = 57 700/T² − 44.6/T + 0.00854 for T ≥ 2780 K and 0 below.
//!
//! # The quadrangles
//!
//! Each nominal CCT's quadrangle has four corners in CIE 1931 (x, y): the
//! points at CCT T_target ∓ ΔT with Duv = Duv₀(T) ± 0.006, the quadrangle's
//! edges being straight lines between them in (x, y), as the standard
//! draws them. The corners are computed here from Table 1 by that
//! construction (CCT and Duv to (x, y) through [`super::uv_prime_of_cct_duv`]),
//! not copied from the standard's corner table. For 2700 K they are, to 4
//! decimals, (0.4813, 0.4319), (0.4562, 0.4260), (0.4373, 0.3893),
//! (0.4593, 0.3944), the same as colour-science 0.4.7's
//! `CCT_to_XYZ_Ohno2013` gives by the same construction. Neighbouring quadrangles share their CCT edges
//! (2340 K, 2580 K, 2870 K, …), so a chromaticity on the locus between
//! 2136 K and 7042 K is in exactly one of them.
//!
//! # Steps
//!
//! The standard sizes its quadrangles to be about a 7-step MacAdam ellipse.
//! [`ansi_c78377_steps`] counts steps in the quadrangle's own metric:
//! n = 7 · √(((CCT − T_target)/ΔT)² + ((Duv − Duv_target)/0.006)²), the
//! distance from the nominal centre with the CCT and Duv tolerances as the
//! 7-step half-axes, from the nominal centre that gives the smallest n. It
//! is not a MacAdam-ellipse (g₁₁, g₁₂, g₂₂) computation: a datasheet's
//! "3-step MacAdam" from ellipse coefficients may differ from it by a
//! fraction of a step.

use std::sync::OnceLock;

use super::cct::uv_prime_of_cct_duv;

/// The Duv tolerance of every ANSI C78.377-2017 quadrangle.
pub const ANSI_DUV_TOLERANCE: f64 = 0.006;

/// The step count of a quadrangle's edge (the standard's 7-step size).
pub const ANSI_QUADRANGLE_STEPS: f64 = 7.0;

/// ANSI C78.377-2017 Table 1: (nominal CCT, target CCT K, CCT tolerance K,
/// target Duv).
pub const NOMINAL: [(&str, f64, f64, f64); 10] = [
    ("2200K", 2238.0, 102.0, 0.0000),
    ("2500K", 2460.0, 120.0, 0.0000),
    ("2700K", 2725.0, 145.0, 0.0000),
    ("3000K", 3045.0, 175.0, 0.0001),
    ("3500K", 3465.0, 245.0, 0.0005),
    ("4000K", 3985.0, 275.0, 0.0010),
    ("4500K", 4503.0, 243.0, 0.0015),
    ("5000K", 5029.0, 283.0, 0.0020),
    ("5700K", 5667.0, 355.0, 0.0025),
    ("6500K", 6532.0, 510.0, 0.0031),
];

/// The standard's centre line: the target Duv at a CCT (0 below 2780 K).
pub fn ansi_c78377_centre_line_duv(cct_k: f64) -> f64 {
    if cct_k < 2780.0 {
        0.0
    } else {
        let r = 1.0 / cct_k;
        57_700.0 * r * r - 44.6 * r + 0.00854
    }
}

/// One nominal CCT's quadrangle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnsiQuadrangle {
    /// The nominal CCT's name: "2200K" … "6500K".
    pub name: &'static str,
    /// Target CCT, K.
    pub target_cct_k: f64,
    /// CCT tolerance ΔT, K.
    pub cct_tolerance_k: f64,
    /// Target Duv.
    pub target_duv: f64,
    /// The centre (target CCT, target Duv) in CIE 1931 (x, y).
    pub centre_xy: [f64; 2],
    /// The corners in CIE 1931 (x, y), in order round the quadrangle:
    /// (T − ΔT, Duv₀ + 0.006), (T + ΔT, Duv₀ + 0.006), (T + ΔT, Duv₀ − 0.006),
    /// (T − ΔT, Duv₀ − 0.006).
    pub corners_xy: [[f64; 2]; 4],
}

impl AnsiQuadrangle {
    /// Whether (x, y) lies in the quadrangle (its edges included).
    pub fn contains_xy(&self, x: f64, y: f64) -> bool {
        let c = &self.corners_xy;
        let mut sign = 0.0_f64;
        for i in 0..4 {
            let [ax, ay] = c[i];
            let [bx, by] = c[(i + 1) % 4];
            let cross = (bx - ax) * (y - ay) - (by - ay) * (x - ax);
            if cross != 0.0 {
                if sign != 0.0 && cross.signum() != sign {
                    return false;
                }
                sign = cross.signum();
            }
        }
        true
    }

    /// Steps from this quadrangle's centre (see the module doc).
    pub fn steps(&self, cct_k: f64, duv: f64) -> f64 {
        let a = (cct_k - self.target_cct_k) / self.cct_tolerance_k;
        let b = (duv - self.target_duv) / ANSI_DUV_TOLERANCE;
        ANSI_QUADRANGLE_STEPS * (a * a + b * b).sqrt()
    }
}

/// CIE 1931 (x, y) of a CCT and Duv.
fn xy_of_cct_duv(cct_k: f64, duv: f64) -> [f64; 2] {
    let (u, v) = uv_prime_of_cct_duv(cct_k, duv);
    let d = 6.0 * u - 16.0 * v + 12.0;
    [9.0 * u / d, 4.0 * v / d]
}

/// The ten quadrangles of ANSI C78.377-2017, warmest first.
pub fn ansi_c78377_quadrangles() -> &'static [AnsiQuadrangle; 10] {
    static Q: OnceLock<[AnsiQuadrangle; 10]> = OnceLock::new();
    Q.get_or_init(|| {
        NOMINAL.map(|(name, t, dt, duv)| {
            let corner = |tc: f64, s: f64| {
                xy_of_cct_duv(tc, ansi_c78377_centre_line_duv(tc) + s * ANSI_DUV_TOLERANCE)
            };
            AnsiQuadrangle {
                name,
                target_cct_k: t,
                cct_tolerance_k: dt,
                target_duv: duv,
                centre_xy: xy_of_cct_duv(t, duv),
                corners_xy: [
                    corner(t - dt, 1.0),
                    corner(t + dt, 1.0),
                    corner(t + dt, -1.0),
                    corner(t - dt, -1.0),
                ],
            }
        })
    })
}

/// The quadrangle by its nominal CCT's name ("2700K", the `K` optional).
pub fn ansi_c78377_quadrangle_named(name: &str) -> Option<&'static AnsiQuadrangle> {
    let n = name.trim().trim_end_matches(['K', 'k']);
    ansi_c78377_quadrangles()
        .iter()
        .find(|q| q.name.trim_end_matches('K') == n)
}

/// The quadrangle that holds the chromaticity (x, y), or None ("outside").
pub fn ansi_c78377_bin(x: f64, y: f64) -> Option<&'static AnsiQuadrangle> {
    if !(x.is_finite() && y.is_finite()) {
        return None;
    }
    ansi_c78377_quadrangles()
        .iter()
        .find(|q| q.contains_xy(x, y))
}

/// The nearest nominal centre of a (CCT, Duv) and the steps from it (see
/// the module doc); None for a non-finite input.
pub fn ansi_c78377_steps(cct_k: f64, duv: f64) -> Option<(&'static AnsiQuadrangle, f64)> {
    if !(cct_k.is_finite() && duv.is_finite()) {
        return None;
    }
    ansi_c78377_quadrangles()
        .iter()
        .map(|q| (q, q.steps(cct_k, duv)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::color::cct_duv_ohno;

    #[test]
    fn table_target_duv_follows_the_centre_line() {
        // Table 1's target Duv is the centre line at the target CCT, to
        // the table's four decimals.
        for (name, t, _, duv) in NOMINAL {
            let line = ansi_c78377_centre_line_duv(t);
            assert!(
                (line - duv).abs() <= 0.5e-4 + 1e-12,
                "{name}: table {duv}, centre line {line}"
            );
        }
    }

    #[test]
    fn neighbouring_quadrangles_share_their_cct_edges() {
        let q = ansi_c78377_quadrangles();
        for w in q.windows(2) {
            let hi = w[0].target_cct_k + w[0].cct_tolerance_k;
            let lo = w[1].target_cct_k - w[1].cct_tolerance_k;
            assert_eq!(hi, lo, "{} / {}", w[0].name, w[1].name);
            for (a, b) in [(1, 0), (2, 3)] {
                for k in 0..2 {
                    assert!((w[0].corners_xy[a][k] - w[1].corners_xy[b][k]).abs() < 1e-12);
                }
            }
        }
    }

    /// A point a fraction `f` of the way from the centre to `p` (f > 1:
    /// beyond it).
    fn toward(q: &AnsiQuadrangle, p: [f64; 2], f: f64) -> [f64; 2] {
        let c = q.centre_xy;
        [c[0] + f * (p[0] - c[0]), c[1] + f * (p[1] - c[1])]
    }

    #[test]
    fn every_centre_and_corner_is_binned_right() {
        let all = ansi_c78377_quadrangles();
        for (i, q) in all.iter().enumerate() {
            // The centre: its own bin, 0 steps, and its CCT and Duv.
            let [x, y] = q.centre_xy;
            assert_eq!(ansi_c78377_bin(x, y).map(|b| b.name), Some(q.name));
            let den = -2.0 * x + 12.0 * y + 3.0;
            let (t, duv) = cct_duv_ohno(4.0 * x / den, 9.0 * y / den).unwrap();
            assert!((t - q.target_cct_k).abs() < 0.5, "{}: {t}", q.name);
            assert!((duv - q.target_duv).abs() < 2e-5, "{}: {duv}", q.name);
            let (near, n) = ansi_c78377_steps(t, duv).unwrap();
            assert_eq!(near.name, q.name);
            assert!(n < 0.05, "{}: {n} steps at the centre", q.name);
            // Just inside each corner: this bin. Just outside across a Duv
            // edge (the corner moved along the Duv direction): outside.
            for (k, &c) in q.corners_xy.iter().enumerate() {
                let [xi, yi] = toward(q, c, 0.999);
                assert_eq!(
                    ansi_c78377_bin(xi, yi).map(|b| b.name),
                    Some(q.name),
                    "{} corner {k} inside",
                    q.name
                );
                let other = q.corners_xy[3 - k]; // the corner across the Duv edge
                let beyond = [
                    c[0] + 0.01 * (c[0] - other[0]),
                    c[1] + 0.01 * (c[1] - other[1]),
                ];
                assert_eq!(
                    ansi_c78377_bin(beyond[0], beyond[1]).map(|b| b.name),
                    None,
                    "{} corner {k} beyond the Duv edge",
                    q.name
                );
            }
            // Across a CCT edge: the neighbour, or outside at the ends.
            let mid = |a: [f64; 2], b: [f64; 2]| [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
            let warm_edge = mid(q.corners_xy[0], q.corners_xy[3]);
            let cool_edge = mid(q.corners_xy[1], q.corners_xy[2]);
            let warm = toward(q, warm_edge, 1.01);
            let cool = toward(q, cool_edge, 1.01);
            assert_eq!(
                ansi_c78377_bin(warm[0], warm[1]).map(|b| b.name),
                i.checked_sub(1).map(|j| all[j].name),
                "{} warm side",
                q.name
            );
            assert_eq!(
                ansi_c78377_bin(cool[0], cool[1]).map(|b| b.name),
                all.get(i + 1).map(|b| b.name),
                "{} cool side",
                q.name
            );
            // The steps are 7 on the tolerance's own axes.
            let on_cct = q.steps(q.target_cct_k + q.cct_tolerance_k, q.target_duv);
            let on_duv = q.steps(q.target_cct_k, q.target_duv - ANSI_DUV_TOLERANCE);
            assert!((on_cct - 7.0).abs() < 1e-12 && (on_duv - 7.0).abs() < 1e-12);
        }
    }

    #[test]
    fn the_2700k_corners_agree_with_colour_science_to_four_decimals() {
        // The module doc's corners, computed by the same construction with
        // colour-science 0.4.7 (CCT_to_XYZ_Ohno2013, then XYZ_to_xy): a
        // check of our CCT, Duv → (x, y) inversion and of the construction.
        let q = ansi_c78377_quadrangle_named("2700").unwrap();
        let want = [
            [0.4813, 0.4319],
            [0.4562, 0.4260],
            [0.4373, 0.3893],
            [0.4593, 0.3944],
        ];
        for (c, w) in q.corners_xy.iter().zip(want) {
            assert!(
                (c[0] - w[0]).abs() <= 0.5e-4 && (c[1] - w[1]).abs() <= 0.5e-4,
                "{c:?} vs {w:?}"
            );
        }
        assert!(ansi_c78377_quadrangle_named("3100K").is_none());
        assert_eq!(ansi_c78377_bin(f64::NAN, 0.4), None);
        assert_eq!(
            ansi_c78377_bin(0.3127, 0.3290).map(|b| b.name),
            Some("6500K")
        );
        assert_eq!(ansi_c78377_bin(0.25, 0.25), None);
    }
}
