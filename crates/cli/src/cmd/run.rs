//! `stokes run SCENE -o DIR [trace flags]`: every stage for one scene —
//! spectra → mesh → trace → analyze — into DIR (`DIR/scene.spectra`,
//! `DIR/scene.ply`, `DIR/scene.tally`, then the analyze outputs
//! `DIR/metrics.json` …).
//!
//! The stages run as child processes of this same executable
//! (`std::env::current_exe()`), exactly as a user or the Makefile would run
//! them, so `run` follows the other subcommands' flags without sharing their
//! argument structs; analyze runs in-process. Re-running on the same DIR
//! resumes the trace (`stokes trace` continues an existing tally of the same
//! scene).

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{bail, Context, Result};

use crate::cmd::Interrupted;
use crate::scene::SceneArgs;

/// Flags passed through to `stokes trace`.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct TraceFlags {
    /// Photons [default: run.photons of the scene].
    #[arg(long, value_name = "N")]
    pub photons: Option<u64>,
    /// Seed [default: run.seed of the scene].
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// Transport mode, poly or mono.
    #[arg(long, value_name = "MODE")]
    pub mode: Option<String>,
    /// Worker threads of the trace (0 = all cores).
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Photons per batch.
    #[arg(long, value_name = "N")]
    pub batch_photons: Option<u64>,
    /// Cap geometry: mesh or analytic.
    #[arg(long, value_name = "KIND")]
    pub geometry: Option<String>,
}

impl TraceFlags {
    fn to_args(&self) -> Vec<OsString> {
        let mut a: Vec<OsString> = Vec::new();
        let mut push = |k: &str, v: Option<String>| {
            if let Some(v) = v {
                a.push(k.into());
                a.push(v.into());
            }
        };
        push("--photons", self.photons.map(|v| v.to_string()));
        push("--seed", self.seed.map(|v| v.to_string()));
        push("--mode", self.mode.clone());
        push("--threads", self.threads.map(|v| v.to_string()));
        push("--batch-photons", self.batch_photons.map(|v| v.to_string()));
        push("--geometry", self.geometry.clone());
        a
    }
}

/// Run every stage (see the module docs).
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Output directory.
    #[arg(short = 'o', long = "output", value_name = "DIR")]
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
    print!("{}", crate::cmd::analyze::summary_table(&a.metrics));
    Ok(())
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

/// Runs `stokes <args>` as a child process: stdio inherited, or, when
/// `quiet`, captured and shown only if the stage fails.
pub(crate) fn stage(name: &str, args: Vec<OsString>, quiet: bool) -> Result<()> {
    let exe = std::env::current_exe().context("cannot find the stokes executable")?;
    let mut cmd = Command::new(&exe);
    cmd.arg(name).args(&args);
    let status = if quiet {
        let out = cmd
            .output()
            .with_context(|| format!("cannot start `{} {name}`", exe.display()))?;
        if !out.status.success() {
            eprint!("{}", String::from_utf8_lossy(&out.stderr));
        }
        out.status
    } else {
        cmd.status()
            .with_context(|| format!("cannot start `{} {name}`", exe.display()))?
    };
    match status.code() {
        Some(0) => Ok(()),
        Some(130) => {
            Err(Interrupted(format!("`stokes {name}` was interrupted; re-run to resume")).into())
        }
        Some(c) => bail!("stage `stokes {name}` failed (exit status {c}); its message is above"),
        None => bail!("stage `stokes {name}` was killed by a signal"),
    }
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
    // Refuse a bad scene before anything is created in `dir`.
    crate::scene::load_scene(scene).map_err(|e| {
        anyhow::anyhow!(
            "{e:#}\n(refused before the first stage, `stokes spectra`, ran: nothing was written)"
        )
    })?;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let spectra_path = match spectra {
        Some(p) => p.to_path_buf(),
        None => {
            let p = dir.join("scene.spectra");
            let mut a = scene_args(scene);
            a.extend(["-o".into(), p.clone().into()]);
            stage("spectra", a, quiet)?;
            p
        }
    };
    let mesh_path = match mesh {
        Some(p) => p.to_path_buf(),
        None => {
            let p = dir.join("scene.ply");
            let mut a = scene_args(scene);
            a.extend(["-o".into(), p.clone().into()]);
            stage("mesh", a, quiet)?;
            p
        }
    };
    let tally = dir.join("scene.tally");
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
    Ok(analysis)
}
