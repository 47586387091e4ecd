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
    /// Ask the operating system for real-time scheduling of the loop (SCHED_FIFO at priority 80)
    /// and to lock the process's memory (mlockall); says on stderr and in the log's /log what it
    /// got, and runs anyway when it is not permitted.
    #[arg(long)]
    pub realtime: bool,
    /// Do not ask for confirmation before moving real cubes (`serial`); without a terminal a
    /// hardware run needs it.
    #[arg(long)]
    pub yes: bool,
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
    if let vsa_cli::config::device::Target::Serial { bus, ids } = &resolved.target
        && !args.yes
    {
        let laws: Vec<&str> = resolved
            .config
            .law
            .laws()
            .iter()
            .map(|l| l.name())
            .collect();
        crate::confirm(&format!(
            "Run {} on cubes {ids:?} on {} ({} s per law at {} Hz): the motors will move. Go?",
            laws.join(", "),
            bus.port,
            resolved.config.duration_secs,
            resolved.config.rate_hz
        ))?;
    }
    let stop = crate::interrupt::stop_flag();
    let mut notes = Vec::new();
    if args.realtime {
        // In the thread that runs the loop (this one).
        let status = vsa_cli::realtime::enable();
        eprintln!("{status}");
        let level = if status.all_enabled() {
            vsa_log::LogLevel::Info
        } else {
            vsa_log::LogLevel::Warning
        };
        notes.push((level, status.to_string()));
    }
    let mut bar = crate::progress::Bar::new(crate::verbosity::progress());
    let report = damp::run_with_notes(&resolved, stop, &mut bar, &notes).map_err(|e| match e {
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
    if let Some(refused) = &report.refused {
        return Err(usage(anyhow::anyhow!(
            "{refused} (the log {} says so)",
            report.out.display()
        )));
    }
    if report.left_envelope {
        eprintln!("stopped: a run left the safety envelope (motors off, the log is finalized)");
    }
    if !report.completed {
        return Ok(1);
    }
    // Data loss: ticks whose read failed (tolerated on a bus): no sample, no command.
    let missed: u64 = report.laws.values().map(|l| l.missed_ticks).sum();
    if missed > 0 {
        eprintln!(
            "finished with data loss: {missed} missed ticks (failed reads: no sample was recorded \
             and nothing commanded on those ticks)"
        );
        return Ok(3);
    }
    Ok(0)
}
