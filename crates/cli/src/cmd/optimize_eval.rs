//! The evaluations of `stokes optimize` (one parameter, two parameters
//! and the curve of one reweighted run alike): each a full `stokes run`
//! into `OUT/eval-NN` with one seed, the `.spectra` and `.ply` made once
//! into `OUT` when no searched parameter changes them, and the large files
//! of all but the best evaluation removed afterwards.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::Serialize;

use analyze::numfmt;

use super::optimize::{keeps_optics, LARGE_FILES};
use crate::cmd::run::{run_pipeline, TraceFlags};
use crate::scene::SceneArgs;

/// Runs the evaluations of one optimisation into its output directory.
pub(crate) struct Evaluator {
    output: PathBuf,
    trace: TraceFlags,
    spectra: Option<PathBuf>,
    mesh: Option<PathBuf>,
}

impl Evaluator {
    /// Creates `output` and, when every one of `params` keeps the optics
    /// ([`keeps_optics`]), makes `output/scene.spectra` and `scene.ply` of
    /// `scene` once (unless given as `spectra` / `mesh`). Every evaluation
    /// traces with `trace` (its seed already fixed by the caller).
    pub fn new(
        output: &Path,
        scene: &SceneArgs,
        params: &[String],
        trace: TraceFlags,
        spectra: Option<PathBuf>,
        mesh: Option<PathBuf>,
    ) -> Result<Self> {
        std::fs::create_dir_all(output)
            .with_context(|| format!("cannot create {}", output.display()))?;
        let (mut spectra, mut mesh) = (spectra, mesh);
        // A volume fraction changes neither the optical data per particle
        // nor the mesh (trace rescales the number density), so make them once.
        if params.iter().all(|p| keeps_optics(p)) {
            for (stage, slot, name) in [
                ("spectra", &mut spectra, "scene.spectra"),
                ("mesh", &mut mesh, "scene.ply"),
            ] {
                if slot.is_none() {
                    let p = output.join(name);
                    let mut a = crate::cmd::run::scene_args(scene);
                    a.extend(["-o".into(), p.clone().into()]);
                    crate::cmd::run::stage(stage, a, true)?;
                    *slot = Some(p);
                }
            }
        }
        Ok(Self {
            output: output.to_path_buf(),
            trace,
            spectra,
            mesh,
        })
    }

    /// Evaluation `n_eval` (from 1): `scene` run into `OUT/eval-NN`; its
    /// directory and analysis.
    pub fn evaluate(
        &self,
        n_eval: usize,
        scene: &SceneArgs,
    ) -> Result<(PathBuf, analyze::Analysis)> {
        let dir = self.output.join(format!("eval-{n_eval:02}"));
        let a = run_pipeline(
            scene,
            &dir,
            &self.trace,
            self.spectra.as_deref(),
            self.mesh.as_deref(),
            true,
        )?;
        Ok((dir, a))
    }
}

/// Removes the large files ([`LARGE_FILES`]) of every run directory in
/// `dirs` except `best` (unless `keep_all`); returns whether it removed them.
pub(crate) fn strip_large_files<'a>(
    dirs: impl IntoIterator<Item = &'a Path>,
    best: &Path,
    keep_all: bool,
) -> Result<bool> {
    if keep_all {
        return Ok(false);
    }
    for dir in dirs.into_iter().filter(|d| *d != best) {
        for f in LARGE_FILES {
            let p = dir.join(f);
            if p.exists() {
                std::fs::remove_file(&p)
                    .with_context(|| format!("cannot remove {}", p.display()))?;
            }
        }
    }
    Ok(true)
}

/// A progress line: on stdout, or on stderr when stdout carries the JSON (`--json`).
pub(crate) fn say(json: bool, line: String) -> Result<()> {
    if json {
        eprintln!("{line}");
        Ok(())
    } else {
        outln!("{line}")
    }
}

/// Writes `OUT/optimize.json` and prints it (`--json`) or where it went.
pub(crate) fn write_optimize_json(
    output: &Path,
    doc: &impl serde::Serialize,
    json: bool,
) -> Result<()> {
    let text = serde_json::to_string_pretty(doc)? + "\n";
    let path = output.join("optimize.json");
    analyze::output::atomic_write(&path, text.as_bytes())?;
    if json {
        out!("{text}")?;
    } else {
        outln!("wrote {}", path.display())?;
    }
    Ok(())
}

/// The top face's metrics of an evaluation (the answer's, or the best
/// one's), each with its standard error: what a designer reads off an
/// optimisation besides the parameters.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct AtAnswer {
    dir: PathBuf,
    x: f64,
    x_stderr: f64,
    y: f64,
    y_stderr: f64,
    cct_k: f64,
    cct_k_stderr: f64,
    duv: f64,
    duv_stderr: f64,
    luminous_lm: f64,
    luminous_lm_stderr: f64,
    radiant_w: f64,
    radiant_w_stderr: f64,
    ra: f64,
    ra_stderr: f64,
    r9: f64,
    r9_stderr: f64,
    tm30_rf: f64,
    tm30_rf_stderr: f64,
    tm30_rg: f64,
    tm30_rg_stderr: f64,
}

impl AtAnswer {
    /// The metrics of the evaluation in `dir`, from its top face.
    pub fn of(dir: PathBuf, t: &analyze::metrics::Top) -> Self {
        Self {
            dir,
            x: t.x,
            x_stderr: t.x_stderr,
            y: t.y,
            y_stderr: t.y_stderr,
            cct_k: t.cct_k,
            cct_k_stderr: t.cct_k_stderr,
            duv: t.duv,
            duv_stderr: t.duv_stderr,
            luminous_lm: t.luminous_lm,
            luminous_lm_stderr: t.luminous_lm_stderr,
            radiant_w: t.radiant_w,
            radiant_w_stderr: t.radiant_w_stderr,
            ra: t.ra,
            ra_stderr: t.ra_stderr,
            r9: t.r9,
            r9_stderr: t.r9_stderr,
            tm30_rf: t.tm30_rf,
            tm30_rf_stderr: t.tm30_rf_stderr,
            tm30_rg: t.tm30_rg,
            tm30_rg_stderr: t.tm30_rg_stderr,
        }
    }

    /// `CCT … K, Duv …, … lm, Ra …, R9 …, TM-30 Rf …, Rg …`, each ± its error.
    pub fn summary(&self) -> String {
        format!(
            "CCT {} K, Duv {}, {} lm, Ra {}, R9 {}, TM-30 Rf {}, Rg {}",
            numfmt::pm(self.cct_k, self.cct_k_stderr),
            numfmt::pm(self.duv, self.duv_stderr),
            numfmt::pm(self.luminous_lm, self.luminous_lm_stderr),
            numfmt::pm(self.ra, self.ra_stderr),
            numfmt::pm(self.r9, self.r9_stderr),
            numfmt::pm(self.tm30_rf, self.tm30_rf_stderr),
            numfmt::pm(self.tm30_rg, self.tm30_rg_stderr)
        )
    }
}
