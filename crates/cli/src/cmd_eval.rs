//! `heatseek synth|variants|eval|demo` (being built).

use std::process::ExitCode;

#[derive(clap::Args)]
pub struct SynthArgs {}
#[derive(clap::Args)]
pub struct VariantsArgs {}
#[derive(clap::Args)]
pub struct EvalArgs {}
#[derive(clap::Args)]
pub struct DemoArgs {}

pub fn run_synth(_a: SynthArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("not built yet")
}
pub fn run_variants(_a: VariantsArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("not built yet")
}
pub fn run_eval(_a: EvalArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("not built yet")
}
pub fn run_demo(_a: DemoArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("not built yet")
}
