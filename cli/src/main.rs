//! `obqac`: simulate, compare and analyse the OBQAC path-tracking controller and its baselines.

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use obqac::commands as cli;

#[derive(Parser, Debug)]
#[command(
    name = "obqac",
    version,
    about = "OBQAC path tracking for the Unitree Go1: simulate, compare, analyse"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Closed-loop simulation of one controller in one scenario.
    Sim(cli::sim::SimArgs),
    /// Run the whole stack (fake Go1, simulated sensors, drivers, bridge, controller) on this machine.
    Demo(cli::demo::DemoArgs),
    /// Convergence-time analysis of the paper's eqs. 13-19.
    Reach(cli::reach::ReachArgs),
    /// Run several controllers on the same random starts and print the paper's comparison.
    Compare(cli::compare::CompareArgs),
    /// The physical limit of a scenario: the whole-run optimal control bound on Xi.
    Bound(cli::bound::BoundArgs),
    /// Search the braking law's parameters on a scenario and its limits.
    Tune(cli::tune::TuneArgs),
    /// Operator commands to the running obqac-controller of a configuration.
    Ctl(cli::ctl::CtlArgs),
    /// Metrics, loop statistics and figures of an obqac-controller recording.
    Report(cli::report::ReportArgs),
    /// Re-run a controller on a recording (bit-identical with the recorded controller).
    Replay(cli::replay::ReplayArgs),
    /// Train a controller (the paper's RL baseline).
    #[command(subcommand)]
    Train(cli::train::TrainCommand),
    /// Field-day checks: configuration, robot link, serial devices, iceoryx2, real time, systemd.
    Doctor(cli::doctor::DoctorArgs),
    /// Press buttons and move sticks on the fake Go1's simulated remote (simulation only).
    FakeRemote(cli::fake_remote::FakeRemoteArgs),
    /// Configuration file tools.
    #[command(subcommand)]
    Config(ConfigCommand),
    /// Route tools: check the configured route against the limits, export it to a map, import one.
    #[command(subcommand)]
    Path(cli::path::PathCommand),
}

#[derive(Subcommand, Debug)]
enum ConfigCommand {
    /// Validate every section of a configuration file.
    Check(cli::config_check::ConfigCheckArgs),
    /// Every key's default, allowed values, reload behaviour and meaning.
    Keys(cli::config_keys::ConfigKeysArgs),
}

fn main() -> ExitCode {
    obqac_ipc::logging::init("warn");
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Sim(a) => cli::sim::run(a),
        Command::Demo(a) => cli::demo::run(a),
        Command::Reach(a) => cli::reach::run(a),
        Command::Compare(a) => cli::compare::run(a),
        Command::Bound(a) => cli::bound::run(a),
        Command::Tune(a) => cli::tune::run(a),
        Command::Ctl(a) => cli::ctl::run(a),
        Command::Report(a) => cli::report::run(a),
        Command::Replay(a) => cli::replay::run(a),
        Command::Train(c) => cli::train::run(c),
        Command::Doctor(a) => cli::doctor::run(a),
        Command::FakeRemote(a) => cli::fake_remote::run(a),
        Command::Config(ConfigCommand::Check(a)) => cli::config_check::run(a),
        Command::Config(ConfigCommand::Keys(a)) => cli::config_keys::run(a),
        Command::Path(c) => cli::path::run(c),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(e.exit_code())
        }
    }
}
