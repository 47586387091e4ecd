//! `vsa`: run the VSA papers' experiments on the simulator and write MCAP logs.
//!
//! Exit codes: 0 ok, 1 error, 2 usage (bad flags or configuration values), 3 interrupted.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use vsa_cli::damp::{self, ActuationKind, DampConfig, ImpactKind, LawChoice, SpringKind};

#[derive(Parser)]
#[command(
    name = "vsa",
    version = vsa_cli::VERSION,
    about = "Optimal control of variable-stiffness actuators: the papers' experiments on a simulator or real qbmoves, logged to MCAP",
    after_help = "Examples:\n  vsa damp                      # all laws, the paper's §2.4.1 case, writes damp.mcap\n  vsa damp --law switching --json\n  vsa damp --config damp.toml --out run.mcap\n\nExit codes: 0 ok, 1 error, 2 usage, 3 interrupted."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Oscillation damping by stiffness switching (D3.2.2 §2): hit a link, compare the laws.
    #[command(
        allow_negative_numbers = true,
        after_help = "Examples:\n  vsa damp\n  vsa damp --law all --impact release --json\n  vsa damp --spring qbmove --stiffness-actuation servo --law anticipated\n\nThe defaults are D3.2.2 §2.4.1: I = 0.00326 kg m², b = 0.01 N m s/rad, k ∈ [0.3, 1] N m/rad,\nan impulse of 0.0683 N m s at 0.2 s, settling band 0.05 rad, 5 s at 1 kHz."
    )]
    Damp(Box<DampArgs>),
}

/// Flags of `vsa damp`; each overrides the same key of `--config`.
#[derive(Args)]
struct DampArgs {
    /// TOML file with the experiment's configuration (keys as in docs/damp.md).
    #[arg(long, value_name = "PATH")]
    config: Option<PathBuf>,
    /// Which law to run, or `all` for a comparison table.
    #[arg(long, value_enum)]
    law: Option<LawChoice>,
    /// Run length per law (s).
    #[arg(long, value_name = "SECS")]
    duration: Option<f64>,
    /// Output MCAP file.
    #[arg(long, value_name = "PATH")]
    out: Option<PathBuf>,
    /// Control rate (Hz).
    #[arg(long, value_name = "HZ")]
    rate: Option<f64>,
    /// Integration step (s); default the control period.
    #[arg(long, value_name = "SECS")]
    dt: Option<f64>,
    /// Settling band around the target (rad).
    #[arg(long, value_name = "RAD")]
    band: Option<f64>,
    /// Spring model of the simulated joint.
    #[arg(long, value_enum)]
    spring: Option<SpringKind>,
    /// Link inertia about the joint (kg m²).
    #[arg(long, value_name = "KG_M2")]
    inertia: Option<f64>,
    /// Viscous friction (N m s/rad).
    #[arg(long, value_name = "NMS_PER_RAD")]
    damping: Option<f64>,
    /// Minimum stiffness (N m/rad).
    #[arg(long, value_name = "NM_PER_RAD")]
    k_min: Option<f64>,
    /// Maximum stiffness (N m/rad).
    #[arg(long, value_name = "NM_PER_RAD")]
    k_max: Option<f64>,
    /// How the stiffness follows its command.
    #[arg(long, value_enum)]
    stiffness_actuation: Option<ActuationKind>,
    /// Time from minimum to maximum stiffness for `rate` / `servo` (s).
    #[arg(long, value_name = "SECS")]
    stiffness_change_time: Option<f64>,
    /// Encoder resolution of reported positions (counts per turn).
    #[arg(long, value_name = "N")]
    counts_per_turn: Option<u32>,
    /// Disturbance model.
    #[arg(long, value_enum)]
    impact: Option<ImpactKind>,
    /// When the disturbance happens (s).
    #[arg(long, value_name = "SECS")]
    impact_at: Option<f64>,
    /// Impulse of `--impact impulse` (N m s).
    #[arg(long, value_name = "NMS")]
    impulse: Option<f64>,
    /// Torque of `--impact pulse` (N m).
    #[arg(long, value_name = "NM")]
    torque: Option<f64>,
    /// Length of `--impact pulse` (s).
    #[arg(long, value_name = "SECS")]
    pulse_duration: Option<f64>,
    /// Deflection of `--impact release` (rad).
    #[arg(long, value_name = "RAD")]
    release_deflection: Option<f64>,
    /// Anticipation horizon of the `anticipated` law (s).
    #[arg(long, value_name = "SECS")]
    anticipation: Option<f64>,
    /// Closed-loop pole of the PID tuning (rad/s).
    #[arg(long, value_name = "RAD_PER_SEC")]
    pid_omega: Option<f64>,
    /// Print the summary as one JSON object on stdout instead of a table.
    #[arg(long)]
    json: bool,
}

impl DampArgs {
    fn config(&self) -> anyhow::Result<DampConfig> {
        let mut c = match &self.config {
            Some(path) => {
                let text = std::fs::read_to_string(path)
                    .with_context(|| format!("reading the configuration {}", path.display()))?;
                toml::from_str::<DampConfig>(&text)
                    .with_context(|| format!("in the configuration {}", path.display()))?
            }
            None => DampConfig::default(),
        };
        macro_rules! set {
            ($flag:expr => $($field:tt)+) => {
                if let Some(v) = $flag.clone() {
                    c.$($field)+ = v;
                }
            };
        }
        set!(self.law => law);
        set!(self.duration => duration_secs);
        set!(self.out => out);
        set!(self.rate => rate_hz);
        set!(self.band => band_rad);
        set!(self.spring => plant.spring);
        set!(self.inertia => plant.inertia_kg_m2);
        set!(self.damping => plant.damping_nm_s_per_rad);
        set!(self.stiffness_actuation => plant.stiffness_actuation);
        set!(self.stiffness_change_time => plant.stiffness_change_time_secs);
        set!(self.impact => impact.kind);
        set!(self.impact_at => impact.at_secs);
        set!(self.impulse => impact.impulse_nms);
        set!(self.torque => impact.torque_nm);
        set!(self.pulse_duration => impact.duration_secs);
        set!(self.release_deflection => impact.deflection_rad);
        if self.dt.is_some() {
            c.dt_secs = self.dt;
        }
        if self.k_min.is_some() {
            c.plant.k_min_nm_per_rad = self.k_min;
        }
        if self.k_max.is_some() {
            c.plant.k_max_nm_per_rad = self.k_max;
        }
        if self.counts_per_turn.is_some() {
            c.plant.counts_per_turn = self.counts_per_turn;
        }
        if self.anticipation.is_some() {
            c.anticipated.horizon_secs = self.anticipation;
        }
        if self.pid_omega.is_some() {
            c.pid.omega_rad_per_sec = self.pid_omega;
        }
        Ok(c)
    }
}

/// An error and the exit code it maps to.
struct Failure {
    code: u8,
    error: anyhow::Error,
}

fn usage(error: impl Into<anyhow::Error>) -> Failure {
    Failure {
        code: 2,
        error: error.into(),
    }
}

fn failure(error: impl Into<anyhow::Error>) -> Failure {
    Failure {
        code: 1,
        error: error.into(),
    }
}

fn damp_cmd(args: &DampArgs) -> Result<u8, Failure> {
    let config = args.config().map_err(usage)?;
    let resolved = config.resolve().map_err(usage)?;
    let stop = vsa_cli::interrupt::stop_flag();
    let show_progress = std::io::stderr().is_terminal();
    let report = damp::run(&resolved, stop, show_progress).map_err(|e| match e {
        damp::RunLawError::Config(_) => usage(e),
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
        eprintln!("log: {}", report.out.display());
    }
    if report.interrupted {
        eprintln!("interrupted: the log holds what ran so far");
        return Ok(3);
    }
    if !report.completed {
        for (law, s) in &report.laws {
            if !s.completed {
                eprintln!("error: {law}: {}", s.stop);
            }
        }
        return Ok(1);
    }
    Ok(0)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Damp(args) => damp_cmd(args),
    };
    match result {
        Ok(code) => ExitCode::from(code),
        Err(Failure { code, error }) => {
            eprintln!("error: {error:#}");
            ExitCode::from(code)
        }
    }
}
