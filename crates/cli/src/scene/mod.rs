//! The scene file (docs/reference.md), read in three steps so every stage
//! refuses a bad scene alike, before writing anything:
//!
//! 1. TOML → `--set` / `--concentration` ([`overrides`]) on the table;
//! 2. → [`SceneSpec`] ([`spec`]): plain data, unknown keys refused, one
//!    variant per shape carrying its own keys;
//! 3. → [`SceneModel`] ([`resolve`]): the domain values (grid, source, cap,
//!    die, every spectrum on the grid), each built by its library's
//!    constructor, which owns the rule; the CLI adds the file and the key.
//!
//! These keys are a contract with scripts outside the project: add keys,
//! never change the meaning of one.

pub mod overrides;
pub mod resolve;
pub mod spec;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::Deserialize;

pub use overrides::{apply_set, set_concentration};
pub use resolve::{check_central_zone, ComponentSpectra, KashaSpectra, SceneModel, SceneSpectra};
pub use spec::*;

/// Scene-reading options shared by every subcommand that reads a scene.
#[derive(Debug, Clone, clap::Args)]
pub struct SceneArgs {
    /// The scene file (TOML, docs/reference.md).
    pub scene: PathBuf,
    /// Override a scene key: `--set cap.height_mm=0.3` (dotted path; array
    /// elements by index, e.g. `cap.components.0.volume_fraction=0.1`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Volume fraction of the first `particles` component (0.12 = 12 %).
    #[arg(long, value_name = "F", allow_negative_numbers = true)]
    pub concentration: Option<f64>,
}

/// A scene read from disk with its overrides applied.
#[derive(Debug, Clone)]
pub struct LoadedScene {
    pub spec: SceneSpec,
    /// The spec as checked domain values.
    pub model: SceneModel,
    /// The scene file as given.
    pub path: PathBuf,
    /// Directory that relative paths in the scene are resolved against.
    pub base_dir: PathBuf,
}

impl LoadedScene {
    /// Resolves a path written in the scene file.
    pub fn resolve_path(&self, p: &str) -> PathBuf {
        let p = Path::new(p);
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.base_dir.join(p)
        }
    }
}

/// Reads a text input file (scene, CSV) through the one input reader,
/// `spectra::io::read_input_text`: a regular file of at most
/// `spectra::io::MAX_TEXT_INPUT_BYTES`, UTF-8 without NUL bytes.
pub fn read_text_input(path: &Path) -> Result<String> {
    spectra::io::read_input_text(path, spectra::io::MAX_TEXT_INPUT_BYTES)
        .map_err(|e| anyhow::anyhow!("{e}"))
}

/// Reads a binary stage file (`.spectra`, `.ply`) through the one input
/// reader: a regular file of at most `spectra::io::MAX_DATA_INPUT_BYTES`.
pub fn read_data_input(path: &Path) -> Result<Vec<u8>> {
    spectra::io::read_input_file(path, spectra::io::MAX_DATA_INPUT_BYTES)
        .map_err(|e| anyhow::anyhow!("{e}"))
}

/// A TOML error as `line L, column C: message`, quoting at most a short,
/// escaped excerpt of the line (never the file's text whole: a scene path
/// may name any file).
fn toml_error(text: &str, message: &str, span: Option<std::ops::Range<usize>>) -> String {
    let message = spectra::io::excerpt_lines(message.trim_end());
    let Some(span) = span else { return message };
    let start = span.start.min(text.len());
    let before = &text.as_bytes()[..start];
    let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
    let line_start = before
        .iter()
        .rposition(|&b| b == b'\n')
        .map_or(0, |i| i + 1);
    let col = String::from_utf8_lossy(&before[line_start..])
        .chars()
        .count()
        + 1;
    let rest = String::from_utf8_lossy(&text.as_bytes()[line_start..]);
    let src = rest.lines().next().unwrap_or("");
    format!(
        "line {line}, column {col}: {message} (the line begins `{}`)",
        spectra::io::excerpt(src)
    )
}

/// Reads a scene, applies `--set` and `--concentration`, checks the keys
/// and then the values ([`resolve`]).
pub fn load_scene(args: &SceneArgs) -> Result<LoadedScene> {
    let path = &args.scene;
    let text = read_text_input(path)
        .context("cannot read the scene file (check the path; a scene is a TOML file)")?;
    let mut value: toml::Table = toml::from_str(&text).map_err(|e| {
        anyhow::anyhow!(
            "{}: not a valid TOML scene: {}",
            path.display(),
            toml_error(&text, e.message(), e.span())
        )
    })?;
    let as_written = value.clone();
    for s in &args.set {
        apply_set(&mut value, s).with_context(|| format!("{}: --set {s}", path.display()))?;
    }
    if let Some(f) = args.concentration {
        set_concentration(&mut value, f)
            .with_context(|| format!("--concentration {f} on {}", path.display()))?;
    }
    let spec: SceneSpec = SceneSpec::deserialize(toml::Value::Table(value)).map_err(|e| {
        // The same error in the file as written carries its line: show that one.
        let located = toml::from_str::<SceneSpec>(&text)
            .err()
            .filter(|t| t.message() == e.message() && t.span().is_some());
        let shown = match (located, responsible_set(&as_written, &args.set, e.message())) {
            (Some(t), _) => toml_error(&text, t.message(), t.span()),
            (None, Some(s)) => format!("--set {s}: {}", spectra::io::excerpt_lines(e.message().trim_end())),
            (None, None) => spectra::io::excerpt_lines(e.message().trim_end()),
        };
        anyhow::anyhow!(
            "{}: {}\n(see the scene keys in the reference docs; `--set` values are included in this check)",
            path.display(),
            shown
        )
    })?;
    let base_dir = base_dir_of(path);
    let model = resolve::resolve(&spec, path, &base_dir)?;
    Ok(LoadedScene {
        spec,
        model,
        path: path.clone(),
        base_dir,
    })
}

/// The first `--set` after which the scene fails to read with `message`
/// (the overrides applied one by one to the table as written): an error of
/// an override has no line in the file, so it is named by its `--set`.
fn responsible_set<'a>(
    as_written: &toml::Table,
    sets: &'a [String],
    message: &str,
) -> Option<&'a String> {
    let mut table = as_written.clone();
    sets.iter().find(|s| {
        apply_set(&mut table, s).is_ok()
            && SceneSpec::deserialize(toml::Value::Table(table.clone()))
                .is_err_and(|e| e.message() == message)
    })
}

/// The directory that relative paths in the scene file at `path` are resolved against.
fn base_dir_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use spectra::SpectrumSpec;

    fn load(text: &str, set: &[&str], conc: Option<f64>) -> Result<LoadedScene> {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.toml");
        std::fs::write(&p, text).unwrap();
        // The EEM the reference scene names (validation checks that it exists).
        std::fs::write(dir.path().join("white-led-eem.csv"), REFERENCE_EEM).unwrap();
        load_scene(&SceneArgs {
            scene: p,
            set: set.iter().map(|s| s.to_string()).collect(),
            concentration: conc,
        })
    }

    const REFERENCE: &str = include_str!("../../../../data/scenes/white-led.toml");
    const REFERENCE_EEM: &str = include_str!("../../../../data/scenes/white-led-eem.csv");

    #[test]
    fn reference_scene_parses_with_overrides() {
        let s = load(
            REFERENCE,
            &["cap.height_mm=0.3", "run.mode=mono"],
            Some(0.04),
        )
        .unwrap();
        assert!(
            matches!(s.spec.cap.shape, CapShapeSpec::Cylinder { height_mm, .. } if height_mm == 0.3)
        );
        assert_eq!(s.model.cap.unwrap().top_half_extent_mm(), [1.25, 1.25]);
        assert_eq!(s.spec.run.mode.as_deref(), Some("mono"));
        match &s.spec.cap.components[0] {
            ComponentSpec::Particles(p) => {
                assert_eq!(p.volume_fraction, 0.04);
                assert!(matches!(p.fluorescence, Some(FluorescenceSpec::Eem(_))));
                assert!(matches!(p.k, SpectrumSpec::Gaussian(_)));
            }
            other => panic!("expected particles, got {other:?}"),
        }
        let s = load(REFERENCE, &["cap.components.0.volume_fraction=0.2"], None).unwrap();
        let ComponentSpec::Particles(p) = &s.spec.cap.components[0] else {
            panic!()
        };
        assert_eq!(p.volume_fraction, 0.2);
    }

    #[test]
    fn unknown_keys_are_refused_with_their_name() {
        let e = load(REFERENCE, &["cap.hieght_mm=0.3"], None).unwrap_err();
        assert!(format!("{e:#}").contains("hieght_mm"), "{e:#}");
        let e = load(REFERENCE, &["cap.components.0.colour=1"], None).unwrap_err();
        assert!(format!("{e:#}").contains("colour"), "{e:#}");
        let e = load(REFERENCE, &["cap.components.3.volume_fraction=0.1"], None).unwrap_err();
        assert!(format!("{e:#}").contains("out of range"), "{e:#}");
        assert!(load(REFERENCE, &[], Some(1.5)).is_err());
    }

    #[test]
    fn both_reference_scenes_validate_and_kasha_parses() {
        for name in ["white-led.toml", "white-led-kasha.toml"] {
            let scene =
                PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/scenes")).join(name);
            let s = load_scene(&SceneArgs {
                scene,
                set: vec![],
                concentration: None,
            })
            .unwrap();
            let ComponentSpec::Particles(p) = &s.spec.cap.components[0] else {
                panic!("{name}")
            };
            let want_kasha = name.contains("kasha");
            assert_eq!(
                matches!(p.fluorescence, Some(FluorescenceSpec::Kasha(_))),
                want_kasha,
                "{name}"
            );
        }
    }

    #[test]
    fn validation_names_the_file_the_key_and_the_value() {
        let e = format!(
            "{:#}",
            load(REFERENCE, &["cap.height_mm=-0.25"], None).unwrap_err()
        );
        // The rule and its words are the library's (`geometry::Cap::new`).
        assert!(
            e.contains("s.toml: invalid shape: cap.height_mm must be a positive finite length in mm, got -0.25"),
            "{e}"
        );
        let e = format!(
            "{:#}",
            load(REFERENCE, &["source.power_w=nan", "tally.pixels=0"], None).unwrap_err()
        );
        assert!(
            e.contains("2 problems")
                && e.contains("source.power_w = NaN")
                && e.contains("tally.pixels = 0"),
            "{e}"
        );
        let e = format!(
            "{:#}",
            load(REFERENCE, &["run.mode=fast"], None).unwrap_err()
        );
        assert!(e.contains("run.mode = \"fast\""), "{e}");
        let e = format!(
            "{:#}",
            load(
                REFERENCE,
                &["cap.components.0.fluorescence.eem=nope.csv"],
                None
            )
            .unwrap_err()
        );
        assert!(
            e.contains("cap.components[0].fluorescence.eem") && e.contains("nope.csv"),
            "{e}"
        );
        // Values that are merely unusual stay accepted.
        load(
            REFERENCE,
            &[
                "cap.gap_mm=0",
                "cap.components.0.volume_fraction=0",
                "tally.pixels=1",
            ],
            None,
        )
        .unwrap();
    }

    #[test]
    fn fluorescence_forms_name_the_bad_key() {
        let e = load(
            REFERENCE,
            &["cap.components.0.fluorescence={ eem = \"white-led-eem.csv\", qy = 1 }"],
            None,
        );
        let e = format!("{:#}", e.unwrap_err());
        assert!(e.contains("unknown field `qy`"), "{e}");
        let e = load(
            REFERENCE,
            &["cap.components.0.fluorescence={ emission = 1.0 }"],
            None,
        );
        let e = format!("{:#}", e.unwrap_err());
        assert!(e.contains("missing field `quantum_yield`"), "{e}");
        let e = load(
            REFERENCE,
            &["cap.components.0.fluorescence={ yield = 1.0 }"],
            None,
        );
        let e = format!("{:#}", e.unwrap_err());
        assert!(e.contains("neither `eem` nor `emission`"), "{e}");
        let ok = load(
            REFERENCE,
            &["cap.components.0.fluorescence={ emission = { blackbody_k = 3000 }, quantum_yield = 0.9, anti_stokes = true }"],
            None,
        )
        .unwrap();
        let ComponentSpec::Particles(p) = &ok.spec.cap.components[0] else {
            panic!()
        };
        assert!(matches!(&p.fluorescence, Some(FluorescenceSpec::Kasha(k)) if k.anti_stokes));
    }
}
