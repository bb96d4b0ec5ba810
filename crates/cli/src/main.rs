//! `stokes` — one subcommand per pipeline stage (docs/reference.md). Stages talk only
//! through files; this binary is the I/O edge of the library crates.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// `print!` that returns an error instead of panicking ([`files::print`]).
macro_rules! out {
    ($($t:tt)*) => { $crate::files::print(&format!($($t)*)) };
}
/// `println!` that returns an error instead of panicking ([`files::print`]).
macro_rules! outln {
    ($($t:tt)*) => { $crate::files::print(&format!("{}\n", format_args!($($t)*))) };
}

mod cmd;
mod files;
mod scene_params;
mod trace_setup;

// The scene reader lives in the library target (shared with the fuzz targets).
use stokes::scene;

/// Spectral Monte Carlo photon tracing in fluorescent scattering media.
#[derive(Debug, Parser)]
#[command(name = "stokes", version, about, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Resolve every spectrum of a scene (and the Mie data) onto its grid → .spectra
    Spectra(cmd::spectra::Args),
    /// Mesh the cap and the die of a scene → .ply
    Mesh(cmd::mesh::Args),
    /// Trace photons → .tally (resumable, mergeable)
    Trace(cmd::trace::Args),
    /// Merge tallies of one scene into one
    Merge(cmd::merge::Args),
    /// Analyze a tally → metrics.json, image.exr, image.png, spectra.csv, angular.csv
    Analyze(cmd::analyze::Args),
    /// One concentration curve from several reweighted runs → curve.csv, curve_optimum.json
    Curve(cmd::curve::Args),
    /// Gather analyses of a sweep → sweep.csv, plots, montage, optimum
    Report(cmd::report::Args),
    /// All stages for one scene into a directory
    Run(cmd::run::Args),
    /// Find the parameter value that minimises d or meets a target CCT
    Optimize(cmd::optimize::Args),
    /// Mie calculator: efficiencies, g and the phase function as JSON
    Mie(cmd::mie::Args),
    /// Colorimetry calculator for a spectrum CSV, as JSON
    Color(cmd::color::Args),
    /// Benchmarks: photons/s and events/s of the transport kernels
    Bench(cmd::bench::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Spectra(a) => cmd::spectra::run(a),
        Command::Mesh(a) => cmd::mesh::run(a),
        Command::Trace(a) => cmd::trace::run(a),
        Command::Merge(a) => cmd::merge::run(a),
        Command::Analyze(a) => cmd::analyze::run(a),
        Command::Curve(a) => cmd::curve::run(a),
        Command::Report(a) => cmd::report::run(a),
        Command::Run(a) => cmd::run::run(a),
        Command::Optimize(a) => cmd::optimize::run(a),
        Command::Mie(a) => cmd::mie::run(a),
        Command::Color(a) => cmd::color::run(a),
        Command::Bench(a) => cmd::bench::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            if e.downcast_ref::<cmd::Interrupted>().is_some() {
                eprintln!("stokes: {e:#}");
                return ExitCode::from(130);
            }
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
