//! The reflector cup traced from its triangles (issue 12, done-means 2):
//! `--geometry mesh` traces the cap, and the cup's wall (body 2 of the
//! `.ply` that `stokes mesh` writes), from 256-segment meshes; against the
//! exact cone and frustum (`--geometry analytic`) every bucket and the
//! far-field intensity of every polar ring agree, on the reference cup
//! scene `data/scenes/cup-led.toml`, on its clear variant (no phosphor:
//! the light meets the wall and floor through the binder, many times), and
//! on a free-standing cap in its cup (the light crosses the air to the
//! mesh wall). A wall and cap of 8 facets are told apart: the test can fail.
//! A `.ply` without the cup, or of another cup, is refused with the key
//! and the command that remakes it.
//!
//! Thresholds: the difference of two independent estimates over its
//! standard error √(σ₁² + σ₂²) (buckets: binomial, the metrics' `_stderr`;
//! far-field rings: batch means, `intensity_w_sr_stderr`), against the
//! normal quantile of a family false-alarm rate of 1e-3 over every
//! comparison of the agreeing runs (Šidák). The faceting of 256 segments
//! changes the cup's volume by 1e-4 relative, far below these errors.

mod common;

use std::path::{Path, PathBuf};

use common::{bucket, farfield_intensities, refused, stokes, BUCKETS_WITH_REFLECTOR};
use testkit::{normal_threshold, sidak_alpha};

const PHOTONS: u64 = 20_000;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// `data/scenes/cup-led.toml` with its `[cap]` table's shape keys replaced
/// by `cap` (None: as it is), a far-field of 10° rings, and its EEM by
/// absolute path (the variant is written elsewhere).
fn cup_led(cap: Option<&str>) -> String {
    let scenes = repo().join("data/scenes");
    let text = std::fs::read_to_string(scenes.join("cup-led.toml")).unwrap();
    let text = text.replace(
        "\"white-led-eem.csv\"",
        &format!(
            "{:?}",
            scenes.join("white-led-eem.csv").display().to_string()
        ),
    );
    let text = match cap {
        None => text,
        Some(cap) => {
            let start = text.find("[cap]\n").unwrap();
            let end = text.find("index = 1.5").unwrap();
            format!("{}[cap]\n{cap}\n{}", &text[..start], &text[end..])
        }
    };
    text + "\n[farfield]\ntheta_step_deg = 10\nphi_bins = 1\n"
}

/// A cylinder standing free in the cup on an air gap over cup-led's
/// 0.15 mm box die (its base 0.05 mm above the die, its top 0.05 mm under
/// the rim): light leaves its side and top into the cup's air and meets the
/// wall there.
const FREE_CAP: &str = "shape = \"cylinder\"\nradius_mm = 1.0\nheight_mm = 0.15\ngap_mm = 0.2";

/// `stokes run` of `scene` into `dir/name`: its metrics.json, with the
/// far-field rings under `_farfield`.
fn run(dir: &Path, name: &str, scene: &str, extra: &[&str], seed: u64) -> serde_json::Value {
    common::run_metrics(dir, name, scene, PHOTONS, extra, seed)
}

/// z-scores of mesh against analytic on every bucket and far-field ring,
/// as lines (the worst |z| first).
fn z_scores(mesh: &serde_json::Value, analytic: &serde_json::Value) -> Vec<(f64, String)> {
    let mut out = Vec::new();
    for name in BUCKETS_WITH_REFLECTOR {
        let ((pm, sm), (pa, sa)) = (bucket(mesh, name), bucket(analytic, name));
        // A bucket empty in both runs has no error; one photon is the resolution.
        let sigma = (sm * sm + sa * sa).sqrt().max(1.0 / PHOTONS as f64);
        let z = (pm - pa) / sigma;
        out.push((
            z,
            format!("{name}: mesh {pm:.5} vs analytic {pa:.5} ({z:+.2}σ)"),
        ));
    }
    let rings = |m: &serde_json::Value| farfield_intensities(m["_farfield"].as_str().unwrap());
    let (rm, ra) = (rings(mesh), rings(analytic));
    assert_eq!(rm.len(), 18, "18 θ rings of 10°");
    for ((t, xm, em), (_, xa, ea)) in rm.iter().zip(&ra) {
        let sigma = (em * em + ea * ea).sqrt();
        if sigma == 0.0 {
            assert_eq!(xm, xa, "θ {t}°: light in one run only");
            continue;
        }
        let z = (xm - xa) / sigma;
        out.push((
            z,
            format!("θ {t}°: mesh {xm:.5} vs analytic {xa:.5} W/sr ({z:+.2}σ)"),
        ));
    }
    out.sort_by(|a, b| b.0.abs().total_cmp(&a.0.abs()));
    out
}

/// The comparisons of one scene pair (buckets and far-field rings).
const PER_SCENE: usize = BUCKETS_WITH_REFLECTOR.len() + 18;

#[test]
fn mesh_wall_and_cap_agree_with_the_cone_and_coarse_facets_are_told_apart() {
    let dir = tempfile::tempdir().unwrap();
    let scenes = [
        ("cup-led", cup_led(None), Vec::new()),
        (
            "clear",
            cup_led(None),
            vec!["--set", "cap.components.0.volume_fraction=0"],
        ),
        ("free", cup_led(Some(FREE_CAP)), Vec::new()),
    ];
    let z_max = normal_threshold(sidak_alpha(1e-3, scenes.len() * PER_SCENE));
    let mut failures = Vec::new();
    let mut clear_analytic = None;
    for (i, (name, scene, sets)) in scenes.iter().enumerate() {
        let with = |g: &'static str| [&["--geometry", g][..], sets].concat();
        let seed = 40 + 2 * i as u64;
        let a = run(
            dir.path(),
            &format!("{name}-analytic"),
            scene,
            &with("analytic"),
            seed,
        );
        let m = run(
            dir.path(),
            &format!("{name}-mesh"),
            scene,
            &with("mesh"),
            seed + 1,
        );
        // The mesh run traced the wall's triangles: the .ply holds the cup.
        let ply = std::fs::read(dir.path().join(format!("{name}-mesh/scene.ply"))).unwrap();
        let head = String::from_utf8_lossy(&ply[..2000]).into_owned();
        assert!(
            head.contains("comment body 2 cup") && head.contains("reflector.height_mm=0.4"),
            "{name}: {head}"
        );
        for (z, line) in z_scores(&m, &a) {
            eprintln!("{name} {line}");
            if z.abs() >= z_max {
                failures.push(format!("{name} {line}"));
            }
        }
        if *name == "clear" {
            clear_analytic = Some(a);
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));

    // Eight facets: the octagonal wall and cap of the clear cup lose a
    // tenth of the cup's floor and volume and mirror the light into other
    // directions; some bucket or ring moves beyond the threshold.
    let coarse = run(
        dir.path(),
        "clear-8",
        &cup_led(None),
        &[
            "--geometry",
            "mesh",
            "--set",
            "cap.segments=8",
            "--set",
            "cap.components.0.volume_fraction=0",
        ],
        47,
    );
    let worst = z_scores(&coarse, clear_analytic.as_ref().unwrap());
    eprintln!("8 segments, worst: {}", worst[0].1);
    assert!(
        worst[0].0.abs() > z_max,
        "8 segments not told apart from the cone: {}",
        worst[0].1
    );
}

#[test]
fn a_ply_without_the_cup_or_of_another_cup_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("cup.toml");
    std::fs::write(&scene, cup_led(None)).unwrap();
    let s = scene.to_str().unwrap();
    let spectra = dir.path().join("s.spectra");
    let ply = dir.path().join("m.ply");
    let (sp, pl) = (spectra.to_str().unwrap(), ply.to_str().unwrap());
    common::ok(stokes(["spectra", s, "-o", sp]));
    common::ok(stokes(["mesh", s, "-o", pl, "--segments", "32"]));
    let trace = |ply: &str, extra: &[&str]| {
        let out = dir.path().join("t.tally");
        let mut args = vec![
            "trace",
            s,
            "--spectra",
            sp,
            "--mesh",
            ply,
            "--geometry",
            "mesh",
            "--photons",
            "200",
            "-o",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = stokes(&args);
        (o, out)
    };
    // The PLY of its scene traces.
    let (o, out) = trace(pl, &[]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    std::fs::remove_file(&out).unwrap();
    // Another cup: the recorded key names what differs, and the fix.
    // (Each with the key that keeps the filling frustum on the wall.)
    for (key, sets) in [
        (
            "reflector.top_radius_mm",
            ["reflector.top_radius_mm=1.7", "cap.top_radius_mm=1.7"],
        ),
        (
            "reflector.height_mm",
            [
                "reflector.height_mm=0.45",
                "reflector.top_radius_mm=1.64375",
            ],
        ),
    ] {
        let (o, out) = trace(pl, &["--set", sets[0], "--set", sets[1]]);
        refused(&o, &[key, "stokes mesh"]);
        assert!(!out.exists());
    }
    // A PLY of the same scene without its cup (written before body 2
    // existed): refused with the fix.
    let bytes = std::fs::read(&ply).unwrap();
    let meshes = geometry::read_scene_meshes(&bytes, "m.ply").unwrap();
    let old = geometry::SceneMeshes {
        cup: None,
        ..meshes.clone()
    };
    let old_ply = dir.path().join("old.ply");
    std::fs::write(
        &old_ply,
        geometry::write_scene_ply(&old, geometry::PlyEncoding::BinaryLittleEndian, "t"),
    )
    .unwrap();
    let (o, out) = trace(old_ply.to_str().unwrap(), &[]);
    refused(&o, &["no cup mesh (body 2", "[reflector]", "stokes mesh"]);
    assert!(!out.exists());
    // A cup of other radii under the right stamp: refused by its geometry.
    let c = geometry::Cup::new(1.3, 1.6, 0.4).unwrap();
    let wrong = geometry::SceneMeshes {
        cup: Some(geometry::mesh_cup(&c, Some([1.0, 1.0]), 32).unwrap()),
        ..meshes
    };
    let wrong_ply = dir.path().join("wrong.ply");
    std::fs::write(
        &wrong_ply,
        geometry::write_scene_ply(&wrong, geometry::PlyEncoding::Ascii, "t"),
    )
    .unwrap();
    let (o, out) = trace(wrong_ply.to_str().unwrap(), &[]);
    refused(
        &o,
        &[
            "cup mesh is not the reflector",
            "reflector.bottom_radius_mm = 1.25",
            "stokes mesh",
        ],
    );
    assert!(!out.exists());
}
