//! `stokes run SCENE -o DIR [trace flags]`: every stage for one scene —
//! spectra → mesh → trace → analyze — into DIR (`DIR/scene.spectra`,
//! `DIR/scene.ply`, `DIR/scene.tally`, then the analyze outputs
//! `DIR/metrics.json` …).
//!
//! The stages run as child processes of this same executable
//! (`std::env::current_exe()`), exactly as a user or the Makefile would run
//! them; the trace flags are `stokes trace`'s own ([`TraceFlags`], one
//! definition); analyze runs in-process. Before the first stage every flag
//! and the scene are checked and every output is guarded
//! (`crate::files`), so a refused run writes nothing. `scene.spectra` and
//! `scene.ply` are built beside DIR's and replace them only when they
//! changed — and never under an existing `scene.tally`, which was traced
//! with the old ones. Re-running on the same DIR resumes the trace.
//! Ctrl-C is passed to the running stage once per press; `run` returns
//! (status 130) only after the stage has saved and ended.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};

use anyhow::{bail, Context, Result};

use crate::cmd::Interrupted;
use crate::scene::SceneArgs;

pub use crate::cmd::trace::TraceFlags;

/// Run every stage (see the module docs).
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Output directory (created if only its last component is missing).
    #[arg(
        short = 'o',
        long = "output",
        value_name = "DIR",
        default_value = "run"
    )]
    pub output: PathBuf,
    #[command(flatten)]
    pub trace: TraceFlags,
    /// Use this .spectra instead of running `stokes spectra`.
    #[arg(long, value_name = "FILE.spectra")]
    pub spectra: Option<PathBuf>,
    /// Use this .ply instead of running `stokes mesh`.
    #[arg(long, value_name = "FILE.ply")]
    pub mesh: Option<PathBuf>,
    /// Only the analyze summary on stdout.
    #[arg(short, long)]
    pub quiet: bool,
}

pub fn run(args: Args) -> Result<()> {
    let a = run_pipeline(
        &args.scene,
        &args.output,
        &args.trace,
        args.spectra.as_deref(),
        args.mesh.as_deref(),
        args.quiet,
    )?;
    crate::files::print(&crate::cmd::analyze::summary_table(&a.metrics))
}

pub(crate) fn scene_args(s: &SceneArgs) -> Vec<OsString> {
    let mut a: Vec<OsString> = vec![s.scene.clone().into()];
    for kv in &s.set {
        a.push("--set".into());
        a.push(kv.into());
    }
    if let Some(c) = s.concentration {
        a.push("--concentration".into());
        a.push(c.to_string().into());
    }
    a
}

/// The pid of the running stage (0 = none), for the Ctrl-C handler.
static CHILD: AtomicU32 = AtomicU32::new(0);

/// Ctrl-C (and SIGTERM) in `run`: passed on to the running stage, which
/// saves and ends; `run` keeps waiting for it. The stages run in their own
/// process group, so each press reaches the stage once (the second press
/// makes `stokes trace` quit at once, as it does on its own).
fn install_ctrlc() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let r = ctrlc::set_handler(|| {
            let pid = CHILD.load(Ordering::SeqCst);
            if pid != 0 {
                // SAFETY: kill(2) with a pid of our own child and SIGINT.
                unsafe {
                    libc::kill(pid as libc::pid_t, libc::SIGINT);
                }
            } else {
                eprintln!("\nstokes: interrupted");
                std::process::exit(130);
            }
        });
        if let Err(e) = r {
            eprintln!("warning: cannot catch Ctrl-C ({e}); an interrupt may end `run` before its stage has saved");
        }
    });
}

/// Runs `stokes <args>` as a child process: stdio inherited, or, when
/// `quiet`, output captured and stderr shown only if the stage fails or is
/// interrupted. Returns when the child has ended.
pub(crate) fn stage(name: &str, args: Vec<OsString>, quiet: bool) -> Result<()> {
    use std::os::unix::process::CommandExt;
    let exe = std::env::current_exe().context("cannot find the stokes executable")?;
    install_ctrlc();
    let mut cmd = Command::new(&exe);
    cmd.arg(name).args(&args).process_group(0);
    if quiet {
        cmd.stdout(Stdio::piped()).stderr(Stdio::piped());
    }
    let child = cmd
        .spawn()
        .with_context(|| format!("cannot start `{} {name}`", exe.display()))?;
    CHILD.store(child.id(), Ordering::SeqCst);
    let out = child.wait_with_output();
    CHILD.store(0, Ordering::SeqCst);
    let out = out.with_context(|| format!("waiting for `stokes {name}`"))?;
    if quiet && !out.status.success() {
        eprint!("{}", String::from_utf8_lossy(&out.stderr));
    }
    match out.status.code() {
        Some(0) => Ok(()),
        Some(130) => {
            Err(Interrupted(format!("`stokes {name}` was interrupted; re-run to resume")).into())
        }
        Some(c) => bail!("stage `stokes {name}` failed (exit status {c}); its message is above"),
        None => bail!("stage `stokes {name}` was killed by a signal"),
    }
}

/// Builds `target` (`dir/scene.spectra` or `dir/scene.ply`) with the stage
/// `name` into a temporary directory in `dir`, then keeps the old file when
/// the bytes are the same, refuses when they differ and `tally` exists
/// (it was traced with the old file), else renames the new file in.
fn build_stage_output(
    name: &str,
    scene: &SceneArgs,
    target: &Path,
    tally: &Path,
    quiet: bool,
) -> Result<()> {
    let dir = target.parent().unwrap_or(Path::new("."));
    let tmp = tempfile::Builder::new()
        .prefix(tally::TEMP_PREFIX)
        .tempdir_in(dir)
        .with_context(|| format!("cannot write into {}", dir.display()))?;
    let new = tmp.path().join(target.file_name().expect("a file name"));
    let mut a = scene_args(scene);
    a.extend(["-o".into(), new.clone().into()]);
    stage(name, a, quiet)?;
    let new_bytes =
        std::fs::read(&new).with_context(|| format!("cannot read {}", new.display()))?;
    match std::fs::read(target) {
        Ok(old) if old == new_bytes => return Ok(()),
        Ok(_) if tally.exists() => bail!(
            "{} would change (the scene or its overrides differ from the run in {}), but {} was traced with the old one; \
             nothing was changed: delete {} to start over, or choose another -o",
            target.display(),
            dir.display(),
            tally.display(),
            tally.display()
        ),
        _ => {}
    }
    std::fs::rename(&new, target).with_context(|| format!("cannot write {}", target.display()))?;
    Ok(())
}

/// spectra → mesh → trace → analyze into `dir`; returns the analysis.
pub fn run_pipeline(
    scene: &SceneArgs,
    dir: &Path,
    trace: &TraceFlags,
    spectra: Option<&Path>,
    mesh: Option<&Path>,
    quiet: bool,
) -> Result<analyze::Analysis> {
    // Refuse a bad scene, bad flags or an output that is not ours before
    // anything is created in `dir`.
    let nothing = "(refused before the first stage, `stokes spectra`, ran: nothing was written)";
    let loaded =
        crate::scene::load_scene(scene).map_err(|e| anyhow::anyhow!("{e:#}\n{nothing}"))?;
    trace
        .resolve(&loaded)
        .map_err(|e| anyhow::anyhow!("{e:#}\n{nothing}"))?;
    crate::files::output_dir(dir)?;
    let tally = dir.join("scene.tally");
    let spectra_path = spectra.map_or_else(|| dir.join("scene.spectra"), Path::to_path_buf);
    let mesh_path = mesh.map_or_else(|| dir.join("scene.ply"), Path::to_path_buf);
    let mut outputs = crate::files::analysis_outputs(dir);
    outputs.push((tally.clone(), crate::files::Kind::Tally));
    outputs.push((tally::sidecar_path(&tally), crate::files::Kind::Json));
    if spectra.is_none() {
        outputs.push((spectra_path.clone(), crate::files::Kind::Spectra));
    }
    if mesh.is_none() {
        outputs.push((mesh_path.clone(), crate::files::Kind::Ply));
    }
    let given: Vec<&Path> = [spectra, mesh].into_iter().flatten().collect();
    for (p, kind) in &outputs {
        crate::files::guard_scene_output(p, *kind, &loaded, &given)?;
    }
    if spectra.is_none() {
        build_stage_output("spectra", scene, &spectra_path, &tally, quiet)?;
    }
    if mesh.is_none() {
        build_stage_output("mesh", scene, &mesh_path, &tally, quiet)?;
    }
    let mut a = scene_args(scene);
    a.extend([
        "-o".into(),
        tally.clone().into(),
        "--spectra".into(),
        spectra_path.into(),
        "--mesh".into(),
        mesh_path.into(),
    ]);
    a.extend(trace.to_args());
    if quiet {
        a.push("--quiet".into());
    }
    stage("trace", a, quiet)?;
    let analysis = crate::cmd::analyze::analyze_file(&tally)?;
    analyze::output::write_analysis(&analysis, dir)
        .with_context(|| format!("cannot write the analysis into {}", dir.display()))?;
    // A reweighted run (`--reweight`, `run.reweight`) also gets its curve.
    if let Some(c) = crate::cmd::analyze::write_curve_of(&tally, dir)? {
        if !quiet {
            eprint!("{}", c.summary);
        }
    }
    Ok(analysis)
}
