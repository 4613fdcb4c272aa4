use clap::Parser;
use reflectance::config::{Cli, Command};
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        None | Some(Command::Serve) => reflectance::serve::run(cli.config),
        Some(Command::Healthcheck { timeout_ms }) => {
            reflectance::serve::healthcheck(&cli.config, timeout_ms)
        }
        Some(Command::Openapi { path, check }) => reflectance::openapi::update_file(&path, check),
    }
}
