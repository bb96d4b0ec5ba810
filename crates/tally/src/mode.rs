//! The transport mode a tally was traced in (it is in the tally's header).

/// Transport mode (physics §2.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Polychromatic packets (the paper's method).
    Poly,
    /// Single-wavelength analog photons.
    Mono,
}

impl Mode {
    /// The mode used when neither `--mode` nor `run.mode` says: the one the
    /// efficiency benchmark (`stokes bench SCENE`, 1 / (Var(d) × time) of the
    /// central-zone d on the reference scene, d and Var(d) = `center.d_stderr`²
    /// from `analyze` as `stokes analyze` reports them) shows more efficient
    /// (physics §2.3).
    /// Measured 2026-12-15 on the 2-core machine (one thread, idle, 4·10⁵
    /// photons per mode in 200 batches): poly/mono = 0.40 on the calibrated
    /// white-LED scene — poly's Var(d) is ~3.7× lower but it takes ~9.5×
    /// longer — so mono. (0.57 the day before, with a slower mono.)
    pub const DEFAULT: Mode = Mode::Mono;

    /// The mode's name in scene files, on the command line and in metrics.json.
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Poly => "poly",
            Mode::Mono => "mono",
        }
    }
}

impl std::str::FromStr for Mode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "poly" => Ok(Mode::Poly),
            "mono" => Ok(Mode::Mono),
            other => Err(format!("unknown mode `{other}`: use `poly` or `mono`")),
        }
    }
}
