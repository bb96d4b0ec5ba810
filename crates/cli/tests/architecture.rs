//! Architecture invariant test: the crate graph points one way, exactly as
//! ARCHITECTURE.md draws it. A new edge between workspace crates fails here
//! until ARCHITECTURE.md (and this table) say it is allowed.

use std::collections::{BTreeMap, BTreeSet};
use std::process::Command;

/// The allowed workspace-internal edges (crate → crates it may use).
const ALLOWED: &[(&str, &[&str])] = &[
    ("spectra", &[]),
    ("geometry", &[]),
    ("medium", &["spectra"]),
    ("trace", &["spectra", "medium", "geometry"]),
    ("analyze", &["spectra", "trace"]),
    ("stokes", &["spectra", "geometry", "medium", "trace", "analyze"]),
    // Test support: a dev-dependency of the others only, itself a leaf.
    ("testkit", &[]),
];

#[test]
fn workspace_crate_graph_points_one_way() {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../Cargo.toml");
    let out = Command::new(cargo)
        .args(["metadata", "--format-version", "1", "--no-deps", "--offline", "--manifest-path", root])
        .output()
        .expect("run cargo metadata");
    assert!(out.status.success(), "cargo metadata failed: {}", String::from_utf8_lossy(&out.stderr));
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let packages = meta["packages"].as_array().unwrap();
    let members: BTreeSet<String> = packages.iter().map(|p| p["name"].as_str().unwrap().to_string()).collect();
    let allowed: BTreeMap<&str, BTreeSet<&str>> =
        ALLOWED.iter().map(|(k, v)| (*k, v.iter().copied().collect())).collect();
    for name in &members {
        assert!(allowed.contains_key(name.as_str()), "crate `{name}` is not in ARCHITECTURE.md's crate graph");
    }
    let architecture = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../ARCHITECTURE.md")).unwrap();
    for p in packages {
        let name = p["name"].as_str().unwrap();
        for d in p["dependencies"].as_array().unwrap() {
            let dep = d["name"].as_str().unwrap();
            // Dev-dependencies may reach sideways for tests, never up to the CLI.
            let is_dev = d["kind"].as_str() == Some("dev");
            if !members.contains(dep) {
                continue;
            }
            if is_dev && dep != "stokes" {
                continue;
            }
            assert!(
                allowed[name].contains(dep),
                "`{name}` depends on `{dep}`: that edge is not in the one-way crate graph of ARCHITECTURE.md"
            );
            assert!(
                architecture.contains(&format!("{name} → {dep}")),
                "ARCHITECTURE.md does not list the edge `{name} → {dep}`"
            );
        }
    }
}
