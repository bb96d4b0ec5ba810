//! The transport on `geometry::Body` caps (what `stokes trace` uses): the
//! geometry crate's analytic cylinder, traced through its own intersection
//! code, agrees with the transport's exact cylinder; a dome and a box cap
//! balance their books in both modes.

mod transport_support;

use geometry::{Body, Cap, CapShape};
use medium::PhaseFunction;
use trace::cap::CapGeometry;
use trace::setup::DieModel;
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
        lambertian_square(),
        cap,
        Some(DieModel {
            size_mm: [1.0, 1.0],
            thickness_mm: 0.0,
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

/// A cylinder sitting on the die (gap 0) is the same cap whether traced as
/// the transport's exact cylinder, through `Body::intersect`, or as its
/// triangle mesh: the buckets agree within 4σ in both modes (the mesh's
/// polygonal side makes its cap slightly smaller, far below 4σ here). And it
/// is not the cap over a 5 µm gap: without the air gap's two interfaces
/// more light reaches the die and less leaves by the bottom.
#[test]
fn cap_on_the_die_agrees_across_geometries() {
    let cyl = CapShape::Cylinder {
        radius_mm: 1.25,
        height_mm: 0.25,
    };
    let touching = Cap {
        shape: cyl,
        gap_mm: 0.0,
    };
    let exact = CapGeometry::from_body(Body::analytic(touching).unwrap());
    assert!(matches!(exact, CapGeometry::Cylinder { z_bottom_mm, .. } if z_bottom_mm == 0.0));
    let mesh =
        geometry::mesh::mesh_cap(&touching, geometry::mesh::MeshResolution::default()).unwrap();
    let caps = [
        ("exact", exact),
        ("body", CapGeometry::Body(Body::analytic(touching).unwrap())),
        ("mesh", CapGeometry::Body(Body::from_mesh(&mesh).unwrap())),
    ];
    let n = 200_000;
    let per = |t: &Transport, mode, seed| run_batches(t, mode, seed, 20, n / 20);
    for mode in [Mode::Mono, Mode::Poly] {
        let runs: Vec<_> = caps
            .iter()
            .enumerate()
            .map(|(i, (name, c))| (*name, per(&transport(c.clone()), mode, 30 + i as u64)))
            .collect();
        for bk in [
            Bucket::ExitTop,
            Bucket::ExitSide,
            Bucket::ExitBottom,
            Bucket::AbsorbedDie,
        ] {
            let f0 = fraction(&runs[0].1, bk);
            for (name, r) in &runs[1..] {
                let f = fraction(r, bk);
                let sigma = (2.0f64).sqrt() * binomial_sigma(0.5 * (f + f0), n).max(1e-12);
                let z = (f - f0) / sigma;
                eprintln!(
                    "{mode:?} gap 0 {}: {name} {f:.5} vs exact {f0:.5} ({z:+.2}σ)",
                    bk.key()
                );
                assert!(
                    z.abs() < 4.0,
                    "{mode:?} {}: {name} {f} vs exact {f0} ({z:.2}σ)",
                    bk.key()
                );
            }
        }
    }
    let gap = per(
        &transport(CapGeometry::from_body(body(cyl))),
        Mode::Mono,
        40,
    );
    let touching_runs = per(&transport(caps[0].1.clone()), Mode::Mono, 41);
    let (die_gap, die_0) = (
        fraction(&gap, Bucket::AbsorbedDie),
        fraction(&touching_runs, Bucket::AbsorbedDie),
    );
    let sigma = (2.0f64).sqrt() * binomial_sigma(die_0, n);
    assert!(
        die_0 - die_gap > 10.0 * sigma,
        "absorbed.die: gap 0 {die_0} vs gap 5 µm {die_gap}"
    );
}
