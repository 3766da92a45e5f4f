//! `obqac-train`: the trainer behind `obqac train` (which runs it with its own arguments).

use std::process::ExitCode;

use clap::Parser;
use obqac::commands::train::TrainCommand;

#[derive(Parser, Debug)]
#[command(
    name = "obqac-train",
    version,
    about = "Train a controller (the paper's RL baseline); run as `obqac train`"
)]
struct Cli {
    #[command(subcommand)]
    command: TrainCommand,
}

fn main() -> ExitCode {
    obqac_ipc::logging::init("warn");
    let cli = Cli::parse();
    obqac_train::run::set_threads(&cli.command);
    match obqac_train::run::run(&cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(e.exit_code())
        }
    }
}
