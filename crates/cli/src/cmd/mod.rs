//! One module per subcommand. Each defines `Args` (clap) and `run(Args)`.

pub mod analyze;
pub mod bench;
pub mod color;
pub mod curve;
pub mod merge;
pub mod mesh;
pub mod mie;
pub mod optimize;
pub mod optimize_curve;
pub mod optimize_eval;
pub mod optimize_xy;
pub mod report;
pub mod run;
pub mod spectra;
pub mod trace;

/// Returned when the user pressed Ctrl-C: the work done so far was saved;
/// `main` exits with 130.
#[derive(Debug)]
pub struct Interrupted(pub String);

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "interrupted: {}", self.0)
    }
}

impl std::error::Error for Interrupted {}
