//! Leak test (issue 4): rays from interior points of every cap shape, analytic
//! and meshed, must hit the boundary exactly once on the way out — no misses,
//! an exiting normal, and no further hit when continued from the offset hit
//! point (every cap is convex) — including rays at grazing angles and rays
//! aimed at edges and vertices. Bounced rays (mirror and random inward
//! directions from `offset_ray_origin`) that start inside must find an exit
//! too. Fixed seeds: the counts are deterministic.

use geometry::{
    mesh_cap, offset_ray_origin, Body, Cap, CapShape, DVec3, MeshResolution, Ray, TaggedMesh,
};
use testkit::SplitMix64;

/// The shared test generator (SplitMix64) with this test's draws.
struct Rng(SplitMix64);
impl Rng {
    fn new(seed: u64) -> Self {
        Rng(SplitMix64(seed))
    }
    fn f(&mut self) -> f64 {
        self.0.next_f64()
    }
    fn sphere(&mut self) -> DVec3 {
        let z = 2.0 * self.f() - 1.0;
        let phi = std::f64::consts::TAU * self.f();
        let s = (1.0 - z * z).max(0.0).sqrt();
        DVec3::new(s * phi.cos(), s * phi.sin(), z)
    }
}

fn caps() -> Vec<(&'static str, Cap)> {
    vec![
        (
            "cylinder",
            Cap::new(
                CapShape::Cylinder {
                    radius_mm: 1.25,
                    height_mm: 0.25,
                },
                0.005,
            )
            .unwrap(),
        ),
        (
            "dome",
            Cap::new(
                CapShape::Dome {
                    radius_mm: 1.25,
                    height_mm: 0.5,
                },
                0.005,
            )
            .unwrap(),
        ),
        (
            "hemisphere",
            Cap::new(
                CapShape::Dome {
                    radius_mm: 1.0,
                    height_mm: 1.0,
                },
                0.0,
            )
            .unwrap(),
        ),
        (
            "tall dome (h > a)",
            Cap::new(
                CapShape::Dome {
                    radius_mm: 1.0,
                    height_mm: 1.6,
                },
                0.0,
            )
            .unwrap(),
        ),
        (
            "box",
            Cap::new(
                CapShape::Box {
                    size_mm: [2.0, 1.5, 0.3],
                },
                0.01,
            )
            .unwrap(),
        ),
    ]
}

/// Points on edges and vertices of the analytic shape (from its mesh rims,
/// whose vertices lie on the rims) and exact corners.
fn analytic_edge_point(cap: &Cap, rng: &mut Rng) -> DVec3 {
    let g = cap.gap_mm;
    match cap.shape {
        CapShape::Cylinder {
            radius_mm: r,
            height_mm: h,
        } => {
            let phi = std::f64::consts::TAU * rng.f();
            let z = if rng.f() < 0.5 { g } else { g + h };
            DVec3::new(r * phi.cos(), r * phi.sin(), z)
        }
        CapShape::Dome {
            radius_mm: a,
            height_mm: h,
        } => {
            if rng.f() < 0.1 {
                return DVec3::new(0.0, 0.0, g + h); // the apex (not an edge, but a pole)
            }
            let phi = std::f64::consts::TAU * rng.f();
            DVec3::new(a * phi.cos(), a * phi.sin(), g)
        }
        CapShape::Box { size_mm: s } => {
            let (lo, hi) = cap.bounds();
            let mut p = DVec3::new(
                if rng.f() < 0.5 { lo.x } else { hi.x },
                if rng.f() < 0.5 { lo.y } else { hi.y },
                if rng.f() < 0.5 { lo.z } else { hi.z },
            );
            // Along one edge (or a corner with probability 1/4).
            let k = (rng.f() * 4.0) as usize;
            if k < 3 {
                p[k] = lo[k] + rng.f() * [s[0], s[1], s[2]][k];
            }
            p
        }
        CapShape::Frustum {
            bottom_radius_mm: a,
            top_radius_mm: b,
            height_mm: h,
        } => {
            let phi = std::f64::consts::TAU * rng.f();
            let (r, z) = if rng.f() < 0.5 { (a, g) } else { (b, g + h) };
            DVec3::new(r * phi.cos(), r * phi.sin(), z)
        }
    }
}

fn mesh_edge_point(m: &TaggedMesh, rng: &mut Rng) -> DVec3 {
    let t = m.triangles[(rng.f() * m.triangles.len() as f64) as usize % m.triangles.len()];
    let (a, b) = (m.vertices[t[0] as usize], m.vertices[t[1] as usize]);
    if rng.f() < 0.3 {
        a
    } else {
        a + (b - a) * rng.f()
    }
}

/// A random point on the mesh (uniform over triangles, then barycentric) with
/// its face normal.
fn mesh_surface_point(m: &TaggedMesh, rng: &mut Rng) -> (DVec3, DVec3) {
    let t = m.triangles[(rng.f() * m.triangles.len() as f64) as usize % m.triangles.len()];
    let [a, b, c] = t.map(|i| m.vertices[i as usize]);
    let (mut u, mut v) = (rng.f(), rng.f());
    if u + v > 1.0 {
        (u, v) = (1.0 - u, 1.0 - v);
    }
    (
        a + (b - a) * u + (c - a) * v,
        (b - a).cross(c - a).normalize(),
    )
}

#[derive(Default, Debug)]
struct Counts {
    rays: u64,
    misses: u64,
    not_exiting: u64,
    extra_hits: u64,
    bounce_rays: u64,
    bounce_misses: u64,
}

fn interior_point(body: &Body, rng: &mut Rng) -> DVec3 {
    let (lo, hi) = body.bounds();
    loop {
        let p = lo + (hi - lo) * DVec3::new(rng.f(), rng.f(), rng.f());
        if body.contains(p) {
            return p;
        }
    }
}

/// One ray from interior `p` along `d`: the exit, then the continuation, then
/// a few bounces inside (mirror / random inward).
fn check_ray(body: &Body, p: DVec3, d: DVec3, rng: &mut Rng, c: &mut Counts) {
    c.rays += 1;
    let Some(h) = body.intersect(&Ray { origin: p, dir: d }, f64::INFINITY) else {
        c.misses += 1;
        if c.misses < 4 {
            eprintln!("MISS p={p:?} d={d:?} contains={}", body.contains(p));
        }
        return;
    };
    let cos_exit = h.normal.dot(d);
    if cos_exit.is_nan() || cos_exit <= 0.0 {
        c.not_exiting += 1;
    }
    let o = offset_ray_origin(h.point, h.normal, d);
    if body
        .intersect(&Ray { origin: o, dir: d }, f64::INFINITY)
        .is_some()
    {
        c.extra_hits += 1;
    }
    // Bounces: mirror, then random inward directions.
    let mut hit = h;
    let mut dir = d;
    for k in 0..3 {
        let n = hit.normal;
        let new_dir = if k == 0 {
            dir - n * (2.0 * dir.dot(n))
        } else {
            let s = rng.sphere();
            if s.dot(n) > 0.0 {
                -s
            } else {
                s
            }
        };
        if new_dir.dot(n) >= 0.0 {
            break;
        }
        let o = offset_ray_origin(hit.point, n, new_dir);
        if !body.contains(o) {
            // At an edge the offset off one face can land outside another:
            // the origin is then outside, and that ray is not a leak test.
            break;
        }
        c.bounce_rays += 1;
        match body.intersect(
            &Ray {
                origin: o,
                dir: new_dir,
            },
            f64::INFINITY,
        ) {
            Some(h2) => {
                hit = h2;
                dir = new_dir;
            }
            None => {
                c.bounce_misses += 1;
                if c.bounce_misses < 4 {
                    eprintln!("BOUNCE MISS k={k} hit={hit:?} o={o:?} d={new_dir:?}");
                }
                break;
            }
        }
    }
}

fn run(name: &str, body: &Body, mesh: Option<&TaggedMesh>, cap: &Cap, rays: u64, seed: u64) {
    let mut rng = Rng::new(seed);
    let mut c = Counts::default();
    let size = {
        let (lo, hi) = body.bounds();
        (hi - lo).length()
    };
    let (mut uniform, mut edge, mut grazing) = (0u64, 0u64, 0u64);
    while c.rays < rays {
        match c.rays % 3 {
            0 => {
                uniform += 1;
                let p = interior_point(body, &mut rng);
                check_ray(body, p, rng.sphere(), &mut rng, &mut c);
            }
            1 => {
                edge += 1;
                let p = interior_point(body, &mut rng);
                let q = match mesh {
                    Some(m) => mesh_edge_point(m, &mut rng),
                    None => analytic_edge_point(cap, &mut rng),
                };
                let d = (q - p).normalize();
                check_ray(body, p, d, &mut rng, &mut c);
            }
            _ => {
                // Grazing: through a surface point q, tangent to the surface
                // there, tilted outward by 10^-9 … 10^-3 rad, from a point
                // inside behind q.
                let (q, n) = match mesh {
                    Some(m) => mesh_surface_point(m, &mut rng),
                    None => {
                        let centre = (body.bounds().0 + body.bounds().1) * 0.5;
                        let h = body
                            .intersect(
                                &Ray {
                                    origin: centre,
                                    dir: rng.sphere(),
                                },
                                f64::INFINITY,
                            )
                            .unwrap();
                        (h.point, h.normal)
                    }
                };
                // The start is kept off the boundary: behind q by the offset
                // bound, then back along the ray.
                let t = n.cross(rng.sphere()).normalize();
                let eps = 10f64.powf(-9.0 + 6.0 * rng.f());
                let d = (t + n * eps).normalize();
                let q_in = offset_ray_origin(q, n, -n);
                // Back by at most ~ε·size, so the start stays inside curved
                // surfaces too.
                let p = q_in - d * (size * eps * 10f64.powf(-3.0 * rng.f()));
                if !body.contains(p) {
                    // Not inside: count it as a ray of another kind.
                    let p = interior_point(body, &mut rng);
                    check_ray(body, p, rng.sphere(), &mut rng, &mut c);
                    continue;
                }
                grazing += 1;
                check_ray(body, p, d, &mut rng, &mut c);
            }
        }
    }
    eprintln!("{name}: {c:?} (uniform {uniform}, edge/vertex {edge}, grazing {grazing})");
    assert_eq!(
        c.misses, 0,
        "{name}: rays from inside that missed the boundary: {c:?}"
    );
    assert_eq!(
        c.not_exiting, 0,
        "{name}: exits with an inward normal: {c:?}"
    );
    assert_eq!(
        c.extra_hits, 0,
        "{name}: hits after leaving a convex body: {c:?}"
    );
    assert_eq!(
        c.bounce_misses, 0,
        "{name}: bounced rays from inside that missed: {c:?}"
    );
    assert!(
        grazing > rays / 5,
        "{name}: too few grazing rays ({grazing})"
    );
}

#[test]
fn analytic_shapes_do_not_leak() {
    for (i, (name, cap)) in caps().into_iter().enumerate() {
        let body = Body::analytic(cap).unwrap();
        run(name, &body, None, &cap, 1_000_000, 1000 + i as u64);
    }
}

#[test]
fn meshed_shapes_do_not_leak() {
    for (i, (name, cap)) in caps().into_iter().enumerate() {
        let mesh = mesh_cap(&cap, MeshResolution::new(64, 8).unwrap()).unwrap();
        let body = Body::from_mesh(&mesh).unwrap();
        run(
            &format!("{name} mesh 64×8"),
            &body,
            Some(&mesh),
            &cap,
            1_000_000,
            2000 + i as u64,
        );
    }
}

#[test]
fn reference_mesh_does_not_leak() {
    let cap = caps()[0].1;
    let mesh = mesh_cap(&cap, MeshResolution::default()).unwrap();
    let body = Body::from_mesh(&mesh).unwrap();
    run(
        "cylinder mesh default resolution",
        &body,
        Some(&mesh),
        &cap,
        300_000,
        3000,
    );
}
