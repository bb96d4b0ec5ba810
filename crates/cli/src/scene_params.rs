//! The resolved scene parameters of a run, recorded beside its tally as
//! `<tally>.scene.json` by `stokes trace` and copied into `metrics.json`
//! (`scene_params`) by `stokes analyze`, so that `stokes report` can tell
//! which parameter a sweep varies and refuse runs of unrelated scenes.
//!
//! # Format
//! `<tally>.scene.json`: `{ "scene_hash": "<hex of the tally's scene
//! hash>", "params": { … } }`, `params` every leaf of the resolved scene
//! (after `--set` and `--concentration`) under its dotted `--set` key path
//! (`cap.height_mm`, `cap.components.0.volume_fraction`), keys sorted. The
//! `run` table is left out (photons may grow; seed and mode are in
//! `metrics.json` on their own), as it is from the scene hash. Analyze uses
//! the file only when its `scene_hash` is the tally's (a stale file next to
//! a tally of another scene is ignored).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde_json::Value;

use crate::scene::SceneSpec;

/// Every leaf of the resolved scene under its dotted key path.
pub fn flatten(spec: &SceneSpec) -> BTreeMap<String, Value> {
    let mut v = serde_json::to_value(spec).expect("a SceneSpec serialises to JSON");
    if let Some(obj) = v.as_object_mut() {
        obj.remove("run");
    }
    let mut out = BTreeMap::new();
    leaves(&v, String::new(), &mut out);
    out
}

fn leaves(v: &Value, prefix: String, out: &mut BTreeMap<String, Value>) {
    let key = |k: &str| {
        if prefix.is_empty() {
            k.to_string()
        } else {
            format!("{prefix}.{k}")
        }
    };
    match v {
        Value::Object(m) if !m.is_empty() => m.iter().for_each(|(k, c)| leaves(c, key(k), out)),
        Value::Array(a) if !a.is_empty() => a
            .iter()
            .enumerate()
            .for_each(|(i, c)| leaves(c, key(&i.to_string()), out)),
        Value::Null => {}
        _ => {
            out.insert(prefix, v.clone());
        }
    }
}

/// `<tally>.scene.json` (shortened with a hash where the full name would be
/// too long, like every companion of a tally).
pub fn path_for(tally: &Path) -> PathBuf {
    tally::companion_path(tally, ".scene.json")
}

fn hex(hash: &[u8; 32]) -> String {
    hash.iter().map(|b| format!("{b:02x}")).collect()
}

/// Writes `<tally>.scene.json` atomically.
pub fn write_for(tally: &Path, spec: &SceneSpec, scene_hash: &[u8; 32]) -> Result<()> {
    let doc = serde_json::json!({ "scene_hash": hex(scene_hash), "params": flatten(spec) });
    let text = serde_json::to_string_pretty(&doc).expect("a map serialises") + "\n";
    let p = path_for(tally);
    tally::write_atomic(&p, text.as_bytes())
        .with_context(|| format!("cannot write {}", p.display()))
}

/// Reads `<tally>.scene.json`; None when absent, unreadable or of another
/// scene than `scene_hash`.
pub fn read_for(tally: &Path, scene_hash: &[u8; 32]) -> Option<BTreeMap<String, Value>> {
    let mut doc: Value =
        serde_json::from_str(&std::fs::read_to_string(path_for(tally)).ok()?).ok()?;
    if doc.get("scene_hash")?.as_str()? != hex(scene_hash) {
        return None;
    }
    serde_json::from_value(doc.get_mut("params")?.take()).ok()
}
