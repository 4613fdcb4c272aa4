use clap::Parser;
use reflectance::cli::{Cli, Command};
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        None | Some(Command::Serve) => reflectance::serve::run(cli.config),
        Some(Command::Healthcheck { timeout_ms }) => {
            reflectance::serve::healthcheck(&cli.config, timeout_ms)
        }
        Some(Command::Lut(args)) => reflectance::cli::run("/v1/lut", &args, &cli.config),
        Some(Command::Table(args)) => reflectance::cli::run("/v1/evaluate", &args, &cli.config),
        Some(Command::Albedo(args)) => reflectance::cli::run("/v1/albedo", &args, &cli.config),
        Some(Command::Openapi { path, check }) => reflectance::openapi::update_file(&path, check),
    }
}
