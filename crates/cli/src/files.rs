//! Output guards: no command overwrites what it did not make.
//!
//! Every subcommand calls [`guard_output`] for each file it is about to
//! write, before its first stage: the output must not be one of the
//! command's inputs (compared canonically, so `./a.toml` and `a.toml` are
//! one file), its directory must exist (a missing directory is an error,
//! never created far up the tree), and an existing file there is replaced
//! only when it is of the output's own format (a `.spectra` is replaced by
//! a `.spectra`, a scene TOML or a user's PLY never). The writing itself is
//! `tally::write_atomic`.

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};

use crate::scene::LoadedScene;

/// What a command writes, recognised by the first bytes of an existing file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// `stokes spectra`: magic `STOKESSP`.
    Spectra,
    /// `stokes mesh`: a PLY with the `comment stokes-mesh` contract line.
    Ply,
    /// `stokes trace`/`merge`: magic `STOKESTL`.
    Tally,
    /// A JSON object (metrics.json, `<tally>.run.json`).
    Json,
    /// A CSV whose header starts with this text.
    Csv(&'static str),
    /// PNG signature.
    Png,
    /// An SVG document (of stokes' plots): `<svg` first.
    Svg,
    /// OpenEXR magic.
    Exr,
    /// An IES LM-63 file: first line `IES:LM-63-…` (`farfield.ies`).
    Ies,
    /// A stokes EULUMDAT file: company line `stokes` (`farfield.ldt`).
    Ldt,
}

impl Kind {
    fn describe(self) -> String {
        match self {
            Kind::Spectra => "a stokes .spectra file (of `stokes spectra`)".into(),
            Kind::Ply => "a stokes PLY (of `stokes mesh`)".into(),
            Kind::Tally => "a stokes tally (of `stokes trace` or `stokes merge`)".into(),
            Kind::Json => "a JSON file".into(),
            Kind::Csv(h) => format!("a CSV with the header `{h}…`"),
            Kind::Png => "a PNG image".into(),
            Kind::Svg => "an SVG image".into(),
            Kind::Exr => "an OpenEXR image".into(),
            Kind::Ies => "an IES LM-63 file (first line `IES:LM-63-…`)".into(),
            Kind::Ldt => "a stokes EULUMDAT file (company line `stokes`)".into(),
        }
    }

    /// Whether `head` (the first bytes of a file) is of this kind.
    fn recognises(self, head: &[u8]) -> bool {
        match self {
            Kind::Spectra => head.starts_with(b"STOKESSP"),
            Kind::Ply => {
                (head.starts_with(b"ply\n") || head.starts_with(b"ply\r\n"))
                    && head.windows(19).any(|w| w == b"comment stokes-mesh")
            }
            Kind::Tally => head.starts_with(tally::TALLY_MAGIC),
            Kind::Json => head.iter().find(|b| !b.is_ascii_whitespace()) == Some(&b'{'),
            Kind::Csv(h) => head.starts_with(h.as_bytes()),
            Kind::Png => head.starts_with(b"\x89PNG\r\n\x1a\n"),
            Kind::Svg => head.starts_with(b"<svg"),
            Kind::Exr => head.starts_with(&[0x76, 0x2f, 0x31, 0x01]),
            Kind::Ies => head.starts_with(b"IES:LM-63-"),
            Kind::Ldt => head.starts_with(b"stokes\r\n"),
        }
    }
}

/// `path` made absolute and free of symlinks, also when it does not exist
/// yet (then its directory is canonicalised).
fn canonical(path: &Path) -> Option<PathBuf> {
    if let Ok(p) = path.canonicalize() {
        return Some(p);
    }
    let dir = parent_dir(path).canonicalize().ok()?;
    Some(dir.join(path.file_name()?))
}

fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Refuses to write `out` (see the module docs) unless it is safe: not an
/// input, in an existing directory, and new, empty or of its own `kind`.
pub fn guard_output(out: &Path, kind: Kind, inputs: &[PathBuf]) -> Result<()> {
    if out.file_name().is_none() {
        bail!("{}: not a file name; name the output file", out.display());
    }
    let dir = parent_dir(out);
    if !dir.is_dir() {
        bail!(
            "{}: the directory {} does not exist; create it first (mkdir -p {}) or choose another output",
            out.display(),
            dir.display(),
            dir.display()
        );
    }
    if let Some(o) = canonical(out) {
        if let Some(i) = inputs
            .iter()
            .find(|i| canonical(i).as_deref() == Some(o.as_path()))
        {
            bail!(
                "{} is also an input of this command ({}); writing it would destroy the input: choose another output",
                out.display(),
                i.display()
            );
        }
    }
    let Ok(meta) = std::fs::metadata(out) else {
        return Ok(());
    };
    if !meta.is_file() {
        bail!(
            "{} exists and is not a regular file; choose another output",
            out.display()
        );
    }
    if meta.len() == 0 {
        return Ok(());
    }
    let mut head = vec![0u8; 4096];
    let n = std::fs::File::open(out)
        .and_then(|mut f| std::io::Read::read(&mut f, &mut head))
        .map_err(|e| anyhow::anyhow!("{}: cannot read the existing file ({e})", out.display()))?;
    if !kind.recognises(&head[..n]) {
        bail!(
            "{} exists and is not {}; stokes replaces only its own outputs: delete or rename it, or choose another output",
            out.display(),
            kind.describe()
        );
    }
    Ok(())
}

/// The files a scene command reads: the scene file and every file it names
/// (any string value of the scene that resolves to an existing file).
pub fn scene_inputs(scene: &LoadedScene) -> Vec<PathBuf> {
    let mut out = vec![scene.path.clone()];
    let text = std::fs::read_to_string(&scene.path).unwrap_or_default();
    let Ok(table) = text.parse::<toml::Table>() else {
        return out;
    };
    fn walk(v: &toml::Value, scene: &LoadedScene, out: &mut Vec<PathBuf>) {
        match v {
            toml::Value::String(s) => {
                let p = scene.resolve_path(s);
                if p.is_file() {
                    out.push(p);
                }
            }
            toml::Value::Array(a) => a.iter().for_each(|v| walk(v, scene, out)),
            toml::Value::Table(t) => t.values().for_each(|v| walk(v, scene, out)),
            _ => {}
        }
    }
    table.values().for_each(|v| walk(v, scene, &mut out));
    out
}

/// [`guard_output`] for a command that reads `scene` (and `extra` inputs).
pub fn guard_scene_output(
    out: &Path,
    kind: Kind,
    scene: &LoadedScene,
    extra: &[&Path],
) -> Result<()> {
    let mut inputs = scene_inputs(scene);
    inputs.extend(extra.iter().map(|p| p.to_path_buf()));
    guard_output(out, kind, &inputs)
}

/// An output directory: used when it exists, created when only its last
/// component is missing, refused when its parent is missing too.
pub fn output_dir(dir: &Path) -> Result<()> {
    match std::fs::metadata(dir) {
        Ok(m) if m.is_dir() => return Ok(()),
        Ok(_) => bail!(
            "{} exists and is not a directory; choose another output directory",
            dir.display()
        ),
        Err(_) => {}
    }
    let parent = parent_dir(dir);
    if !parent.is_dir() {
        bail!(
            "cannot create the output directory {}: its parent {} does not exist; create it first (mkdir -p {})",
            dir.display(),
            parent.display(),
            dir.display()
        );
    }
    std::fs::create_dir(dir)
        .map_err(|e| anyhow::anyhow!("cannot create the output directory {}: {e}", dir.display()))
}

/// The outputs of `stokes analyze` in `dir`, with their kinds: every file
/// it may write, the far-field files too (written only for a tally with a
/// far-field, removed as stale otherwise).
pub fn analysis_outputs(dir: &Path) -> Vec<(PathBuf, Kind)> {
    use analyze::output::{ANALYSIS_FILES, FARFIELD_FILES};
    ANALYSIS_FILES
        .iter()
        .chain(FARFIELD_FILES.iter())
        .map(|name| {
            let kind = match *name {
                "spectra.csv" => Kind::Csv("wavelength_nm,"),
                "angular.csv" => Kind::Csv("theta_min_deg,"),
                "farfield.csv" => Kind::Csv("theta_min_deg,theta_max_deg,phi_min_deg,"),
                "color_over_angle.csv" => Kind::Csv("theta_min_deg,theta_max_deg,included,"),
                "farfield.ies" => Kind::Ies,
                "farfield.ldt" => Kind::Ldt,
                "image.exr" => Kind::Exr,
                "image.png" => Kind::Png,
                _ => Kind::Json,
            };
            (dir.join(name), kind)
        })
        .collect()
}

/// Writes to stdout like a Unix tool: errors are returned (not a panic),
/// and a closed pipe (`stokes analyze … | head -1`) ends the program
/// quietly with status 141, as a shell reports a tool killed by SIGPIPE.
pub fn print(text: &str) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    let r = out.write_all(text.as_bytes()).and_then(|()| out.flush());
    match r {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => std::process::exit(141),
        Err(e) => bail!("cannot write to stdout: {e}"),
    }
}
