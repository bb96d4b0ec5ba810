//! `stokes mie`: the Mie engine as a calculator.
//!
//! Either the dimensionless form `--x X --m-re A [--m-im B]` (m relative to
//! the host) or the physical form `--diameter-um D --n-particle N [--k K]
//! --n-medium M --wavelength-nm L` (x = π D M / L, m = (N + iK)/M). Prints
//! JSON `{x, m_re, m_im, terms, qext, qsca, qabs, qback, g, phase}` with
//! `phase = [[theta_deg, p], …]`, p per steradian normalised over the sphere
//! (∫ p dΩ = 1), at `--angles` (degrees).

use anyhow::{bail, Context, Result};
use medium::complex::C64;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Size parameter x = π d n_medium / λ.
    #[arg(long = "x", value_name = "X")]
    pub x: Option<f64>,
    /// Real part of the relative index m.
    #[arg(long = "m-re", value_name = "A")]
    pub m_re: Option<f64>,
    /// Imaginary part of the relative index m (≥ 0).
    #[arg(long = "m-im", value_name = "B")]
    pub m_im: Option<f64>,
    /// Particle diameter in µm.
    #[arg(long = "diameter-um", value_name = "D")]
    pub diameter_um: Option<f64>,
    /// Real index of the particle.
    #[arg(long = "n-particle", value_name = "N")]
    pub n_particle: Option<f64>,
    /// Imaginary index k of the particle (≥ 0).
    #[arg(long = "k", value_name = "K")]
    pub k: Option<f64>,
    /// Index of the host medium.
    #[arg(long = "n-medium", value_name = "M")]
    pub n_medium: Option<f64>,
    /// Vacuum wavelength in nm.
    #[arg(long = "wavelength-nm", value_name = "L")]
    pub wavelength_nm: Option<f64>,
    /// Scattering angles in degrees, comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "0,1,5,10,30,60,90,120,150,180"
    )]
    pub angles: Vec<f64>,
}

/// (x, m) from the arguments.
fn size_and_index(a: &Args) -> Result<(f64, C64)> {
    let physical = a.diameter_um.is_some()
        || a.n_particle.is_some()
        || a.k.is_some()
        || a.n_medium.is_some()
        || a.wavelength_nm.is_some();
    let dimensionless = a.x.is_some() || a.m_re.is_some() || a.m_im.is_some();
    match (dimensionless, physical) {
        (true, true) => bail!(
            "give either --x/--m-re/--m-im or --diameter-um/--n-particle/--k/--n-medium/--wavelength-nm, not both"
        ),
        (false, false) => bail!(
            "nothing to compute: give --x X --m-re A [--m-im B], or --diameter-um D --n-particle N [--k K] \
             --n-medium M --wavelength-nm L"
        ),
        (true, false) => {
            let x = a.x.context("--x is required with --m-re")?;
            let re = a.m_re.context("--m-re is required with --x")?;
            Ok((x, C64::new(re, a.m_im.unwrap_or(0.0))))
        }
        (false, true) => {
            let d = a.diameter_um.context("--diameter-um is required")?;
            let n = a.n_particle.context("--n-particle is required")?;
            let nm = a.n_medium.context("--n-medium is required (1.5 for the reference binder)")?;
            let l = a.wavelength_nm.context("--wavelength-nm is required")?;
            if !(d > 0.0 && nm > 0.0 && l > 0.0) {
                bail!("--diameter-um, --n-medium and --wavelength-nm must be positive (got {d}, {nm}, {l})");
            }
            Ok((medium::mie::size_parameter(d, nm, l), C64::new(n / nm, a.k.unwrap_or(0.0) / nm)))
        }
    }
}

/// The JSON document of one Mie calculation.
pub fn mie_json(x: f64, m: C64, angles_deg: &[f64]) -> Result<serde_json::Value> {
    for &t in angles_deg {
        if !(t.is_finite() && (0.0..=180.0).contains(&t)) {
            bail!("--angles: {t} is not an angle in [0, 180] degrees");
        }
    }
    let c = medium::mie::mie(x, m).map_err(|e| anyhow::anyhow!("{e}"))?;
    let e = c.efficiencies();
    let phase: Vec<[f64; 2]> = angles_deg
        .iter()
        .map(|&t| [t, c.phase_function(t.to_radians().cos(), e.qsca)])
        .collect();
    Ok(serde_json::json!({
        "x": x,
        "m_re": m.re,
        "m_im": m.im,
        "terms": c.terms(),
        "qext": e.qext,
        "qsca": e.qsca,
        // qext − qsca: a non-absorbing sphere absorbs exactly nothing, and
        // a difference at the rounding level of qext is printed as zero.
        "qabs": if m.im == 0.0 { 0.0 } else { analyze::numfmt::zero_below_rounding(e.qabs, e.qext) },
        "qback": e.qback,
        "g": e.g,
        "phase": phase,
    }))
}

pub fn run(args: Args) -> Result<()> {
    let (x, m) = size_and_index(&args)?;
    let v = mie_json(x, m, &args.angles)?;
    outln!("{}", serde_json::to_string_pretty(&v)?)?;
    Ok(())
}
