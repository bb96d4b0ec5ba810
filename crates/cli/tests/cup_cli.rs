//! The reflector cup end to end (`[reflector]`, `cap.shape = "frustum"`):
//! the books balance with the new bucket `absorbed.reflector`; a cap that
//! fills the cup lets light out through its top only; the analytic cone
//! and its triangle mesh (`--geometry mesh`, the `.ply` of `stokes mesh`)
//! agree on every bucket and on the far-field by polar angle; mono and poly
//! agree on every bucket; bad cups are refused with the key and the fix.
//! The same with the box die of `[die] thickness_mm` emitting from its
//! sides (`source.faces`): in the binder of a filled cup and under the air
//! gap of a free cap, mono against poly, analytic against mesh, and its
//! refusals.
//!
//! Thresholds: the difference of two independent binomial fractions over
//! its standard error √(σ₁² + σ₂²) (each √(p(1 − p)/N), the metrics'
//! `_stderr`), and of two far-field intensities over their batch-means
//! errors, against the normal quantile of a family false-alarm rate of
//! 1e-3 over every comparison of the test (Šidák): a seeded, deterministic
//! test that a real bias of a few σ fails.

mod common;

use std::path::Path;

use common::{bucket, farfield_intensities, refused, stokes, BUCKETS_WITH_REFLECTOR, TINY};
use testkit::{normal_threshold, sidak_alpha};

const PHOTONS: u64 = 40_000;

/// TINY's medium in a cup: a 1 × 1 mm die on a substrate of R = 0.9,
/// inside a wall from radius 1.25 mm to 1.6 mm over 0.4 mm.
fn cup_scene(cap: &str, finish: &str) -> String {
    let start = TINY.find("[cap]").unwrap();
    let end = TINY.find("index = 1.5").unwrap();
    format!(
        "{}[substrate]\nreflectance = 0.9\n[reflector]\nbottom_radius_mm = 1.25\ntop_radius_mm = 1.6\n\
         height_mm = 0.4\nreflectance = 0.95\nfinish = \"{finish}\"\n[farfield]\ntheta_step_deg = 10\n\
         phi_bins = 1\n[cap]\n{cap}\n{}",
        &TINY[..start],
        &TINY[end..]
    )
}

const FILLING: &str = "shape = \"frustum\"\nbottom_radius_mm = 1.25\ntop_radius_mm = 1.6\nheight_mm = 0.4\ngap_mm = 0.0";
const FREE: &str = "shape = \"cylinder\"\nradius_mm = 1.0\nheight_mm = 0.25\ngap_mm = 0.005";

/// The scene with the box die: 0.15 mm tall, 25 % of its photons
/// from its sides.
fn box_die(scene: &str) -> String {
    let flat = "power_w = 1.0\n[die]\nsize_mm = [1.0, 1.0]\n";
    assert!(scene.contains(flat), "the scene has TINY's die");
    scene.replacen(
        flat,
        "power_w = 1.0\nfaces = { top = 0.75, sides = 0.25 }\n[die]\nsize_mm = [1.0, 1.0]\nthickness_mm = 0.15\n",
        1,
    )
}

/// A free cylinder over the box die, its base 0.05 mm above the die's top
/// (its top 0.05 mm under the rim).
const FREE_OVER_BOX: &str = "shape = \"cylinder\"\nradius_mm = 1.0\nheight_mm = 0.15\ngap_mm = 0.2";

fn run(dir: &Path, name: &str, scene: &str, extra: &[&str], seed: u64) -> serde_json::Value {
    common::run_metrics(dir, name, scene, PHOTONS, extra, seed)
}

/// (θ_min, intensity, stderr) per row of a folded farfield.csv.
fn intensities(m: &serde_json::Value) -> Vec<(f64, f64, f64)> {
    farfield_intensities(m["_farfield"].as_str().unwrap())
}

/// Books: every bucket (the reflector's included) sums to 1.
fn assert_books(name: &str, m: &serde_json::Value) {
    let sum: f64 = BUCKETS_WITH_REFLECTOR.iter().map(|b| bucket(m, b).0).sum();
    assert!((sum - 1.0).abs() < 1e-12, "{name}: buckets sum to {sum}");
    let reported = m["buckets"]["sum"].as_f64().unwrap();
    assert!(
        (reported - 1.0).abs() < 1e-12,
        "{name}: buckets.sum = {reported}"
    );
}

/// z-scores of the buckets of `a` against `b`, as lines, failures marked.
fn compare_buckets(
    what: &str,
    a: &serde_json::Value,
    b: &serde_json::Value,
    z_max: f64,
    failures: &mut Vec<String>,
) {
    for name in BUCKETS_WITH_REFLECTOR {
        let ((pa, sa), (pb, sb)) = (bucket(a, name), bucket(b, name));
        // A bucket empty in both runs has no error; one photon is the resolution.
        let sigma = (sa * sa + sb * sb).sqrt().max(1.0 / PHOTONS as f64);
        let z = (pa - pb) / sigma;
        let line = format!("{what} {name}: {pa:.5} vs {pb:.5} ({z:+.2}σ)");
        eprintln!("{line}");
        if z.abs() >= z_max {
            failures.push(line);
        }
    }
}

#[test]
fn a_filled_cup_lets_light_out_through_its_top_and_the_books_balance() {
    let dir = tempfile::tempdir().unwrap();
    for finish in ["specular", "diffuse"] {
        let m = run(
            dir.path(),
            finish,
            &cup_scene(FILLING, finish),
            &["--geometry", "analytic"],
            21,
        );
        assert_books(finish, &m);
        // The binder meets the wall and the floor everywhere but the top:
        // no side or bottom exit is possible, exactly.
        assert_eq!(bucket(&m, "exit.side").0, 0.0, "{finish}");
        assert_eq!(bucket(&m, "exit.bottom").0, 0.0, "{finish}");
        // The wall absorbs: 5 % of each bounce, many bounces.
        let (r, sr) = bucket(&m, "absorbed.reflector");
        assert!(
            r > 5.0 * sr && sr > 0.0,
            "{finish}: absorbed.reflector {r} ± {sr}"
        );
    }
}

#[test]
fn a_free_standing_cap_in_a_wider_cup_meets_the_wall_through_the_air() {
    let dir = tempfile::tempdir().unwrap();
    let m = run(
        dir.path(),
        "free",
        &cup_scene(FREE, "diffuse"),
        &["--geometry", "analytic"],
        22,
    );
    assert_books("free", &m);
    let (r, sr) = bucket(&m, "absorbed.reflector");
    assert!(r > 5.0 * sr && sr > 0.0, "absorbed.reflector {r} ± {sr}");
    // Light leaving the cap's side or bottom into the air may escape
    // (it is tallied by the face it left) after wall or floor bounces.
    let (s, ss) = bucket(&m, "exit.side");
    assert!(s > 5.0 * ss, "exit.side {s} ± {ss}");
}

/// The analytic cone and its 256-segment mesh on `scene`: every bucket and
/// every far-field θ ring within the family threshold (at least 3σ).
fn assert_mesh_agrees(what: &str, scene: &str, seeds: (u64, u64)) {
    let dir = tempfile::tempdir().unwrap();
    let a = run(
        dir.path(),
        "analytic",
        scene,
        &["--geometry", "analytic"],
        seeds.0,
    );
    let m = run(
        dir.path(),
        "mesh",
        scene,
        &["--geometry", "mesh", "--set", "cap.segments=256"],
        seeds.1,
    );
    assert_books("analytic", &a);
    assert_books("mesh", &m);
    let ia = intensities(&a);
    let im = intensities(&m);
    assert_eq!(ia.len(), 18, "18 θ rings of 10°");
    let z_max =
        normal_threshold(sidak_alpha(1e-3, BUCKETS_WITH_REFLECTOR.len() + ia.len())).max(3.0);
    let mut failures = Vec::new();
    compare_buckets(
        &format!("{what}: mesh vs analytic"),
        &m,
        &a,
        z_max,
        &mut failures,
    );
    for ((t, xa, ea), (_, xm, em)) in ia.iter().zip(&im) {
        let sigma = (ea * ea + em * em).sqrt();
        if sigma == 0.0 {
            assert_eq!(xa, xm, "{what}: θ {t}°: no light in one run only");
            continue;
        }
        let z = (xm - xa) / sigma;
        let line = format!("{what}: θ {t}°: mesh {xm:.5} vs analytic {xa:.5} W/sr ({z:+.2}σ)");
        eprintln!("{line}");
        if z.abs() >= z_max {
            failures.push(line);
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Mono and poly on `scene`: every bucket within the family threshold (at
/// least 4σ); the books of both balance.
fn assert_modes_agree(what: &str, scene: &str, seeds: (u64, u64)) {
    let dir = tempfile::tempdir().unwrap();
    let mono = run(
        dir.path(),
        "mono",
        scene,
        &["--geometry", "analytic", "--mode", "mono"],
        seeds.0,
    );
    let poly = run(
        dir.path(),
        "poly",
        scene,
        &["--geometry", "analytic", "--mode", "poly"],
        seeds.1,
    );
    assert_books("mono", &mono);
    assert_books("poly", &poly);
    let z_max = normal_threshold(sidak_alpha(1e-3, BUCKETS_WITH_REFLECTOR.len())).max(4.0);
    let mut failures = Vec::new();
    compare_buckets(
        &format!("{what}: poly vs mono"),
        &poly,
        &mono,
        z_max,
        &mut failures,
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// `stokes spectra` on each scene is refused (exit 2) with every needle in
/// its message, and writes nothing.
fn assert_refused(cases: &[(&str, String, &[&str])]) {
    let dir = tempfile::tempdir().unwrap();
    for (name, scene, needles) in cases {
        let path = dir.path().join(format!("{name}.toml"));
        std::fs::write(&path, scene).unwrap();
        let out = dir.path().join(format!("{name}.spectra"));
        let o = stokes([
            "spectra",
            path.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ]);
        refused(&o, needles);
        assert!(!out.exists(), "{name}: an output was written");
    }
}

#[test]
fn analytic_cone_and_its_mesh_agree_on_buckets_and_far_field() {
    assert_mesh_agrees("flat die", &cup_scene(FILLING, "specular"), (23, 24));
}

#[test]
fn mono_and_poly_agree_on_the_cup_scene() {
    assert_modes_agree("flat die", &cup_scene(FILLING, "specular"), (25, 26));
}

#[test]
fn bad_cups_are_refused_with_the_key_and_the_fix() {
    let cases: [(&str, String, &[&str]); 4] = [
        (
            "narrow",
            cup_scene(FREE, "specular").replace(
                "bottom_radius_mm = 1.25\ntop",
                "bottom_radius_mm = 0.6\ntop",
            ),
            &["reflector.bottom_radius_mm = 0.6", "narrower than the die"],
        ),
        (
            "top",
            cup_scene(
                &FILLING.replace("top_radius_mm = 1.6", "top_radius_mm = 1.5"),
                "specular",
            ),
            &["cap.top_radius_mm = 1.5", "give cap.top_radius_mm = 1.6"],
        ),
        (
            "reflectance",
            cup_scene(FILLING, "specular").replace("reflectance = 0.95", "reflectance = 1.2"),
            &["reflector.reflectance"],
        ),
        (
            "crossing",
            cup_scene(
                &FREE.replace("radius_mm = 1.0", "radius_mm = 1.4"),
                "specular",
            ),
            &["crosses the reflector wall", "make the cap narrower"],
        ),
    ];
    assert_refused(&cases);
}

#[test]
fn a_box_die_in_the_binder_and_under_the_gap_balances_and_returns_light() {
    let dir = tempfile::tempdir().unwrap();
    for (name, cap) in [("embedded", FILLING), ("gap", FREE_OVER_BOX)] {
        let m = run(
            dir.path(),
            name,
            &box_die(&cup_scene(cap, "diffuse")),
            &["--geometry", "analytic"],
            31,
        );
        assert_books(name, &m);
        // The die's faces absorb 40 % of what meets them: light returned
        // by the binder, the wall and the floor meets them often.
        let (a, sa) = bucket(&m, "absorbed.die");
        assert!(a > 5.0 * sa && sa > 0.0, "{name}: absorbed.die {a} ± {sa}");
        let (t, st) = bucket(&m, "exit.top");
        assert!(t > 5.0 * st, "{name}: exit.top {t} ± {st}");
    }
}

#[test]
fn mono_and_poly_agree_on_the_box_die_cup_scene() {
    assert_modes_agree(
        "box die",
        &box_die(&cup_scene(FILLING, "specular")),
        (32, 33),
    );
}

#[test]
fn analytic_cone_and_its_mesh_agree_with_a_box_die() {
    assert_mesh_agrees(
        "box die",
        &box_die(&cup_scene(FILLING, "specular")),
        (34, 35),
    );
}

#[test]
fn bad_box_dies_and_face_shares_are_refused_with_the_key_and_the_fix() {
    let filled = box_die(&cup_scene(FILLING, "specular"));
    let no_cup = box_die(TINY);
    let cases: Vec<(&str, String, &[&str])> =
        vec![
        (
            "sum",
            filled.replace("sides = 0.25", "sides = 0.2"),
            &["source.faces", "sum to 1"],
        ),
        (
            "negative",
            filled.replace("top = 0.75, sides = 0.25", "top = 1.25, sides = -0.25"),
            &["source.faces.sides = -0.25", "≥ 0"],
        ),
        (
            "flat",
            filled.replace("thickness_mm = 0.15\n", ""),
            &["source.faces.sides = 0.25", "needs a box die", "thickness_mm > 0"],
        ),
        (
            "above-rim",
            filled.replace("thickness_mm = 0.15", "thickness_mm = 0.4"),
            &["die.thickness_mm = 0.4", "reflector.height_mm = 0.4", "thinner die"],
        ),
        (
            "taller-than-cap",
            no_cup
                .replace("gap_mm = 0.005", "gap_mm = 0.0")
                .replace("thickness_mm = 0.15", "thickness_mm = 0.3"),
            &["die.thickness_mm = 0.3", "taller than the cap", "die.thickness_mm < 0.25"],
        ),
        (
            "reaches-cap",
            no_cup.clone(),
            &[
                "die.thickness_mm = 0.15",
                "cap.gap_mm = 0.005",
                "set cap.gap_mm = 0 to embed the die in the binder or raise the gap above the die",
            ],
        ),
        (
            "corners",
            no_cup
                .replace("gap_mm = 0.005", "gap_mm = 0.0")
                .replace("radius_mm = 1.25", "radius_mm = 0.6"),
            &["die.size_mm = [1, 1]", "outside the cap's bottom face", "smaller die.size_mm"],
        ),
        (
            "corners-under-gap",
            no_cup
                .replace("gap_mm = 0.005", "gap_mm = 0.2")
                .replace("radius_mm = 1.25", "radius_mm = 0.6"),
            &["die.size_mm = [1, 1]", "cap's bottom face", "wider cap"],
        ),
    ];
    for (name, scene, _) in &cases {
        assert_ne!(scene, &filled, "{name}: the case changes the scene");
    }
    assert_refused(&cases);
}
