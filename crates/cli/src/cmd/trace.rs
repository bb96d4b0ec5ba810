//! `stokes trace SCENE`: trace photons into a `.tally` file — resumable,
//! shardable, interruptible, and bitwise reproducible (see `trace::runner`).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{bail, Context, Result};
use tally::Mode;
use tally::{RunInfo, Tally, TallyHeader};
use trace::runner::{self, Progress, RunObserver, RunOptions, Shard};
use trace::transport::Transport;

use crate::files;
use crate::scene::{self, SceneArgs};
use crate::trace_setup::{self, GeometryChoice, TraceInputs};

const LONG_HELP: &str = "\
Photons run in batches of --batch-photons; batch b always uses the random
stream of (seed, b), so the same seed and photon count give the same tally
bytes whatever --threads, --shard or interruptions. --photons is rounded up
to whole batches.

Re-running on an existing tally of the same run (same scene and overrides,
.spectra, .ply, seed, mode) continues it: after Ctrl-C, or to a larger
--photons. A tally of anything else is refused. Ctrl-C finishes the batches
in flight, saves, and exits with status 130; the tally is also saved every
--checkpoint-s seconds, so even a kill -9 keeps the last checkpoint. Where
stderr is not a terminal (a batch job's log), each checkpoint prints a
progress line there instead of the bar.

One process writes a tally at a time: it holds an exclusive lock on
<tally>.lock (which names it) for the whole run, and a second `stokes trace`
on the same tally, of another shard or seed, is refused with exit status 2.

Next to the tally, <tally>.run.json records wall-clock time, threads, host
and photons/s (kept out of the tally so that it stays reproducible).";

/// The flags of a trace, one definition shared by `stokes trace`, `stokes
/// run` and `stokes optimize` (which pass them on to `stokes trace`).
#[derive(Debug, Clone, clap::Args)]
pub struct TraceFlags {
    /// Photons in the finished tally, at most 4000000000 (2e6 = 2000000) [default: run.photons of the scene].
    #[arg(long, value_name = "N", value_parser = parse_count)]
    pub photons: Option<u64>,
    /// Seed of the random streams [default: run.seed of the scene].
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// Transport mode [default: run.mode of the scene, else mono — the more efficient for d, see `stokes bench`].
    #[arg(long, value_name = "MODE", value_parser = mode_parser())]
    pub mode: Option<Mode>,
    /// Worker threads, 0 = all cores (more than the cores or the batches are not started).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub threads: usize,
    /// Photons per batch, fixed for a tally [default: the existing tally's,
    /// else photons/32 rounded up, at most 10000: up to 320000 photons that
    /// makes at most 32 batches (31 or 32 from 1000 photons, fewer for tiny
    /// runs: 100 photons are 25 batches of 4), above it more than 32].
    #[arg(long, value_name = "N", value_parser = parse_count)]
    pub batch_photons: Option<u64>,
    /// Cap geometry to trace in.
    #[arg(long, value_enum, default_value_t = GeometryChoice::Auto)]
    pub geometry: GeometryChoice,
    /// Also tally the curve: reweight every photon to N scale factors from
    /// A to B of the first particle component's volume fraction (mono only;
    /// `stokes analyze` writes curve.csv) [default: run.reweight of the scene, else none].
    #[arg(long, value_name = "A..B:N", value_parser = parse_reweight)]
    pub reweight: Option<ScaleGrid>,
    /// With --reweight: this run is one anchor of a curve combined per
    /// photon by the balance heuristic (multiple importance sampling) from
    /// one run at each of these volume fractions, its --concentration among
    /// them, e.g. 0.01,0.05,0.11,0.19; `stokes curve` sums the anchors'
    /// runs [default: run.reweight_anchors of the scene, else none].
    #[arg(long, value_name = "C1,C2,…", value_delimiter = ',', num_args = 1)]
    pub reweight_anchors: Option<Vec<f64>>,
    /// Also keep the image channel and the polar-angle sums per block of
    /// batches (batch b in block b mod N, 2 … 256; 16 is a good choice) so
    /// `stokes analyze` gives the spot figures and angular.csv standard
    /// errors; 0 = none [default: tally.spot_blocks of the scene, else 0].
    #[arg(long, value_name = "N")]
    pub spot_blocks: Option<usize>,
}

/// A `--reweight` grid: its text and its factors.
#[derive(Debug, Clone, PartialEq)]
pub struct ScaleGrid {
    pub text: String,
    pub scales: Vec<f64>,
}

fn parse_reweight(s: &str) -> Result<ScaleGrid, String> {
    Ok(ScaleGrid {
        text: s.to_string(),
        scales: tally::reweight::parse_scale_grid(s)?,
    })
}

/// A count written as an integer (`2000000`) or in exponent form (`2e6`).
fn parse_count(s: &str) -> Result<u64, String> {
    if let Ok(n) = s.parse::<u64>() {
        return Ok(n);
    }
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && x >= 0.0 && x.fract() == 0.0 && x < u64::MAX as f64 => {
            Ok(x as u64)
        }
        _ => Err(format!(
            "`{s}` is not a whole number ≥ 0 (write e.g. 2000000 or 2e6)"
        )),
    }
}

fn mode_parser() -> impl clap::builder::TypedValueParser<Value = Mode> {
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new([Mode::Poly.as_str(), Mode::Mono.as_str()])
        .map(|s| s.parse::<Mode>().expect("a possible value"))
}

/// What the flags and the scene say about a trace.
#[derive(Debug, Clone)]
pub struct Resolved {
    pub photons: u64,
    pub seed: u64,
    pub mode: Mode,
    /// The reweighting factors, if any (mono only: checked here).
    pub reweight: Option<Vec<f64>>,
    /// The volume fractions of the anchor runs this run is one of
    /// (`--reweight-anchors`; only with `reweight`, checked here).
    pub reweight_anchors: Option<Vec<f64>>,
    /// Blocks of the spot-and-angle section (`SPOTBLKS`), 0 = none.
    pub spot_blocks: usize,
}

impl TraceFlags {
    /// The flags as `stokes trace` arguments.
    pub fn to_args(&self) -> Vec<std::ffi::OsString> {
        let mut a: Vec<std::ffi::OsString> = Vec::new();
        let mut push = |k: &str, v: Option<String>| {
            if let Some(v) = v {
                a.push(k.into());
                a.push(v.into());
            }
        };
        push("--photons", self.photons.map(|v| v.to_string()));
        push("--seed", self.seed.map(|v| v.to_string()));
        push("--mode", self.mode.map(|m| m.as_str().to_string()));
        push("--threads", Some(self.threads.to_string()));
        push("--batch-photons", self.batch_photons.map(|v| v.to_string()));
        let geometry = clap::ValueEnum::to_possible_value(&self.geometry).expect("not skipped");
        push("--geometry", Some(geometry.get_name().to_string()));
        push("--reweight", self.reweight.as_ref().map(|g| g.text.clone()));
        push(
            "--reweight-anchors",
            self.reweight_anchors.as_ref().map(|a| {
                a.iter()
                    .map(|c| c.to_string())
                    .collect::<Vec<_>>()
                    .join(",")
            }),
        );
        push("--spot-blocks", self.spot_blocks.map(|n| n.to_string()));
        a
    }

    /// Photons, seed and mode from the flags, else the scene; checks the
    /// run's size ([`runner::check_run_size`]) with `--batch-photons` or
    /// the default (an existing tally may fix another batch size: checked
    /// again when it is read). Everything a trace needs to know about its
    /// flags, before any file is written.
    pub fn resolve(&self, loaded: &scene::LoadedScene) -> Result<Resolved> {
        let spec = &loaded.spec;
        let photons = self.photons.unwrap_or(spec.run.photons);
        let seed = self.seed.unwrap_or(spec.run.seed);
        let mode = match (self.mode, spec.run.mode.as_deref()) {
            (Some(m), _) => m,
            (None, Some(s)) => s
                .parse::<Mode>()
                .map_err(|e| anyhow::anyhow!("{}: run.mode: {e}", loaded.path.display()))?,
            // The mode the efficiency benchmark favours (see Mode::DEFAULT).
            (None, None) => Mode::DEFAULT,
        };
        let batch = self
            .batch_photons
            .unwrap_or_else(|| runner::default_batch_photons(photons));
        runner::check_run_size(photons, batch).map_err(|e| {
            let from_scene = if self.photons.is_none() {
                format!(" (run.photons of {})", loaded.path.display())
            } else {
                String::new()
            };
            anyhow::anyhow!("{e}{from_scene}")
        })?;
        let reweight = match (&self.reweight, &spec.run.reweight) {
            (Some(g), _) => Some(g.scales.clone()),
            (None, Some(text)) => Some(
                tally::reweight::parse_scale_grid(text)
                    .map_err(|e| anyhow::anyhow!("{}: run.reweight: {e}", loaded.path.display()))?,
            ),
            (None, None) => None,
        };
        if reweight.is_some() && mode == Mode::Poly {
            bail!(
                "--reweight (run.reweight of {}) works in mono mode only: a poly packet's \
                 spectral tracking draws its flights from a majorant and its losses by \
                 spectrum-averaged roulette, both of which depend on the particle fraction, \
                 so the per-path weight would be a whole spectrum per scale factor (not \
                 derived here). Fix: add --mode mono, or drop --reweight",
                loaded.path.display()
            );
        }
        let reweight_anchors = self
            .reweight_anchors
            .clone()
            .or_else(|| spec.run.reweight_anchors.clone());
        if let Some(a) = &reweight_anchors {
            let from = if self.reweight_anchors.is_some() {
                "--reweight-anchors".to_string()
            } else {
                format!("run.reweight_anchors of {}", loaded.path.display())
            };
            if reweight.is_none() {
                bail!(
                    "{from} makes this run one anchor of a reweighted curve, and it has no \
                     --reweight (or run.reweight): add --reweight A..B:N, the factors of \
                     every point of the curve"
                );
            }
            tally::reweight::check_anchor_fractions(a)
                .map_err(|e| anyhow::anyhow!("{from}: {e}"))?;
        }
        let spot_blocks = self.spot_blocks.unwrap_or(spec.tally.spot_blocks as usize);
        if spot_blocks != 0 && !(2..=tally::MAX_SPOT_BLOCKS).contains(&spot_blocks) {
            bail!(
                "--spot-blocks {spot_blocks} (or tally.spot_blocks of {}): give 0 (none) or \
                 2 … {} blocks of batches (16 is a good choice)",
                loaded.path.display(),
                tally::MAX_SPOT_BLOCKS
            );
        }
        Ok(Resolved {
            photons,
            seed,
            mode,
            reweight,
            reweight_anchors,
            spot_blocks,
        })
    }
}

/// The mixture of a run at volume fraction `c0` that is one anchor of
/// `anchors` (volume fractions, checked): factors cₖ/c₀ (exactly 1 for its
/// own) and equal photon shares.
fn mixture_of(anchors: &[f64], c0: Option<f64>, scene: &Path) -> Result<tally::reweight::Mixture> {
    let list = anchors
        .iter()
        .map(|c| c.to_string())
        .collect::<Vec<_>>()
        .join(",");
    let c0 = c0.ok_or_else(|| {
        anyhow::anyhow!(
            "--reweight-anchors {list}: {} has no particle component",
            scene.display()
        )
    })?;
    let own = anchors
        .iter()
        .position(|&c| (c - c0).abs() <= tally::reweight::SAME_ANCHOR_RTOL * c0)
        .ok_or_else(|| {
            anyhow::anyhow!(
                "this run's volume fraction {c0} is not one of --reweight-anchors {list}: \
                 trace each anchor as one run with its --concentration, or add {c0} to the anchors"
            )
        })?;
    let factors = anchors
        .iter()
        .enumerate()
        .map(|(k, c)| if k == own { 1.0 } else { c / c0 })
        .collect();
    let shares = vec![1.0 / anchors.len() as f64; anchors.len()];
    tally::reweight::Mixture::new(factors, shares)
        .map_err(|e| anyhow::anyhow!("--reweight-anchors {list}: {e}"))
}

/// Trace photons through a scene into a tally (see LONG_HELP).
#[derive(Debug, clap::Args)]
#[command(after_long_help = LONG_HELP)]
pub struct Args {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Output tally [default: <scene stem>.tally in the current directory].
    #[arg(short = 'o', long = "output", value_name = "FILE.tally")]
    pub output: Option<PathBuf>,
    /// Optical data from `stokes spectra` [default: the output path with
    /// extension .spectra].
    #[arg(long, value_name = "FILE.spectra")]
    pub spectra: Option<PathBuf>,
    /// Meshes from `stokes mesh` [default: the output path with extension
    /// .ply]; unused with --geometry analytic.
    #[arg(long, value_name = "FILE.ply")]
    pub mesh: Option<PathBuf>,
    #[command(flatten)]
    pub flags: TraceFlags,
    /// Trace only shard I of N: the batches b with b mod N = I; merge the
    /// shards with `stokes merge`.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<Shard>,
    /// Seconds between checkpoints (atomic rewrites of the tally).
    #[arg(long, value_name = "SECONDS", default_value_t = 10.0)]
    pub checkpoint_s: f64,
    /// No progress bar or summary line.
    #[arg(short, long)]
    pub quiet: bool,
}

/// Set by Ctrl-C (and SIGTERM); a second Ctrl-C exits at once.
static STOP: AtomicBool = AtomicBool::new(false);

fn install_ctrlc() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let r = ctrlc::set_handler(|| {
            if STOP.swap(true, Ordering::SeqCst) {
                eprintln!("\nstokes: second interrupt, exiting now (the last checkpoint is intact)");
                std::process::exit(130);
            }
            eprintln!("\nstokes: interrupted; finishing the batches in flight and saving (Ctrl-C again to quit now)");
        });
        if let Err(e) = r {
            eprintln!("warning: cannot catch Ctrl-C ({e}); an interrupt loses work since the last checkpoint");
        }
    });
}

fn producer() -> String {
    format!("stokes {}", env!("CARGO_PKG_VERSION"))
}

pub(crate) fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .or_else(|_| std::fs::read_to_string("/etc/hostname"))
        .map(|s| s.trim().to_string())
        .ok()
        .filter(|s| !s.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "unknown".into())
}

fn default_output(scene: &Path) -> PathBuf {
    let stem = scene
        .file_stem()
        .map(|s| s.to_os_string())
        .unwrap_or_else(|| "scene".into());
    PathBuf::from(stem).with_extension("tally")
}

/// Writes checkpoints and draws progress: a bar on a terminal, else (a batch
/// job's log, a pipe) one line per checkpoint when `log_lines`.
struct CliObserver<'a> {
    path: &'a Path,
    bar: Option<indicatif::ProgressBar>,
    log_lines: bool,
    last: Option<Progress>,
}

impl RunObserver for CliObserver<'_> {
    fn progress(&mut self, p: &Progress) {
        if let Some(bar) = &self.bar {
            bar.set_position(p.photons_done);
        }
        self.last = Some(*p);
    }
    fn checkpoint(&mut self, tally: &Tally) -> Result<(), String> {
        tally::write_tally_file(self.path, tally).map_err(|e| e.to_string())?;
        if let (true, Some(p)) = (self.log_lines, &self.last) {
            let rate = p.photons_done as f64 / p.elapsed.as_secs_f64().max(1e-9);
            let left_s = p.photons_todo.saturating_sub(p.photons_done) as f64 / rate.max(1e-9);
            eprintln!(
                "{}: checkpoint, {} of {} photons of this run ({:.0} %), {:.0} photons/s, about {:.0} s left",
                self.path.display(),
                p.photons_done,
                p.photons_todo,
                100.0 * p.photons_done as f64 / p.photons_todo.max(1) as f64,
                rate,
                left_s
            );
        }
        Ok(())
    }
}

/// Who holds a tally's lock: written into `<tally>.lock`.
pub(crate) fn lock_holder(command: &str) -> String {
    format!(
        "`stokes {command}` (pid {} on {})",
        std::process::id(),
        host_name()
    )
}

pub fn run(args: Args) -> Result<()> {
    let loaded = scene::load_scene(&args.scene)?;
    let spec = &loaded.spec;
    let out_path = args
        .output
        .clone()
        .unwrap_or_else(|| default_output(&args.scene.scene));
    let spectra_path = args
        .spectra
        .clone()
        .unwrap_or_else(|| trace_setup::with_extension(&out_path, "spectra"));
    let mesh_path = args
        .mesh
        .clone()
        .unwrap_or_else(|| trace_setup::with_extension(&out_path, "ply"));
    let Resolved {
        photons,
        seed,
        mode,
        reweight,
        reweight_anchors,
        spot_blocks,
    } = args.flags.resolve(&loaded)?;
    let shard = args.shard.unwrap_or(Shard::ALL);
    if !(args.checkpoint_s.is_finite() && args.checkpoint_s >= 0.0) {
        bail!(
            "--checkpoint-s must be a non-negative number of seconds, got {}",
            args.checkpoint_s
        );
    }
    let sidecar = tally::sidecar_path(&out_path);
    let inputs = [spectra_path.as_path(), mesh_path.as_path()];
    files::guard_scene_output(&out_path, files::Kind::Tally, &loaded, &inputs)?;
    files::guard_scene_output(&sidecar, files::Kind::Json, &loaded, &inputs)?;
    // One writer per tally, for the whole run; then a failed save shows now,
    // not at the first checkpoint.
    let _lock = tally::TallyLock::acquire(&out_path, &lock_holder("trace"))?;
    // From here on an interrupt saves what is done and releases the lock
    // (one during the setup below stops the run before its first batch).
    install_ctrlc();
    tally::check_writable(&out_path).context("the tally could not be saved there")?;

    let prepared = trace_setup::prepare(&TraceInputs {
        loaded: &loaded,
        spectra_path: &spectra_path,
        mesh_path: &mesh_path,
        geometry: args.flags.geometry,
    })?;

    let existing = if out_path.exists() {
        let t = tally::read_tally_file(&out_path).map_err(|e| {
            anyhow::anyhow!(
                "{e}\n(the output exists but cannot be continued: delete it or choose another -o)"
            )
        })?;
        Some(t)
    } else {
        None
    };
    let batch_photons = match (args.flags.batch_photons, &existing) {
        (Some(b), _) => b,
        (None, Some(t)) => t.header.batch_photons,
        (None, None) => runner::default_batch_photons(photons),
    };
    runner::check_run_size(photons, batch_photons).map_err(|e| {
        anyhow::anyhow!(
            "{e} ({} was traced with {batch_photons} photons per batch)",
            out_path.display()
        )
    })?;
    let mixture = reweight_anchors
        .as_deref()
        .map(|a| mixture_of(a, prepared.volume_fraction, &loaded.path))
        .transpose()?;
    let optics = &prepared.scene.optics;
    let header = TallyHeader {
        scene_hash: prepared.scene_hash,
        scene_name: spec.name.clone(),
        seed,
        mode,
        batch_photons,
        grid_nm: optics.grid.centers_nm().to_vec(),
        layout: prepared.scene.tally_layout.clone(),
        power_in_w: prepared.scene.source.power_w,
        source_photon_pdf: optics.source_photon_pdf.clone(),
        volume_fraction: prepared.volume_fraction,
        producer: producer(),
    };
    // What the reweighted tallies keep beyond buckets and spectra: the
    // mixture, the reflector's bucket, the far-field's θ rings (with the
    // far-field section's own projections; only computed when reweighting).
    let parts = tally::reweight::ReweightParts {
        mixture,
        reflector: spec.reflector.is_some(),
        rings: match (&spec.farfield, &reweight) {
            (Some(f), Some(_)) => Some(tally::reweight::RingProjections {
                theta_bins: f
                    .theta_bins()
                    .ok_or_else(|| anyhow::anyhow!("farfield.theta_step_deg must divide 180°"))?,
                weights: analyze::farfield::projection_weights(&header)?,
            }),
            _ => None,
        },
    };
    let resumed = existing.is_some();
    let tally = match existing {
        Some(t) => {
            if let Some(what) = t.header.mismatch(&header) {
                bail!(
                    "{} is a tally of another run: it differs in {what}.\n\
                     Delete it to start over, or choose another -o.",
                    out_path.display()
                );
            }
            let had = t.sections.reweight.as_ref().map(|r| r.scales.clone());
            if had != reweight {
                bail!(
                    "{} was traced {}, this run asks {}: continue it with the same \
                     --reweight (or run.reweight), or choose another -o",
                    out_path.display(),
                    had.as_ref()
                        .map_or("without --reweight".to_string(), |s| format!(
                            "with {} reweighting factors from {} to {}",
                            s.len(),
                            s[0],
                            s[s.len() - 1]
                        )),
                    reweight
                        .as_ref()
                        .map_or("for none".to_string(), |s| format!(
                            "for {} factors from {} to {}",
                            s.len(),
                            s[0],
                            s[s.len() - 1]
                        ))
                );
            }
            let had = t
                .sections
                .reweight
                .as_ref()
                .and_then(|r| r.parts.mixture.clone());
            let mixture = &parts.mixture;
            if had.as_ref().map(|m| &m.anchors) != mixture.as_ref().map(|m| &m.anchors) {
                bail!(
                    "{} was traced {}, this run asks {}: continue it with the same \
                     --reweight-anchors (or run.reweight_anchors), or choose another -o",
                    out_path.display(),
                    had.map_or("as no anchor of a curve".to_string(), |m| format!(
                        "as one of {} anchors (factors {:?} of its volume fraction)",
                        m.anchors.len(),
                        m.anchors
                    )),
                    mixture.as_ref().map_or("for none".to_string(), |m| format!(
                        "for {} anchors (factors {:?})",
                        m.anchors.len(),
                        m.anchors
                    ))
                );
            }
            if let Some(r) = &t.sections.reweight {
                if r.parts != parts {
                    let keeps = |p: &tally::reweight::ReweightParts| {
                        format!(
                            "{} reflector bucket and {} far-field rings",
                            if p.reflector { "a" } else { "no" },
                            p.rings.as_ref().map_or(0, |r| r.theta_bins)
                        )
                    };
                    bail!(
                        "{}'s reweighted tallies keep {}, this scene's would keep {} (a tally \
                         of an earlier stokes, or another [reflector] or [farfield]): delete it \
                         to start over, or choose another -o",
                        out_path.display(),
                        keeps(&r.parts),
                        keeps(&parts)
                    );
                }
            }
            let had = t.sections.spot_blocks.as_ref().map_or(0, |s| s.blocks);
            if had != spot_blocks {
                bail!(
                    "{} was traced with --spot-blocks {had}, this run asks {spot_blocks}: \
                     continue it with the same --spot-blocks (or tally.spot_blocks), or \
                     choose another -o",
                    out_path.display()
                );
            }
            t
        }
        None => {
            let n_bins = header.layout.n_bins;
            let mut t = new_tally(header, spec, spot_blocks)?;
            t.sections.reweight = reweight
                .clone()
                .map(|s| tally::reweight::Reweight::new(s, n_bins).with_parts(parts.clone()));
            t
        }
    };

    let nb = runner::n_batches(photons, batch_photons);
    let todo = runner::missing_batches(&tally, nb, shard);
    let shard_note = if shard == Shard::ALL {
        String::new()
    } else {
        format!(" (shard {shard})")
    };
    if nb * batch_photons != photons && !args.quiet {
        eprintln!(
            "note: --photons {photons} rounded up to {} batches of {batch_photons} = {} photons",
            nb,
            nb * batch_photons
        );
    }
    // The resolved scene beside the tally (for metrics.json), before the
    // first checkpoint so that an interrupted tally has it too.
    crate::scene_params::write_for(&out_path, spec, &prepared.scene_hash)?;
    if todo.is_empty() {
        if !resumed {
            tally::write_tally_file(&out_path, &tally)?;
        }
        if !args.quiet {
            eprintln!(
                "{}: already holds {} photons{shard_note}, nothing to trace",
                out_path.display(),
                tally.photons()
            );
        }
        return Ok(());
    }
    let threads = runner::useful_threads(args.flags.threads, todo.len());
    if args.flags.threads > threads && !args.quiet {
        eprintln!(
            "note: --threads {} capped to {threads} (the cores, or the {} batches to trace)",
            args.flags.threads,
            todo.len()
        );
    }

    let transport = Transport::new(prepared.scene).and_then(|t| match &reweight {
        Some(s) => t.with_reweight(s.clone(), parts.clone()),
        None => Ok(t),
    });
    let transport = transport.with_context(|| {
        format!(
            "cannot trace {} with {}{}",
            loaded.path.display(),
            spectra_path.display(),
            if args.flags.geometry != GeometryChoice::Analytic {
                format!(" and {}", mesh_path.display())
            } else {
                String::new()
            }
        )
    })?;
    let todo_photons = todo.len() as u64 * batch_photons;
    let bar = (!args.quiet && std::io::stderr().is_terminal()).then(|| {
        let bar = indicatif::ProgressBar::new(todo_photons);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {wide_bar} {human_pos}/{human_len} photons  {rate}  ETA {eta}",
            )
            .expect("valid template")
            // `{per_sec}` would print "374,418.8219/s": three digits and a unit.
            .with_key("rate", |s: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
                let _ = write!(w, "{}photons/s", analyze::numfmt::si3(s.per_sec()) + " ");
            }),
        );
        bar.enable_steady_tick(Duration::from_millis(200));
        bar
    });
    let log_lines = !args.quiet && bar.is_none();
    let mut observer = CliObserver {
        path: &out_path,
        bar,
        log_lines,
        last: None,
    };
    let opts = RunOptions {
        threads,
        checkpoint_interval: Duration::from_secs_f64(args.checkpoint_s),
    };
    let before = tally.photons();
    let outcome = runner::run_batches(
        tally,
        &todo,
        |rng, n, out| transport.trace_batch(mode, rng, n, out),
        &opts,
        &STOP,
        &mut observer,
    )
    .with_context(|| format!("tracing {}", out_path.display()))?;
    if let Some(bar) = &observer.bar {
        bar.finish_and_clear();
    }
    tally::write_tally_file(&out_path, &outcome.tally)?;

    let elapsed = outcome.elapsed.as_secs_f64();
    let previous_s = if resumed {
        run_record(&out_path).map_or(0.0, |i| i.elapsed_s)
    } else {
        0.0
    };
    let rate = outcome.photons_traced as f64 / elapsed.max(1e-9);
    let info = RunInfo {
        elapsed_s: previous_s + elapsed,
        elapsed_s_last_run: elapsed,
        photons_last_run: outcome.photons_traced,
        photons_per_s: rate,
        photons_total: outcome.tally.photons(),
        threads: outcome.threads,
        host: host_name(),
        producer: producer(),
    };
    tally::write_run_sidecar(&out_path, &info)?;
    if !args.quiet {
        eprintln!(
            "{}: traced {} photons{shard_note} in {:.2} s ({:.0} photons/s, {} thread(s), {} mode); the tally holds {} photons{}",
            out_path.display(),
            outcome.photons_traced,
            elapsed,
            rate,
            outcome.threads,
            mode.as_str(),
            outcome.tally.photons(),
            if before > 0 { format!(" ({before} before)") } else { String::new() }
        );
    }
    if outcome.interrupted {
        return Err(crate::cmd::Interrupted(format!(
            "{} saved with {} photons; run the same command again to continue",
            out_path.display(),
            outcome.tally.photons()
        ))
        .into());
    }
    Ok(())
}

/// The sidecar `<tally>.run.json` of `tally_path` when there is one; a
/// sidecar that cannot be read is reported on stderr and treated as absent
/// (it records only the run's cost, never photons).
pub fn run_record(tally_path: &Path) -> Option<RunInfo> {
    tally::read_run_sidecar(tally_path).unwrap_or_else(|e| {
        eprintln!("warning: {e}; its time is left out");
        None
    })
}

/// A new, empty tally of `header` with the optional sections `spec` asks
/// for (`[farfield]`: the far-field with stokes' projections; `spot_blocks`
/// > 0: the spot-and-angle blocks with stokes' projections).
fn new_tally(
    header: TallyHeader,
    spec: &crate::scene::SceneSpec,
    spot_blocks: usize,
) -> Result<Tally> {
    let mut tally = Tally::new(header);
    if spot_blocks > 0 {
        let (weights, image) = analyze::spot_errors::projection_weights(&tally.header)?;
        tally.sections.spot_blocks = Some(
            tally::SpotBlocks::new(spot_blocks, &tally.header, &weights, image)
                .map_err(|e| anyhow::anyhow!("--spot-blocks: {e}"))?,
        );
    }
    if spec.reflector.is_some() {
        tally.sections.reflector = Some(tally::ReflectorAbsorbed::default());
    }
    if let Some(f) = &spec.farfield {
        let theta_bins = f
            .theta_bins()
            .ok_or_else(|| anyhow::anyhow!("farfield.theta_step_deg must divide 180°"))?;
        let weights = analyze::farfield::projection_weights(&tally.header)?;
        let n = tally.header.layout.n_bins;
        tally.sections.farfield = Some(
            tally::FarField::new(theta_bins, f.phi_bins as usize, n, weights)
                .map_err(|e| anyhow::anyhow!("farfield: {e}"))?,
        );
    }
    Ok(tally)
}
