//! Architecture invariant test: the crate graph points one way, exactly as
//! ARCHITECTURE.md draws it. A new edge between workspace crates fails here
//! until ARCHITECTURE.md (and this table) say it is allowed, and an edge
//! ARCHITECTURE.md lists that the manifests do not have fails too, so the
//! map never drifts from the code.

use std::collections::{BTreeMap, BTreeSet};
use std::process::Command;

/// The allowed workspace-internal edges (crate → crates it may use).
const ALLOWED: &[(&str, &[&str])] = &[
    ("spectra", &[]),
    ("geometry", &[]),
    ("medium", &["spectra"]),
    // The tally, its file, the sidecar and the atomic writer: a leaf, so
    // that reading a tally never links the transport.
    ("tally", &[]),
    ("trace", &["spectra", "medium", "geometry", "tally"]),
    // Never `trace`: analyze reads tallies through the `tally` crate.
    ("analyze", &["spectra", "tally"]),
    (
        "stokes",
        &["spectra", "geometry", "medium", "tally", "trace", "analyze"],
    ),
    // Test support: a dev-dependency of the others only, itself a leaf.
    ("testkit", &[]),
];

struct Workspace {
    members: BTreeSet<String>,
    /// Normal (and build) edges between members.
    edges: BTreeSet<(String, String)>,
    /// Every edge between members, dev-dependencies included.
    all_edges: BTreeSet<(String, String)>,
}

fn workspace() -> Workspace {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../Cargo.toml");
    let out = Command::new(cargo)
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
            "--manifest-path",
            root,
        ])
        .output()
        .expect("run cargo metadata");
    assert!(
        out.status.success(),
        "cargo metadata failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let packages = meta["packages"].as_array().unwrap();
    let members: BTreeSet<String> = packages
        .iter()
        .map(|p| p["name"].as_str().unwrap().to_string())
        .collect();
    let (mut edges, mut all_edges) = (BTreeSet::new(), BTreeSet::new());
    for p in packages {
        let name = p["name"].as_str().unwrap().to_string();
        for d in p["dependencies"].as_array().unwrap() {
            let dep = d["name"].as_str().unwrap().to_string();
            if !members.contains(&dep) {
                continue;
            }
            all_edges.insert((name.clone(), dep.clone()));
            if d["kind"].as_str() != Some("dev") {
                edges.insert((name.clone(), dep));
            }
        }
    }
    Workspace {
        members,
        edges,
        all_edges,
    }
}

/// The edges `a → b` of ARCHITECTURE.md's crate graph (its `- a → b` lines).
fn documented_edges(members: &BTreeSet<String>) -> BTreeSet<(String, String)> {
    let architecture = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../ARCHITECTURE.md"
    ))
    .unwrap();
    architecture
        .lines()
        .filter_map(|l| {
            let (a, b) = l.strip_prefix("- ")?.split_once(" → ")?;
            let (a, b) = (a.trim(), b.trim());
            (members.contains(a) && members.contains(b)).then(|| (a.to_string(), b.to_string()))
        })
        .collect()
}

#[test]
fn workspace_crate_graph_points_one_way() {
    let ws = workspace();
    let allowed: BTreeMap<&str, BTreeSet<&str>> = ALLOWED
        .iter()
        .map(|(k, v)| (*k, v.iter().copied().collect()))
        .collect();
    for name in &ws.members {
        assert!(
            allowed.contains_key(name.as_str()),
            "crate `{name}` is not in ARCHITECTURE.md's crate graph"
        );
    }
    let documented = documented_edges(&ws.members);
    for (name, dep) in &ws.edges {
        assert!(
            allowed[name.as_str()].contains(dep.as_str()),
            "`{name}` depends on `{dep}`: that edge is not in the one-way crate graph of ARCHITECTURE.md"
        );
        assert!(
            documented.contains(&(name.clone(), dep.clone())),
            "ARCHITECTURE.md does not list the edge `{name} → {dep}`"
        );
    }
    // Dev-dependencies may reach sideways for tests, never up to the CLI.
    for (name, dep) in &ws.all_edges {
        assert!(
            dep != "stokes",
            "`{name}` depends on the CLI `stokes` (even for tests)"
        );
    }
}

/// Every edge ARCHITECTURE.md lists is in the manifests, and allowed: the
/// map shows the code as it is, not as it was.
#[test]
fn every_documented_edge_exists() {
    let ws = workspace();
    let documented = documented_edges(&ws.members);
    assert!(
        !documented.is_empty(),
        "ARCHITECTURE.md lists no `- a → b` crate edges"
    );
    for (a, b) in &documented {
        assert!(
            ws.edges.contains(&(a.clone(), b.clone())),
            "ARCHITECTURE.md lists `{a} → {b}`, but `{a}` does not depend on `{b}`: remove the line or the map is wrong"
        );
    }
}

/// The analysis reads tallies through the `tally` crate and never links the
/// transport, not even for its tests.
#[test]
fn analyze_never_depends_on_trace() {
    let ws = workspace();
    assert!(
        ws.edges.contains(&("analyze".into(), "tally".into())),
        "analyze must read tallies through `tally`"
    );
    assert!(
        !ws.all_edges.contains(&("analyze".into(), "trace".into())),
        "analyze depends on trace: read tallies through the `tally` crate instead"
    );
    let below_tally: Vec<_> = ws
        .edges
        .iter()
        .filter(|(a, _)| a == "tally")
        .map(|(_, b)| b)
        .collect();
    assert!(
        below_tally.is_empty(),
        "`tally` must stay a leaf, but it depends on {below_tally:?}"
    );
}
