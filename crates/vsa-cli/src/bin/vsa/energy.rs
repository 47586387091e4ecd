//! `vsa energy`: flags and printing around [`vsa_cli::experiments::energy`].

use std::io::IsTerminal;
use std::path::PathBuf;

use clap::{ArgMatches, Args};
use vsa_cli::experiments::energy::{self, EnergyConfig, EnergyRunError};

use crate::{Failure, failure, usage};

/// Flags of `vsa energy`: the experiment's configuration (each flag overrides the key of the
/// same path of `--config`), and how to print it.
#[derive(Args)]
pub struct EnergyArgs {
    /// TOML file with the experiment's configuration (keys as in docs/energy.md).
    #[arg(long = "config", value_name = "PATH")]
    pub config_file: Option<PathBuf>,
    /// The experiment.
    #[command(flatten)]
    pub config: EnergyConfig,
    /// Print the resolved configuration as TOML (what the run would use) and exit.
    #[arg(long)]
    pub print_config: bool,
    /// Print the report as one JSON object on stdout instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Optimize, simulate, record and print.
pub fn run(args: &EnergyArgs, matches: &ArgMatches) -> Result<u8, Failure> {
    let (config, _) =
        crate::args::merge(args.config_file.as_deref(), &args.config, matches).map_err(usage)?;
    let resolved = config.resolve().map_err(usage)?;
    if args.print_config {
        print!("{}", resolved.to_toml().map_err(failure)?);
        return Ok(0);
    }
    let stop = crate::interrupt::stop_flag();
    let mut bar = crate::progress::Bar::new(std::io::stderr().is_terminal());
    let report = energy::run(&resolved, stop, &mut bar).map_err(|e| match e {
        // Values the machinery refuses, a torque beyond the limit, a path that cannot be
        // written: the input's fault.
        EnergyRunError::Config(_)
        | EnergyRunError::TorqueLimit { .. }
        | EnergyRunError::Energy(_)
        | EnergyRunError::Output { .. } => usage(e),
        other => failure(other),
    })?;
    crate::report(
        args.json,
        &report,
        &resolved.config,
        || energy::run::table(&report),
        &report.out,
        crate::Ending {
            interrupted: report.interrupted,
            completed: report.completed,
            stopped: &report.stop,
        },
    )
}
