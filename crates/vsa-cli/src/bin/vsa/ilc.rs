//! `vsa ilc`: flags and printing around [`vsa_cli::experiments::ilc`].

use std::path::PathBuf;

use clap::{ArgMatches, Args};
use vsa_cli::experiments::ilc::{self, IlcConfig, IlcRunError};

use crate::{Failure, failure, usage};

/// Flags of `vsa ilc`: the experiment's configuration (each flag overrides the key of the same
/// path of `--config`), and how to print it.
#[derive(Args)]
pub struct IlcArgs {
    /// TOML file with the experiment's configuration (keys as in docs/ilc.md).
    #[arg(long = "config", value_name = "PATH")]
    pub config_file: Option<PathBuf>,
    /// The experiment.
    #[command(flatten)]
    pub config: IlcConfig,
    /// Print the resolved configuration as TOML (what the run would use) and exit.
    #[arg(long)]
    pub print_config: bool,
    /// Check the configuration (file, flags, device, limits) and exit without running:
    /// nothing is opened, moved or written.
    #[arg(long)]
    pub check: bool,
    /// Print the report as one JSON object on stdout instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Learn, record and print.
pub fn run(args: &IlcArgs, matches: &ArgMatches) -> Result<u8, Failure> {
    let (config, _) = crate::args::merge(
        args.config_file.as_deref(),
        &args.config,
        matches,
        Some(vsa_cli::experiments::catalog::ExperimentKind::Ilc),
    )
    .map_err(usage)?;
    let resolved = config.resolve().map_err(usage)?;
    if args.print_config {
        print!("{}", resolved.to_toml().map_err(failure)?);
        return Ok(0);
    }
    if args.check {
        return Ok(crate::checked("ilc", resolved.device.name(), &resolved.out));
    }
    if crate::verbosity::verbose() {
        crate::verbosity::config(&resolved.to_toml().map_err(failure)?);
    }
    let stop = crate::interrupt::stop_flag();
    let mut bar = crate::progress::Bar::new(crate::verbosity::progress());
    let report = ilc::run(&resolved, stop, &mut bar).map_err(|e| match e {
        IlcRunError::Output { .. } => usage(e),
        other => failure(other),
    })?;
    crate::report(
        args.json,
        &report,
        &resolved.config,
        || ilc::table(&report),
        &report.out,
        crate::Ending {
            interrupted: report.interrupted,
            completed: report.completed,
            stopped: &format!("learning stopped: {}", report.stop),
        },
    )
}
