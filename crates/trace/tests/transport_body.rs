//! The transport on `geometry::Body` caps (what `stokes trace` uses): the
//! geometry crate's analytic cylinder, traced through its own intersection
//! code, agrees with the transport's exact cylinder; a dome and a box cap
//! balance their books in both modes.

mod transport_support;

use geometry::{Body, Cap, CapShape};
use medium::PhaseFunction;
use trace::cap::CapGeometry;
use trace::setup::{DieModel, Emission, SourceShape};
use trace::tally::Bucket;
use trace::transport::Transport;
use trace::Mode;
use transport_support::*;

fn optics() -> medium::OpticalData {
    let mut o = grey_optics(1.5, 0.0, 0.0, 0.0, 0.6);
    let g = o.grid.clone();
    let n = g.len();
    let mu_a = absorption_band(&g, 3.0);
    let fl = spec_eem(&g, &mu_a);
    o.components = vec![bulk(
        n,
        vec![20.0; n],
        mu_a,
        vec![PhaseFunction::HenyeyGreenstein { g: 0.8 }; n],
        Some(fl),
    )];
    o
}

fn transport(cap: CapGeometry) -> Transport {
    Transport::from_setup(setup(
        optics(),
        source(
            SourceShape::Square {
                width_mm: 1.0,
                depth_mm: 1.0,
            },
            Emission::Lambertian,
        ),
        cap,
        Some(DieModel {
            size_mm: [1.0, 1.0],
        }),
        1.25,
    ))
    .unwrap()
}

fn body(shape: CapShape) -> Body {
    Body::analytic(Cap {
        shape,
        gap_mm: GAP_MM,
    })
    .unwrap()
}

#[test]
fn geometry_body_cylinder_agrees_with_the_transport_cylinder() {
    let cyl = CapShape::Cylinder {
        radius_mm: 1.25,
        height_mm: 0.25,
    };
    // Forced through Body::intersect (no conversion to the transport's own shape).
    let via_body = transport(CapGeometry::Body(body(cyl)));
    let exact = transport(CapGeometry::Cylinder {
        radius_mm: 1.25,
        z_bottom_mm: GAP_MM,
        z_top_mm: GAP_MM + 0.25,
    });
    assert!(matches!(
        CapGeometry::from_body(body(cyl)),
        CapGeometry::Cylinder { .. }
    ));
    let n = 400_000;
    let a = run_batches(&via_body, Mode::Mono, 21, 20, n / 20);
    let b = run_batches(&exact, Mode::Mono, 22, 20, n / 20);
    for bk in [
        Bucket::ExitTop,
        Bucket::ExitSide,
        Bucket::ExitBottom,
        Bucket::AbsorbedDie,
    ] {
        let (fa, fb) = (fraction(&a, bk), fraction(&b, bk));
        let sigma = (2.0f64).sqrt() * binomial_sigma(0.5 * (fa + fb), n);
        let z = (fa - fb) / sigma;
        eprintln!("{}: body {fa:.5} vs exact {fb:.5} ({z:+.2}σ)", bk.key());
        assert!(
            z.abs() < 4.0,
            "{}: body {fa} vs exact {fb} ({z:.2}σ)",
            bk.key()
        );
    }
}

#[test]
fn dome_and_box_bodies_balance_their_books() {
    for shape in [
        CapShape::Dome {
            radius_mm: 1.25,
            height_mm: 0.6,
        },
        CapShape::Box {
            size_mm: [2.0, 2.0, 0.3],
        },
    ] {
        let t = transport(CapGeometry::Body(body(shape)));
        for mode in [Mode::Mono, Mode::Poly] {
            let ts = run_batches(&t, mode, 23, 4, 5_000);
            let top = fraction(&ts, Bucket::ExitTop);
            assert!(top > 0.2, "{shape:?} {mode:?}: exit.top = {top}");
            assert_eq!(fraction(&ts, Bucket::Truncated), 0.0);
        }
    }
}
