//! `stokes analyze TALLY -o DIR`: a tally → `metrics.json`, `spectra.csv`,
//! `angular.csv`, `image.exr`, `image.png` (formats: `analyze::output`), and
//! a short summary table on stdout.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

const LONG_HELP: &str = "\
Outputs (written all or nothing: every file is written in full before the
first replaces an older one; metrics.json last):
  metrics.json  every number (keys and units: docs/reference.md), each headline
                value with a _stderr (batch means over >= 20 groups of batches)
  spectra.csv   wavelength_nm,top,side,bottom: photons per nm per launched photon;
                top_w_per_nm,side_w_per_nm,bottom_w_per_nm: W/nm per W of source
  angular.csv   colour over polar angle: power_w, x, y, u', v', CCT, Duv, delta u'v'
                (and a _stderr column for each when traced with --spot-blocks,
                which also gives the spot.* figures their _stderr)
  image.exr     the top face: OpenEXR spectral layout (S0.<lambda>nm channels,
                per-nm spectral radiance W.m^-2.sr^-1.nm^-1) + linear sRGB R,G,B + X,Y,Z
  image.png     sRGB rendering, normalised to its own maximum
elapsed_s is read from the sidecar <TALLY>.run.json when it exists.";

/// Analyze a tally (see LONG_HELP).
#[derive(Debug, clap::Args)]
#[command(after_long_help = LONG_HELP)]
pub struct Args {
    /// The tally written by `stokes trace` (or `stokes merge`).
    pub tally: PathBuf,
    /// Output directory [default: the tally's directory].
    #[arg(short = 'o', long = "output", value_name = "DIR")]
    pub output: Option<PathBuf>,
    /// No summary table.
    #[arg(short, long)]
    pub quiet: bool,
    /// Testing aid: write a synthetic toy-LED tally (known answers) to TALLY
    /// instead of analysing it.
    #[arg(long, hide = true)]
    pub write_synthetic_tally: bool,
    /// With --write-synthetic-tally: photons.
    #[arg(long, hide = true, default_value_t = 200_000)]
    pub synthetic_photons: u64,
    /// With --write-synthetic-tally: image pixels.
    #[arg(long, hide = true, default_value_t = 32)]
    pub synthetic_pixels: usize,
    /// With --write-synthetic-tally: fraction of blue among escaping photons.
    #[arg(long, hide = true, default_value_t = 0.3)]
    pub synthetic_blue_fraction: f64,
    /// With --write-synthetic-tally: the volume fraction put in the header.
    #[arg(long, hide = true, default_value_t = 0.12)]
    pub synthetic_volume_fraction: f64,
    /// With --write-synthetic-tally: weight of the square part of the spot.
    #[arg(long, hide = true, default_value_t = 0.8)]
    pub synthetic_square_weight: f64,
    /// With --write-synthetic-tally: seed.
    #[arg(long, hide = true, default_value_t = 1)]
    pub synthetic_seed: u64,
}

pub fn run(args: Args) -> Result<()> {
    if args.write_synthetic_tally {
        let led = analyze::synthetic::SyntheticLed {
            photons: args.synthetic_photons,
            pixels: args.synthetic_pixels,
            blue_fraction: args.synthetic_blue_fraction,
            volume_fraction: Some(args.synthetic_volume_fraction),
            square_weight: args.synthetic_square_weight,
            seed: args.synthetic_seed,
            ..Default::default()
        };
        crate::files::guard_output(&args.tally, crate::files::Kind::Tally, &[])?;
        let bytes = tally::write_tally_bytes(&led.tally());
        return analyze::output::atomic_write(&args.tally, &bytes).map_err(Into::into);
    }
    let out = args
        .output
        .clone()
        .unwrap_or_else(|| match args.tally.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        });
    let analysis = analyze_file(&args.tally)?;
    crate::files::output_dir(&out)?;
    let inputs = [args.tally.clone(), tally::sidecar_path(&args.tally)];
    for (p, kind) in crate::files::analysis_outputs(&out) {
        crate::files::guard_output(&p, kind, &inputs)?;
    }
    analyze::output::write_analysis(&analysis, &out).with_context(|| {
        format!(
            "cannot write the analysis of {} into {}",
            args.tally.display(),
            out.display()
        )
    })?;
    if analysis.farfield.is_none() {
        // Far-field files of an earlier analysis (checked ours above) would
        // not belong to this tally.
        for name in analyze::output::FARFIELD_FILES {
            let p = out.join(name);
            if p.is_file() {
                std::fs::remove_file(&p)
                    .with_context(|| format!("cannot remove the stale {}", p.display()))?;
            }
        }
    }
    let curve = write_curve_of(&args.tally, &out)?;
    if !args.quiet {
        crate::files::print(&format!(
            "{}{}wrote {}/{{metrics.json, spectra.csv, angular.csv, image.exr, image.png{}{}}}\n",
            summary_table(&analysis.metrics),
            curve.as_ref().map_or("", |c| c.summary.as_str()),
            out.display(),
            if analysis.farfield.is_some() {
                ", farfield.csv, color_over_angle.csv, farfield.ies, farfield.ldt"
            } else {
                ""
            },
            curve.as_ref().map_or("", |c| c.files)
        ))?;
    }
    Ok(())
}

/// What [`write_curve_of`] did: its summary line and the files it wrote
/// (", curve.csv, …" for the analyze summary; empty when it wrote none).
pub struct CurveWritten {
    pub summary: String,
    pub files: &'static str,
}

/// The files [`write_curve_into`] writes for `curve`, as ", a, b, …".
pub fn curve_file_list(curve: &analyze::curve::Curve) -> &'static str {
    if curve.ring_count().is_some() {
        ", curve.csv, curve_optimum.json, curve.svg, curve.png, curve_angle.{csv, svg, png}"
    } else {
        ", curve.csv, curve_optimum.json, curve.svg, curve.png"
    }
}

/// When the tally at `tally` is reweighted (`--reweight`), writes its
/// curve.csv, curve_optimum.json, its plot curve.svg/png and, with a
/// far-field, curve_angle.csv into `out`, and says so; for one anchor of
/// a mixture it writes nothing and says why.
pub fn write_curve_of(tally: &Path, out: &Path) -> Result<Option<CurveWritten>> {
    let t = tally::read_tally_file(tally)
        .with_context(|| format!("cannot analyze {}", tally.display()))?;
    let Some(r) = &t.sections.reweight else {
        return Ok(None);
    };
    if let (Some(m), Some(c0)) = (&r.parts.mixture, t.header.volume_fraction) {
        // Its tallies are its part of each point, not a curve by themselves.
        let anchors: Vec<String> = m.anchors.iter().map(|a| format!("{}", a * c0)).collect();
        return Ok(Some(CurveWritten {
            summary: format!(
                "  curve     not written: this run is the anchor {} of {} (--reweight-anchors {}); \
                 its reweighted tallies are its part of each point: `stokes curve` of all {} runs \
                 gives the curve\n",
                c0,
                anchors.len(),
                anchors.join(","),
                anchors.len()
            ),
            files: "",
        }));
    }
    guard_curve_outputs(out, &[tally.to_path_buf()])?;
    let curve = analyze::curve::curve(&t)
        .with_context(|| format!("cannot analyze the curve of {}", tally.display()))?;
    let summary = write_curve_into(&curve, out, &Default::default())?;
    Ok(Some(CurveWritten {
        summary,
        files: curve_file_list(&curve),
    }))
}

/// Refuses to write the curve's files (curve.csv, curve_optimum.json,
/// curve.svg, curve.png) into `out` unless safe ([`crate::files::guard_output`]).
pub fn guard_curve_outputs(out: &Path, inputs: &[PathBuf]) -> Result<()> {
    for name in analyze::output::curve::CURVE_FILES
        .into_iter()
        .chain(analyze::output::curve::CURVE_ANGLE_FILES)
    {
        let kind = match name.rsplit('.').next() {
            Some("csv") => crate::files::Kind::Csv("volume_fraction,"),
            Some("svg") => crate::files::Kind::Svg,
            Some("png") => crate::files::Kind::Png,
            _ => crate::files::Kind::Json,
        };
        crate::files::guard_output(&out.join(name), kind, inputs)?;
    }
    Ok(())
}

/// Writes curve.csv, curve_optimum.json and the plot of `curve` (with
/// `sweep`'s points beside it) into `out` (guarded by
/// [`guard_curve_outputs`]) and returns a summary line.
pub fn write_curve_into(
    curve: &analyze::curve::Curve,
    out: &Path,
    sweep: &analyze::output::curve::SweepOverlay,
) -> Result<String> {
    analyze::output::curve::write_curve(curve, out, sweep)
        .with_context(|| format!("cannot write the curve into {}", out.display()))?;
    // curve_angle.* of an earlier curve (checked ours by
    // guard_curve_outputs) would not belong to a curve without a far-field.
    for name in analyze::output::curve::CURVE_ANGLE_FILES {
        let stale = out.join(name);
        if curve.ring_count().is_none() && stale.is_file() {
            std::fs::remove_file(&stale)
                .with_context(|| format!("cannot remove the stale {}", stale.display()))?;
        }
    }
    let o = curve.optimum();
    let (first, last) = (&curve.points[0], &curve.points[curve.points.len() - 1]);
    Ok(format!(
        "  curve     {} points, volume fraction {:.2} … {:.2} %; optimum of d {}\n",
        curve.points.len(),
        100.0 * first.volume_fraction,
        100.0 * last.volume_fraction,
        match o {
            Ok(o) => format!(
                "at {} % (d = {}{})",
                pm(100.0 * o.x_opt, 100.0 * o.x_opt_stderr, 3),
                pm(o.y_opt, o.y_opt_stderr, 4),
                if o.inside {
                    ""
                } else {
                    ", at the end of the range"
                }
            ),
            Err(e) => format!("not found: {e}"),
        }
    ))
}

/// Reads and analyses one tally file (with its sidecar's elapsed time).
pub fn analyze_file(tally: &Path) -> Result<analyze::Analysis> {
    let t = tally::read_tally_file(tally)
        .with_context(|| format!("cannot analyze {}", tally.display()))?;
    let elapsed = crate::cmd::trace::run_record(tally).map(|i| i.elapsed_s);
    let mut a = analyze::analyze(&t, elapsed)
        .with_context(|| format!("cannot analyze {}", tally.display()))?;
    a.metrics.scene_params = crate::scene_params::read_for(tally, &t.header.scene_hash);
    Ok(a)
}

/// `v ± e` rounded to the error (`digits` decimals when there is none).
fn pm(v: f64, e: f64, digits: usize) -> String {
    if e.is_finite() && e > 0.0 {
        analyze::numfmt::pm(v, e)
    } else {
        format!("{v:.digits$}")
    }
}

/// The human summary printed by `stokes analyze`.
pub fn summary_table(m: &analyze::metrics::Metrics) -> String {
    let mut s = String::new();
    let vf = m
        .volume_fraction
        .map(|f| format!("{:.2} %", 100.0 * f))
        .unwrap_or_else(|| "-".into());
    s += &format!(
        "{} ({} mode, {} photons, volume fraction {vf})\n",
        m.scene, m.mode, m.photons
    );
    let b = &m.buckets;
    s += &format!(
        "  buckets   top {:.4}  side {:.4}  bottom {:.4}  die {:.4}  substrate {:.4}  medium {:.4}  truncated {:.4}{}  (sum {:.6})\n",
        b.exit_top, b.exit_side, b.exit_bottom, b.absorbed_die, b.absorbed_substrate, b.absorbed_medium, b.truncated,
        if b.absorbed_reflector > 0.0 { format!("  reflector {:.4}", b.absorbed_reflector) } else { String::new() },
        b.sum
    );
    let c = &m.center;
    s += &format!(
        "  center    R {}  G {}  B {} (W/mm² per W of source power)  d {}\n",
        pm(c.R, c.R_stderr, 4),
        pm(c.G, c.G_stderr, 4),
        pm(c.B, c.B_stderr, 4),
        pm(c.d, c.d_stderr, 4)
    );
    let t = &m.top;
    s += &format!(
        "  top       x {}  y {}  CCT {} K  Duv {}  {} lm  {} W\n",
        pm(t.x, t.x_stderr, 4),
        pm(t.y, t.y_stderr, 4),
        pm(t.cct_k, t.cct_k_stderr, 0),
        pm(t.duv, t.duv_stderr, 4),
        pm(t.luminous_lm, t.luminous_lm_stderr, 2),
        pm(t.radiant_w, t.radiant_w_stderr, 4)
    );
    s += &if t.ra.is_finite() || t.tm30_rf.is_finite() {
        let q = |v: f64, e: f64| {
            if v.is_finite() {
                pm(v, e, 1)
            } else {
                "-".into()
            }
        };
        format!(
            "  rendering Ra {}  R9 {}  TM-30 Rf {}  Rg {}\n",
            q(t.ra, t.ra_stderr),
            q(t.r9, t.r9_stderr),
            q(t.tm30_rf, t.tm30_rf_stderr),
            q(t.tm30_rg, t.tm30_rg_stderr)
        )
    } else {
        "  rendering Ra, R9, TM-30: undefined (the top light has no CCT)\n".into()
    };
    if let Some(b) = &m.bin {
        s += &format!(
            "  bin       ANSI C78.377-2017 {}, {} steps from the {} centre\n",
            if b.ansi == "outside" {
                "outside every quadrangle"
            } else {
                &b.ansi
            },
            pm(b.sdcm, b.sdcm_stderr, 1),
            b.nearest
        );
    }
    let p = &m.power;
    s += &format!(
        "  power     in {:.4} W  out {:.4} W  Stokes loss {:.4} W  efficiency {:.4} (out/in)\n",
        p.in_w, p.out_w, p.stokes_loss_w, p.efficiency
    );
    let sp = &m.spot;
    s += &match (
        sp.squareness_stderr,
        sp.half_max_area_mm2_stderr,
        sp.rms_radius_mm_stderr,
    ) {
        (Some(qe), Some(ae), Some(re)) => format!(
            "  spot      {} (squareness {}, half-max area {} mm², rms radius {} mm)\n",
            sp.shape,
            pm(sp.squareness, qe, 2),
            pm(sp.half_max_area_mm2, ae, 3),
            pm(sp.rms_radius_mm, re, 3)
        ),
        _ => format!(
            "  spot      {} (squareness {:.2}, half-max area {:.3} mm², rms radius {:.3} mm; \
             no standard errors: trace with --spot-blocks 16)\n",
            sp.shape, sp.squareness, sp.half_max_area_mm2, sp.rms_radius_mm
        ),
    };
    s += &format!(
        "  events    {} per photon",
        format_args!("{:.2}", m.events.per_photon)
    );
    if let Some(e) = m.elapsed_s {
        s += &format!("   traced in {e:.1} s");
    }
    s.push('\n');
    s
}
