//! Dome, box and cylinder caps — analytic bodies and their triangle meshes
//! (`geometry::mesh::mesh_cap`, what `--geometry mesh` traces) — against an
//! independent estimate written here.
//!
//! The scene makes the answer a plain integral: an index-matched (n = 1)
//! cap of a purely absorbing binder (μ_a = 1.5/mm, nothing scatters) over
//! the 1 × 1 mm Lambertian source, no die. A photon flies straight: it
//! enters through the bottom face, crosses a chord of length L and leaves by
//! the face the chord ends on with probability exp(−μ_a L), else it is
//! absorbed. So exit.top, exit.side and absorbed.medium are E[1{face}
//! e^{−μ_a L}] and E[1 − e^{−μ_a L}] over source points and Lambertian
//! directions, which this file estimates with its own ray–box, ray–sphere
//! and ray–cylinder chords (4·10⁶ rays of its own random stream).
//!
//! Statistics: z = (engine − estimate)/√(σ_engine² + σ_estimate²), binomial
//! σ's; family false-alarm rate 1e-3 over the file's `N_CHECKS`
//! comparisons, Šidák-corrected. The meshes' facets shorten chords by
//! ~(1 − cos(π/N)) ≈ 5e-4 relative (N = segments), an effect below one σ
//! here. Seeds shift with `STOKES_TEST_SEED_OFFSET`.

mod transport_support;

use geometry::mesh::{mesh_cap, MeshResolution};
use geometry::{Body, Cap, CapShape};
use testkit::{normal_threshold, sidak_alpha, SplitMix64};
use trace::cap::CapGeometry;
use trace::tally::Bucket;
use trace::transport::Transport;
use trace::Mode;
use transport_support::*;

const MU_A_PER_MM: f64 = 1.5;
/// 3 shapes × 2 bodies (analytic, mesh) × 2 modes × 3 buckets.
const N_CHECKS: usize = 36;

fn z_max() -> f64 {
    normal_threshold(sidak_alpha(1e-3, N_CHECKS))
}

fn shapes() -> [(&'static str, CapShape); 3] {
    [
        (
            "cylinder",
            CapShape::Cylinder {
                radius_mm: 1.25,
                height_mm: 0.25,
            },
        ),
        (
            "dome",
            CapShape::Dome {
                radius_mm: 1.25,
                height_mm: 0.6,
            },
        ),
        (
            "box",
            CapShape::Box {
                size_mm: [2.0, 1.6, 0.3],
            },
        ),
    ]
}

#[derive(Clone, Copy, PartialEq, Debug)]
enum Face {
    Top,
    Side,
}

/// Where a straight ray from inside the cap (at its bottom face) leaves
/// it: (distance, face). The bottom face is z = gap.
fn chord(shape: &CapShape, gap: f64, p: [f64; 3], d: [f64; 3]) -> (f64, Face) {
    match *shape {
        CapShape::Box {
            size_mm: [w, dp, h],
        } => {
            let t_top = (gap + h - p[2]) / d[2];
            let side = |x: f64, dx: f64, half: f64| {
                if dx > 0.0 {
                    (half - x) / dx
                } else if dx < 0.0 {
                    (-half - x) / dx
                } else {
                    f64::INFINITY
                }
            };
            let t_side = side(p[0], d[0], 0.5 * w).min(side(p[1], d[1], 0.5 * dp));
            if t_top <= t_side {
                (t_top, Face::Top)
            } else {
                (t_side, Face::Side)
            }
        }
        CapShape::Cylinder {
            radius_mm: r,
            height_mm: h,
        } => {
            let t_top = (gap + h - p[2]) / d[2];
            let a = d[0] * d[0] + d[1] * d[1];
            let b = p[0] * d[0] + p[1] * d[1];
            let c = p[0] * p[0] + p[1] * p[1] - r * r;
            let t_side = if a > 0.0 {
                (-b + (b * b - a * c).sqrt()) / a
            } else {
                f64::INFINITY
            };
            if t_top <= t_side {
                (t_top, Face::Top)
            } else {
                (t_side, Face::Side)
            }
        }
        CapShape::Dome {
            radius_mm: a,
            height_mm: h,
        } => {
            // Sphere through the rim (a, gap) and the apex (0, gap + h).
            let big_r = (a * a + h * h) / (2.0 * h);
            let zc = gap + h - big_r;
            let q = [p[0], p[1], p[2] - zc];
            let b = q[0] * d[0] + q[1] * d[1] + q[2] * d[2];
            let c = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] - big_r * big_r;
            ((-b + (b * b - c).sqrt()), Face::Top)
        }
        CapShape::Frustum { .. } => unreachable!("not among these shapes"),
    }
}

/// The footprint of the bottom face at z = gap.
fn on_bottom(shape: &CapShape, x: f64, y: f64) -> bool {
    match *shape {
        CapShape::Box { size_mm: [w, d, _] } => x.abs() <= 0.5 * w && y.abs() <= 0.5 * d,
        CapShape::Cylinder { radius_mm: r, .. } | CapShape::Dome { radius_mm: r, .. } => {
            x * x + y * y <= r * r
        }
        CapShape::Frustum { .. } => unreachable!("not among these shapes"),
    }
}

/// (exit.top, exit.side, absorbed.medium) by rays of our own, with their
/// binomial standard errors.
fn independent(shape: &CapShape, gap: f64, rays: usize, seed: u64) -> [(f64, f64); 3] {
    let mut rng = SplitMix64(seed);
    let mut sum = [0.0f64; 3];
    let mut sum2 = [0.0f64; 3];
    for _ in 0..rays {
        let (x, y) = (rng.next_f64() - 0.5, rng.next_f64() - 0.5);
        let mu = rng.next_f64().sqrt();
        let phi = 2.0 * std::f64::consts::PI * rng.next_f64();
        let s = (1.0 - mu * mu).sqrt();
        let d = [s * phi.cos(), s * phi.sin(), mu];
        let t_in = gap / mu;
        let p = [x + t_in * d[0], y + t_in * d[1], gap];
        let mut v = [0.0; 3];
        if on_bottom(shape, p[0], p[1]) {
            let (len, face) = chord(shape, gap, p, d);
            let through = (-MU_A_PER_MM * len).exp();
            v[if face == Face::Top { 0 } else { 1 }] = through;
            v[2] = 1.0 - through;
        }
        for i in 0..3 {
            sum[i] += v[i];
            sum2[i] += v[i] * v[i];
        }
    }
    let n = rays as f64;
    [0, 1, 2].map(|i| {
        let m = sum[i] / n;
        (m, ((sum2[i] / n - m * m).max(0.0) / n).sqrt())
    })
}

fn transport(cap: CapGeometry) -> Transport {
    Transport::from_setup(setup(
        grey_optics(1.0, 0.0, MU_A_PER_MM, 0.0, 0.0),
        lambertian_square(),
        cap,
        None,
        1.25,
    ))
    .unwrap()
}

#[test]
fn analytic_and_mesh_caps_match_an_independent_chord_integral() {
    let photons_per_batch = 10_000;
    let batches = 20;
    let n = (photons_per_batch * batches) as u64;
    let mut worst = 0.0f64;
    let mut failures = Vec::new();
    for (si, (name, shape)) in shapes().into_iter().enumerate() {
        let cap = Cap {
            shape,
            gap_mm: GAP_MM,
        };
        let want = independent(&shape, GAP_MM, 4_000_000, testkit::seed(900 + si as u64));
        let mesh = mesh_cap(&cap, MeshResolution::default()).unwrap();
        let bodies = [
            ("analytic", CapGeometry::Body(Body::analytic(cap).unwrap())),
            ("mesh", CapGeometry::Body(Body::from_mesh(&mesh).unwrap())),
        ];
        for (bi, (kind, geometry)) in bodies.into_iter().enumerate() {
            let t = transport(geometry);
            for (mi, mode) in [Mode::Mono, Mode::Poly].into_iter().enumerate() {
                let seed = 700 + 10 * si as u64 + 2 * bi as u64 + mi as u64;
                let ts = run_batches(&t, mode, seed, batches, photons_per_batch);
                assert_eq!(fraction(&ts, Bucket::Truncated), 0.0);
                for (k, bucket) in [Bucket::ExitTop, Bucket::ExitSide, Bucket::AbsorbedMedium]
                    .into_iter()
                    .enumerate()
                {
                    let got = fraction(&ts, bucket);
                    let (w, sw) = want[k];
                    let sigma = (binomial_sigma(got, n).powi(2) + sw * sw).sqrt().max(1e-9);
                    let z = (got - w) / sigma;
                    worst = worst.max(z.abs());
                    let line = format!(
                        "{name} {kind} {mode:?} {}: engine {got:.5}, independent {w:.5} ± {sw:.1e} ({z:+.2}σ)",
                        bucket.key()
                    );
                    eprintln!("{line}");
                    if z.abs() >= z_max() {
                        failures.push(line);
                    }
                }
            }
        }
    }
    eprintln!("worst |z| = {worst:.2}, limit {:.2}", z_max());
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
