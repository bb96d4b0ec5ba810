//! One entry point per file reader, shared by the fuzz targets (`fuzz/`,
//! cargo-fuzz, nightly only) and their replay under stable `cargo test`
//! (`crates/cli/tests/fuzz_replay.rs`), so the two cannot drift.
//!
//! Each entry takes the fuzzer's bytes, feeds them to the same reader the
//! stages use (plus the step each stage runs right after reading, where a
//! half-checked input would show up), and returns the reader's verdict. A
//! bad input must come back as `Err` with a message; a panic is a bug.
//!
//! Inputs with several parts separate them with a NUL byte (`\0`). Entries
//! that read files get a scratch directory `work_dir` (they write their
//! files there and remove them again).

use std::path::{Path, PathBuf};

use anyhow::{anyhow, bail, Result};
use sha2::{Digest, Sha256};
use spectra::{SpectrumSpec, ValueRules, WavelengthGrid};

use crate::scene::{load_scene, SceneArgs};

/// The names of the fuzz targets, in the order of the functions below.
pub const TARGETS: &[&str] = &[
    "scene",
    "spectrum_csv",
    "eem_csv",
    "ply",
    "spectra_file",
    "tally",
    "report_metrics",
];

/// Runs the entry named `target` on `data`.
pub fn run(target: &str, data: &[u8], work_dir: &Path) -> Result<()> {
    match target {
        "scene" => scene(data, work_dir),
        "spectrum_csv" => spectrum_csv(data, work_dir),
        "eem_csv" => eem_csv(data),
        "ply" => ply(data),
        "spectra_file" => spectra_file(data),
        "tally" => tally(data),
        "report_metrics" => report_metrics(data, work_dir),
        _ => panic!("unknown fuzz target `{target}`"),
    }
}

/// Files written into the scratch directory, removed on drop.
struct Scratch(Vec<PathBuf>);

impl Scratch {
    fn write(&mut self, path: PathBuf, bytes: &[u8]) -> Result<PathBuf> {
        std::fs::write(&path, bytes)
            .map_err(|e| anyhow!("fuzz scratch {}: {e}", path.display()))?;
        self.0.push(path.clone());
        Ok(path)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        for p in &self.0 {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// A file name a fuzz input may ask for: 1–24 characters of `[A-Za-z0-9._-]`,
/// not starting with a dot.
fn plain_file_name(name: &str) -> bool {
    (1..=24).contains(&name.len())
        && !name.starts_with('.')
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"._-".contains(&b))
}

/// The reference grid (380–780 nm, 5 nm) the single-file entries resolve onto.
fn reference_grid() -> WavelengthGrid {
    WavelengthGrid::uniform(380.0, 780.0, 5.0).expect("the reference grid is valid")
}

/// Scene TOML with overrides, as every stage reads it ([`load_scene`]).
///
/// Input: the scene text, then NUL-separated parts, each one of
/// `--set KEY=VALUE`, `--concentration F`, or `file NAME\n<contents>` (a file
/// the scene may name, written next to it). Other parts are ignored.
pub fn scene(data: &[u8], work_dir: &Path) -> Result<()> {
    let mut parts = data.split(|&b| b == 0);
    let text = parts.next().unwrap_or_default();
    let mut scratch = Scratch(Vec::new());
    let mut args = SceneArgs {
        scene: work_dir.join("scene.toml"),
        set: Vec::new(),
        concentration: None,
    };
    for part in parts {
        let part = String::from_utf8_lossy(part);
        if let Some(s) = part.strip_prefix("--set ") {
            args.set.push(s.to_string());
        } else if let Some(f) = part.strip_prefix("--concentration ") {
            // The CLI (clap) refuses what does not parse as f64.
            if let Ok(f) = f.trim().parse::<f64>() {
                args.concentration = Some(f);
            }
        } else if let Some(rest) = part.strip_prefix("file ") {
            let (name, contents) = rest.split_once('\n').unwrap_or((rest, ""));
            if plain_file_name(name) && name != "scene.toml" {
                scratch.write(work_dir.join(name), contents.as_bytes())?;
            }
        }
    }
    scratch.write(args.scene.clone(), text)?;
    load_scene(&args).map(|_| ())
}

/// The value rules and grid coverage a spectrum CSV can be read with.
const SPECTRUM_RULES: [ValueRules; 8] = [
    ValueRules::any(),
    ValueRules::non_negative(),
    ValueRules::positive(),
    ValueRules::emission(),
    ValueRules::any().zero_extend(),
    ValueRules::non_negative().zero_extend(),
    ValueRules::positive().zero_extend(),
    ValueRules::emission().zero_extend(),
];

/// A spectrum CSV as a scene names it (`k = "file.csv"`): read, checked and
/// resolved onto the reference grid. Input: one byte choosing the value
/// rules, then the file.
pub fn spectrum_csv(data: &[u8], work_dir: &Path) -> Result<()> {
    let Some((&rule, file)) = data.split_first() else {
        bail!("empty input");
    };
    let rules = SPECTRUM_RULES[rule as usize % SPECTRUM_RULES.len()];
    let mut scratch = Scratch(Vec::new());
    scratch.write(work_dir.join("spectrum.csv"), file)?;
    let values = SpectrumSpec::File("spectrum.csv".into()).resolve(
        work_dir,
        &reference_grid(),
        "fuzz.k",
        rules,
    )?;
    if values.len() != reference_grid().len() || values.iter().any(|v| !v.is_finite()) {
        bail!(
            "BUG: a spectrum CSV resolved to {} values, some not finite",
            values.len()
        );
    }
    Ok(())
}

/// An EEM CSV as `stokes spectra` reads it: parsed, then turned into
/// fluorescence on the reference grid. Input: one flag byte (bit 0:
/// `anti_stokes`; bit 1: absorption only below 500 nm, else everywhere), then
/// the file.
pub fn eem_csv(data: &[u8]) -> Result<()> {
    let Some((&flags, file)) = data.split_first() else {
        bail!("empty input");
    };
    let anti_stokes = flags & 1 == 1;
    let text = std::str::from_utf8(file).map_err(|e| anyhow!("fuzz.csv: not UTF-8 text: {e}"))?;
    let eem = medium::fluorescence::Eem::parse_csv(text, "fuzz.csv", anti_stokes)?;
    let grid = reference_grid();
    let absorption: Vec<f64> = grid
        .centers_nm()
        .iter()
        .map(|&l| {
            if flags & 2 == 0 || l < 500.0 {
                1.0
            } else {
                0.0
            }
        })
        .collect();
    eem.to_fluorescence(&grid, &absorption, anti_stokes, "fuzz")?;
    Ok(())
}

/// A scene PLY as `stokes trace` reads it: the meshes, then the cap body
/// (the declared exact shape, and the triangles in a BVH).
pub fn ply(data: &[u8]) -> Result<()> {
    let meshes = geometry::read_scene_meshes(data, "fuzz.ply")?;
    if meshes.analytic_cap.is_some() {
        meshes.cap_body()?;
    }
    geometry::Body::from_mesh(&meshes.cap)?;
    Ok(())
}

/// Bytes before the body of a `.spectra` file: magic, version, length, SHA-256.
const SPECTRA_HEADER_LEN: usize = 8 + 4 + 8 + 32;

/// A `.spectra` file as `stokes trace` reads it
/// ([`medium::optics::decode_optics`], then the transport built from it and
/// a few photons traced, see [`trace_a_few_photons`]). Input: one mode
/// byte, then the bytes. Mode 0: the bytes as they are; else the bytes are
/// a body and get a correct header (magic, version, length, checksum) so the
/// fuzzer reaches the body decoder.
pub fn spectra_file(data: &[u8]) -> Result<()> {
    let Some((&mode, rest)) = data.split_first() else {
        bail!("empty input");
    };
    let framed;
    let bytes = if mode == 0 {
        rest
    } else {
        let mut b = Vec::with_capacity(SPECTRA_HEADER_LEN + rest.len());
        b.extend_from_slice(medium::optics::MAGIC);
        b.extend_from_slice(&medium::optics::FORMAT_VERSION.to_le_bytes());
        b.extend_from_slice(&(rest.len() as u64).to_le_bytes());
        b.extend_from_slice(&Sha256::digest(rest));
        b.extend_from_slice(rest);
        framed = b;
        &framed
    };
    let mut optics = medium::optics::decode_optics(bytes)?;
    for c in &mut optics.components {
        // What `stokes trace` does with a scene's volume fraction (refused for bulk).
        let _ = c.set_volume_fraction(0.1);
    }
    trace_a_few_photons(optics)
}

/// Builds the transport from decoded optical data (which validates it
/// against its grid) in a fixed small scene and traces a few photons of both
/// modes: decoded data that pass the checks must trace without a panic.
fn trace_a_few_photons(optics: medium::OpticalData) -> Result<()> {
    use trace::setup::{DieModel, Emission, SourceModel, SourceShape, TraceScene};
    let cap = geometry::Cap::new(
        geometry::CapShape::Cylinder {
            radius_mm: 1.0,
            height_mm: 0.5,
        },
        0.0,
    )?;
    let cap = geometry::Body::analytic(cap)?;
    let tally_layout = tally::TallyLayout {
        n_bins: optics.grid.len(),
        pixels: 2,
        angle_bins: 2,
        central_zone_mm: [1.0, 1.0],
        image_half_extent_mm: cap.top_half_extent_mm(),
    };
    let scene = TraceScene {
        optics,
        source: SourceModel {
            shape: SourceShape::Square {
                width_mm: 0.5,
                depth_mm: 0.5,
            },
            emission: Emission::Lambertian,
            power_w: 1.0,
            faces: trace::setup::EmissionFaces::TOP,
        },
        cap,
        die: Some(DieModel {
            size_mm: [0.5, 0.5],
            thickness_mm: 0.0,
        }),
        reflector: None,
        tally_layout: tally_layout.clone(),
        max_events: 200,
    };
    let transport = trace::transport::Transport::new(scene)?;
    for mode in [tally::Mode::Poly, tally::Mode::Mono] {
        let mut out = tally::BatchTally::new(tally_layout.clone());
        transport.trace_batch(mode, &mut trace::rng::Rng::for_batch(1, 0), 4, &mut out);
    }
    Ok(())
}

/// A `.tally` file as `stokes analyze` reads it: decoded and checked
/// ([`tally::read_tally`]), then analysed. Input: one mode byte,
/// then the bytes. Mode 0: as they are; else the last 32 bytes are replaced
/// by the SHA-256 of the rest, so the fuzzer reaches the decoder.
pub fn tally(data: &[u8]) -> Result<()> {
    let Some((&mode, rest)) = data.split_first() else {
        bail!("empty input");
    };
    let mut bytes = rest.to_vec();
    if mode != 0 && bytes.len() >= 32 {
        let end = bytes.len() - 32;
        let digest = Sha256::digest(&bytes[..end]);
        bytes[end..].copy_from_slice(&digest);
    }
    let t = tally::read_tally(&bytes)?;
    analyze::analyze(&t, None)?;
    Ok(())
}

/// A run directory as `stokes report` reads it
/// ([`analyze::output::report::read_run`]). Input: NUL-separated parts
/// `metrics.json`, `spectra.csv`, `angular.csv`, the parameter key (default
/// `volume_fraction`), then `image.exr` (all the remaining bytes, NULs
/// included); a missing or empty part is a missing file.
pub fn report_metrics(data: &[u8], work_dir: &Path) -> Result<()> {
    let parts: Vec<&[u8]> = data.splitn(5, |&b| b == 0).collect();
    let dir = work_dir.join("run");
    std::fs::create_dir_all(&dir).map_err(|e| anyhow!("fuzz scratch {}: {e}", dir.display()))?;
    let mut scratch = Scratch(Vec::new());
    for (i, name) in [
        (0, "metrics.json"),
        (1, "spectra.csv"),
        (2, "angular.csv"),
        (4, "image.exr"),
    ] {
        match parts.get(i) {
            Some(p) if !p.is_empty() => {
                scratch.write(dir.join(name), p)?;
            }
            _ => {}
        }
    }
    let param = match parts.get(3) {
        Some(p) if !p.is_empty() => String::from_utf8_lossy(p).into_owned(),
        _ => "volume_fraction".to_string(),
    };
    analyze::output::report::read_run(&dir, &param)?;
    Ok(())
}
