//! `docs/reference.md` against the program it documents:
//! - every scene table's keys as the real scene loader accepts them (an
//!   unknown key fed through `--set` makes the loader list the expected ones),
//!   and the allowed values of the enumerated keys, against the tables of the
//!   reference — both ways;
//! - every `metrics.json` key, and the columns of `spectra.csv` and
//!   `angular.csv`, of a small run against the reference — both ways;
//! - every subcommand has a section, and its options are the ones the
//!   section mentions — both ways;
//! - the new user-facing files (the reference, the example scenes) point to
//!   no file outside the repository.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

mod common;

use common::{stokes, TINY};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn reference() -> String {
    std::fs::read_to_string(root().join("docs/reference.md")).expect("docs/reference.md")
}

/// The lines of the section under the heading line `heading` (exact), up to
/// the next heading of the same or a higher level.
fn section<'a>(doc: &'a str, heading: &str) -> Vec<&'a str> {
    let level = heading.chars().take_while(|&c| c == '#').count();
    let mut lines = doc.lines();
    assert!(
        lines.by_ref().any(|l| l.trim_end() == heading),
        "docs/reference.md has no heading `{heading}`"
    );
    lines
        .take_while(|l| {
            let h = l.chars().take_while(|&c| c == '#').count();
            !(h > 0 && h <= level && l[h..].starts_with(' '))
        })
        .collect()
}

/// Splits a markdown table row into its cells.
fn cells(row: &str) -> Vec<&str> {
    let r = row.trim();
    r.trim_start_matches('|')
        .trim_end_matches('|')
        .split('|')
        .map(str::trim)
        .collect()
}

/// The `code` spans of a text.
fn code_spans(s: &str) -> Vec<String> {
    s.split('`')
        .enumerate()
        .filter(|(i, _)| i % 2 == 1)
        .map(|(_, t)| t.to_string())
        .collect()
}

/// Rows of the tables in `lines` whose header's first cell is `first`, as
/// (first-cell code spans, all cells).
fn table_rows<'a>(lines: &[&'a str], first: &str) -> Vec<(Vec<String>, Vec<&'a str>)> {
    let mut out = Vec::new();
    let mut in_table = false;
    for l in lines {
        if !l.trim_start().starts_with('|') {
            in_table = false;
            continue;
        }
        let c = cells(l);
        if c[0] == first {
            in_table = true;
            continue;
        }
        if !in_table || c[0].starts_with("---") {
            continue;
        }
        out.push((code_spans(c[0]), c));
    }
    out
}

/// The keys documented in the table under `heading`.
fn documented_keys(doc: &str, heading: &str) -> BTreeSet<String> {
    let rows = table_rows(&section(doc, heading), "key");
    assert!(!rows.is_empty(), "no key table under `{heading}`");
    rows.into_iter().flat_map(|(k, _)| k).collect()
}

/// The quoted values in the "allowed" cell of `key`'s row under `heading`.
fn documented_values(doc: &str, heading: &str, key: &str) -> BTreeSet<String> {
    let rows = table_rows(&section(doc, heading), "key");
    let (_, c) = rows
        .into_iter()
        .find(|(k, _)| k.iter().any(|k| k == key))
        .unwrap_or_else(|| panic!("`{key}` is not in the table under `{heading}`"));
    code_spans(c[4])
        .into_iter()
        .filter_map(|s| {
            s.strip_prefix('"')
                .and_then(|s| s.strip_suffix('"'))
                .map(str::to_string)
        })
        .collect()
}

/// A scene with a particles component (0) and a bulk component (1), on which
/// the probes are set.
const BASE: &str = r#"
name = "probe"
[grid]
min_nm = 380
max_nm = 780
step_nm = 10
[source]
shape = "square"
size_mm = [1.0, 1.0]
emission = "lambertian"
spectrum = 1.0
power_w = 1.0
[cap]
shape = "cylinder"
radius_mm = 1.0
height_mm = 0.2
index = 1.5
[[cap.components]]
kind = "particles"
diameter_um = 10.0
index = 2.0
volume_fraction = 0.1
[[cap.components]]
kind = "bulk"
scattering_per_mm = 1.0
"#;

/// The scene loader's message for the base scene with `--set assignment`.
fn refusal(dir: &Path, assignment: &str) -> String {
    let scene = dir.join("base.toml");
    std::fs::write(&scene, BASE).unwrap();
    let o = stokes([
        "mesh".as_ref(),
        scene.as_os_str(),
        "-o".as_ref(),
        dir.join("probe.ply").as_os_str(),
        "--set".as_ref(),
        assignment.as_ref(),
    ]);
    assert_eq!(o.status.code(), Some(2), "--set {assignment} was accepted");
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// What the loader says it expects instead of the probe: the `code` (or, for
/// the values checked after parsing, "quoted") tokens after "expected" on the
/// line that names the probe.
fn expected_after_probe(msg: &str) -> BTreeSet<String> {
    let line = msg
        .lines()
        .find(|l| l.contains("__probe"))
        .unwrap_or_else(|| panic!("the refusal does not name the probe:\n{msg}"));
    let rest = &line[line
        .find("expected")
        .unwrap_or_else(|| panic!("no `expected` list:\n{msg}"))..];
    let backticked: BTreeSet<String> = code_spans(rest).into_iter().collect();
    if !backticked.is_empty() {
        return backticked;
    }
    rest.split('"')
        .enumerate()
        .filter(|(i, _)| i % 2 == 1)
        .map(|(_, t)| t.to_string())
        .collect()
}

#[test]
fn every_scene_key_the_parser_accepts_is_documented_and_no_other() {
    let doc = reference();
    let dir = tempfile::tempdir().unwrap();
    // (reference heading, --set probe that makes the loader list that table's keys)
    let tables: [(&str, &str); 18] = [
        ("### Top level", "__probe=1"),
        ("### `[grid]`", "grid.__probe=1"),
        ("### `[source]`", "source.__probe=1"),
        ("### `[die]`", "die.__probe=1"),
        ("### `[substrate]`", "substrate.__probe=1"),
        ("### `[reflector]`", "reflector.__probe=1"),
        ("### `[cap]`", "cap.__probe=1"),
        (
            "### `[[cap.components]]` kind = \"particles\"",
            "cap.components.0.__probe=1",
        ),
        (
            "### `[[cap.components]]` kind = \"bulk\"",
            "cap.components.1.__probe=1",
        ),
        (
            "### size = { lognormal = … }",
            "cap.components.0.size={ lognormal = { median_um = 10, sigma = 0.3, __probe = 1 } }",
        ),
        (
            "### fluorescence = { eem = … }",
            "cap.components.0.fluorescence={ eem = \"x.csv\", __probe = 1 }",
        ),
        (
            "### fluorescence = { emission = … }",
            "cap.components.0.fluorescence={ emission = 1.0, quantum_yield = 1.0, __probe = 1 }",
        ),
        ("### `[tally]`", "tally.__probe=1"),
        ("### `[run]`", "run.__probe=1"),
        ("### `[operating]`", "operating.__probe=1"),
        (
            "### size = { d_values = … }",
            "cap.components.0.size={ d_values = { d10_um = 1, d50_um = 2, d90_um = 3, __probe = 1 } }",
        ),
        (
            "### quenching = { … }",
            "cap.components.0.fluorescence={ emission = 1.0, quantum_yield = 1.0, quenching = { activation_ev = 0.3, rate = 1, __probe = 1 } }",
        ),
        (
            "### Spectrum: `{ gaussian = … }`",
            "source.spectrum={ gaussian = { peak_nm = 450, fwhm_nm = 20, __probe = 1 } }",
        ),
    ];
    let mut problems = Vec::new();
    for (heading, probe) in tables {
        let mut accepted = expected_after_probe(&refusal(dir.path(), probe));
        if heading.contains("[[cap.components]]") {
            // The tag that chose the table (its values are checked below).
            accepted.insert("kind".into());
        }
        let documented = documented_keys(&doc, heading);
        for k in accepted.difference(&documented) {
            problems.push(format!(
                "`{heading}`: the parser accepts `{k}`, the reference does not document it"
            ));
        }
        for k in documented.difference(&accepted) {
            problems.push(format!(
                "`{heading}`: the reference documents `{k}`, the parser refuses it"
            ));
        }
    }
    // Enumerated values: (heading, key, probe).
    let values = [
        ("### `[source]`", "shape", "source.shape=__probe"),
        ("### `[source]`", "emission", "source.emission=__probe"),
        ("### `[cap]`", "shape", "cap.shape=__probe"),
        (
            "### `[[cap.components]]` kind = \"particles\"",
            "kind",
            "cap.components.0.kind=__probe",
        ),
        (
            "### `[[cap.components]]` kind = \"bulk\"",
            "kind",
            "cap.components.1.kind=__probe",
        ),
        (
            "### `[[cap.components]]` kind = \"particles\"",
            "dependent_scattering",
            "cap.components.0.dependent_scattering=__probe",
        ),
        (
            "### `[[cap.components]]` kind = \"particles\"",
            "phase",
            "cap.components.0.phase=__probe",
        ),
        ("### `[run]`", "mode", "run.mode=__probe"),
        ("### `[reflector]`", "finish", "reflector.finish=__probe"),
    ];
    for (heading, key, probe) in values {
        let accepted = expected_after_probe(&refusal(dir.path(), probe));
        let documented = documented_values(&doc, heading, key);
        if accepted != documented {
            problems.push(format!(
                "`{heading}` `{key}`: the parser accepts {accepted:?}, the reference lists {documented:?}"
            ));
        }
    }
    // The forms of `size`: each variant the parser knows appears as `{ NAME = … }`.
    let sizes = expected_after_probe(&refusal(
        dir.path(),
        "cap.components.0.size={ __probe = 1 }",
    ));
    let heading = "### `[[cap.components]]` kind = \"particles\"";
    let rows = table_rows(&section(&doc, heading), "key");
    let allowed = rows
        .iter()
        .find(|(k, _)| k.iter().any(|k| k == "size"))
        .map(|(_, c)| c[4].to_string())
        .unwrap_or_default();
    let documented: BTreeSet<String> = code_spans(&allowed)
        .iter()
        .filter_map(|s| s.strip_prefix("{ ")?.split(' ').next().map(str::to_string))
        .collect();
    if sizes != documented {
        problems.push(format!(
            "`size`: the parser knows the forms {sizes:?}, the reference lists {documented:?}"
        ));
    }
    assert!(
        problems.is_empty(),
        "docs/reference.md is out of date:\n  {}",
        problems.join("\n  ")
    );
}

/// Dotted paths of every leaf of a JSON object (`buckets` keys keep their dots).
fn leaf_keys(v: &serde_json::Value, prefix: &str, out: &mut BTreeSet<String>) {
    match v.as_object() {
        Some(map) => {
            for (k, child) in map {
                let path = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                leaf_keys(child, &path, out);
            }
        }
        None => {
            out.insert(prefix.to_string());
        }
    }
}

fn csv_header(path: &Path) -> BTreeSet<String> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines()
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect()
}

fn set_diff(what: &str, have: &BTreeSet<String>, documented: &BTreeSet<String>) -> Vec<String> {
    let mut p = Vec::new();
    for k in have.difference(documented) {
        p.push(format!("{what}: `{k}` is written but not documented"));
    }
    for k in documented.difference(have) {
        p.push(format!("{what}: `{k}` is documented but not written"));
    }
    p
}

#[test]
fn every_metrics_key_and_csv_column_is_documented_and_no_other() {
    let doc = reference();
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("tiny.toml");
    std::fs::write(&scene, TINY).unwrap();
    let out = dir.path().join("run");
    let o = stokes([
        "run".as_ref(),
        scene.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
        "--photons".as_ref(),
        "4000".as_ref(),
        "--threads".as_ref(),
        "1".as_ref(),
        // With a far-field, so the keys that only a far-field gives are written too.
        "--set".as_ref(),
        "farfield.theta_step_deg=5".as_ref(),
        "--set".as_ref(),
        "farfield.phi_bins=24".as_ref(),
        // With spot blocks, so the spot and angular standard errors are too.
        "--spot-blocks".as_ref(),
        "4".as_ref(),
        "-q".as_ref(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    let mut written = BTreeSet::new();
    leaf_keys(&m, "", &mut written);
    // `scene_params` is a flat map of the scene's own keys (documented with
    // the scene file), documented as one row.
    let written: BTreeSet<String> = written
        .into_iter()
        .map(|k| {
            if k.starts_with("scene_params.") {
                "scene_params".to_string()
            } else {
                k
            }
        })
        .collect();
    let metrics_section = section(&doc, "## metrics.json");
    let documented: BTreeSet<String> = table_rows(&metrics_section, "key")
        .into_iter()
        .flat_map(|(k, _)| k)
        .collect();
    let mut problems = set_diff("metrics.json", &written, &documented);
    for (file, heading) in [
        ("spectra.csv", "### spectra.csv"),
        ("angular.csv", "### angular.csv"),
    ] {
        let documented: BTreeSet<String> = table_rows(&section(&doc, heading), "column")
            .into_iter()
            .flat_map(|(k, _)| k)
            .collect();
        problems.extend(set_diff(file, &csv_header(&out.join(file)), &documented));
    }
    assert!(
        problems.is_empty(),
        "docs/reference.md is out of date:\n  {}",
        problems.join("\n  ")
    );
}

/// Long options (`--name`) in a text.
fn long_options(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let b = text.as_bytes();
    let mut i = 0;
    while i + 2 < b.len() {
        let starts = b[i] == b'-'
            && b[i + 1] == b'-'
            && (i == 0 || !(b[i - 1] as char).is_alphanumeric() && b[i - 1] != b'-');
        if starts && b[i + 2].is_ascii_lowercase() {
            let mut j = i + 2;
            while j < b.len() && (b[j].is_ascii_alphanumeric() || b[j] == b'-') {
                j += 1;
            }
            out.insert(text[i..j].trim_end_matches('-').to_string());
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

#[test]
fn every_subcommand_and_option_is_documented_and_no_other() {
    let doc = reference();
    let help = String::from_utf8(stokes(["--help"]).stdout).unwrap();
    let commands: Vec<String> = help
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .filter(|c| c != "help")
        .collect();
    assert!(commands.len() >= 10, "{help}");
    let mut problems = Vec::new();
    for c in &commands {
        let o = stokes([c.as_str(), "--help"]);
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        // Options as defined (lines that start with the option), not as mentioned in prose.
        let defined: BTreeSet<String> = text
            .lines()
            .filter(|l| l.trim_start().starts_with('-'))
            .flat_map(|l| {
                let l = l.trim_start();
                let head = l.split("  ").next().unwrap_or(l);
                long_options(head)
            })
            .filter(|o| o != "--help" && o != "--version")
            .collect();
        let heading = format!("### stokes {c}");
        if !doc.lines().any(|l| l.trim_end() == heading) {
            problems.push(format!("no section `{heading}`"));
            continue;
        }
        let body = section(&doc, &heading).join("\n");
        let mut mentioned = long_options(&body);
        // `-o DIR` in the reference stands for `--output DIR` (`-o, --output` in the help).
        for l in text.lines().map(str::trim_start) {
            if let (Some(short), Some(long)) =
                (l.get(..2), l.get(2..).and_then(|r| r.strip_prefix(", ")))
            {
                if short.starts_with('-') && short != "--" && body.contains(&format!("{short} ")) {
                    if let Some(long) = long_options(long.split(' ').next().unwrap_or(""))
                        .into_iter()
                        .next()
                    {
                        mentioned.insert(long);
                    }
                }
            }
        }
        for o in defined.difference(&mentioned) {
            problems.push(format!(
                "`stokes {c}` has {o}, its section does not mention it"
            ));
        }
        for o in mentioned.difference(&defined) {
            problems.push(format!(
                "`stokes {c}`'s section mentions {o}, the command has no such option"
            ));
        }
    }
    assert!(
        problems.is_empty(),
        "docs/reference.md is out of date:\n  {}",
        problems.join("\n  ")
    );
}

/// Whether a line points outside the repository (the project's
/// specification and notes are not part of it, so a user of the clone cannot
/// follow them): the word `SPEC` (not `SPECTRUM`), `FIELD-NOTES`,
/// `STYLE.md`, `../shared`, `/work/shared`.
fn points_outside(line: &str) -> bool {
    let word_spec = line.match_indices("SPEC").any(|(i, _)| {
        let before = line[..i].chars().next_back();
        let after = line[i + 4..].chars().next();
        !before.is_some_and(|c| c.is_alphanumeric() || c == '_')
            && !after.is_some_and(|c| c.is_alphanumeric() || c == '_')
    });
    word_spec
        || ["FIELD-NOTES", "STYLE.md", "../shared", "/work/shared"]
            .iter()
            .any(|o| line.contains(o))
}

fn outside_references(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines()
        .enumerate()
        .filter(|(_, l)| points_outside(l))
        .map(|(i, l)| format!("{}:{}: {}", path.display(), i + 1, l.trim()))
        .collect()
}

fn files_under(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            files_under(&p, out);
        } else if p
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| ["md", "toml", "rs", "py", "csv", "ply", "sh", "mk"].contains(&e))
        {
            out.push(p);
        }
    }
}

#[test]
fn the_reference_and_the_examples_point_to_nothing_outside_the_repository() {
    let r = root();
    let mut files = vec![r.join("docs/reference.md")];
    files_under(&r.join("data/scenes/examples"), &mut files);
    let found: Vec<String> = files.iter().flat_map(|f| outside_references(f)).collect();
    assert!(found.is_empty(), "{}", found.join("\n"));
    // The check itself: it sees what it must and not what it must not.
    assert!(
        points_outside("(see SPEC §5 for the scene keys)") && points_outside("../shared/SPEC.md")
    );
    assert!(!points_outside("stokes color SPECTRUM.csv"));
}

/// The whole repository (code, docs, tests, data, pipelines): nothing cites
/// a document a user of a clone does not have.
#[test]
fn nothing_in_the_repository_points_outside_it() {
    let r = root();
    let mut files = vec![
        r.join("README.md"),
        r.join("ARCHITECTURE.md"),
        r.join("Makefile"),
    ];
    for d in ["crates", "docs", "data", "tests", "pipelines"] {
        files_under(&r.join(d), &mut files);
    }
    let this = Path::new(file!()).file_name().unwrap().to_owned();
    let found: Vec<String> = files
        .iter()
        .filter(|f| f.file_name() != Some(&this))
        .flat_map(|f| outside_references(f))
        .collect();
    assert!(
        found.is_empty(),
        "{} lines:\n{}",
        found.len(),
        found.join("\n")
    );
}
