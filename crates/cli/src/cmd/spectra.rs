//! `stokes spectra` (not implemented yet).

#[derive(Debug, clap::Args)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`stokes spectra` is not implemented yet")
}
