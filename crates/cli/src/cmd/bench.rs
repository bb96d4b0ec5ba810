//! `stokes bench` (not implemented yet).

#[derive(Debug, clap::Args)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`stokes bench` is not implemented yet")
}
