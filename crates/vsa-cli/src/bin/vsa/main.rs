//! `vsa`: run the VSA papers' experiments on the simulator and write MCAP logs.
//!
//! Exit codes: 0 ok, 1 error, 2 usage (bad flags or configuration values), 3 interrupted or
//! finished with data loss (`vsa damp`: missed ticks, i.e. failed reads on a bus).

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, CommandFactory, FromArgMatches, Parser, Subcommand};
use vsa_cli::damp::DampConfig;
use vsa_cli::experiments::energy::EnergyConfig;
use vsa_cli::experiments::ilc::IlcConfig;
use vsa_cli::experiments::throw::ThrowConfig;
use vsa_cli::kick::KickConfig;

mod args;
mod damp;
mod energy;
mod ilc;
mod interrupt;
mod kick;
mod play;
mod progress;
mod report;
mod sweep;
mod throw;
mod verbosity;

#[derive(Parser)]
#[command(
    name = "vsa",
    version = vsa_cli::VERSION,
    about = "Optimal control of variable-stiffness actuators: the papers' experiments on a simulator or real qbmoves, logged to MCAP",
    after_help = "Examples:\n  vsa damp                      # all laws, the paper's §2.4.1 case, writes damp.mcap\n  vsa damp --law switching --json\n  vsa damp --config damp.toml --out run.mcap\n\nExit codes: 0 ok, 1 error, 2 usage, 3 interrupted or finished with data loss (missed ticks)."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Say more on stderr: the resolved configuration before a run, the log's topics with
    /// their message counts after it.
    #[arg(short = 'v', long = "verbose", global = true, action = clap::ArgAction::Count)]
    verbose: u8,
    /// Say less on stderr: no progress, status lines or notes; results, warnings and errors
    /// stay.
    #[arg(short = 'q', long = "quiet", global = true, conflicts_with = "verbose")]
    quiet: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Run an experiment file: any experiment (damp, kick, ilc, energy, throw) on its `[device]`,
    /// from one TOML file that names it (`experiment = "damp"`; what `vsa <exp> --print-config`
    /// prints). The same as `vsa <exp> --config FILE`.
    #[command(
        after_help = "Examples:\n  vsa run examples/experiments/damp.toml\n  vsa run examples/experiments/kick-vsa.toml --out kick.mcap --json\n  vsa run my-run.toml --check                    # validate only: nothing runs, nothing is written\n  vsa run examples/experiments/damp.toml -- --law switching --duration 2\n  vsa damp --law pid --print-config > pid.toml && vsa run pid.toml\n\nThe file's keys are the experiment's (docs/experiments.md); unknown keys are errors that name\nthe key and the line. Flags after `--` are the experiment's own and override the file's keys."
    )]
    Run {
        /// The experiment file (TOML).
        #[arg(value_name = "EXPERIMENT.toml")]
        file: PathBuf,
        /// Output MCAP file (overrides the file's `out`).
        #[arg(long, value_name = "PATH")]
        out: Option<PathBuf>,
        /// Check the file (keys, values, device) and exit without running: nothing is opened,
        /// moved or written.
        #[arg(long)]
        check: bool,
        /// Print the resolved configuration (file, flags, defaults) as TOML and exit.
        #[arg(long)]
        print_config: bool,
        /// Print the summary as one JSON object on stdout instead of a table.
        #[arg(long)]
        json: bool,
        /// The experiment's own flags (as `vsa <exp> --help` lists them), after `--`.
        #[arg(last = true, value_name = "FLAGS")]
        flags: Vec<String>,
    },
    /// Run an experiment file over a grid of parameter values on the simulator, in parallel on
    /// all cores: one CSV row per point, a PNG for 1-D and 2-D grids.
    #[command(
        after_help = "Examples:\n  vsa sweep examples/experiments/damp.toml --param plant.inertia_kg_m2=0.002:0.006:9\n  vsa sweep examples/experiments/damp.toml \\\n      --param plant.inertia_kg_m2=0.002:0.006:5 --param plant.k_max_nm_per_rad=0.6:1.4:5 --out grid.csv\n  vsa sweep examples/experiments/kick-vsa.toml --param terminal_time_secs=1:3:11 --metric final_speed_rad_per_sec\n  vsa sweep my.toml --param rate_hz=250,500,1000 --jobs 1      # the serial run\n\nThe columns are the parameters, every number of the experiment's summary (`vsa <exp> --json`)\nby dotted path, then `completed` and `error` (docs/sweep.md)."
    )]
    Sweep(Box<sweep::SweepArgs>),
    /// Play a motor program planned elsewhere (a CSV of time and, per cube, both motor angles
    /// or the equilibrium and preset) on any device, within its limits, and log the run.
    #[command(
        allow_negative_numbers = true,
        after_help = "Examples:\n  vsa play program.csv                                   # on the simulated chain\n  vsa play program.csv --device virtual --ids 1,2\n  vsa play program.csv --port /dev/ttyUSB0 --ids 1,2 --rate 200 --out run.mcap\n  vsa play program.csv --check\n\nThe program (docs/play.md):\n  time_secs,joint_1.motor_1_rad,joint_1.motor_2_rad\n  0,0,0\n  1,0.4,0.2\nEvery row is checked against the device's limits before the motors go on."
    )]
    Play(Box<play::PlayArgs>),
    /// Print a shell completion script for `vsa` (bash, zsh, fish, elvish, powershell).
    #[command(
        after_help = "Examples:\n  vsa completions bash > ~/.local/share/bash-completion/completions/vsa\n  vsa completions zsh > ~/.zfunc/_vsa       # with fpath+=~/.zfunc in ~/.zshrc\n  vsa completions fish > ~/.config/fish/completions/vsa.fish"
    )]
    Completions {
        /// The shell.
        #[arg(value_enum, value_name = "SHELL")]
        shell: clap_complete::Shell,
    },
    /// List the serial ports (USB-serial adapters of qbmoves are marked).
    #[command(after_help = "Examples:\n  vsa ports\n  vsa ports --json")]
    Ports {
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Find the cubes on a bus (pings IDs 1-254, or the given ones).
    #[command(
        after_help = "Examples:\n  vsa scan --port /dev/ttyUSB0\n  vsa scan --port /dev/ttyUSB0 --ids 1-10 --json"
    )]
    Scan {
        #[command(flatten)]
        bus: BusArgs,
        /// IDs to try, e.g. `1,2,3` or `1-10` (default all of 1-254).
        #[arg(long, value_name = "IDS")]
        ids: Option<String>,
        /// Print one JSON object (key `ids`).
        #[arg(long)]
        json: bool,
    },
    /// Ping one cube and report the round trip.
    #[command(
        after_help = "Examples:\n  vsa ping --port /dev/ttyUSB0 --id 1\n  vsa ping --port /dev/pts/3 --id 2 --json"
    )]
    Ping(CubeArgs),
    /// Show a cube's GET_INFO text, its limits and parameters.
    #[command(
        after_help = "Examples:\n  vsa info --port /dev/ttyUSB0 --id 1\n  vsa info --port /dev/ttyUSB0 --id 1 --json"
    )]
    Info(CubeArgs),
    /// Stream the cubes' states (motors, shaft, currents) to the terminal or an MCAP file.
    #[command(
        after_help = "Examples:\n  vsa read --port /dev/ttyUSB0 --ids 1,2,3 --rate 500 --samples 5000 --out read.mcap\n  vsa read --port /dev/pts/3 --samples 10 --json"
    )]
    Read {
        #[command(flatten)]
        bus: BusArgs,
        /// Cubes to read, e.g. `1,2,3`.
        #[arg(long, value_name = "IDS", default_value = "1")]
        ids: String,
        /// Sample rate (Hz).
        #[arg(long, value_name = "HZ", default_value_t = 100.0)]
        rate: f64,
        /// Stop after N samples (default: until Ctrl-C).
        #[arg(long, value_name = "N")]
        samples: Option<u64>,
        /// Read the motor currents too (the default: one more request per cube and sample).
        #[arg(long, overrides_with = "no_currents")]
        currents: bool,
        /// Do not read the motor currents (halves the requests per sample).
        #[arg(long)]
        no_currents: bool,
        /// Record to this MCAP file.
        #[arg(long, value_name = "PATH")]
        out: Option<PathBuf>,
        /// End after this many failed samples in a row.
        #[arg(long, value_name = "N", default_value_t = 50)]
        max_consecutive_errors: u64,
        /// Print one JSON object with every sample.
        #[arg(long)]
        json: bool,
    },
    /// Command one cube: `--position RAD --stiffness FRACTION` (SET_POS_STIFF) or
    /// `--motors RAD,RAD` (SET_INPUTS). Asks before moving unless `--yes`.
    #[command(
        allow_negative_numbers = true,
        after_help = "Examples:\n  vsa set --port /dev/ttyUSB0 --id 1 --position 0.2 --stiffness 0.5\n  vsa set --port /dev/ttyUSB0 --id 1 --motors 0.1,-0.1 --yes\n\nThe values are checked against the cube's limits before anything is sent."
    )]
    Set {
        #[command(flatten)]
        cube: CubeArgs,
        /// Shaft equilibrium (rad).
        #[arg(
            long,
            value_name = "RAD",
            requires = "stiffness",
            conflicts_with = "motors"
        )]
        position: Option<f64>,
        /// Stiffness preset as a fraction of the cube's maximum, in [0, 1].
        #[arg(long, value_name = "FRACTION", requires = "position")]
        stiffness: Option<f64>,
        /// Both motor angles (rad), e.g. `0.1,-0.1`.
        #[arg(
            long,
            value_name = "RAD,RAD",
            value_delimiter = ',',
            num_args = 1,
            allow_hyphen_values = true
        )]
        motors: Option<Vec<f64>>,
        /// Do not ask for confirmation.
        #[arg(long)]
        yes: bool,
    },
    /// Switch a cube's motors on (references first set to the measured positions).
    #[command(after_help = "Examples:\n  vsa activate --port /dev/ttyUSB0 --id 1")]
    Activate(CubeArgs),
    /// Serve a virtual qbmove bus on a pseudo-terminal (prints its path; Ctrl-C stops it).
    #[command(
        after_help = "Examples:\n  vsa serve --ids 1,2,3\n  vsa serve --ids 1,2,3 --arm vertical\n  vsa serve --faults drop=0.05,corrupt=0.01,seed=7\n  vsa serve --impact id=1,at=2s,impulse=0.0683\n\nThen point any qbmove client at the printed path, e.g. vsa read --port PATH --ids 1,2,3."
    )]
    Serve {
        /// Cube IDs on the bus, e.g. `1,2,3` or `1-3`.
        #[arg(long, value_name = "IDS", default_value = "1")]
        ids: String,
        /// Faults to inject, e.g. `drop=0.05,corrupt=0.01,delay=0.02:5ms,disconnect=after:1000,seed=7`.
        #[arg(long, value_name = "SPEC")]
        faults: Option<String>,
        /// An external impact on a cube's link, `at` after the cube's motors are switched on
        /// (again after each switch-on), e.g. `id=1,at=0.2s,impulse=0.0683`.
        #[arg(long, value_name = "SPEC")]
        impact: Option<String>,
        /// Reply latency of the emulated firmware (µs).
        #[arg(long, value_name = "US", default_value_t = 100)]
        latency_us: u64,
        /// Baud rate the bytes are paced at.
        #[arg(long, value_name = "BAUD", default_value_t = 2_000_000)]
        baud: u32,
        /// Never sleep between requests (as the firmware polls its UART): one core busy, but
        /// no wake-up delays; use it when measuring loop rates.
        #[arg(long)]
        busy_poll: bool,
        /// Run the cubes as one arm (cube 1 the base joint), each answering for its joint:
        /// the ILC experiments' chain (0.6 kg cubes, axes 0.1 m apart, a 0.1 kg bar at the end)
        /// in a vertical plane under gravity, or a horizontal one.
        #[arg(long, value_enum, value_name = "PLANE")]
        arm: Option<vsa_cli::config::chain::ArmOrientation>,
        /// A chain from a TOML file (links, gravity, viscous and Coulomb friction; see
        /// `vsa_cli::config::chain`); `--arm` overrides its orientation.
        #[arg(long, value_name = "PATH")]
        arm_config: Option<PathBuf>,
        /// Print the path as one JSON object (`{"port": …}`).
        #[arg(long)]
        json: bool,
    },
    /// Switch a cube's motors off.
    #[command(after_help = "Examples:\n  vsa deactivate --port /dev/ttyUSB0 --id 1")]
    Deactivate(CubeArgs),
    /// Oscillation damping by stiffness switching (D3.2.2 §2): hit a link, compare the laws.
    #[command(
        allow_negative_numbers = true,
        after_help = "Examples:\n  vsa damp\n  vsa damp --law all --impact release --json\n  vsa damp --spring qbmove --stiffness-actuation servo --law anticipated\n\nThe defaults are D3.2.2 §2.4.1: I = 0.00326 kg m², b = 0.01 N m s/rad, k ∈ [0.3, 1] N m/rad,\nan impulse of 0.0683 N m s at 0.2 s, settling band 0.05 rad, 5 s at 1 kHz."
    )]
    Damp(Box<damp::DampArgs>),
    /// The VSA Kick paper: the fastest link speed at q(T) = 0 at a fixed terminal time, planned
    /// (SEA models of Table I, the constrained SEA, the VSA, the hammer), played back on the
    /// simulator and logged.
    #[command(
        allow_negative_numbers = true,
        args_conflicts_with_subcommands = true,
        after_help = "Examples:\n  vsa kick                                  # the VSA, best policy found (θ and k free), T = 2 s\n  vsa kick --one-switch --terminal-time 3   # Theorem 1's class\n  vsa kick --model sea-accel --json\n  vsa kick --model hammer --out hammer.mcap\n\nThe defaults are the paper's Fig. 6 joint: m = 1 kg m², θ_max = π rad, k ∈ [1, 6.25] N m/rad\n(ω_min = 1, ω_max = 2.5 rad/s), the SEA models at k_max; motor limits 3 rad/s and 30 rad/s²."
    )]
    Kick(Box<kick::KickArgs>),
    /// Anticipatory control (D3.2.2 §4): a TVLQR feedback and a feed-forward learned by
    /// iterative learning control, on a simulated chain of qbmoves.
    #[command(
        after_help = "Examples:\n  vsa ilc                                   # Experiment 1, one cube, 150 iterations\n  vsa ilc --chain 3 --iterations 30\n  vsa ilc --experiment 2 --preset 0.44 --json\n  vsa ilc --experiment 2 --q-filter 0       # the paper's literal law: diverges with a servo motor\n\nThe chain has what the controller does not model: servo motors of 40 rad/s, Coulomb friction,\nencoders of 4096 counts per turn, the arm's coupling and gravity (docs/ilc.md)."
    )]
    Ilc(Box<ilc::IlcArgs>),
    /// Energy-optimal springs for cyclic tasks (D3.2.2 §3): the SEA stiffness, or the PEA
    /// stiffness and pre-load, minimizing J1 or J2 for a trajectory, with the saving, and the
    /// cycle run on the simulator with that spring.
    #[command(
        allow_negative_numbers = true,
        args_conflicts_with_subcommands = true,
        after_help = "Examples:\n  vsa energy                                # Table 2's two-link pick and place, SEA, J1\n  vsa energy --actuation pea --index j2 --json\n  vsa energy --model single-joint --amplitude 0.8 --omega 6\n  vsa energy --trajectory-csv cycle.csv     # one sampled cycle: time_secs,q_joint_1,q_joint_2\n  vsa energy --spring qbmove                # the constant qbmove preset instead of a spring\n  vsa energy sweep                          # the saving maps of Fig. 11: CSV and PNG\n\nThe defaults are D3.2.2 §3.4.2: point masses 0.34 and 0.135 kg at the ends of 0.1 m links,\nhorizontal, J_m = 1e-5 kg m², q1 = 0.45 cos 4.5t + 1.5, q2 = 1.5 cos 4.5t + 0.1 (docs/energy.md)."
    )]
    Energy(Box<energy::EnergyArgs>),
    /// Throwing a ball with two qbmoves (Braun et al. §VII): the release distance planned with
    /// iLQR for the VSA, the SEA at frozen presets and the rigid arm, the VSA and SEA plans
    /// executed on the simulator, logged and plotted.
    #[command(
        allow_negative_numbers = true,
        after_help = "Examples:\n  vsa throw                                   # VSA, SEA at 5 presets, rigid; throw.mcap and throw.png\n  vsa throw --json\n  vsa throw --bandwidth paper --variants vsa,sea\n  vsa throw --steps 50 --sea-presets 0.3,0.575 --max-iterations 60 --out quick.mcap\n\nThe defaults are the issue's arm: link 1 0.10 m with the elbow cube (0.6 kg), link 2 a 0.15 m rod\n(0.05 kg) with a 0.06 kg ball, hanging at q = 0, shoulder 1.0 m above the floor; motors ±2.876 rad\nand 8 rad/s, presets in [0, 0.575] rad; T = 1 s in 200 steps (docs/throw-cli.md)."
    )]
    Throw(Box<throw::ThrowArgs>),
    /// Report an experiment's log: print its summary (read back from the log), write PNG plots
    /// of what the experiment is about and, with `--html`, one self-contained page.
    #[command(
        after_help = "Examples:\n  vsa report damp.mcap                  # the table; damp_report/damp_response.png\n  vsa report kick.mcap --out plots --html\n  vsa report throw.mcap --json\n\nA log cut short (Ctrl-C, SIGKILL) is reported with what it holds and a warning (exit 0).\nExit codes: 0 ok, 1 error, 2 not an experiment's log (or a newer schema, or no such file)."
    )]
    Report(report::ReportArgs),
}

/// How to reach a qbmove bus.
#[derive(Args, Clone)]
struct BusArgs {
    /// Serial port (e.g. /dev/ttyUSB0, or the pty `vsa serve` prints).
    #[arg(long, value_name = "PATH")]
    port: String,
    /// Baud rate: 2000000 or 460800.
    #[arg(long, value_name = "BAUD", default_value = "2000000", value_parser = vsa_cli::hw::parse_baud)]
    baud: vsa_qbmove::transport::BaudRate,
    /// Deadline of each request (ms); qbAPI uses 4.
    #[arg(long, value_name = "MS", default_value_t = 4.0)]
    timeout_ms: f64,
    /// Extra attempts of a request without side effects (reported, never silent).
    #[arg(long, value_name = "N", default_value_t = 0)]
    retries: u32,
}

impl BusArgs {
    fn options(&self) -> Result<vsa_cli::hw::BusOptions, Failure> {
        vsa_core::error::positive("timeout_ms", self.timeout_ms).map_err(usage)?;
        Ok(vsa_cli::hw::BusOptions {
            port: self.port.clone(),
            baud: self.baud,
            timeout: std::time::Duration::from_secs_f64(self.timeout_ms * 1e-3),
            retries: self.retries,
        })
    }
}

/// One cube on a bus, and how to print the answer.
#[derive(Args, Clone)]
struct CubeArgs {
    #[command(flatten)]
    bus: BusArgs,
    /// Cube ID (1-254).
    #[arg(long, value_name = "ID", default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=254))]
    id: u8,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

/// An error and the exit code it maps to.
pub(crate) struct Failure {
    code: u8,
    error: anyhow::Error,
}

pub(crate) fn usage(error: impl Into<anyhow::Error>) -> Failure {
    Failure {
        code: 2,
        error: error.into(),
    }
}

pub(crate) fn failure(error: impl Into<anyhow::Error>) -> Failure {
    Failure {
        code: 1,
        error: error.into(),
    }
}

/// How an experiment's run ended, for [`report()`].
pub(crate) struct Ending<'a> {
    /// The stop flag ended it.
    pub interrupted: bool,
    /// Every part of it ran.
    pub completed: bool,
    /// What to say when it did not complete.
    pub stopped: &'a str,
}

/// Print an experiment's report: one JSON object with the resolved `config` added under
/// `"config"`, or the table and the log's path; then the exit code (0 ok, 1 did not complete,
/// 3 interrupted).
pub(crate) fn report<R: serde::Serialize, C: serde::Serialize>(
    json: bool,
    report: &R,
    config: &C,
    table: impl FnOnce() -> String,
    out: &std::path::Path,
    ending: Ending<'_>,
) -> Result<u8, Failure> {
    if json {
        let mut v = serde_json::to_value(report).map_err(failure)?;
        if let serde_json::Value::Object(m) = &mut v {
            m.insert(
                "config".into(),
                serde_json::to_value(config).map_err(failure)?,
            );
        }
        println!("{v}");
    } else {
        print!("{}", table());
        verbosity::log_written(out);
    }
    if ending.interrupted {
        eprintln!("interrupted: the log holds what ran so far");
        return Ok(3);
    }
    if !ending.completed {
        eprintln!("error: {}", ending.stopped);
        return Ok(1);
    }
    Ok(0)
}

/// `--check`'s answer: the configuration is good, what would run where, and the log's path.
pub(crate) fn checked(experiment: &str, device: &str, out: &std::path::Path) -> u8 {
    println!(
        "ok: {experiment} on {device}, would write {}",
        out.display()
    );
    0
}

/// `vsa ports` as a table: one port a line, or a sentence when there is none.
fn ports_table(v: &serde_json::Value) -> String {
    let ports = v["ports"].as_array().map(Vec::as_slice).unwrap_or(&[]);
    if ports.is_empty() {
        return "no serial ports found\n".into();
    }
    let mut t = format!(
        "{:<24} {:<12} {:<8} {}\n",
        "PATH", "KIND", "QBMOVE", "LATENCY TIMER"
    );
    for p in ports {
        let latency = match p["latency_timer_ms"].as_u64() {
            Some(ms) => format!("{ms} ms"),
            None => "-".into(),
        };
        t += &format!(
            "{:<24} {:<12} {:<8} {latency}\n",
            p["path"].as_str().unwrap_or("?"),
            p["kind"].as_str().unwrap_or("?"),
            if p["qbmove_adapter"].as_bool() == Some(true) {
                "yes"
            } else {
                "no"
            },
        );
    }
    t
}

/// Print `value` as JSON, or as `key: value` lines.
fn emit(json: bool, value: &serde_json::Value) {
    if json {
        println!("{value}");
    } else if let serde_json::Value::Object(m) = value {
        for (k, v) in m {
            match v {
                serde_json::Value::String(s) if k == "text" => println!("{k}:\n{s}"),
                serde_json::Value::String(s) => println!("{k}: {s}"),
                other => println!("{k}: {other}"),
            }
        }
    }
}

/// Ask `question` with `[y/N]` on the terminal; without a terminal, refuse (usage, exit 2).
pub(crate) fn confirm(question: &str) -> Result<(), Failure> {
    use std::io::{BufRead, Write};
    if !std::io::stdin().is_terminal() {
        return Err(usage(anyhow::anyhow!(
            "refusing to move a cube without confirmation: pass --yes"
        )));
    }
    eprint!("{question} [y/N] ");
    let _ = std::io::stderr().flush();
    let mut line = String::new();
    std::io::stdin()
        .lock()
        .read_line(&mut line)
        .map_err(failure)?;
    if matches!(line.trim(), "y" | "Y" | "yes") {
        Ok(())
    } else {
        Err(usage(anyhow::anyhow!("not confirmed: nothing sent")))
    }
}

/// `vsa run FILE`: read the experiment's name from the file, then run `vsa <exp> --config FILE`
/// with the given flags, so both take one code path.
fn run_file(
    file: &std::path::Path,
    (out, check, print_config, json): (Option<&std::path::Path>, bool, bool, bool),
    flags: &[String],
) -> Result<u8, Failure> {
    let origin = file.display().to_string();
    let text = std::fs::read_to_string(file)
        .map_err(|e| usage(anyhow::anyhow!("reading the experiment file {origin}: {e}")))?;
    let (kind, _) =
        vsa_cli::experiments::catalog::strip_experiment_key(&text, &origin, None).map_err(usage)?;
    let kind = kind.ok_or_else(|| usage(anyhow::anyhow!("{origin}: names no experiment")))?;
    let mut argv: Vec<std::ffi::OsString> = vec![
        "vsa".into(),
        kind.name().into(),
        "--config".into(),
        file.as_os_str().to_owned(),
    ];
    if let Some(out) = out {
        argv.push("--out".into());
        argv.push(out.as_os_str().to_owned());
    }
    for (given, flag) in [
        (check, "--check"),
        (print_config, "--print-config"),
        (json, "--json"),
    ] {
        if given {
            argv.push(flag.into());
        }
    }
    argv.extend(flags.iter().map(Into::into));
    let matches = match command().try_get_matches_from(argv) {
        Ok(m) => m,
        Err(e) => {
            let _ = e.print();
            return Ok(2);
        }
    };
    let cli = Cli::from_arg_matches(&matches).map_err(usage)?;
    if matches!(cli.command, Command::Run { .. }) {
        return Err(usage(anyhow::anyhow!(
            "{origin}: an experiment file cannot run `vsa run`"
        )));
    }
    run(&cli.command, &matches)
}

fn run(command: &Command, matches: &clap::ArgMatches) -> Result<u8, Failure> {
    use vsa_cli::hw;
    match command {
        Command::Sweep(args) => return sweep::run(args),
        Command::Play(args) => return play::run(args),
        Command::Completions { shell } => {
            // Into memory first: the generator panics on a write error (e.g. `| head`).
            let mut script = Vec::new();
            clap_complete::generate(*shell, &mut self::command(), "vsa", &mut script);
            use std::io::Write;
            let mut stdout = std::io::stdout().lock();
            if let Err(e) = stdout.write_all(&script).and_then(|()| stdout.flush())
                && e.kind() != std::io::ErrorKind::BrokenPipe
            {
                return Err(failure(e));
            }
        }
        Command::Run {
            file,
            out,
            check,
            print_config,
            json,
            flags,
        } => {
            return run_file(file, (out.as_deref(), *check, *print_config, *json), flags);
        }
        Command::Ports { json } => {
            let v = hw::ports();
            if *json {
                println!("{v}");
            } else {
                print!("{}", ports_table(&v));
            }
        }
        Command::Scan { bus, ids, json } => {
            let ids = ids
                .as_deref()
                .map(hw::parse_ids)
                .transpose()
                .map_err(|e| usage(anyhow::anyhow!(e)))?;
            emit(
                *json,
                &hw::scan(&bus.options()?, ids.as_deref()).map_err(failure)?,
            );
        }
        Command::Ping(c) => emit(c.json, &hw::ping(&c.bus.options()?, c.id).map_err(failure)?),
        Command::Info(c) => emit(c.json, &hw::info(&c.bus.options()?, c.id).map_err(failure)?),
        Command::Read {
            bus,
            ids,
            rate,
            samples,
            currents: _,
            no_currents,
            out,
            max_consecutive_errors,
            json,
        } => {
            let ids = hw::parse_ids(ids).map_err(|e| usage(anyhow::anyhow!(e)))?;
            vsa_core::error::positive("rate_hz", *rate).map_err(usage)?;
            if *samples == Some(0) {
                return Err(usage(anyhow::anyhow!(
                    "--samples 0 is out of range: must be ≥ 1 (omit it to read until Ctrl-C)"
                )));
            }
            let opts = hw::ReadOptions {
                ids,
                rate_hz: *rate,
                samples: *samples,
                currents: !*no_currents,
                keep_samples: *json,
                max_consecutive_errors: (*max_consecutive_errors).max(1),
            };
            let stop = interrupt::stop_flag();
            let report =
                hw::read(&bus.options()?, &opts, out.as_deref(), stop).map_err(|e| match e {
                    hw::ReadError::Config(_) => usage(e),
                    other => failure(other),
                })?;
            if *json {
                println!("{}", serde_json::to_value(&report).map_err(failure)?);
            } else {
                let mut v = serde_json::to_value(&report).map_err(failure)?;
                if let serde_json::Value::Object(m) = &mut v {
                    m.remove("samples");
                    // Nothing to say when the run completed; the reason when it did not.
                    if m.get("stopped_early")
                        .is_some_and(serde_json::Value::is_null)
                    {
                        m.remove("stopped_early");
                    }
                }
                emit(false, &v);
            }
            if report.overruns > 0 {
                eprintln!(
                    "warning: {} of {} samples overran their period: the bus achieved {:.1} Hz of \
                     the {rate} Hz asked (fewer cubes, --no-currents or a lower --rate keep up)",
                    report.overruns, report.attempted, report.achieved_rate_hz
                );
            }
            if report.interrupted {
                return Ok(3);
            }
            if report.stopped_early.is_some() {
                return Ok(1);
            }
        }
        Command::Set {
            cube,
            position,
            stiffness,
            motors,
            yes,
        } => {
            let target = match (position, stiffness, motors) {
                (Some(p), Some(s), None) => hw::SetTarget::PositionStiffness {
                    position_rad: *p,
                    stiffness_fraction: *s,
                },
                (None, None, Some(m)) if m.len() == 2 => hw::SetTarget::Motors {
                    motor_1_rad: m[0],
                    motor_2_rad: m[1],
                },
                _ => {
                    return Err(usage(anyhow::anyhow!(
                        "give --position RAD --stiffness FRACTION, or --motors RAD,RAD"
                    )));
                }
            };
            if !*yes {
                confirm(&format!(
                    "Move cube {} on {} to {target:?}?",
                    cube.id, cube.bus.port
                ))?;
            }
            emit(
                cube.json,
                &hw::set(&cube.bus.options()?, cube.id, target).map_err(failure)?,
            );
        }
        Command::Activate(c) => emit(
            c.json,
            &hw::activate(&c.bus.options()?, c.id, true).map_err(failure)?,
        ),
        Command::Deactivate(c) => emit(
            c.json,
            &hw::activate(&c.bus.options()?, c.id, false).map_err(failure)?,
        ),
        Command::Serve {
            ids,
            faults,
            impact,
            latency_us,
            baud,
            busy_poll,
            arm,
            arm_config,
            json,
        } => {
            return serve_cmd(
                ids,
                faults.as_deref(),
                impact.as_deref(),
                (*latency_us, *baud, *busy_poll),
                (*arm, arm_config.as_deref()),
                *json,
            );
        }
        Command::Damp(args) => {
            let sub = matches
                .subcommand_matches("damp")
                .ok_or_else(|| failure(anyhow::anyhow!("no damp arguments")))?;
            return damp::run(args, sub);
        }
        Command::Ilc(args) => {
            let sub = matches
                .subcommand_matches("ilc")
                .ok_or_else(|| failure(anyhow::anyhow!("no ilc arguments")))?;
            return ilc::run(args, sub);
        }
        Command::Energy(args) => {
            let sub = matches
                .subcommand_matches("energy")
                .ok_or_else(|| failure(anyhow::anyhow!("no energy arguments")))?;
            return energy::run(args, sub);
        }
        Command::Kick(args) => {
            let sub = matches
                .subcommand_matches("kick")
                .ok_or_else(|| failure(anyhow::anyhow!("no kick arguments")))?;
            return kick::run(args, sub);
        }
        Command::Report(args) => return report::run(args),
        Command::Throw(args) => {
            let sub = matches
                .subcommand_matches("throw")
                .ok_or_else(|| failure(anyhow::anyhow!("no throw arguments")))?;
            return throw::run(args, sub);
        }
    }
    Ok(0)
}

fn serve_cmd(
    ids: &str,
    faults: Option<&str>,
    impact: Option<&str>,
    (latency_us, baud, busy_poll): (u64, u32, bool),
    (arm, arm_config): (
        Option<vsa_cli::config::chain::ArmOrientation>,
        Option<&std::path::Path>,
    ),
    json: bool,
) -> Result<u8, Failure> {
    use vsa_sim::qbmove::{FaultConfig, ServeConfig};
    let ids = ServeConfig::parse_ids(ids).map_err(usage)?;
    let mut config = ServeConfig::with_ids(&ids);
    if let Some(f) = faults {
        config.faults = FaultConfig::parse(f).map_err(usage)?;
    }
    if let Some(i) = impact {
        let (id, imp) = ServeConfig::parse_impact(i).map_err(usage)?;
        config.set_impact(id, imp).map_err(usage)?;
    }
    if baud == 0 {
        return Err(usage(anyhow::anyhow!(
            "baud = 0 is out of range: must be > 0"
        )));
    }
    config.bus.baud_rate = baud;
    config.bus.latency_ns = latency_us.saturating_mul(1000);
    config.busy_poll = busy_poll;
    let mut chain_text = String::new();
    if arm.is_some() || arm_config.is_some() {
        let mut file = match arm_config {
            Some(path) => {
                let text = std::fs::read_to_string(path).map_err(|e| {
                    usage(anyhow::anyhow!("reading the chain {}: {e}", path.display()))
                })?;
                vsa_cli::config::from_toml::<vsa_cli::config::chain::ChainFile>(
                    &text,
                    &path.display().to_string(),
                )
                .map_err(usage)?
            }
            None => vsa_cli::config::chain::ChainFile::default(),
        };
        if let Some(o) = arm {
            file.orientation = o;
        }
        let chain = file.chain(ids.len()).map_err(usage)?;
        chain_text = format!(
            " as one arm ({} links, gravity {} m/s²)",
            chain.links.len(),
            chain.gravity_m_per_s2
        );
        config.bus.chain = Some(chain);
    }
    let server = vsa_sim::qbmove::serve(config).map_err(failure)?;
    if json {
        println!(
            "{}",
            serde_json::json!({ "port": server.path(), "ids": ids })
        );
    } else {
        println!("{}", server.path());
    }
    use std::io::Write;
    let _ = std::io::stdout().flush();
    eprintln!(
        "serving cubes {ids:?}{chain_text} on {} until Ctrl-C",
        server.path()
    );
    let stop = interrupt::stop_flag();
    while !stop.load(std::sync::atomic::Ordering::Relaxed) && server.is_running() {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let counters = server.stop().map_err(failure)?;
    eprintln!("{}", served_summary(&counters));
    Ok(0)
}

/// One readable line of what `vsa serve` served, every counter by name.
fn served_summary(c: &vsa_sim::qbmove::Counters) -> String {
    format!(
        "served: {} requests, {} replies ({} dropped, {} corrupted, {} delayed), \
         {} bytes in, {} bytes out, {} bytes lost, {} collisions, {} writes \
         (late by {} µs on average, {} µs at most), {} client opens, {} hang-ups \
         ({} bytes left for departed clients discarded){}",
        c.requests,
        c.replies_sent,
        c.replies_dropped,
        c.replies_corrupted,
        c.replies_delayed,
        c.bytes_in,
        c.bytes_out,
        c.bytes_lost,
        c.collisions,
        c.writes,
        c.mean_write_late_ns() / 1000,
        c.write_late_max_ns / 1000,
        c.opens,
        c.hangups,
        c.bytes_discarded,
        if c.disconnected { ", disconnected" } else { "" },
    )
}

/// The command line, with each experiment's flags defaulting to its configuration's `Default`.
fn command() -> clap::Command {
    Cli::command()
        .mut_subcommand("damp", |s| args::with_defaults(s, &DampConfig::default()))
        .mut_subcommand("ilc", |s| args::with_defaults(s, &IlcConfig::default()))
        .mut_subcommand("energy", |s| {
            args::with_defaults(s, &EnergyConfig::default()).mut_subcommand("sweep", |s| {
                args::with_defaults(s, &energy::SweepFile::default())
            })
        })
        .mut_subcommand("kick", |s| {
            args::with_defaults(s, &KickConfig::default()).mut_subcommand("sweep", |s| {
                args::with_defaults(s, &kick::SweepFile::default())
            })
        })
        .mut_subcommand("throw", |s| args::with_defaults(s, &ThrowConfig::default()))
        .mut_subcommand("play", |s| {
            args::with_defaults(s, &play::PlayDefaults::default())
        })
}

fn main() -> ExitCode {
    let matches = command().get_matches();
    let cli = match Cli::from_arg_matches(&matches) {
        Ok(cli) => cli,
        Err(e) => e.exit(),
    };
    verbosity::set(cli.verbose, cli.quiet);
    let result = run(&cli.command, &matches);
    match result {
        Ok(code) => ExitCode::from(code),
        Err(Failure { code, error }) => {
            eprintln!("error: {error:#}");
            ExitCode::from(code)
        }
    }
}

#[cfg(test)]
mod tests {
    /// Every subcommand (and sub-subcommand) shows examples, and every flag and argument has a
    /// help text.
    #[test]
    fn every_command_has_examples_and_every_flag_a_help() {
        fn walk(cmd: &clap::Command, path: &str, missing: &mut Vec<String>) {
            for sub in cmd.get_subcommands() {
                let name = format!("{path} {}", sub.get_name());
                if sub.get_name() == "help" {
                    continue;
                }
                let after = sub
                    .get_after_help()
                    .map(|h| h.to_string())
                    .unwrap_or_default();
                if !after.contains("Examples:") {
                    missing.push(format!("{name}: no examples"));
                }
                for arg in sub.get_arguments() {
                    let id = arg.get_id().as_str();
                    if matches!(id, "help" | "version") {
                        continue;
                    }
                    if arg.get_help().is_none() && arg.get_long_help().is_none() {
                        missing.push(format!("{name}: {id} has no help"));
                    }
                }
                walk(sub, &name, missing);
            }
        }
        let mut missing = Vec::new();
        walk(&super::command(), "vsa", &mut missing);
        assert!(missing.is_empty(), "{missing:#?}");
    }
}
