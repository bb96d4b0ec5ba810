//! Benchmark (run on demand, not in `make test`):
//! `cargo test --release -p geometry --test bench -- --ignored --nocapture`
//! prints ray–cap intersections per second on one core for the reference cap
//! (cylinder r = 1.25, h = 0.25, gap 0.005 mm): analytic and the mesh BVH at
//! the default resolution (256 × 16, 16 384 triangles). Rays start at random
//! interior points in random directions, as in the transport.

use std::time::Instant;

use geometry::{mesh_cap, Body, Cap, CapShape, DVec3, MeshResolution, Ray};

fn rays(body: &Body, n: usize) -> Vec<Ray> {
    let mut s = 0x1234_5678_9abc_def0u64;
    let mut f = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let (lo, hi) = body.bounds();
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let p = lo + (hi - lo) * DVec3::new(f(), f(), f());
        if !body.contains(p) {
            continue;
        }
        let z = 2.0 * f() - 1.0;
        let phi = std::f64::consts::TAU * f();
        let r = (1.0 - z * z).sqrt();
        out.push(Ray {
            origin: p,
            dir: DVec3::new(r * phi.cos(), r * phi.sin(), z),
        });
    }
    out
}

fn rate(name: &str, body: &Body, rays: &[Ray]) -> f64 {
    let mut best = 0.0f64;
    for _ in 0..5 {
        let t = Instant::now();
        let mut sum = 0.0;
        for r in rays {
            sum += body.intersect(r, f64::INFINITY).map_or(0.0, |h| h.t);
        }
        let el = t.elapsed().as_secs_f64();
        assert!(sum > 0.0);
        best = best.max(rays.len() as f64 / el);
    }
    println!(
        "{name}: {:.2} M intersections/s (best of 5, one core)",
        best / 1e6
    );
    best
}

#[test]
#[ignore = "benchmark: run with --ignored --nocapture"]
fn intersections_per_second() {
    let cap = Cap::new(
        CapShape::Cylinder {
            radius_mm: 1.25,
            height_mm: 0.25,
        },
        0.005,
    )
    .unwrap();
    let analytic = Body::analytic(cap).unwrap();
    let rs = rays(&analytic, 1_000_000);
    rate("analytic cylinder", &analytic, &rs);
    for res in [
        MeshResolution::default(),
        MeshResolution::new(64, 4).unwrap(),
        MeshResolution::new(1024, 64).unwrap(),
    ] {
        let m = mesh_cap(&cap, res).unwrap();
        let t = Instant::now();
        let body = Body::from_mesh(&m).unwrap();
        let build = t.elapsed().as_secs_f64();
        println!(
            "mesh {}×{}: {} triangles, validation + BVH build {:.1} ms",
            res.segments,
            res.rings,
            m.triangles.len(),
            build * 1e3
        );
        rate(
            &format!("mesh BVH {}×{}", res.segments, res.rings),
            &body,
            &rs,
        );
    }
}
