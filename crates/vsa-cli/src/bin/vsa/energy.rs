//! `vsa energy`: flags and printing around [`vsa_cli::experiments::energy`].

use std::path::PathBuf;

use clap::{ArgMatches, Args, Subcommand};
use serde::{Deserialize, Serialize};
use vsa_cli::experiments::energy::sweep::{self, SweepConfig, SweepError};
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
    /// Check the configuration (file, flags, device, limits) and exit without running:
    /// nothing is opened, moved or written.
    #[arg(long)]
    pub check: bool,
    /// Print the report as one JSON object on stdout instead of a table.
    #[arg(long)]
    pub json: bool,
    /// `sweep`: the energy-saving maps of Fig. 11 instead of one trajectory.
    #[command(subcommand)]
    pub command: Option<EnergyCommand>,
}

/// The subcommands of `vsa energy`.
#[derive(Subcommand)]
pub enum EnergyCommand {
    /// The saving of the optimal spring against the stiff actuator over amplitude and
    /// frequency (Fig. 11: SEA and PEA, J1 and J2, one joint, with gravity and horizontal) as
    /// a CSV and a PNG heat map.
    #[command(
        allow_negative_numbers = true,
        after_help = "Examples:\n  vsa energy sweep                       # energy_sweep.csv and energy_sweep.png, under a second in release\n  vsa energy sweep --no-gravity --json\n  vsa energy sweep --amplitude-samples 20 --omega-samples 20 --csv maps.csv --png maps.png"
    )]
    Sweep(Box<SweepArgs>),
}

/// What `vsa energy sweep` reads from its TOML file and flags: the `[sweep]` table and the
/// outputs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Args)]
#[serde(deny_unknown_fields, default)]
pub struct SweepFile {
    /// The grid and the joint.
    #[command(flatten)]
    pub sweep: SweepConfig,
    /// The CSV to write (one row per cell and map, see docs/energy-sweep.md).
    #[arg(long = "csv", id = "csv", value_name = "PATH")]
    pub csv: PathBuf,
    /// The PNG to write (the maps as heat maps).
    #[arg(long = "png", id = "png", value_name = "PATH")]
    pub png: PathBuf,
}

impl Default for SweepFile {
    fn default() -> Self {
        Self {
            sweep: SweepConfig::default(),
            csv: "energy_sweep.csv".into(),
            png: "energy_sweep.png".into(),
        }
    }
}

/// Flags of `vsa energy sweep`.
#[derive(Args)]
pub struct SweepArgs {
    /// TOML file with a `[sweep]` table (keys as in docs/energy-sweep.md) and `csv`, `png`.
    #[arg(long = "config", value_name = "PATH")]
    pub config_file: Option<PathBuf>,
    /// The sweep and its outputs.
    #[command(flatten)]
    pub file: SweepFile,
    /// Print the resolved configuration as TOML and exit.
    #[arg(long)]
    pub print_config: bool,
    /// Print the report as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// `vsa energy sweep`: compute, write the CSV and the PNG, print each map's range.
fn sweep_cmd(args: &SweepArgs, matches: &ArgMatches) -> Result<u8, Failure> {
    let (file, _) = crate::args::merge(args.config_file.as_deref(), &args.file, matches, None)
        .map_err(usage)?;
    file.sweep.validate().map_err(usage)?;
    if args.print_config {
        print!("{}", toml::to_string(&file).map_err(failure)?);
        return Ok(0);
    }
    let stop = crate::interrupt::stop_flag();
    let report = match sweep::run(&file.sweep, Some(&file.csv), Some(&file.png), stop) {
        Ok(r) => r,
        Err(SweepError::Interrupted) => {
            eprintln!("interrupted: nothing written");
            return Ok(3);
        }
        Err(e @ (SweepError::Config(_) | SweepError::Io { .. })) => return Err(usage(e)),
        Err(e) => return Err(failure(e)),
    };
    if args.json {
        println!("{}", serde_json::to_value(&report).map_err(failure)?);
        return Ok(0);
    }
    println!(
        "{:<11} {:<4} {:<3} {:>9} {:>9} {:>9}   best cell (A rad, ω rad/s, K̂ N m/rad)",
        "joint", "act", "J", "min", "mean", "max"
    );
    for m in &report.maps {
        println!(
            "{:<11} {:<4} {:<3} {:>8.1}% {:>8.1}% {:>8.1}%   A = {:.3}, ω = {:.3}, K̂ = {:.4}",
            if m.gravity { "gravity" } else { "horizontal" },
            m.actuation,
            m.index,
            100.0 * m.min_saving_fraction,
            100.0 * m.mean_saving_fraction,
            100.0 * m.max_saving_fraction,
            m.best.amplitude_rad,
            m.best.omega_rad_per_sec,
            m.best.stiffness_nm_per_rad
        );
    }
    eprintln!(
        "wrote {} ({} rows) and {} in {:.2} s",
        file.csv.display(),
        report.csv_rows,
        file.png.display(),
        report.compute_secs + report.write_secs
    );
    Ok(0)
}

/// Optimize, simulate, record and print.
pub fn run(args: &EnergyArgs, matches: &ArgMatches) -> Result<u8, Failure> {
    if let Some(EnergyCommand::Sweep(s)) = &args.command {
        let sub = matches
            .subcommand_matches("sweep")
            .ok_or_else(|| failure(anyhow::anyhow!("no sweep arguments")))?;
        return sweep_cmd(s, sub);
    }
    let (config, _) = crate::args::merge(
        args.config_file.as_deref(),
        &args.config,
        matches,
        Some(vsa_cli::experiments::catalog::ExperimentKind::Energy),
    )
    .map_err(usage)?;
    let resolved = config.resolve().map_err(usage)?;
    if args.print_config {
        print!("{}", resolved.to_toml().map_err(failure)?);
        return Ok(0);
    }
    if args.check {
        return Ok(crate::checked("energy", "sim", &resolved.out));
    }
    if crate::verbosity::verbose() {
        crate::verbosity::config(&resolved.to_toml().map_err(failure)?);
    }
    let stop = crate::interrupt::stop_flag();
    let mut bar = crate::progress::Bar::new(crate::verbosity::progress());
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
