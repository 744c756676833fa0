//! `heatseek index|add|remove|info` (being built).

use std::process::ExitCode;

#[derive(clap::Args)]
pub struct IndexArgs {}
#[derive(clap::Args)]
pub struct AddArgs {}
#[derive(clap::Args)]
pub struct RemoveArgs {}
#[derive(clap::Args)]
pub struct InfoArgs {}

pub fn run_index(_a: IndexArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("not built yet")
}
pub fn run_add(_a: AddArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("not built yet")
}
pub fn run_remove(_a: RemoveArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("not built yet")
}
pub fn run_info(_a: InfoArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("not built yet")
}
