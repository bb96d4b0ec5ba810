//! No photon trapped between surfaces (issue 10, item 8): a ray that has
//! just crossed a face, restarted from `offset_ray_origin`, must not be told
//! by `Body::intersect` that it is leaving that face again.
//!
//! Each test walks straight rays through an index-matched cap the way the
//! transport does (inside: the exit; outside: the next entry, where a
//! *leaving* hit means "in fact inside" and sends the photon back without
//! counting) and counts the interface events of every ray. Every cap is
//! convex, so a ray from inside crosses exactly one face (1 event) and a ray
//! from below that enters crosses two (2 events). Before the fix, on a 5 µm
//! gap under a 100 mm box, points of the bottom face more than ~10 mm off the
//! axis alternated inside / outside on the spot until the event limit.

use geometry::{mesh_cap, offset_ray_origin, Body, Cap, CapShape, DVec3, MeshResolution, Ray};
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
    /// A uniform direction in the lower (`down`) or upper hemisphere with
    /// |dir.z| ≥ `min_abs_z`.
    fn hemisphere(&mut self, down: bool, min_abs_z: f64) -> DVec3 {
        let z = min_abs_z + (1.0 - min_abs_z) * self.f();
        let phi = std::f64::consts::TAU * self.f();
        let s = (1.0 - z * z).max(0.0).sqrt();
        DVec3::new(s * phi.cos(), s * phi.sin(), if down { -z } else { z })
    }
}

/// Most interface events a walk may take before it counts as trapped.
const LIMIT: u32 = 1000;

/// Walks a straight ray through the body like the transport (index matched:
/// every crossing refracts without turning) and returns its interface events.
fn events(body: &Body, mut pos: DVec3, dir: DVec3, mut inside: bool) -> u32 {
    let mut n = 0;
    while n < LIMIT {
        let Some(hit) = body.intersect(&Ray { origin: pos, dir }, f64::INFINITY) else {
            assert!(
                !inside,
                "a ray from inside at {pos:?} along {dir:?} found no exit"
            );
            return n;
        };
        let leaving = hit.normal.dot(dir) > 0.0;
        if !inside && leaving {
            // The transport's safety net: "leaving without having entered".
            inside = true;
            continue;
        }
        assert_eq!(
            inside, leaving,
            "an entry from inside at {pos:?} along {dir:?}"
        );
        n += 1;
        inside = !inside;
        pos = offset_ray_origin(hit.point, hit.normal, dir);
    }
    n
}

fn bodies() -> Vec<(String, Body)> {
    let mut out = Vec::new();
    let shapes = [
        (
            "box 100 mm",
            CapShape::Box {
                size_mm: [100.0, 100.0, 100.0],
            },
        ),
        (
            "box 2 mm",
            CapShape::Box {
                size_mm: [2.0, 2.0, 0.5],
            },
        ),
        (
            "cylinder 40 mm",
            CapShape::Cylinder {
                radius_mm: 40.0,
                height_mm: 10.0,
            },
        ),
        (
            "dome 30 mm",
            CapShape::Dome {
                radius_mm: 30.0,
                height_mm: 12.0,
            },
        ),
    ];
    for (name, shape) in shapes {
        for gap_mm in [0.005, 0.05] {
            let cap = Cap::new(shape, gap_mm).unwrap();
            out.push((
                format!("{name}, gap {gap_mm}, analytic"),
                Body::analytic(cap).unwrap(),
            ));
            let res = MeshResolution::new(64, 8).unwrap();
            let mesh = mesh_cap(&cap, res).unwrap();
            out.push((
                format!("{name}, gap {gap_mm}, mesh"),
                Body::from_mesh(&mesh).unwrap(),
            ));
        }
    }
    out
}

/// A point of the body's bottom face (z = its lowest z), at a fraction
/// `u, v` ∈ [0, 1) of its bounds, if it lies on the bottom face.
fn bottom_point(body: &Body, u: f64, v: f64) -> Option<DVec3> {
    let (lo, hi) = body.bounds();
    let p = DVec3::new(lo.x + u * (hi.x - lo.x), lo.y + v * (hi.y - lo.y), lo.z);
    // Inside the footprint: a point just above must be inside the body.
    body.contains(p + DVec3::Z * 1e-3 * (hi.z - lo.z))
        .then_some(p)
}

/// Rays leaving through the bottom face (the gap's upper face) at every
/// distance from the axis, steep and grazing: exactly one event each.
#[test]
fn rays_leaving_into_a_thin_gap_cross_once() {
    let mut rng = Rng::new(10);
    for (name, body) in bodies() {
        let (lo, hi) = body.bounds();
        let mut worst = 0;
        let mut walked = 0;
        for i in 0..4000 {
            let (u, v) = (rng.f(), rng.f());
            let Some(p) = bottom_point(&body, u, v) else {
                continue;
            };
            // Grazing for a quarter of the rays (|dir.z| down to 1e-6).
            let min_z = if i % 4 == 0 { 1e-6 } else { 0.05 };
            let mut dir = rng.hemisphere(true, min_z);
            if i % 4 == 0 {
                dir.z = -1e-6 - 1e-4 * rng.f();
                dir = dir.normalize();
            }
            // Start a little inside, on the ray back from the face point.
            let back = 1e-3 * (hi.z - lo.z);
            let start = p - dir * (back / -dir.z).min(1e-3 * (hi - lo).max_element());
            if !body.contains(start) {
                continue;
            }
            let n = events(&body, start, dir, true);
            worst = worst.max(n);
            walked += 1;
        }
        assert!(walked > 1000, "{name}: only {walked} rays walked");
        assert_eq!(
            worst, 1,
            "{name}: a ray leaving through the bottom took {worst} interface events"
        );
    }
}

/// Rays from the die plane z = 0 up through the gap into the body and out of
/// it, steep and grazing: exactly two events each.
#[test]
fn rays_entering_from_the_gap_cross_twice() {
    let mut rng = Rng::new(11);
    for (name, body) in bodies() {
        let mut entered = 0;
        for i in 0..4000 {
            let (u, v) = (rng.f(), rng.f());
            let Some(p) = bottom_point(&body, u, v) else {
                continue;
            };
            let dir = rng.hemisphere(false, if i % 4 == 0 { 1e-4 } else { 0.05 });
            // From z = 0 below, aimed at p.
            let start = p - dir * (p.z / dir.z);
            let n = events(&body, start, dir, false);
            assert!(
                n == 2 || n == 0,
                "{name}: a ray entering from the gap took {n} interface events"
            );
            entered += usize::from(n == 2);
        }
        assert!(entered > 1000, "{name}: only {entered} rays entered");
    }
}

/// Rays through the bottom edges and corners of the boxes (where the offset
/// off one face leaves the point on the plane of the next): one event out.
#[test]
fn rays_through_edges_and_corners_cross_once() {
    let mut rng = Rng::new(12);
    for (name, body) in bodies().into_iter().filter(|(n, _)| n.starts_with("box")) {
        let (lo, hi) = body.bounds();
        for i in 0..4000 {
            let t = rng.f();
            // A point on a bottom edge (or a corner for every 8th ray).
            let p = match i % 8 {
                0 => DVec3::new(lo.x, lo.y, lo.z),
                1 | 2 => DVec3::new(lo.x + t * (hi.x - lo.x), lo.y, lo.z),
                3 | 4 => DVec3::new(hi.x, lo.y + t * (hi.y - lo.y), lo.z),
                5 | 6 => DVec3::new(lo.x + t * (hi.x - lo.x), hi.y, lo.z),
                _ => DVec3::new(hi.x, hi.y, lo.z),
            };
            let dir = rng.hemisphere(true, if i % 3 == 0 { 1e-5 } else { 0.05 });
            let start = (lo + hi) * 0.5;
            // Aim from the centre through the edge point, then perturb.
            let aim = (p - start).normalize();
            let d = (aim + dir * 1e-3).normalize();
            let n = events(&body, start, d, true);
            assert_eq!(
                n, 1,
                "{name}: a ray through the edge at {p:?} took {n} interface events"
            );
        }
    }
}
