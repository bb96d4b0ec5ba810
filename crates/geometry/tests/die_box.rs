//! `Die::box_entry`, the one intersection of the box die (docs/physics.md
//! §2.10), against an independent slab intersection written here: for
//! 20 000 rays from random points outside the box in random directions
//! (fixed seed) both agree on hit or miss, and on a hit on the distance
//! (to 1e-12 mm), the point (exactly on the face), the outward normal and
//! the face's tag. Rays that start on a face and leave it, that end
//! (t_max) before the box, and every ray at a flat die, give no entry.

use geometry::{DVec3, Die, SurfaceTag};
use testkit::SplitMix64;

const W: f64 = 1.0;
const D: f64 = 0.8;
const T: f64 = 0.15;

fn box_die() -> Die {
    Die::new([W, D], Some(T)).expect("a box die")
}

/// The entry of a ray into the box |x| ≤ W/2, |y| ≤ D/2, 0 ≤ z ≤ T from
/// outside it, by the slab method: the largest of the three entry
/// distances, if it is below the smallest exit distance. Returns the
/// distance and the axis (0 x, 1 y, 2 z) and side (−1 low, +1 high) of the
/// entry face.
fn slab_entry(o: DVec3, d: DVec3) -> Option<(f64, usize, f64)> {
    let lo = [-W / 2.0, -D / 2.0, 0.0];
    let hi = [W / 2.0, D / 2.0, T];
    let (o, d) = (o.to_array(), d.to_array());
    let (mut t_in, mut t_out) = (f64::NEG_INFINITY, f64::INFINITY);
    let mut face = (usize::MAX, 0.0);
    for a in 0..3 {
        if d[a] == 0.0 {
            if o[a] < lo[a] || o[a] > hi[a] {
                return None;
            }
            continue;
        }
        let (t0, t1) = ((lo[a] - o[a]) / d[a], (hi[a] - o[a]) / d[a]);
        let (near, far, side) = if t0 < t1 {
            (t0, t1, -1.0)
        } else {
            (t1, t0, 1.0)
        };
        if near > t_in {
            t_in = near;
            face = (a, side);
        }
        t_out = t_out.min(far);
    }
    (t_in > 0.0 && t_in <= t_out).then_some((t_in, face.0, face.1))
}

fn unit(rng: &mut SplitMix64) -> DVec3 {
    let z = 2.0 * rng.next_f64() - 1.0;
    let phi = 2.0 * std::f64::consts::PI * rng.next_f64();
    let r = (1.0 - z * z).sqrt();
    DVec3::new(r * phi.cos(), r * phi.sin(), z)
}

#[test]
fn box_entry_agrees_with_an_independent_slab_intersection() {
    let die = box_die();
    let mut rng = SplitMix64(testkit::seed(20261220));
    let (mut hits, mut faces) = (0, [0usize; 3]);
    for i in 0..20_000 {
        // A start outside the box, within 1 mm of it; a direction towards a
        // random point of the box for half the rays (so that many hit).
        let o = loop {
            let p = DVec3::new(
                3.0 * rng.next_f64() - 1.5,
                3.0 * rng.next_f64() - 1.5,
                1.2 * rng.next_f64() - 0.5,
            );
            if p.x.abs() > W / 2.0 || p.y.abs() > D / 2.0 || p.z < 0.0 || p.z > T {
                break p;
            }
        };
        let d = if i % 2 == 0 {
            let target = DVec3::new(
                W * (rng.next_f64() - 0.5),
                D * (rng.next_f64() - 0.5),
                T * rng.next_f64(),
            );
            (target - o).normalize()
        } else {
            unit(&mut rng)
        };
        let got = die.box_entry(o, d, f64::INFINITY);
        let want = slab_entry(o, d);
        match (got, want) {
            (None, None) => {}
            (Some(h), Some((t, axis, side))) => {
                hits += 1;
                faces[axis] += 1;
                assert!((h.t - t).abs() <= 1e-12, "ray {i}: t {} vs {t}", h.t);
                let mut n = [0.0; 3];
                n[axis] = side;
                assert_eq!(h.normal, DVec3::from_array(n), "ray {i}: normal");
                let on_face = [W / 2.0, D / 2.0, if side > 0.0 { T } else { 0.0 }];
                let p = h.point.to_array();
                let expect = if axis == 2 {
                    on_face[2]
                } else {
                    side * on_face[axis]
                };
                assert_eq!(
                    p[axis], expect,
                    "ray {i}: the point lies exactly on its face"
                );
                assert!((h.point - (o + t * d)).length() <= 1e-12, "ray {i}: point");
                let tag = match (axis, side > 0.0) {
                    (2, true) => SurfaceTag::DieTop,
                    (2, false) => SurfaceTag::DieBottom,
                    _ => SurfaceTag::DieSide,
                };
                assert_eq!(h.tag, tag, "ray {i}: tag");
                // A t_max just short of the box: no entry.
                assert!(die.box_entry(o, d, 0.999 * t).is_none(), "ray {i}: t_max");
                // From the entry point onwards along the outward normal: no entry.
                let away = (h.normal + 0.1 * d).normalize();
                if away.dot(h.normal) > 0.0 {
                    assert!(
                        die.box_entry(h.point, away, f64::INFINITY).is_none(),
                        "ray {i}: leaving"
                    );
                }
            }
            (g, w) => panic!("ray {i} from {o} along {d}: box_entry {g:?}, slab {w:?}"),
        }
    }
    // Every face kind was met many times (the test is not vacuous).
    assert!(hits > 8_000, "{hits} hits");
    assert!(faces.iter().all(|&f| f > 500), "{faces:?}");
}

#[test]
fn a_flat_die_has_no_body_to_enter() {
    let flat = Die::new([W, D], None).expect("a flat die");
    assert!(!flat.is_box());
    let o = DVec3::new(0.0, 0.0, 1.0);
    assert!(flat
        .box_entry(o, DVec3::new(0.0, 0.0, -1.0), f64::INFINITY)
        .is_none());
    assert!(box_die()
        .box_entry(o, DVec3::new(0.0, 0.0, -1.0), f64::INFINITY)
        .is_some());
}
