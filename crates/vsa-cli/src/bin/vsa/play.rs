//! `vsa play`: flags and printing around [`vsa_cli::play`].

use std::path::PathBuf;

use clap::Args;
use vsa_cli::config::device::{DeviceConfig, DeviceKind, Target};
use vsa_cli::config::safety::SafetyConfig;
use vsa_cli::play::{self, PlayConfig, Program};

use crate::{Failure, failure, usage};

/// Flags of `vsa play`.
#[derive(Args)]
pub struct PlayArgs {
    /// The motor program: a CSV with `time_secs` and, per joint n, `joint_<n>.motor_1_rad,
    /// joint_<n>.motor_2_rad` or `joint_<n>.equilibrium_rad,joint_<n>.preset_rad`
    /// (docs/play.md).
    #[arg(value_name = "PROGRAM.csv")]
    pub program: PathBuf,
    /// The playback's rate (Hz); the command is interpolated linearly between rows.
    #[arg(long = "rate", value_name = "HZ", default_value_t = 200.0)]
    pub rate_hz: f64,
    /// Where to play.
    #[command(flatten)]
    pub device: DeviceConfig,
    /// The safety envelope of bus runs.
    #[command(flatten)]
    pub safety: SafetyConfig,
    /// Output MCAP file; default `<program>-play.mcap` beside the program.
    #[arg(long, value_name = "PATH")]
    pub out: Option<PathBuf>,
    /// Check the program (and its limits on the simulator's cubes) and exit without playing.
    #[arg(long)]
    pub check: bool,
    /// Do not ask for confirmation before moving real cubes.
    #[arg(long)]
    pub yes: bool,
    /// Print the summary as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Parse, check, play, print.
pub fn run(args: &PlayArgs) -> Result<u8, Failure> {
    let origin = args.program.display().to_string();
    let text = std::fs::read_to_string(&args.program)
        .map_err(|e| usage(anyhow::anyhow!("reading the program {origin}: {e}")))?;
    let program = Program::from_csv(&text, &origin).map_err(usage)?;
    let mut device = args.device.clone();
    if device.port.is_some() && device.kind == Some(DeviceKind::Sim) {
        device.kind = Some(DeviceKind::Serial);
    }
    let config = PlayConfig {
        program_path: args.program.clone(),
        rate_hz: args.rate_hz,
        device,
        safety: args.safety.clone(),
        out: args
            .out
            .clone()
            .unwrap_or_else(|| play::default_out(&args.program)),
    };
    let target = play::check(&config, &program).map_err(usage)?;
    if args.check {
        println!(
            "ok: {} rows, {} joint(s), {:.3} s of {}; would play on {} and write {}",
            program.times_secs.len(),
            program.joints,
            program.duration_secs(),
            program.mode.name(),
            target.kind().name(),
            config.out.display()
        );
        return Ok(0);
    }
    if let Target::Serial { bus, ids } = &target
        && !args.yes
    {
        crate::confirm(&format!(
            "Play {origin} ({:.3} s) on cubes {ids:?} on {}: the motors will move. Go?",
            program.duration_secs(),
            bus.port
        ))?;
    }
    let stop = crate::interrupt::stop_flag();
    let report = play::run(&config, &program, stop).map_err(|e| match e {
        play::PlayError::Config(_) | play::PlayError::Output { .. } => usage(e),
        other => failure(other),
    })?;
    if args.json {
        println!("{}", serde_json::to_value(&report).map_err(failure)?);
    } else {
        let s = &report.summary;
        println!(
            "played {} ({} rows, {} joint(s), {:.3} s) at {} Hz on {}: {} ticks, {} missed, {} overruns, max |q - r| {}",
            s.program,
            s.rows,
            s.joints,
            s.duration_secs,
            s.rate_hz,
            s.device,
            s.ticks,
            s.missed_ticks,
            s.overruns,
            s.max_deflection_rad
                .map_or("-".into(), |d| format!("{d:.4} rad"))
        );
        crate::verbosity::log_written(&report.out);
    }
    if report.interrupted {
        eprintln!("interrupted: the log holds what ran so far");
        return Ok(3);
    }
    if !report.completed {
        eprintln!("error: {}", report.summary.stop);
        return Ok(1);
    }
    if report.summary.missed_ticks > 0 {
        eprintln!(
            "finished with data loss: {} missed ticks",
            report.summary.missed_ticks
        );
        return Ok(3);
    }
    Ok(0)
}

/// The defaults of the flattened device and safety flags (as an experiment's, by key path).
#[derive(serde::Serialize, Default)]
pub struct PlayDefaults {
    device: DeviceConfig,
    safety: SafetyConfig,
}
