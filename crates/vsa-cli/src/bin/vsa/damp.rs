//! `vsa damp`: flags and printing around [`vsa_cli::damp`].

use std::path::PathBuf;

use clap::{ArgMatches, Args};
use vsa_cli::config::device::DeviceKind;
use vsa_cli::damp::{self, DampConfig, Status};

use crate::{Failure, failure, usage};

/// Flags of `vsa damp`: the experiment's configuration (each flag overrides the key of the same
/// path of `--config`), and how to run and print it.
#[derive(Args)]
pub struct DampArgs {
    /// TOML file with the experiment's configuration (keys as in docs/damp.md).
    #[arg(long = "config", value_name = "PATH")]
    pub config_file: Option<PathBuf>,
    /// The experiment.
    #[command(flatten)]
    pub config: DampConfig,
    /// Print the resolved configuration as TOML (what the run would use) and exit.
    #[arg(long)]
    pub print_config: bool,
    /// Check the configuration (file, flags, device, limits) and exit without running:
    /// nothing is opened, moved or written.
    #[arg(long)]
    pub check: bool,
    /// Run against a virtual bus with the serial device's IDs and the same envelope instead of
    /// the cubes: nothing on the serial port is touched.
    #[arg(long)]
    pub dry_run: bool,
    /// Print the summary as one JSON object on stdout instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// The `--print-config` text of the default configuration (for tests and docs).
pub fn run(args: &DampArgs, matches: &ArgMatches) -> Result<u8, Failure> {
    let (mut config, table) = crate::args::merge(
        args.config_file.as_deref(),
        &args.config,
        matches,
        Some(vsa_cli::experiments::catalog::ExperimentKind::Damp),
    )
    .map_err(usage)?;
    // `--port` alone means real cubes on that port.
    if crate::args::given(matches, "device.port")
        && !crate::args::given(matches, "device.kind")
        && table.get("device").and_then(|d| d.get("kind")).is_none()
    {
        config.device.kind = Some(DeviceKind::Serial);
    }
    let resolved = config.resolve(args.dry_run).map_err(usage)?;
    if args.print_config {
        print!("{}", resolved.to_toml().map_err(failure)?);
        return Ok(0);
    }
    if args.check {
        return Ok(crate::checked(
            "damp",
            resolved.target.kind().name(),
            &resolved.out,
        ));
    }
    if crate::verbosity::verbose() {
        crate::verbosity::config(&resolved.to_toml().map_err(failure)?);
    }
    let stop = crate::interrupt::stop_flag();
    let mut bar = crate::progress::Bar::new(crate::verbosity::progress());
    let report = damp::run(&resolved, stop, &mut bar).map_err(|e| match e {
        damp::DampError::Output { .. } => usage(e),
        other => failure(other),
    })?;
    if args.json {
        let mut v = serde_json::to_value(&report).map_err(failure)?;
        if let serde_json::Value::Object(m) = &mut v {
            m.insert("config".into(), resolved.to_json());
        }
        println!("{v}");
    } else {
        print!("{}", damp::table(&report));
        crate::verbosity::log_written(&report.out);
    }
    for (law, s) in &report.laws {
        if s.status == Status::Failed {
            eprintln!("error: {law}: {}", s.stop);
        }
    }
    if report.interrupted {
        eprintln!("interrupted: the log holds what ran so far");
        return Ok(3);
    }
    if report.left_envelope {
        eprintln!("stopped: a run left the safety envelope (motors off, the log is finalized)");
    }
    Ok(if report.completed { 0 } else { 1 })
}
