//! The frustum cap and the reflector cup (`geometry::cone`): the line–cone
//! interval against the inside test point by point, the exact volume
//! against the mesh's (second-order faceting), and the cup's exits and
//! its checks of a cap and a die.

use geometry::{
    mesh_cap, Body, Cap, CapShape, Cup, CupExit, DVec3, MeshResolution, Ray, SurfaceTag,
};

fn frustums() -> Vec<Cap> {
    [
        (1.25, 1.6, 0.4, 0.0),
        (1.0, 0.5, 0.3, 0.01),
        (0.8, 0.8001, 0.2, 0.0),
    ]
    .iter()
    .map(|&(a, b, h, g)| {
        Cap::new(
            CapShape::Frustum {
                bottom_radius_mm: a,
                top_radius_mm: b,
                height_mm: h,
            },
            g,
        )
        .unwrap()
    })
    .collect()
}

/// A deterministic sequence in [0, 1) (the additive recurrence of the
/// golden ratio): no RNG needed for a geometric check.
fn seq(i: usize, k: f64) -> f64 {
    ((i as f64 + 1.0) * (0.618_033_988_749_894_8 + k)).fract()
}

#[test]
fn the_interval_is_exactly_where_the_line_is_inside() {
    for cap in frustums() {
        let (lo, hi) = cap.bounds();
        for i in 0..4000 {
            let o = DVec3::new(
                (seq(i, 0.1) * 2.0 - 1.0) * 2.0 * hi.x,
                (seq(i, 0.2) * 2.0 - 1.0) * 2.0 * hi.y,
                lo.z + (seq(i, 0.3) * 3.0 - 1.0) * (hi.z - lo.z),
            );
            let z = seq(i, 0.4) * 2.0 - 1.0;
            let phi = seq(i, 0.5) * std::f64::consts::TAU;
            let s = (1.0 - z * z).sqrt();
            let d = DVec3::new(s * phi.cos(), s * phi.sin(), z);
            let iv = cap.interval(o, d);
            // Sample the line: inside exactly within the interval (away
            // from its ends by a rounding margin).
            for j in 0..200 {
                let t = -6.0 + 12.0 * j as f64 / 199.0;
                let inside = cap.contains(o + t * d);
                let margin = 1e-9;
                match iv {
                    Some(iv) if t > iv.t_in + margin && t < iv.t_out - margin => {
                        assert!(inside, "{cap:?}: o {o} d {d} t {t} in {iv:?} but outside")
                    }
                    Some(iv) if t < iv.t_in - margin || t > iv.t_out + margin => {
                        assert!(
                            !inside,
                            "{cap:?}: o {o} d {d} t {t} outside {iv:?} but inside"
                        )
                    }
                    None => assert!(
                        !inside,
                        "{cap:?}: o {o} d {d} t {t}: no interval but inside"
                    ),
                    _ => {}
                }
            }
        }
    }
}

#[test]
fn the_side_hit_lies_on_the_cone_with_its_outward_normal() {
    let cap = frustums()[0];
    let body = Body::analytic(cap).unwrap();
    for i in 0..2000 {
        let o = DVec3::new(
            seq(i, 0.1) - 0.5,
            seq(i, 0.2) - 0.5,
            0.01 + 0.3 * seq(i, 0.3),
        );
        let phi = seq(i, 0.5) * std::f64::consts::TAU;
        let d = DVec3::new(phi.cos(), phi.sin(), 0.3 * (seq(i, 0.6) - 0.5)).normalize();
        let h = body
            .intersect(&Ray { origin: o, dir: d }, f64::INFINITY)
            .unwrap();
        if h.tag != SurfaceTag::CapSide {
            continue;
        }
        let rho = (h.point.x * h.point.x + h.point.y * h.point.y).sqrt();
        assert!((rho - (1.25 + 0.875 * h.point.z)).abs() < 1e-12, "{h:?}");
        let k = 0.875f64;
        let want = DVec3::new(h.point.x / rho, h.point.y / rho, -k) / (1.0 + k * k).sqrt();
        assert!((h.normal - want).length() < 1e-12, "{h:?}");
        assert!(h.normal.dot(d) > 0.0);
    }
}

#[test]
fn the_mesh_volume_converges_to_the_exact_volume_at_second_order() {
    for cap in frustums() {
        let v = cap.volume_mm3();
        let err = |n: u32| {
            let m = mesh_cap(&cap, MeshResolution::new(n, 4).unwrap()).unwrap();
            m.check_closed_oriented().unwrap();
            (v - m.volume()) / v
        };
        let (e1, e2) = (err(64), err(128));
        assert!(e1 > 0.0 && e2 > 0.0, "an inscribed mesh is smaller");
        // (2π/N)²/6 relative for the polygon area; halving the step quarters it.
        assert!((e1 / e2 - 4.0).abs() < 0.05, "{e1} {e2}");
        assert!(
            e1 < (std::f64::consts::TAU / 64.0).powi(2) / 6.0 * 1.01,
            "{e1}"
        );
    }
}

#[test]
fn the_cup_exits_through_wall_floor_and_opening() {
    let cup = Cup::new(1.25, 1.6, 0.4).unwrap();
    let o = DVec3::new(0.0, 0.0, 0.2);
    match cup.exit(o, DVec3::X) {
        CupExit::Wall(h) => {
            assert!((h.point.x - cup.radius_at(0.2)).abs() < 1e-12 && h.normal.x > 0.0);
            assert!(h.normal.z < 0.0, "a cup opening upward faces down-out");
        }
        e => panic!("{e:?}"),
    }
    assert!(matches!(cup.exit(o, DVec3::Z), CupExit::Opening));
    match cup.exit(o, DVec3::NEG_Z) {
        CupExit::Floor(t) => assert!((t - 0.2).abs() < 1e-15),
        e => panic!("{e:?}"),
    }
}

#[test]
fn the_cup_checks_its_cap_and_its_die() {
    let cup = Cup::new(1.25, 1.6, 0.4).unwrap();
    let [fill, ..] = frustums()[..] else {
        unreachable!()
    };
    assert!(
        cup.check_cap(&fill).unwrap(),
        "the filling frustum lies on the wall"
    );
    let free = Cap::new(
        CapShape::Cylinder {
            radius_mm: 1.0,
            height_mm: 0.25,
        },
        0.005,
    )
    .unwrap();
    assert!(!cup.check_cap(&free).unwrap());
    let wide = Cap::new(
        CapShape::Cylinder {
            radius_mm: 1.3,
            height_mm: 0.25,
        },
        0.0,
    )
    .unwrap();
    assert!(cup
        .check_cap(&wide)
        .unwrap_err()
        .to_string()
        .contains("crosses"));
    let narrow_top = Cap::new(
        CapShape::Frustum {
            bottom_radius_mm: 1.25,
            top_radius_mm: 1.5,
            height_mm: 0.4,
        },
        0.0,
    )
    .unwrap();
    let e = cup.check_cap(&narrow_top).unwrap_err().to_string();
    assert!(e.contains("cap.top_radius_mm = 1.6"), "{e}");
    assert!(cup.check_die([1.0, 1.0]).is_ok());
    assert!(cup
        .check_die([2.0, 2.0])
        .unwrap_err()
        .to_string()
        .contains("narrower than the die"));
    assert!(Cup::new(1.0, -1.0, 0.4).is_err());
}
