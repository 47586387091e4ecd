//! `vsa kick`: flags and printing around [`vsa_cli::kick`].

use std::path::PathBuf;

use clap::{ArgMatches, Args, Subcommand};
use serde::{Deserialize, Serialize};
use vsa_cli::kick::sweep::{self, SweepConfig, SweepError};
use vsa_cli::kick::{self, KickConfig, KickRunError};

use crate::{Failure, failure, usage};

/// Flags of `vsa kick`: the experiment's configuration (each flag overrides the key of the same
/// path of `--config`), and how to print it.
#[derive(Args)]
pub struct KickArgs {
    /// TOML file with the experiment's configuration (keys as in docs/kick.md).
    #[arg(long = "config", value_name = "PATH")]
    pub config_file: Option<PathBuf>,
    /// The experiment.
    #[command(flatten)]
    pub config: KickConfig,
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
    /// `sweep`: the data of the paper's Figs. 2-6 instead of one kick.
    #[command(subcommand)]
    pub command: Option<KickCommand>,
}

/// The subcommands of `vsa kick`.
#[derive(Subcommand)]
pub enum KickCommand {
    /// The final speed over T and ω (Figs. 2-4: SEA models P, S, A; Fig. 5: the constrained
    /// SEA; Fig. 6: VSA vs SEA) as a CSV and a PNG plot.
    #[command(
        allow_negative_numbers = true,
        after_help = "Examples:\n  vsa kick sweep                          # kick_sweep.csv and kick_sweep.png, about 6 s in release\n  vsa kick sweep --t-samples 50 --omega-samples 50 --free-t-samples 0 --json\n  vsa kick sweep --csv figs.csv --png figs.png"
    )]
    Sweep(Box<SweepArgs>),
}

/// What `vsa kick sweep` reads from its TOML file and flags: the `[sweep]` table and the
/// outputs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Args)]
#[serde(deny_unknown_fields, default)]
pub struct SweepFile {
    /// The sweep.
    #[command(flatten)]
    pub sweep: SweepConfig,
    /// The CSV to write (one row per point, see docs/kick.md).
    #[arg(long = "csv", id = "csv", value_name = "PATH")]
    pub csv: PathBuf,
    /// The PNG to write (Figs. 2-6 in one image).
    #[arg(long = "png", id = "png", value_name = "PATH")]
    pub png: PathBuf,
}

impl Default for SweepFile {
    fn default() -> Self {
        Self {
            sweep: SweepConfig::default(),
            csv: "kick_sweep.csv".into(),
            png: "kick_sweep.png".into(),
        }
    }
}

/// Flags of `vsa kick sweep`.
#[derive(Args)]
pub struct SweepArgs {
    /// TOML file with a `[sweep]` table (keys as the flags' long names in docs/kick.md) and
    /// `csv`, `png`.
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

/// `vsa kick sweep`: compute, write the CSV and the PNG, print the peaks.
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
    } else {
        println!(
            "{:<8} {:<34} {:>10} {:>12} {:>14}",
            "figure", "series", "T (s)", "ω (rad/s)", "peak (rad/s)"
        );
        for p in &report.peaks {
            println!(
                "{:<8} {:<34} {:>10.4} {:>12} {:>14.4}",
                p.figure,
                p.model,
                p.terminal_time_secs,
                p.omega_rad_per_sec
                    .map_or("-".to_owned(), |w| format!("{w:.4}")),
                p.final_speed_rad_per_sec
            );
        }
        if let Some(g) = &report.vsa_gain_over_sea {
            println!(
                "Fig. 6: the VSA's largest gain over the SEA at k_max: +{:.4} rad/s at T = {:.4} s",
                g.gain_rad_per_sec, g.terminal_time_secs
            );
        }
        eprintln!(
            "wrote {} ({} rows) and {} in {:.2} s",
            file.csv.display(),
            report.csv_rows,
            file.png.display(),
            report.compute_secs
        );
    }
    Ok(0)
}

/// Plan, play back, record and print.
pub fn run(args: &KickArgs, matches: &ArgMatches) -> Result<u8, Failure> {
    if let Some(KickCommand::Sweep(s)) = &args.command {
        let sub = matches
            .subcommand_matches("sweep")
            .ok_or_else(|| failure(anyhow::anyhow!("no sweep arguments")))?;
        return sweep_cmd(s, sub);
    }
    let (config, _) = crate::args::merge(
        args.config_file.as_deref(),
        &args.config,
        matches,
        Some(vsa_cli::experiments::catalog::ExperimentKind::Kick),
    )
    .map_err(usage)?;
    let resolved = config.resolve().map_err(usage)?;
    if args.print_config {
        print!("{}", resolved.to_toml().map_err(failure)?);
        return Ok(0);
    }
    if args.check {
        return Ok(crate::checked("kick", "sim", &resolved.out));
    }
    if crate::verbosity::verbose() {
        crate::verbosity::config(&resolved.to_toml().map_err(failure)?);
    }
    let stop = crate::interrupt::stop_flag();
    let mut bar = crate::progress::Bar::new(crate::verbosity::progress());
    let report = kick::run(&resolved, stop, &mut bar).map_err(|e| match e {
        // No plan for these values, or a path that cannot be written: the input's fault.
        KickRunError::Plan(_) | KickRunError::Output { .. } => usage(e),
        other => failure(other),
    })?;
    crate::report(
        args.json,
        &report,
        &resolved.config,
        || kick::table(&report),
        &report.out,
        crate::Ending {
            interrupted: report.interrupted,
            completed: report.completed,
            stopped: &format!("the playback {}", report.stop),
        },
    )
}
