//! `vsa throw`: flags and printing around [`vsa_cli::experiments::throw`].

use std::path::PathBuf;

use clap::{ArgMatches, Args};
use vsa_cli::experiments::throw::{self, ThrowConfig, ThrowRunError};

use crate::{Failure, failure, usage};

/// Flags of `vsa throw`: the experiment's configuration (each flag overrides the key of the
/// same name of `--config`), and how to print it.
#[derive(Args)]
pub struct ThrowArgs {
    /// TOML file with the experiment's configuration (keys as in docs/throw-cli.md).
    #[arg(long = "config", value_name = "PATH")]
    pub config_file: Option<PathBuf>,
    /// The experiment.
    #[command(flatten)]
    pub config: ThrowConfig,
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
    /// Print every iLQR iteration's progress as a line on stderr (by default a terminal shows
    /// it on one updating status line, and only each start's end is a line).
    #[arg(long)]
    pub iterations: bool,
}

/// Plan, execute, record, plot and print.
pub fn run(args: &ThrowArgs, matches: &ArgMatches) -> Result<u8, Failure> {
    let (config, _) = crate::args::merge(
        args.config_file.as_deref(),
        &args.config,
        matches,
        Some(vsa_cli::experiments::catalog::ExperimentKind::Throw),
    )
    .map_err(usage)?;
    let resolved = config.resolve().map_err(usage)?;
    if args.print_config {
        print!("{}", resolved.to_toml().map_err(failure)?);
        return Ok(0);
    }
    if args.check {
        return Ok(crate::checked("throw", "sim", &resolved.out));
    }
    if crate::verbosity::verbose() {
        crate::verbosity::config(&resolved.to_toml().map_err(failure)?);
    }
    let stop = crate::interrupt::stop_flag();
    let quiet = crate::verbosity::quiet();
    let lines = args.iterations;
    let status = (!quiet && !lines && std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .then(indicatif::ProgressBar::new_spinner);
    let mut on_start = |p: throw::ThrowProgress<'_>| {
        if quiet {
            return;
        }
        match p {
            throw::ThrowProgress::Iteration(i) => {
                if lines {
                    eprintln!("{}", i.line());
                } else if let Some(s) = &status {
                    s.set_message(i.line());
                    s.tick();
                }
            }
            throw::ThrowProgress::Start(s) => match &status {
                Some(bar) => bar.println(s.line()),
                None => eprintln!("{}", s.line()),
            },
        }
    };
    let report = throw::run(&resolved, stop, &mut on_start);
    if let Some(s) = &status {
        s.finish_and_clear();
    }
    let report = report.map_err(|e| match e {
        // A path that cannot be written: the input's fault.
        ThrowRunError::Output { .. } | ThrowRunError::PlotPath { .. } => usage(e),
        other => failure(other),
    })?;
    crate::report(
        args.json,
        &report,
        &resolved.config,
        || throw::table(&report),
        &report.out,
        crate::Ending {
            interrupted: report.interrupted,
            completed: report.completed,
            stopped: &report.stop,
        },
    )
}
