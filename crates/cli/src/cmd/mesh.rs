//! `stokes mesh SCENE -o FILE.ply` — the mesh stage (docs/reference.md): meshes the cap
//! (`cap.shape` cylinder | dome | box | frustum, or validates and copies the user's
//! `cap.file` for `mesh`), the die and, with a `[reflector]`, the cup's
//! open surface (wall and floor, `geometry::mesh_cup`) into one PLY file
//! (format: the `geometry::ply` module doc), written atomically, and prints a summary.
//!
//! Scene keys used: `cap.shape`, `cap.radius_mm`, `cap.height_mm`,
//! `cap.size_mm`, `cap.bottom_radius_mm`, `cap.top_radius_mm`, `cap.file`, `cap.gap_mm`,
//! `cap.segments` (default 256; also the cup's wall), `cap.rings` (default 16; 64 for a
//! dome), `die.size_mm`, `die.thickness_mm` (default 0, the flat die),
//! `reflector.bottom_radius_mm`, `reflector.top_radius_mm`, `reflector.height_mm`.
//! `--segments` / `--rings` override the scene's resolution.
//!
//! Other stages load the file with [`load_scene_ply`].

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use geometry::{
    mesh_cap, mesh_cup, mesh_die, Cap, MeshResolution, PlyEncoding, SceneMeshes, TaggedMesh,
};

use crate::scene::{load_scene, CapShapeSpec, LoadedScene, SceneArgs};

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Output PLY file (cap + die + cup, tagged faces).
    #[arg(short = 'o', long = "output", value_name = "FILE.ply")]
    pub output: PathBuf,
    /// Write ASCII PLY instead of binary little-endian.
    #[arg(long)]
    pub ascii: bool,
    /// Angular segments around the axis (overrides `cap.segments`).
    #[arg(long, value_name = "N")]
    pub segments: Option<u32>,
    /// Rings (overrides `cap.rings`).
    #[arg(long, value_name = "N")]
    pub rings: Option<u32>,
}

/// Reads and validates a scene PLY (ours, the trimesh mesher's or a user's):
/// closed, outward meshes of the cap and, if present, the die. Warnings are
/// printed to stderr. Build the cap body with `geometry::Body::from_mesh(&m.cap)`.
pub fn load_scene_ply(path: &Path) -> Result<SceneMeshes> {
    let bytes = crate::scene::read_data_input(path).context("cannot read the mesh file")?;
    // The reader may quote words of the file: escaped and cut at the boundary.
    let m = geometry::read_scene_meshes(&bytes, &path.display().to_string())
        .map_err(|e| anyhow::anyhow!("{}", spectra::io::excerpt_lines(&e.to_string())))?;
    for w in &m.warnings {
        eprintln!(
            "warning: {}: {}",
            path.display(),
            spectra::io::excerpt_lines(w)
        );
    }
    Ok(m)
}

/// Meshes the scene's cap and die (see the module doc).
pub fn build_meshes(
    scene: &LoadedScene,
    segments: Option<u32>,
    rings: Option<u32>,
) -> Result<(SceneMeshes, Option<Cap>)> {
    let spec = &scene.spec;
    let path = &scene.path;
    let analytic = scene.model.cap;
    let def = analytic
        .map(|c| MeshResolution::default_for(&c.shape))
        .unwrap_or_default();
    let res = MeshResolution::new(
        segments.or(spec.cap.segments).unwrap_or(def.segments),
        rings.or(spec.cap.rings).unwrap_or(def.rings),
    )
    .map_err(|e| anyhow::anyhow!("{}: {e} (or the --segments / --rings flag)", path.display()))?;
    let mut warnings = Vec::new();
    // A user file may itself declare its exact shape (`comment analytic_cap`).
    let mut declared = None;
    let cap_mesh = match &analytic {
        Some(cap) => mesh_cap(cap, res).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?,
        None => {
            let CapShapeSpec::Mesh { file } = &spec.cap.shape else {
                bail!(
                    "internal error: {}: a cap without an exact shape is not a mesh",
                    path.display()
                )
            };
            let file_path = scene.resolve_path(file);
            let user = load_scene_ply(&file_path)
                .with_context(|| format!("cap.file in {}", path.display()))?;
            if user.die.is_some() {
                warnings.push(format!(
                    "{}: the die faces in this file are ignored; the die comes from [die] in the scene",
                    file_path.display()
                ));
            }
            if user.cup.is_some() {
                warnings.push(format!(
                    "{}: the cup faces (body 2) in this file are ignored; the cup comes from [reflector] in the scene",
                    file_path.display()
                ));
            }
            let (lo, _) = user.cap.bounds();
            if spec.die.is_some() && lo.z < 0.0 {
                warnings.push(format!(
                    "{}: the cap mesh reaches z = {} mm, below the die top (z = 0)",
                    file_path.display(),
                    lo.z
                ));
            }
            declared = user.analytic_cap;
            user.cap
        }
    };
    let die_mesh = scene.model.die.as_ref().map(mesh_die);
    // The cup's wall has the cap's segments round (a filling frustum shares its vertices).
    let cup_mesh = match &scene.model.reflector {
        None => None,
        Some(r) => Some(
            mesh_cup(
                &r.cup,
                scene.model.die.as_ref().map(|d| d.size_mm),
                res.segments,
            )
            .map_err(|e| anyhow::anyhow!("{}: {e} (or the --segments flag)", path.display()))?,
        ),
    };
    // What the file records of the scene (`comment scene_geometry`): the
    // geometry keys and the resolution used.
    let mut stamp = crate::trace_setup::geometry_entries(scene)?;
    stamp.push(("cap.segments".into(), res.segments.to_string()));
    stamp.push(("cap.rings".into(), res.rings.to_string()));
    let stamp: Vec<String> = stamp.into_iter().map(|(k, v)| format!("{k}={v}")).collect();
    Ok((
        SceneMeshes {
            cap: cap_mesh,
            die: die_mesh,
            cup: cup_mesh,
            analytic_cap: analytic.or(declared),
            scene_geometry: Some(stamp.join(" ")),
            warnings,
        },
        analytic,
    ))
}

fn summary(name: &str, m: &TaggedMesh, exact_volume: Option<f64>) -> String {
    let mut s = format!(
        "{name}: {} triangles, {} vertices, volume {:.9} mm³",
        m.triangles.len(),
        m.vertices.len(),
        m.volume()
    );
    if let Some(v) = exact_volume {
        s += &format!(
            " (exact {v:.9}, faceting {:+.3e} relative)",
            m.volume() / v - 1.0
        );
    }
    for (tag, a) in m.area_by_tag() {
        s += &format!("\n  {:<11} {a:.9} mm²", tag.name());
    }
    s
}

/// The cup: an open surface; the volume it encloses closed by its opening
/// and the die's footprint.
fn cup_summary(m: &TaggedMesh, enclosed_mm3: f64) -> String {
    let mut s = format!(
        "cup: {} triangles, {} vertices, open surface (not a volume); closed by its opening \
         and the die's footprint it encloses {enclosed_mm3:.9} mm³",
        m.triangles.len(),
        m.vertices.len()
    );
    for (tag, a) in m.area_by_tag() {
        s += &format!("\n  {:<14} {a:.9} mm²", tag.name());
    }
    s
}

pub fn run(args: Args) -> Result<()> {
    let scene = load_scene(&args.scene)?;
    crate::files::guard_scene_output(&args.output, crate::files::Kind::Ply, &scene, &[])?;
    let (meshes, analytic) = build_meshes(&scene, args.segments, args.rings)?;
    for w in &meshes.warnings {
        eprintln!("warning: {w}");
    }
    meshes.cap.check_closed_oriented().context("the cap mesh")?;
    if let Some(d) = &meshes.die {
        d.check_closed_oriented().context("the die mesh")?;
    }
    let cup_volume = match &meshes.cup {
        Some(c) => Some(c.check_cup_surface().context("the cup mesh")?),
        None => None,
    };
    if args.output.extension().and_then(|e| e.to_str()) != Some("ply") {
        bail!(
            "{}: the output of `stokes mesh` is a PLY file; name it *.ply",
            args.output.display()
        );
    }
    let enc = if args.ascii {
        PlyEncoding::Ascii
    } else {
        PlyEncoding::BinaryLittleEndian
    };
    let generator = format!(
        "stokes {} mesh {}",
        env!("CARGO_PKG_VERSION"),
        scene.path.display()
    );
    let bytes = geometry::write_scene_ply(&meshes, enc, &generator);
    // Read back what we wrote: the file must pass the same checks as a user's.
    geometry::read_scene_meshes(&bytes, &args.output.display().to_string())
        .context("internal error: the written mesh does not read back")?;
    crate::cmd::spectra::write_atomically(&args.output, &bytes)?;
    let mut text = format!("wrote {} ({} bytes)\n", args.output.display(), bytes.len());
    text += &summary("cap", &meshes.cap, analytic.map(|c| c.volume_mm3()));
    if let Some(d) = &meshes.die {
        text += "\n";
        text += &summary("die", d, None);
    }
    if let (Some(c), Some(v)) = (&meshes.cup, cup_volume) {
        text += "\n";
        text += &cup_summary(c, v);
    }
    // A closed pipe (`| head`) is not an error of the mesh stage.
    let _ = writeln!(std::io::stdout().lock(), "{text}");
    Ok(())
}
