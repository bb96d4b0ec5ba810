//! Building a [`TraceScene`] from the three inputs of `stokes trace`: the
//! scene (after overrides), the `.spectra` file and the `.ply` file (or the
//! analytic shapes), plus the scene hash that ties a tally to them.
//!
//! The `.spectra` file is computed once per sweep; the scene's volume
//! fractions are applied here, so one `.spectra` serves every concentration.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use geometry::{Body, CapShape};
use medium::{Extinction, OpticalData};
use tally::TallyLayout;
use trace::scene_hash::{scene_hash, GeometrySource};
use trace::setup::{DieModel, ReflectorModel, TraceScene};

use crate::scene::{check_central_zone, CapShapeSpec, ComponentSpec, LoadedScene, SceneSpec};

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
        // How many blocks the standard errors keep is not the scene.
        if let Some(t) = obj.get_mut("tally").and_then(|t| t.as_object_mut()) {
            t.remove("spot_blocks");
        }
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

/// The optical part of the resolved scene as canonical JSON: every key
/// `stokes spectra` computes the `.spectra` file from — the grid,
/// `source.spectrum`, `die.reflectance`, `substrate.reflectance`,
/// `cap.index`, `cap.absorption_per_mm`, every key of
/// `cap.components` except `volume_fraction` (which trace applies) and,
/// when the scene has it, `[operating]` (the quenching temperature). Recorded
/// in the `.spectra` file; `trace` recomputes it and refuses a mismatch.
pub fn optical_scene_json(spec: &SceneSpec) -> String {
    use serde_json::{json, Value};
    let v = serde_json::to_value(spec).expect("a SceneSpec serialises to JSON");
    let get = |path: &[&str]| -> Value {
        let mut cur = &v;
        for k in path {
            match cur.get(k) {
                Some(x) => cur = x,
                None => return Value::Null,
            }
        }
        cur.clone()
    };
    let die = match get(&["die"]) {
        Value::Null => Value::Null,
        d => json!({ "reflectance": d.get("reflectance").cloned().unwrap_or(Value::Null) }),
    };
    let components: Vec<Value> = match get(&["cap", "components"]) {
        Value::Array(items) => items
            .into_iter()
            .map(|mut c| {
                if let Some(o) = c.as_object_mut() {
                    o.remove("volume_fraction");
                }
                c
            })
            .collect(),
        _ => Vec::new(),
    };
    let mut optical = json!({
        "grid": get(&["grid"]),
        "source": { "spectrum": get(&["source", "spectrum"]) },
        "die": die,
        "substrate": get(&["substrate"]),
        "cap": {
            "index": get(&["cap", "index"]),
            "absorption_per_mm": get(&["cap", "absorption_per_mm"]),
            "components": components,
        },
    });
    // The operating temperature sets every thermal quenching; a scene
    // without `[operating]` keeps the optical JSON (and hash) it always had.
    if let operating @ Value::Object(_) = get(&["operating"]) {
        optical["operating"] = operating;
    }
    let mut out = String::new();
    write_canonical(&optical, &mut out);
    out
}

/// The keys (dotted, arrays by index) where two JSON values differ, with
/// the value in `a` and in `b` as short escaped JSON.
fn json_differences(a: &serde_json::Value, b: &serde_json::Value) -> Vec<(String, String, String)> {
    use serde_json::Value;
    fn walk(a: &Value, b: &Value, key: &str, out: &mut Vec<(String, String, String)>) {
        let sub = |k: &str| {
            if key.is_empty() {
                k.to_string()
            } else {
                format!("{key}.{k}")
            }
        };
        match (a, b) {
            (Value::Object(x), Value::Object(y)) => {
                let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
                keys.sort();
                keys.dedup();
                for k in keys {
                    let (va, vb) = (
                        x.get(k).unwrap_or(&Value::Null),
                        y.get(k).unwrap_or(&Value::Null),
                    );
                    walk(va, vb, &sub(k), out);
                }
            }
            (Value::Array(x), Value::Array(y)) if x.len() == y.len() => {
                for (i, (va, vb)) in x.iter().zip(y).enumerate() {
                    walk(va, vb, &sub(&i.to_string()), out);
                }
            }
            _ if same_json(a, b) => {}
            _ => out.push((
                if key.is_empty() {
                    "(the whole scene)".into()
                } else {
                    key.to_string()
                },
                shown(a),
                shown(b),
            )),
        }
    }
    fn same_json(a: &Value, b: &Value) -> bool {
        match (a.as_f64(), b.as_f64()) {
            (Some(x), Some(y)) => x == y,
            _ => a == b,
        }
    }
    fn shown(v: &Value) -> String {
        match v {
            Value::Null => "absent".into(),
            v => spectra::io::excerpt(&v.to_string()),
        }
    }
    let mut out = Vec::new();
    walk(a, b, "", &mut out);
    out
}

/// "KEY is A in FILE but B in the scene" for at most five differences.
fn describe_differences(diffs: &[(String, String, String)], file: &str) -> String {
    let mut parts: Vec<String> = diffs
        .iter()
        .take(5)
        .map(|(k, a, b)| format!("`{k}` is {a} in {file} but {b} in the scene"))
        .collect();
    if diffs.len() > 5 {
        parts.push(format!("and {} more", diffs.len() - 5));
    }
    parts.join("; ")
}

/// Checks that a `.spectra` file was made from the optical part of this
/// scene (after every override): refuses another scene's file naming the
/// keys that differ and the command that fixes it.
pub fn check_spectra_scene(
    loaded: &LoadedScene,
    provenance: &medium::optics::Provenance,
    spectra_path: &Path,
) -> Result<()> {
    let want = optical_scene_json(&loaded.spec);
    if medium::optics::Provenance::optical_hash(&want) == provenance.optical_scene_sha256
        && want == provenance.optical_scene_json
    {
        return Ok(());
    }
    let file = spectra_path.display().to_string();
    let parse =
        |s: &str| serde_json::from_str::<serde_json::Value>(s).unwrap_or(serde_json::Value::Null);
    let diffs = json_differences(&parse(&provenance.optical_scene_json), &parse(&want));
    let what = if diffs.is_empty() {
        "its recorded optical scene does not match its hash (the file was edited)".to_string()
    } else {
        describe_differences(&diffs, &file)
    };
    bail!(
        "{file} was made for another scene: {what}. Its optical data would be traced as this scene's. \
         Fix: re-run `stokes spectra {} -o {file}` with the same --set / --concentration options as this trace \
         (volume fractions may differ: trace applies them), or give the .spectra of this scene",
        loaded.path.display()
    )
}

/// The geometry keys of a scene as the `.ply` records them (`comment
/// scene_geometry`, see `geometry::ply`), in order; the mesh resolution
/// (`cap.segments`, `cap.rings`) is added by the mesh stage.
pub fn geometry_entries(loaded: &LoadedScene) -> Result<Vec<(String, String)>> {
    let spec = &loaded.spec;
    let c = &spec.cap;
    let join = |xs: &[f64]| {
        xs.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(",")
    };
    let mut e = vec![("cap.shape".to_string(), c.shape.name().to_string())];
    match &c.shape {
        CapShapeSpec::Cylinder {
            radius_mm,
            height_mm,
        }
        | CapShapeSpec::Dome {
            radius_mm,
            height_mm,
        } => {
            e.push(("cap.radius_mm".into(), radius_mm.to_string()));
            e.push(("cap.height_mm".into(), height_mm.to_string()));
        }
        CapShapeSpec::Box { size_mm } => e.push(("cap.size_mm".into(), join(size_mm))),
        CapShapeSpec::Frustum {
            bottom_radius_mm,
            top_radius_mm,
            height_mm,
        } => {
            e.push(("cap.bottom_radius_mm".into(), bottom_radius_mm.to_string()));
            e.push(("cap.top_radius_mm".into(), top_radius_mm.to_string()));
            e.push(("cap.height_mm".into(), height_mm.to_string()));
        }
        CapShapeSpec::Mesh { file } => {
            let path = loaded.resolve_path(file);
            let bytes = crate::scene::read_data_input(&path)
                .with_context(|| format!("{}: cap.file", loaded.path.display()))?;
            e.push((
                "cap.file_sha256".into(),
                trace::scene_hash::sha256_hex(&bytes),
            ));
        }
    }
    e.push(("cap.gap_mm".into(), c.gap_mm.to_string()));
    match &loaded.model.die {
        None => e.push(("die".into(), "none".into())),
        Some(d) => {
            e.push(("die.size_mm".into(), join(&d.size_mm)));
            e.push(("die.thickness_mm".into(), d.thickness_mm.to_string()));
        }
    }
    // The cup (body 2), only for a scene with one: other scenes' lines are as before.
    if let Some(r) = &spec.reflector {
        e.push((
            "reflector.bottom_radius_mm".into(),
            r.bottom_radius_mm.to_string(),
        ));
        e.push((
            "reflector.top_radius_mm".into(),
            r.top_radius_mm.to_string(),
        ));
        e.push(("reflector.height_mm".into(), r.height_mm.to_string()));
    }
    Ok(e)
}

/// Checks the meshes of a `.ply` against the scene: the geometry keys it
/// records, its die (where trace puts the die: `die.size_mm`, top at
/// z = 0) and its cap (the scene's exact shape, when it has one).
fn check_mesh_scene(
    loaded: &LoadedScene,
    meshes: &geometry::SceneMeshes,
    ply_path: &Path,
) -> Result<()> {
    let file = ply_path.display().to_string();
    let scene = loaded.path.display().to_string();
    let fix = format!(
        "Fix: re-run `stokes mesh {scene} -o {file}` with the same --set options as this trace, \
         or give the .ply of this scene (or --geometry analytic)"
    );
    let Some(recorded) = &meshes.scene_geometry else {
        bail!(
            "{file} records no scene geometry (no `comment scene_geometry` line: written by an older \
             stokes or another program), so it cannot be checked against {scene}. {fix}"
        );
    };
    let mut have: Vec<(String, String)> = Vec::new();
    for w in recorded.split_ascii_whitespace() {
        match w.split_once('=') {
            Some((k, v)) => have.push((k.to_string(), v.to_string())),
            None => bail!(
                "{file}: `comment scene_geometry`: `{}` is not KEY=VALUE; the file is damaged. {fix}",
                spectra::io::excerpt(w)
            ),
        }
    }
    let spec = &loaded.spec;
    let mut want = geometry_entries(loaded)?;
    // The resolution is checked only where the scene sets it.
    if let Some(n) = spec.cap.segments {
        want.push(("cap.segments".into(), n.to_string()));
    }
    if let Some(n) = spec.cap.rings {
        want.push(("cap.rings".into(), n.to_string()));
    }
    let same = |a: &str, b: &str| {
        let (xa, xb): (Vec<&str>, Vec<&str>) = (a.split(',').collect(), b.split(',').collect());
        xa.len() == xb.len()
            && xa
                .iter()
                .zip(&xb)
                .all(|(p, q)| match (p.parse::<f64>(), q.parse::<f64>()) {
                    (Ok(x), Ok(y)) => x == y,
                    _ => p == q,
                })
    };
    let lookup = |list: &[(String, String)], k: &str| {
        list.iter().find(|(x, _)| x == k).map(|(_, v)| v.clone())
    };
    let mut keys: Vec<String> = want.iter().map(|(k, _)| k.clone()).collect();
    for (k, _) in &have {
        if !keys.contains(k) && !matches!(k.as_str(), "cap.segments" | "cap.rings") {
            keys.push(k.clone());
        }
    }
    let mut diffs = Vec::new();
    for k in keys {
        let (a, b) = (lookup(&have, &k), lookup(&want, &k));
        let ok = match (&a, &b) {
            (Some(x), Some(y)) => same(x, y),
            _ => false,
        };
        if !ok {
            let show = |v: &Option<String>| {
                v.as_deref()
                    .map_or("absent".to_string(), spectra::io::excerpt)
            };
            diffs.push((k, show(&a), show(&b)));
        }
    }
    if !diffs.is_empty() {
        bail!(
            "{file} was made for another scene: {}. Its meshes would be traced as this scene's. {fix}",
            describe_differences(&diffs, &file)
        );
    }

    // The die trace uses is the scene's: the file's die must be that one.
    match (&loaded.model.die, &meshes.die) {
        (None, None) => {}
        (Some(_), None) => bail!("{file} holds no die mesh but {scene} has a [die]. {fix}"),
        (None, Some(_)) => bail!("{file} holds a die mesh but {scene} has no [die]. {fix}"),
        (Some(d), Some(m)) => {
            let [w, dd] = d.size_mm;
            let (lo, hi) = m.bounds();
            let (want_lo, want_hi) = d.body_bounds_mm();
            let tol = 1e-9 * w.max(dd).max(want_hi.z - want_lo.z);
            let off = (0..3)
                .any(|i| (lo[i] - want_lo[i]).abs() > tol || (hi[i] - want_hi[i]).abs() > tol);
            if off {
                bail!(
                    "{file}: its die mesh spans x {}..{}, y {}..{}, z {}..{} mm, but the die of {scene} \
                     (die.size_mm = [{w}, {dd}], die.thickness_mm = {}, centred) spans x {}..{}, y {}..{}, z {}..{} mm: \
                     trace puts the die where the scene says. {fix}",
                    lo.x, hi.x, lo.y, hi.y, lo.z, hi.z, d.thickness_mm, want_lo.x, want_hi.x, want_lo.y, want_hi.y,
                    want_lo.z, want_hi.z
                );
            }
        }
    }

    // The cup trace puts around the die is the scene's: the file's cup must be that one.
    match (&loaded.model.reflector, &meshes.cup) {
        (None, None) => {}
        (Some(_), None) => bail!(
            "{file} holds no cup mesh (body 2: the reflector wall and floor) but {scene} has a \
             [reflector] (written before `stokes mesh` meshed the cup, or by another program). {fix}"
        ),
        (None, Some(_)) => bail!(
            "{file} holds a cup mesh (body 2) but {scene} has no [reflector]. {fix}"
        ),
        (Some(r), Some(m)) => {
            let c = &r.cup;
            geometry::check_mesh_fits_cup(m, c).map_err(|why| {
                anyhow::anyhow!(
                    "{file}: its cup mesh is not the reflector of {scene} (reflector.bottom_radius_mm = {}, \
                     reflector.top_radius_mm = {}, reflector.height_mm = {}): {why}. {fix}",
                    c.bottom_radius_mm,
                    c.top_radius_mm,
                    c.height_mm
                )
            })?;
        }
    }

    // The cap: the scene's exact shape, when it has one.
    if let Some(cap) = loaded.model.cap {
        if let Some(a) = &meshes.analytic_cap {
            let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * x.abs().max(y.abs()).max(1e-300);
            let same_shape = match (a.shape, cap.shape) {
                (
                    CapShape::Cylinder {
                        radius_mm: r1,
                        height_mm: h1,
                    },
                    CapShape::Cylinder {
                        radius_mm: r2,
                        height_mm: h2,
                    },
                )
                | (
                    CapShape::Dome {
                        radius_mm: r1,
                        height_mm: h1,
                    },
                    CapShape::Dome {
                        radius_mm: r2,
                        height_mm: h2,
                    },
                ) => close(r1, r2) && close(h1, h2),
                (CapShape::Box { size_mm: s1 }, CapShape::Box { size_mm: s2 }) => {
                    (0..3).all(|i| close(s1[i], s2[i]))
                }
                (
                    CapShape::Frustum {
                        bottom_radius_mm: a1,
                        top_radius_mm: b1,
                        height_mm: h1,
                    },
                    CapShape::Frustum {
                        bottom_radius_mm: a2,
                        top_radius_mm: b2,
                        height_mm: h2,
                    },
                ) => close(a1, a2) && close(b1, b2) && close(h1, h2),
                _ => false,
            };
            if !same_shape || !(close(a.gap_mm, cap.gap_mm) || a.gap_mm == cap.gap_mm) {
                bail!(
                    "{file}: its `comment analytic_cap` ({:?}, gap {} mm) is not the cap of {scene} \
                     ({:?}, gap {} mm). {fix}",
                    a.shape, a.gap_mm, cap.shape, cap.gap_mm
                );
            }
        }
        geometry::check_mesh_fits_cap(&meshes.cap, &cap).map_err(|m| {
            anyhow::anyhow!(
                "{file}: its cap mesh is not the cap of {scene} ({:?}, gap {} mm): {m}. {fix}",
                cap.shape,
                cap.gap_mm
            )
        })?;
    }
    Ok(())
}

fn read(path: &Path, what: &str, fix: &str) -> Result<Vec<u8>> {
    crate::scene::read_data_input(path).with_context(|| format!("cannot read the {what}: {fix}"))
}

/// Reads the inputs, checks them against each other, and builds the scene.
pub fn prepare(inputs: &TraceInputs<'_>) -> Result<PreparedScene> {
    let spec = &inputs.loaded.spec;
    let spectra_bytes = read(
        inputs.spectra_path,
        ".spectra file",
        "write it with `stokes spectra SCENE -o FILE.spectra`, or pass --spectra",
    )?;
    let file = medium::optics::decode(&spectra_bytes)
        .map_err(|e| anyhow::anyhow!("{}: {e}", inputs.spectra_path.display()))?;
    check_spectra_scene(inputs.loaded, &file.provenance, inputs.spectra_path)?;
    let mut optics = file.optics;
    check_grid(&inputs.loaded.model.grid, &optics, inputs.spectra_path)?;
    let volume_fraction = apply_volume_fractions(spec, &mut optics, inputs.spectra_path)?;
    clamp_rounding_of_quantum_yields(&mut optics);

    let mut wall_mesh = None;
    let (cap, hash) = match inputs.geometry {
        GeometryChoice::Mesh | GeometryChoice::Auto => {
            let ply = read(
                inputs.mesh_path,
                ".ply mesh",
                "write it with `stokes mesh SCENE -o FILE.ply`, pass --mesh, or use --geometry analytic",
            )?;
            let (body, exact, cup) = mesh_body(
                inputs.loaded,
                &ply,
                inputs.mesh_path,
                inputs.geometry == GeometryChoice::Auto,
            )?;
            // `--geometry mesh` traces the wall from the file's triangles too.
            if inputs.geometry == GeometryChoice::Mesh {
                wall_mesh = cup;
            }
            let source = if exact {
                GeometrySource::MeshExact(&ply)
            } else {
                GeometrySource::Mesh(&ply)
            };
            (
                body,
                scene_hash(&canonical_scene_json(spec), &spectra_bytes, source),
            )
        }
        GeometryChoice::Analytic => {
            let body = analytic_body(inputs.loaded)?;
            (
                body,
                scene_hash(
                    &canonical_scene_json(spec),
                    &spectra_bytes,
                    GeometrySource::Analytic,
                ),
            )
        }
    };

    let source = inputs.loaded.model.source.clone();
    let die = inputs.loaded.model.die.map(DieModel::from);
    let t = &spec.tally;
    // A mesh cap's top is known only now (an exact cap's was checked with the scene).
    check_central_zone(t.central_zone_mm, cap.top_half_extent_mm())
        .map_err(|e| anyhow::anyhow!("{}: {e}", inputs.loaded.path.display()))?;
    let tally_layout = TallyLayout {
        n_bins: optics.grid.len(),
        pixels: t.pixels as usize,
        angle_bins: t.angle_bins as usize,
        central_zone_mm: t.central_zone_mm,
        image_half_extent_mm: cap.top_half_extent_mm(),
    };
    let reflector = inputs
        .loaded
        .model
        .reflector
        .clone()
        .map(|r| ReflectorModel {
            wall_mesh: wall_mesh.take(),
            ..r
        });
    let scene = TraceScene {
        optics,
        source,
        cap,
        die,
        reflector,
        tally_layout,
        max_events: MAX_EVENTS,
    };
    Ok(PreparedScene {
        scene,
        scene_hash: hash,
        volume_fraction,
    })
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
/// The cap body of a `.ply` file, whether it is the exact shape the file
/// declares (`prefer_exact`) rather than its triangles, and the file's cup
/// surface (body 2), if any.
/// The meshes are checked against the scene first ([`check_mesh_scene`]).
fn mesh_body(
    loaded: &LoadedScene,
    bytes: &[u8],
    path: &Path,
    prefer_exact: bool,
) -> Result<(Body, bool, Option<geometry::TaggedMesh>)> {
    let name = path.display().to_string();
    // The reader may quote words of the file: escaped and cut at the boundary.
    let meshes = geometry::read_scene_meshes(bytes, &name)
        .map_err(|e| anyhow::anyhow!("{}", spectra::io::excerpt_lines(&e.to_string())))?;
    check_mesh_scene(loaded, &meshes, path)?;
    for w in &meshes.warnings {
        eprintln!("warning: {name}: {}", spectra::io::excerpt_lines(w));
    }
    let exact = prefer_exact && meshes.analytic_cap.is_some();
    let body = if exact {
        meshes.cap_body()
    } else {
        Body::from_mesh(&meshes.cap)
    };
    Ok((
        body.map_err(|e| anyhow::anyhow!("{name}: the cap mesh: {e}"))?,
        exact,
        meshes.cup,
    ))
}

/// The scene's grid must be the grid of the `.spectra` file.
fn check_grid(
    want: &spectra::WavelengthGrid,
    optics: &OpticalData,
    spectra_path: &Path,
) -> Result<()> {
    let same = want.len() == optics.grid.len()
        && want
            .centers_nm()
            .iter()
            .zip(optics.grid.centers_nm())
            .all(|(a, b)| (a - b).abs() <= 1e-9 * a.abs());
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
fn apply_volume_fractions(
    spec: &SceneSpec,
    optics: &mut OpticalData,
    spectra_path: &Path,
) -> Result<Option<f64>> {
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

/// The exact cap of the scene as a body.
pub fn analytic_body(loaded: &LoadedScene) -> Result<Body> {
    let scene = loaded.path.display();
    let cap = loaded.model.cap.with_context(|| {
        format!("{scene}: cap.shape = \"mesh\" has no analytic form: use --geometry mesh")
    })?;
    Body::analytic(cap).map_err(|e| anyhow::anyhow!("{scene}: {e}"))
}

/// `path` with its extension replaced.
pub fn with_extension(path: &Path, ext: &str) -> PathBuf {
    path.with_extension(ext)
}

#[cfg(test)]
mod tests;
