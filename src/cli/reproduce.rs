use std::process::ExitCode;
#[derive(Debug, clap::Args)]
pub struct ReproduceArgs {}
pub fn run(_a: ReproduceArgs) -> anyhow::Result<ExitCode> { Ok(ExitCode::SUCCESS) }
