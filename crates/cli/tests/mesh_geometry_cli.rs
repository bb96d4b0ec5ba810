//! `stokes run --geometry mesh` traces the triangles of the `.ply` that
//! `stokes mesh` wrote, for every cap shape (cylinder, dome, box), and gets
//! the buckets of `--geometry analytic` within the binomial errors of both
//! (family false-alarm rate 1e-3 over 3 shapes × 4 buckets, Šidák: |z| <
//! 4.0). The faceting of the default meshes changes the cap by far less
//! than these errors (see `crates/trace/tests/caps_independent.rs`).

mod common;

use common::{stokes, TINY};
use testkit::{normal_threshold, sidak_alpha};

fn scene(cap: &str) -> String {
    let start = TINY.find("[cap]").unwrap();
    let end = TINY.find("index = 1.5").unwrap();
    format!(
        "{}[cap]\n{cap}\ngap_mm = 0.005\n{}",
        &TINY[..start],
        &TINY[end..]
    )
}

#[test]
fn mesh_geometry_agrees_with_analytic_for_every_shape() {
    let dir = tempfile::tempdir().unwrap();
    let z_max = normal_threshold(sidak_alpha(1e-3, 12));
    let mut failures = Vec::new();
    for (name, cap) in [
        (
            "cylinder",
            "shape = \"cylinder\"\nradius_mm = 1.25\nheight_mm = 0.25",
        ),
        (
            "dome",
            "shape = \"dome\"\nradius_mm = 1.25\nheight_mm = 0.6",
        ),
        ("box", "shape = \"box\"\nsize_mm = [2.0, 1.6, 0.3]"),
    ] {
        let path = dir.path().join(format!("{name}.toml"));
        std::fs::write(&path, scene(cap)).unwrap();
        let mut metrics = Vec::new();
        for (geometry, seed) in [("analytic", "11"), ("mesh", "12")] {
            let out = dir.path().join(format!("{name}-{geometry}"));
            let o = stokes([
                "run".as_ref(),
                path.as_os_str(),
                "-o".as_ref(),
                out.as_os_str(),
                "--geometry".as_ref(),
                geometry.as_ref(),
                "--photons".as_ref(),
                "40000".as_ref(),
                "--seed".as_ref(),
                testkit::seed(seed.parse().unwrap()).to_string().as_ref(),
                "-q".as_ref(),
            ]);
            assert!(
                o.status.success(),
                "{name} {geometry}: {}",
                String::from_utf8_lossy(&o.stderr)
            );
            if geometry == "mesh" {
                let ply = std::fs::read(out.join("scene.ply")).unwrap();
                let head = String::from_utf8_lossy(&ply[..ply.len().min(2000)]).into_owned();
                assert!(
                    head.contains("element face"),
                    "{name}: no triangles in scene.ply"
                );
            }
            let m: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap())
                    .unwrap();
            metrics.push(m);
        }
        for b in ["exit.top", "exit.side", "absorbed.die", "absorbed.medium"] {
            let (a, sa) = (
                metrics[0]["buckets"][b].as_f64().unwrap(),
                metrics[0]["buckets"][format!("{b}_stderr")]
                    .as_f64()
                    .unwrap(),
            );
            let (m, sm) = (
                metrics[1]["buckets"][b].as_f64().unwrap(),
                metrics[1]["buckets"][format!("{b}_stderr")]
                    .as_f64()
                    .unwrap(),
            );
            let sigma = (sa * sa + sm * sm).sqrt().max(1.0 / 40000.0);
            let z = (m - a) / sigma;
            let line = format!("{name} {b}: mesh {m:.5} vs analytic {a:.5} ({z:+.2}σ)");
            eprintln!("{line}");
            if z.abs() >= z_max {
                failures.push(line);
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
