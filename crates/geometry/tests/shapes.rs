//! The analytic shapes of `geometry::shape`: validated constructors, the
//! floor hit, the dome's sphere, the convex-interval intersection and the
//! side-aware cylinder the transport traces.

use geometry::shape::Cylinder;
use geometry::{floor_hit, Cap, CapShape, DVec3, Die, Ray, SurfaceTag};

#[test]
fn constructors_validate() {
    assert!(Cap::new(
        CapShape::Cylinder {
            radius_mm: 1.0,
            height_mm: 0.0
        },
        0.0
    )
    .is_err());
    assert!(Cap::new(
        CapShape::Cylinder {
            radius_mm: f64::NAN,
            height_mm: 1.0
        },
        0.0
    )
    .is_err());
    assert!(Cap::new(
        CapShape::Box {
            size_mm: [1.0, -1.0, 1.0]
        },
        0.0
    )
    .is_err());
    assert!(Cap::new(
        CapShape::Dome {
            radius_mm: 1.0,
            height_mm: 1.0
        },
        -0.1
    )
    .is_err());
    assert!(Cap::new(
        CapShape::Dome {
            radius_mm: 1.0,
            height_mm: 2.0
        },
        0.0
    )
    .is_ok());
    // Thickness 0 is the flat die top; a box die is > 0; negative or NaN is refused.
    assert!(!Die::new([1.0, 1.0], Some(0.0)).unwrap().is_box());
    assert!(Die::new([1.0, 1.0], Some(0.15)).unwrap().is_box());
    assert!(!Die::new([1.0, 1.0], None).unwrap().is_box());
    for bad in [-0.1, f64::NAN, f64::INFINITY] {
        let e = Die::new([1.0, 1.0], Some(bad)).unwrap_err();
        assert!(e.to_string().contains("die.thickness_mm"), "{e}");
    }
    assert!(Die::new([0.0, 1.0], None).is_err());
    let e = Cap::new(
        CapShape::Cylinder {
            radius_mm: 1.0,
            height_mm: -2.0,
        },
        0.0,
    )
    .unwrap_err();
    assert!(e.to_string().contains("cap.height_mm"), "{e}");
}

#[test]
fn floor_hits_die_then_substrate() {
    let die = Die::new([1.0, 1.0], None).unwrap();
    let down = |x: f64| Ray {
        origin: DVec3::new(x, 0.0, 0.5),
        dir: DVec3::new(0.6, 0.0, -0.8),
    };
    let h = floor_hit(&down(0.0), f64::INFINITY, Some(&die), false).unwrap();
    assert_eq!(h.tag, SurfaceTag::DieTop);
    assert!((h.t - 0.625).abs() < 1e-15 && (h.point.x - 0.375).abs() < 1e-15 && h.point.z == 0.0);
    assert!(floor_hit(&down(0.2), f64::INFINITY, Some(&die), false).is_none()); // x = 0.575 > 0.5
    assert_eq!(
        floor_hit(&down(0.2), f64::INFINITY, Some(&die), true)
            .unwrap()
            .tag,
        SurfaceTag::Substrate
    );
    assert!(floor_hit(&down(0.0), 0.6, Some(&die), true).is_none());
    let up = Ray {
        origin: DVec3::new(0.0, 0.0, 0.5),
        dir: DVec3::Z,
    };
    assert!(floor_hit(&up, f64::INFINITY, Some(&die), true).is_none());
}

#[test]
fn hemisphere_sphere() {
    let c = Cap::new(
        CapShape::Dome {
            radius_mm: 2.0,
            height_mm: 2.0,
        },
        0.5,
    )
    .unwrap();
    let (r, zc) = c.dome_sphere().unwrap();
    assert_eq!((r, zc), (2.0, 0.5));
    let v = c.volume_mm3();
    assert!((v - 2.0 / 3.0 * std::f64::consts::PI * 8.0).abs() < 1e-12);
}

#[test]
fn axis_ray_through_cylinder() {
    let c = Cap::new(
        CapShape::Cylinder {
            radius_mm: 1.25,
            height_mm: 0.25,
        },
        0.005,
    )
    .unwrap();
    let iv = c.interval(DVec3::new(0.1, 0.2, -1.0), DVec3::Z).unwrap();
    assert!((iv.t_in - 1.005).abs() < 1e-15 && iv.tag_in == SurfaceTag::CapBottom);
    assert!((iv.t_out - 1.255).abs() < 1e-15 && iv.tag_out == SurfaceTag::CapTop);
    let iv = c.interval(DVec3::new(-5.0, 0.0, 0.1), DVec3::X).unwrap();
    assert!((iv.t_in - 3.75).abs() < 1e-15 && iv.tag_in == SurfaceTag::CapSide);
    assert!(c.interval(DVec3::new(-5.0, 0.0, 0.3), DVec3::X).is_none());
}

#[test]
fn cylinder_entry_and_exit_from_each_side() {
    let c = Cylinder {
        radius_mm: 1.0,
        z_bottom_mm: 0.1,
        z_top_mm: 0.3,
    };
    // From below, straight up: enters the bottom at t = 0.1, leaves the top at 0.2 more.
    let h = c.entry(DVec3::ZERO, DVec3::Z, 10.0).unwrap();
    assert!((h.t - 0.1).abs() < 1e-15 && h.tag == SurfaceTag::CapBottom);
    let h2 = c.exit(h.point, DVec3::Z, 10.0).unwrap();
    assert!((h2.t - 0.2).abs() < 1e-15 && h2.tag == SurfaceTag::CapTop);
    // Horizontal from inside: leaves the side at r = 1.
    let h3 = c.exit(DVec3::new(0.5, 0.0, 0.2), DVec3::X, 10.0).unwrap();
    assert!((h3.t - 0.5).abs() < 1e-12 && h3.tag == SurfaceTag::CapSide);
    assert!((h3.normal - DVec3::X).length() < 1e-12);
    // From outside the side, horizontal: enters at x = -1.
    let h4 = c.entry(DVec3::new(-3.0, 0.0, 0.2), DVec3::X, 10.0).unwrap();
    assert!((h4.t - 2.0).abs() < 1e-12 && h4.tag == SurfaceTag::CapSide);
    // Misses: passes above, or below going down.
    assert!(c
        .entry(DVec3::new(-3.0, 0.0, 0.5), DVec3::X, 10.0)
        .is_none());
    assert!(c
        .entry(DVec3::new(0.0, 0.0, 0.05), DVec3::NEG_Z, 10.0)
        .is_none());
    // Beyond t_max.
    assert!(c.entry(DVec3::ZERO, DVec3::Z, 0.05).is_none());
    // Oblique from the gap outside the radius, going up and in: enters the side.
    let d = DVec3::new(-1.0, 0.0, 1.0).normalize();
    let h5 = c.entry(DVec3::new(1.05, 0.0, 0.08), d, 10.0).unwrap();
    assert_eq!(h5.tag, SurfaceTag::CapSide);
    assert!((h5.point.x - 1.0).abs() < 1e-12);
    // The cap's view of a placed cylinder is the same shape.
    let cap = Cap::new(
        CapShape::Cylinder {
            radius_mm: 1.0,
            height_mm: 0.2,
        },
        0.1,
    )
    .unwrap();
    let v = cap.cylinder().unwrap();
    assert_eq!((v.radius_mm, v.z_bottom_mm), (1.0, 0.1));
    assert!((v.z_top_mm - 0.3).abs() < 1e-15);
}
