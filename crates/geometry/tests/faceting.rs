//! Faceting error of the meshed caps against the analytic ones: hit points of
//! the mesh lie inside the analytic surface by at most the largest facet
//! sagitta s (cylinder r (1 − cos(π/N)); dome R (1 − cos δ), δ the angular
//! half-diagonal of a facet), hit distances differ by at most s / cos θ, and
//! both shrink as N⁻².

use std::f64::consts::PI;

use geometry::{mesh_cap, Body, Cap, CapShape, DVec3, MeshResolution, Ray};

struct Rng(u64);
impl Rng {
    fn f(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    fn sphere(&mut self) -> DVec3 {
        let z = 2.0 * self.f() - 1.0;
        let phi = 2.0 * PI * self.f();
        let s = (1.0 - z * z).max(0.0).sqrt();
        DVec3::new(s * phi.cos(), s * phi.sin(), z)
    }
}

/// Depth of q below the analytic curved surface (0 on flat faces).
fn depth(cap: &Cap, q: DVec3) -> f64 {
    match cap.shape {
        CapShape::Cylinder {
            radius_mm: r,
            height_mm: h,
        } => {
            let on_flat = (q.z - cap.gap_mm).abs() < 1e-12 || (q.z - cap.gap_mm - h).abs() < 1e-12;
            if on_flat {
                0.0
            } else {
                r - (q.x * q.x + q.y * q.y).sqrt()
            }
        }
        CapShape::Dome { .. } => {
            let (big_r, zc) = cap.dome_sphere().unwrap();
            if (q.z - cap.gap_mm).abs() < 1e-12 {
                0.0
            } else {
                big_r - (q - DVec3::new(0.0, 0.0, zc)).length()
            }
        }
        CapShape::Box { .. } => 0.0,
        CapShape::Frustum { .. } => unreachable!("not among these shapes"),
    }
}

/// Angular half-diagonal δ of the largest facet.
fn half_diagonal(cap: &Cap, res: MeshResolution) -> f64 {
    let alpha = 2.0 * PI / res.segments as f64;
    match cap.shape {
        CapShape::Dome { height_mm: h, .. } => {
            let (big_r, _) = cap.dome_sphere().unwrap();
            let beta = ((big_r - h) / big_r).acos() / res.rings as f64;
            ((alpha / 2.0).powi(2) + (beta / 2.0).powi(2)).sqrt()
        }
        _ => alpha / 2.0,
    }
}

fn sagitta(cap: &Cap, res: MeshResolution) -> f64 {
    let alpha = 2.0 * PI / res.segments as f64;
    match cap.shape {
        CapShape::Cylinder { radius_mm: r, .. } => r * (1.0 - (alpha / 2.0).cos()),
        CapShape::Dome { height_mm: h, .. } => {
            let (big_r, _) = cap.dome_sphere().unwrap();
            let beta = ((big_r - h) / big_r).acos() / res.rings as f64;
            big_r * (1.0 - ((alpha / 2.0).powi(2) + (beta / 2.0).powi(2)).sqrt().cos())
        }
        CapShape::Box { .. } => 0.0,
        CapShape::Frustum { .. } => unreachable!("not among these shapes"),
    }
}

/// (max depth, max |Δt| cos θ, mean |Δt|) over `n` rays from interior points.
fn measure(cap: &Cap, res: MeshResolution, n: usize, seed: u64) -> (f64, f64, f64) {
    let delta = half_diagonal(cap, res);
    let analytic = Body::analytic(*cap).unwrap();
    let mesh = Body::from_mesh(&mesh_cap(cap, res).unwrap()).unwrap();
    let mut rng = Rng(seed);
    let (lo, hi) = analytic.bounds();
    let (mut max_depth, mut max_dt_cos, mut sum_dt) = (0.0f64, 0.0f64, 0.0);
    let mut k = 0;
    while k < n {
        let p = lo + (hi - lo) * DVec3::new(rng.f(), rng.f(), rng.f());
        if !mesh.contains(p) {
            continue;
        }
        k += 1;
        let d = rng.sphere();
        let ha = analytic
            .intersect(&Ray { origin: p, dir: d }, f64::INFINITY)
            .unwrap();
        let hm = mesh
            .intersect(&Ray { origin: p, dir: d }, f64::INFINITY)
            .unwrap();
        let dep = depth(cap, hm.point);
        assert!(
            dep >= -1e-12,
            "{cap:?}: mesh hit outside the analytic surface by {dep:e}"
        );
        assert!(
            hm.t <= ha.t + 1e-12,
            "{cap:?}: the inscribed mesh is hit after the analytic surface"
        );
        max_depth = max_depth.max(dep);
        // Same surface, not grazing: the gap along the ray is ≤ s seen at
        // the angle between the ray and the facet, whose normal is within
        // the facet's angular half-diagonal δ of the analytic normal.
        let cos = ha.normal.dot(d);
        if ha.tag == hm.tag && cos >= 0.5 {
            max_dt_cos = max_dt_cos.max((ha.t - hm.t) * (cos - delta.sin()));
        }
        sum_dt += ha.t - hm.t;
    }
    (max_depth, max_dt_cos, sum_dt / n as f64)
}

#[test]
fn mesh_hits_are_within_the_sagitta_and_converge_second_order() {
    let caps = [
        Cap::new(
            CapShape::Cylinder {
                radius_mm: 1.25,
                height_mm: 0.25,
            },
            0.005,
        )
        .unwrap(),
        Cap::new(
            CapShape::Dome {
                radius_mm: 1.25,
                height_mm: 0.5,
            },
            0.005,
        )
        .unwrap(),
        Cap::new(
            CapShape::Dome {
                radius_mm: 1.0,
                height_mm: 1.6,
            },
            0.0,
        )
        .unwrap(),
    ];
    for cap in caps {
        let mut prev: Option<f64> = None;
        for n in [32u32, 128] {
            let res = MeshResolution::new(n, n / 4).unwrap();
            let s = sagitta(&cap, res);
            let (max_depth, max_dt_cos, mean_dt) = measure(&cap, res, 100_000, 7);
            eprintln!("{cap:?} N={n}: sagitta {s:.3e}, max depth {max_depth:.3e}, max Δt·(cosθ − sin δ) {max_dt_cos:.3e}, mean Δt {mean_dt:.3e}");
            assert!(
                max_depth <= s * (1.0 + 1e-9),
                "depth {max_depth:e} > sagitta {s:e}"
            );
            assert!(
                max_dt_cos <= s * (1.0 + 1e-6) + 1e-12,
                "Δt cos θ {max_dt_cos:e} > {s:e}"
            );
            // The bound is reached within a factor 3 (facet centres are hit).
            assert!(
                max_depth >= s / 3.0,
                "depth {max_depth:e} ≪ sagitta {s:e}: bound not tight"
            );
            if let Some(p) = prev {
                let ratio = p / mean_dt;
                assert!(
                    (10.0..22.0).contains(&ratio),
                    "mean Δt ratio {ratio} for 4× segments"
                );
            }
            prev = Some(mean_dt);
        }
    }
}
