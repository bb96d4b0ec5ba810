//! Building a [`TraceScene`] from the three inputs of `stokes trace`: the
//! scene (after overrides), the `.spectra` file and the `.ply` file (or the
//! analytic shapes), plus the scene hash that ties a tally to them.
//!
//! The `.spectra` file is computed once per sweep; the scene's volume
//! fractions are applied here, so one `.spectra` serves every concentration.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use geometry::{Body, Cap, CapShape};
use medium::{Extinction, OpticalData};
use trace::scene_hash::{scene_hash, GeometrySource};
use trace::setup::{DieModel, Emission, SourceModel, SourceShape, TraceScene};
use trace::tally::TallyLayout;

use crate::scene::{CapShapeSpec, ComponentSpec, EmissionSpec, LoadedScene, SceneSpec, SourceShapeSpec};

/// Which cap body to trace in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum GeometryChoice {
    /// The `.ply` file: the exact cylinder, dome or box it declares (its
    /// `comment analytic_cap` line, which the reader checks against the
    /// triangles), else its triangles — a user mesh.
    Auto,
    /// The closed triangle mesh of the `.ply` file, always.
    Mesh,
    /// The exact analytic cylinder, dome or box of the scene (no `.ply` needed).
    Analytic,
}

/// Last-resort path limit: a path with more events ends in `truncated`.
pub const MAX_EVENTS: u64 = 1_000_000;

/// Everything `trace` needs besides the run parameters.
pub struct PreparedScene {
    pub scene: TraceScene,
    pub scene_hash: [u8; 32],
    /// Volume fraction of the first `particles` component, if any.
    pub volume_fraction: Option<f64>,
}

/// Where the inputs of a trace live.
pub struct TraceInputs<'a> {
    pub loaded: &'a LoadedScene,
    pub spectra_path: &'a Path,
    pub mesh_path: &'a Path,
    pub geometry: GeometryChoice,
}

/// The resolved scene as canonical JSON for the scene hash: object keys
/// sorted at every level (whatever serde_json's map order), no whitespace,
/// and the `run` table left out (photons may grow; seed and mode are
/// checked on their own).
pub fn canonical_scene_json(spec: &SceneSpec) -> Vec<u8> {
    let mut v = serde_json::to_value(spec).expect("a SceneSpec serialises to JSON");
    if let Some(obj) = v.as_object_mut() {
        obj.remove("run");
    }
    let mut out = String::new();
    write_canonical(&v, &mut out);
    out.into_bytes()
}

fn write_canonical(v: &serde_json::Value, out: &mut String) {
    use serde_json::Value;
    match v {
        Value::Object(map) => {
            let mut keys: Vec<&String> = map.keys().collect();
            keys.sort();
            out.push('{');
            for (i, k) in keys.into_iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                out.push_str(&Value::String(k.clone()).to_string());
                out.push(':');
                write_canonical(&map[k], out);
            }
            out.push('}');
        }
        Value::Array(items) => {
            out.push('[');
            for (i, x) in items.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                write_canonical(x, out);
            }
            out.push(']');
        }
        scalar => out.push_str(&scalar.to_string()),
    }
}

fn read(path: &Path, what: &str, fix: &str) -> Result<Vec<u8>> {
    std::fs::read(path).with_context(|| format!("cannot read the {what} {}: {fix}", path.display()))
}

/// Reads the inputs, checks them against each other, and builds the scene.
pub fn prepare(inputs: &TraceInputs<'_>) -> Result<PreparedScene> {
    let spec = &inputs.loaded.spec;
    let spectra_bytes = read(
        inputs.spectra_path,
        ".spectra file",
        "write it with `stokes spectra SCENE -o FILE.spectra`, or pass --spectra",
    )?;
    let mut optics = decode_spectra(&spectra_bytes, inputs.spectra_path)?;
    check_grid(spec, &optics, inputs.spectra_path)?;
    let volume_fraction = apply_volume_fractions(spec, &mut optics, inputs.spectra_path)?;
    clamp_rounding_of_quantum_yields(&mut optics);

    let (cap, hash) = match inputs.geometry {
        GeometryChoice::Mesh | GeometryChoice::Auto => {
            let ply = read(
                inputs.mesh_path,
                ".ply mesh",
                "write it with `stokes mesh SCENE -o FILE.ply`, pass --mesh, or use --geometry analytic",
            )?;
            let (body, exact) = mesh_body(&ply, inputs.mesh_path, inputs.geometry == GeometryChoice::Auto)?;
            let source = if exact { GeometrySource::MeshExact(&ply) } else { GeometrySource::Mesh(&ply) };
            (body, scene_hash(&canonical_scene_json(spec), &spectra_bytes, source))
        }
        GeometryChoice::Analytic => {
            let body = analytic_body(spec, &inputs.loaded.path)?;
            (body, scene_hash(&canonical_scene_json(spec), &spectra_bytes, GeometrySource::Analytic))
        }
    };

    let source = source_model(spec, &inputs.loaded.path)?;
    let die = spec.die.as_ref().map(|d| DieModel { size_mm: d.size_mm });
    let t = &spec.tally;
    if t.pixels == 0 || t.angle_bins == 0 {
        bail!("{}: tally.pixels and tally.angle_bins must be ≥ 1", inputs.loaded.path.display());
    }
    let tally_layout = TallyLayout {
        n_bins: optics.grid.len(),
        pixels: t.pixels as usize,
        angle_bins: t.angle_bins as usize,
        central_zone_mm: t.central_zone_mm,
        image_half_extent_mm: cap.top_half_extent_mm(),
    };
    let scene = TraceScene { optics, source, cap, die, tally_layout, max_events: MAX_EVENTS };
    Ok(PreparedScene { scene, scene_hash: hash, volume_fraction })
}

/// Decodes a `.spectra` file with the medium crate's decoder.
fn decode_spectra(bytes: &[u8], path: &Path) -> Result<OpticalData> {
    medium::optics::decode_optics(bytes).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

/// Quantum yields computed as 1 can come out of the EEM integration as
/// 1 + 1e-11; the transport accepts QY ∈ [0, 1] only. Values within 1e-9 of
/// 1 are set to 1 (anything further above 1 is left for the transport to
/// refuse).
fn clamp_rounding_of_quantum_yields(optics: &mut OpticalData) {
    for c in &mut optics.components {
        if let Some(f) = &mut c.fluorescence {
            for qy in &mut f.quantum_yield {
                if *qy > 1.0 && *qy <= 1.0 + 1e-9 {
                    *qy = 1.0;
                }
            }
        }
    }
}

/// Reads the cap out of a `.ply` scene mesh (warnings go to stderr).
/// The cap body of a `.ply` file and whether it is the exact shape the file
/// declares (`prefer_exact`) rather than its triangles.
fn mesh_body(bytes: &[u8], path: &Path, prefer_exact: bool) -> Result<(Body, bool)> {
    let name = path.display().to_string();
    let meshes = geometry::read_scene_meshes(bytes, &name).map_err(|e| anyhow::anyhow!("{e}"))?;
    for w in &meshes.warnings {
        eprintln!("warning: {name}: {w}");
    }
    let exact = prefer_exact && meshes.analytic_cap.is_some();
    let body = if exact { meshes.cap_body() } else { Body::from_mesh(&meshes.cap) };
    Ok((body.map_err(|e| anyhow::anyhow!("{name}: the cap mesh: {e}"))?, exact))
}

/// The scene's grid must be the grid of the `.spectra` file.
fn check_grid(spec: &SceneSpec, optics: &OpticalData, spectra_path: &Path) -> Result<()> {
    let g = &spec.grid;
    let want = spectra::WavelengthGrid::uniform(g.min_nm, g.max_nm, g.step_nm)
        .map_err(|e| anyhow::anyhow!("scene [grid]: {e}"))?;
    let same = want.len() == optics.grid.len()
        && want.centers_nm().iter().zip(optics.grid.centers_nm()).all(|(a, b)| (a - b).abs() <= 1e-9 * a.abs());
    if !same {
        bail!(
            "{}: its grid ({} bins, {}–{} nm) is not the scene's [grid] ({} bins, {}–{} nm): \
             re-run `stokes spectra` for this scene",
            spectra_path.display(),
            optics.grid.len(),
            optics.grid.min_nm(),
            optics.grid.max_nm(),
            want.len(),
            want.min_nm(),
            want.max_nm()
        );
    }
    Ok(())
}

/// Sets each particle component of the optics to the scene's volume fraction
/// (after `--concentration` / `--set`); returns that of the first one.
fn apply_volume_fractions(spec: &SceneSpec, optics: &mut OpticalData, spectra_path: &Path) -> Result<Option<f64>> {
    let comps = &spec.cap.components;
    if comps.len() != optics.components.len() {
        bail!(
            "{}: it holds {} cap components but the scene has {}: re-run `stokes spectra` for this scene",
            spectra_path.display(),
            optics.components.len(),
            comps.len()
        );
    }
    let mut first = None;
    for (i, (c, o)) in comps.iter().zip(optics.components.iter_mut()).enumerate() {
        match (c, &o.extinction) {
            (ComponentSpec::Particles(p), Extinction::Particles { .. }) => {
                o.set_volume_fraction(p.volume_fraction).map_err(|e| {
                    anyhow::anyhow!("cap.components.{i}.volume_fraction (with {}): {e}", spectra_path.display())
                })?;
                first.get_or_insert(p.volume_fraction);
            }
            (ComponentSpec::Bulk(_), Extinction::Bulk { .. }) => {}
            _ => bail!(
                "{}: component {i} is `{}` there but of another kind in the scene: re-run `stokes spectra`",
                spectra_path.display(),
                o.label
            ),
        }
    }
    Ok(first)
}

fn need<T: Copy>(v: Option<T>, scene: &Path, key: &str, what: &str) -> Result<T> {
    v.ok_or_else(|| anyhow::anyhow!("{}: `{key}` is required {what}", scene.display()))
}

/// The analytic cap of the scene.
pub fn analytic_body(spec: &SceneSpec, scene: &Path) -> Result<Body> {
    let c = &spec.cap;
    let shape = match c.shape {
        CapShapeSpec::Cylinder => CapShape::Cylinder {
            radius_mm: need(c.radius_mm, scene, "cap.radius_mm", "for a cylinder")?,
            height_mm: need(c.height_mm, scene, "cap.height_mm", "for a cylinder")?,
        },
        CapShapeSpec::Dome => CapShape::Dome {
            radius_mm: need(c.radius_mm, scene, "cap.radius_mm", "for a dome")?,
            height_mm: need(c.height_mm, scene, "cap.height_mm", "for a dome")?,
        },
        CapShapeSpec::Box => CapShape::Box { size_mm: need(c.size_mm, scene, "cap.size_mm", "for a box")? },
        CapShapeSpec::Mesh => {
            bail!("{}: cap.shape = \"mesh\" has no analytic form: use --geometry mesh", scene.display())
        }
    };
    Body::analytic(Cap { shape, gap_mm: c.gap_mm }).map_err(|e| anyhow::anyhow!("{}: {e}", scene.display()))
}

/// The primary source of the scene.
pub fn source_model(spec: &SceneSpec, scene: &Path) -> Result<SourceModel> {
    let s = &spec.source;
    let shape = match s.shape {
        SourceShapeSpec::Square => {
            let [w, d] = need(s.size_mm, scene, "source.size_mm", "for a square source")?;
            SourceShape::Square { width_mm: w, depth_mm: d }
        }
        SourceShapeSpec::Disk => {
            SourceShape::Disk { radius_mm: need(s.radius_mm, scene, "source.radius_mm", "for a disk source")? }
        }
        SourceShapeSpec::Point => SourceShape::Point,
    };
    let emission = match s.emission {
        EmissionSpec::Lambertian => Emission::Lambertian,
        EmissionSpec::Collimated => Emission::Collimated,
    };
    if !(s.power_w.is_finite() && s.power_w > 0.0) {
        bail!("{}: source.power_w must be a positive number of watts, got {}", scene.display(), s.power_w);
    }
    Ok(SourceModel { shape, emission, power_w: s.power_w })
}

/// `path` with its extension replaced.
pub fn with_extension(path: &Path, ext: &str) -> PathBuf {
    path.with_extension(ext)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{load_scene, SceneArgs};

    fn json(set: &[&str], conc: Option<f64>) -> String {
        let scene = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/scenes/white-led.toml"));
        let args = SceneArgs { scene, set: set.iter().map(|s| s.to_string()).collect(), concentration: conc };
        String::from_utf8(canonical_scene_json(&load_scene(&args).unwrap().spec)).unwrap()
    }

    #[test]
    fn canonical_scene_leaves_out_run_and_sees_every_override() {
        let base = json(&[], None);
        assert!(!base.contains("\"run\"") && !base.contains(' '), "{base}");
        // Keys sorted at the top level: cap < die < grid < name < source < tally.
        let pos = |k: &str| base.find(&format!("\"{k}\":")).unwrap();
        assert!(pos("cap") < pos("die") && pos("die") < pos("grid") && pos("source") < pos("tally"));
        assert_eq!(base, json(&["run.photons=5", "run.seed=9", "run.mode=mono"], None));
        assert_ne!(base, json(&["cap.height_mm=0.3"], None));
        assert_ne!(base, json(&[], Some(0.04)));
    }
}
