//! `robowire`: the one binary of the runtime. `run` launches a whole experiment; `world`,
//! `broker` and `agent` are the process entry points (the launcher starts them, and so can a
//! user, by hand, in separate terminals with the same `--domain`); `map` inspects floors;
//! `bench` measures the runtime on this machine.

// The flags' doc comments are clap's help text, written for the terminal (`MODE[:per=P]`,
// `runs/<UTC time>`), not rustdoc markup.
#![allow(rustdoc::broken_intra_doc_links, rustdoc::invalid_html_tags)]

mod bench;
mod cmd;
mod crew;
mod engine;
mod figure;
mod fl;
mod fuzz;
mod launcher;
mod logging;
mod record;
mod report;
mod scenario_args;
mod summary;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// robowire: multi-robot experiments with one process per robot over iceoryx2.
#[derive(Parser, Debug)]
#[command(name = "robowire", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run an experiment: world, broker and N agents as processes (or --in-process)
    Run(cmd::run::RunCmd),
    /// The world process (ground truth and clock)
    World(cmd::nodes::WorldCmd),
    /// The broker process (the wireless medium)
    Broker(cmd::nodes::BrokerCmd),
    /// One agent process (a robot)
    Agent(cmd::nodes::AgentCmd),
    /// Join this host's domain to the other hosts of a run through Zenoh (see docs/hosts.md)
    Gateway(cmd::gateway::GatewayCmd),
    /// Run a grid of policies x agents x seeds x pe in-process; write sweep.csv and figures
    Sweep(cmd::sweep::SweepCmd),
    /// Run the wireless collaboration experiments in-process (radio settings x seeds); write
    /// radio.csv, radio.md and figures
    Radio(cmd::radio::RadioCmd),
    /// Run the federated-learning experiments in-process (settings x seeds); write learn.csv,
    /// learn.md and accuracy-per-round figures
    Learn(cmd::learn::LearnCmd),
    /// Play a run folder's scenario again in-process and check its trace digest, or print the
    /// floor at a tick
    Replay(cmd::replay::ReplayCmd),
    /// Write a self-contained HTML report of one or more run folders (paths, coverage, links,
    /// alignment, learning, every figure explained)
    Report(report::ReportCmd),
    /// Complete the run folder of processes started by hand with --run-dir: summary.json,
    /// run.mcap and the report, as `run` writes them
    Collect(cmd::collect::CollectCmd),
    /// Remove what a domain's processes left behind (for processes started by hand)
    Clean(cmd::clean::CleanCmd),
    /// Write each agent's key file from the run's master key and print the fusion center's
    /// public key (for processes started by hand with --fl fedavg)
    Keys(cmd::keys::KeysCmd),
    /// Inspect floors (MovingAI .map files)
    Map(cmd::map::MapCmd),
    /// Measure the runtime on this machine
    Bench(bench::BenchCmd),
    /// Fuzz every decoder of foreign input (messages, frames, a robot hearing frames, scenario,
    /// map and key files) from a seed corpus; prints a table, saves findings
    Fuzz(fuzz::FuzzCmd),
    /// Run the default floor as processes again and again under seeded random faults (kills,
    /// pauses, stops, the launcher killed, restarts); count wrong results, hangs, leftovers
    Chaos(cmd::chaos::ChaosCmd),
    /// One side of a benchmark (started by `robowire bench`)
    #[command(hide = true)]
    BenchNode(bench::BenchNodeCmd),
}

/// Exit codes: 0 done (target coverage reached), 1 error, 2 bad usage (clap), 3 the run ended
/// without reaching the target coverage, 130 interrupted.
fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(c) => c.execute(),
        Command::World(c) => c.execute(),
        Command::Broker(c) => c.execute(),
        Command::Agent(c) => c.execute(),
        Command::Gateway(c) => c.execute(),
        Command::Sweep(c) => c.execute(),
        Command::Radio(c) => c.execute(),
        Command::Learn(c) => c.execute(),
        Command::Replay(c) => c.execute(),
        Command::Report(c) => c.execute(),
        Command::Collect(c) => c.execute(),
        Command::Clean(c) => c.execute(),
        Command::Keys(c) => c.execute(),
        Command::Map(c) => c.execute(),
        Command::Bench(c) => c.execute(),
        Command::Fuzz(c) => c.execute(),
        Command::Chaos(c) => c.execute(),
        Command::BenchNode(c) => c.execute(),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}
