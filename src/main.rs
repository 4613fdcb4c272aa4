use clap::Parser;
use reflectance::cli::{Cli, Command};
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        None => reflectance::serve::run(cli.config),
        Some(Command::Serve(args)) => reflectance::serve::run(args.config),
        Some(Command::Healthcheck { addr, timeout_ms }) => {
            reflectance::serve::healthcheck(addr, timeout_ms)
        }
        Some(Command::Lut(args)) => reflectance::cli::lut(&args),
        Some(Command::Table(args)) => reflectance::cli::table(&args),
        Some(Command::Albedo(args)) => reflectance::cli::albedo(&args),
        Some(Command::Fit(args)) => reflectance::cli::fit(&args),
        Some(Command::Openapi { path, check }) => reflectance::openapi::update_file(&path, check),
    }
}
