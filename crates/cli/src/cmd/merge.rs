//! `stokes merge` (not implemented yet).

#[derive(Debug, clap::Args)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`stokes merge` is not implemented yet")
}
