//! `vsa kick`'s configuration: one struct, [`KickConfig`], that is the TOML file and (with the
//! `cli` feature) the flags; [`KickConfig::resolve`] checks it and derives the run's timing and
//! simulator before anything is planned or run.
//!
//! The defaults are the VSA Kick paper's Fig. 6 joint: `m = 1 kg m²`, `θ_max = π rad`,
//! `ω_max = 2.5 rad/s` (`k_max = 6.25 N m/rad`), `ω_min = 1 rad/s` (`k_min = 1 N m/rad`), the
//! SEA models at `ω = ω_max`, `T = 2 s`; the motor limits of Table I (S) and (A) and §III-B
//! are 3 rad/s and 30 rad/s² (issue 11's defaults; the paper's were in a missing figure).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use vsa_core::error::{Allowed, ConfigError, positive};
use vsa_core::hal::Interval;
use vsa_sim::SimConfig;

use crate::config::Invalid;
use crate::config::device::DeviceConfig;
use crate::experiments::catalog::{ExperimentKind, header};
use crate::runner::RunSpec;

/// Which kick problem to plan and play back (VSA Kick paper).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum KickModel {
    /// SEA, the motor position as input, |θ| ≤ θ_max (Table I (P)).
    SeaPosition,
    /// SEA, the motor speed as input, |θ̇| ≤ motor_speed_max (Table I (S)).
    SeaSpeed,
    /// SEA, the motor acceleration as input, |θ̈| ≤ motor_accel_max (Table I (A)).
    SeaAccel,
    /// SEA, model (A) under |θ| ≤ θ_max, |θ̇| ≤ motor_speed_max, |θ̈| ≤ motor_accel_max
    /// (§III-B): the best motion with `reversals` motor reversals.
    SeaConstrained,
    /// VSA with θ and k as inputs (Table II): the best policy found with both free, or with
    /// `--one-switch` Theorem 1's class (one θ switch).
    Vsa,
    /// The free-time hammer law k = k_max if q̇·q̈ > 0 else k_min, in closed loop.
    Hammer,
}

impl KickModel {
    /// Every model.
    pub const ALL: [KickModel; 6] = [
        KickModel::SeaPosition,
        KickModel::SeaSpeed,
        KickModel::SeaAccel,
        KickModel::SeaConstrained,
        KickModel::Vsa,
        KickModel::Hammer,
    ];

    /// The command-line / JSON / log name (`sea-position`, …).
    pub fn name(self) -> &'static str {
        match self {
            KickModel::SeaPosition => "sea-position",
            KickModel::SeaSpeed => "sea-speed",
            KickModel::SeaAccel => "sea-accel",
            KickModel::SeaConstrained => "sea-constrained",
            KickModel::Vsa => "vsa",
            KickModel::Hammer => "hammer",
        }
    }

    /// Whether the model is a SEA (one constant stiffness).
    pub fn is_sea(self) -> bool {
        matches!(
            self,
            KickModel::SeaPosition
                | KickModel::SeaSpeed
                | KickModel::SeaAccel
                | KickModel::SeaConstrained
        )
    }
}

/// The whole experiment: the TOML file (every key optional) and, with the `cli` feature, the
/// flags of `vsa kick` (each overrides the key of the same path).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(deny_unknown_fields, default)]
pub struct KickConfig {
    /// The kick problem.
    #[cfg_attr(
        feature = "cli",
        arg(long = "model", id = "model", value_enum, value_name = "MODEL")
    )]
    pub model: KickModel,
    /// The fixed terminal time T at which the link must pass q = 0 (s); the hammer is
    /// free-time and runs to its hit.
    #[cfg_attr(
        feature = "cli",
        arg(long = "terminal-time", id = "terminal_time_secs", value_name = "SECS")
    )]
    pub terminal_time_secs: f64,
    /// `vsa` only: Theorem 1's class (one switch of θ) instead of the best policy found with θ
    /// and k free.
    #[cfg_attr(feature = "cli", arg(long = "one-switch", id = "one_switch"))]
    pub one_switch: bool,
    /// Link inertia m (kg m²).
    #[cfg_attr(
        feature = "cli",
        arg(long = "inertia", id = "inertia_kg_m2", value_name = "KG_M2")
    )]
    pub inertia_kg_m2: f64,
    /// Lowest stiffness k_min (N m/rad).
    #[cfg_attr(
        feature = "cli",
        arg(long = "k-min", id = "k_min_nm_per_rad", value_name = "NM_PER_RAD")
    )]
    pub k_min_nm_per_rad: f64,
    /// Highest stiffness k_max (N m/rad).
    #[cfg_attr(
        feature = "cli",
        arg(long = "k-max", id = "k_max_nm_per_rad", value_name = "NM_PER_RAD")
    )]
    pub k_max_nm_per_rad: f64,
    /// The SEA models' constant stiffness (N m/rad), within [k_min, k_max]; default k_max
    /// (ω = ω_max).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "stiffness",
            id = "stiffness_nm_per_rad",
            value_name = "NM_PER_RAD"
        )
    )]
    pub stiffness_nm_per_rad: Option<f64>,
    /// Motor position bound θ_max (rad): model P's input bound, the VSA's and the hammer's
    /// motor range, the constrained SEA's position limit.
    #[cfg_attr(
        feature = "cli",
        arg(long = "theta-max", id = "theta_max_rad", value_name = "RAD")
    )]
    pub theta_max_rad: f64,
    /// Motor speed bound (rad/s): model S's input bound and the constrained SEA's |θ̇| limit.
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "motor-speed-max",
            id = "motor_speed_max_rad_per_sec",
            value_name = "RAD_PER_SEC"
        )
    )]
    pub motor_speed_max_rad_per_sec: f64,
    /// Motor acceleration bound (rad/s²): model A's input bound and the constrained SEA's |θ̈|
    /// limit.
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "motor-accel-max",
            id = "motor_accel_max_rad_per_sec2",
            value_name = "RAD_PER_SEC2"
        )
    )]
    pub motor_accel_max_rad_per_sec2: f64,
    /// `sea-constrained` only: motor reversals allowed, 1 (the paper's class) to 3.
    #[cfg_attr(
        feature = "cli",
        arg(long = "reversals", id = "reversals", value_name = "N")
    )]
    pub reversals: usize,
    /// Control rate of the playback (Hz).
    #[cfg_attr(feature = "cli", arg(long = "rate", id = "rate_hz", value_name = "HZ"))]
    pub rate_hz: f64,
    /// Integration step of the simulator (s); default the control period.
    #[cfg_attr(feature = "cli", arg(long = "dt", id = "dt_secs", value_name = "SECS"))]
    pub dt_secs: Option<f64>,
    /// Output MCAP file; default kick.mcap.
    #[cfg_attr(feature = "cli", arg(long = "out", id = "out", value_name = "PATH"))]
    pub out: Option<PathBuf>,
    /// Where to run (the `[device]` table): only `sim`; the other kinds are refused with the
    /// reason (docs/experiments.md).
    #[cfg_attr(feature = "cli", command(flatten))]
    pub device: DeviceConfig,
}

impl Default for KickConfig {
    fn default() -> Self {
        Self {
            model: KickModel::Vsa,
            terminal_time_secs: 2.0,
            one_switch: false,
            inertia_kg_m2: 1.0,
            k_min_nm_per_rad: 1.0,
            k_max_nm_per_rad: 6.25,
            stiffness_nm_per_rad: None,
            theta_max_rad: core::f64::consts::PI,
            motor_speed_max_rad_per_sec:
                vsa_core::control::kick::sea::DEFAULT_SPEED_U_MAX_RAD_PER_SEC,
            motor_accel_max_rad_per_sec2:
                vsa_core::control::kick::sea::DEFAULT_ACCEL_U_MAX_RAD_PER_SEC2,
            reversals: 1,
            rate_hz: 1000.0,
            dt_secs: None,
            out: None,
            device: DeviceConfig::default(),
        }
    }
}

/// The playback's time grid: `periods` control periods of `period_ns` from 0.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Grid {
    /// The control period (ns).
    pub period_ns: u64,
    /// Control periods; the last tick, at `periods · period_ns`, only reads.
    pub periods: u64,
}

impl Grid {
    /// The grid ending at `end_ns` with a period near `1/rate_hz`: the smallest count of
    /// periods from `round(end·rate)` up to twice that which divides `end_ns` exactly, so the
    /// last tick falls on `end_ns` (the terminal time) to the nanosecond; if none does, that
    /// count with the period rounded (the last tick then misses `end_ns` by less than
    /// `periods/2` ns, see [`Grid::end_ns`]).
    pub fn new(end_ns: u64, rate_hz: f64) -> Self {
        let n0 = ((end_ns as f64 * 1e-9 * rate_hz).round() as u64).max(1);
        let exact = (n0..=n0.saturating_mul(2)).find(|&n| end_ns.is_multiple_of(n));
        match exact {
            Some(n) => Self {
                period_ns: end_ns / n,
                periods: n,
            },
            None => Self {
                period_ns: ((end_ns as f64 / n0 as f64).round() as u64).max(1),
                periods: n0,
            },
        }
    }

    /// The last tick (ns).
    pub fn end_ns(&self) -> u64 {
        self.period_ns * self.periods
    }

    /// The run's timing.
    pub fn spec(&self) -> RunSpec {
        RunSpec::new(self.period_ns, self.end_ns())
    }
}

/// Everything [`KickConfig::resolve`] derives, checked.
#[derive(Clone, Debug)]
pub struct Resolved {
    /// The configuration as given, with every derived default filled in (what
    /// `--print-config` prints; running it gives the same run).
    pub config: KickConfig,
    /// The SEA models' stiffness (N m/rad).
    pub sea_stiffness_nm_per_rad: f64,
    /// The output file.
    pub out: PathBuf,
    /// The simulator's integration step (s).
    pub dt_secs: f64,
}

impl KickConfig {
    /// Validate everything a plan and its playback need; nothing is planned, opened or run
    /// before this succeeds. Errors name the key, the value and the allowed range.
    pub fn resolve(&self) -> Result<Resolved, Invalid> {
        ExperimentKind::Kick.check_device(self.device.resolve()?.kind())?;
        positive("terminal_time_secs", self.terminal_time_secs)?;
        if self.terminal_time_secs > 60.0 {
            return Err(ConfigError::new(
                "terminal_time_secs",
                self.terminal_time_secs,
                Allowed::AtMost {
                    max: 60.0,
                    reason: "a kick lasts seconds",
                },
            )
            .into());
        }
        positive("inertia_kg_m2", self.inertia_kg_m2)?;
        positive("k_min_nm_per_rad", self.k_min_nm_per_rad)?;
        positive("k_max_nm_per_rad", self.k_max_nm_per_rad)?;
        if self.k_min_nm_per_rad >= self.k_max_nm_per_rad {
            return Err(ConfigError::new(
                "k_min_nm_per_rad",
                self.k_min_nm_per_rad,
                Allowed::AtMost {
                    max: self.k_max_nm_per_rad,
                    reason: "must be < k_max_nm_per_rad",
                },
            )
            .into());
        }
        positive("theta_max_rad", self.theta_max_rad)?;
        positive(
            "motor_speed_max_rad_per_sec",
            self.motor_speed_max_rad_per_sec,
        )?;
        positive(
            "motor_accel_max_rad_per_sec2",
            self.motor_accel_max_rad_per_sec2,
        )?;
        let k = self.stiffness_nm_per_rad.unwrap_or(self.k_max_nm_per_rad);
        let range = Interval::new(self.k_min_nm_per_rad, self.k_max_nm_per_rad);
        if !range.contains(k) {
            return Err(ConfigError::new(
                "stiffness_nm_per_rad",
                k,
                Allowed::Range {
                    min: range.min,
                    max: range.max,
                },
            )
            .into());
        }
        if self.reversals == 0
            || self.reversals > vsa_core::control::kick::constrained::MAX_REVERSALS
        {
            return Err(ConfigError::new(
                "reversals",
                self.reversals as f64,
                Allowed::Range {
                    min: 1.0,
                    max: vsa_core::control::kick::constrained::MAX_REVERSALS as f64,
                },
            )
            .into());
        }
        if self.one_switch && self.model != KickModel::Vsa {
            return Err(Invalid::new(
                "one_switch",
                "true",
                format!(
                    "applies to the vsa model only, not to {} (drop --one-switch)",
                    self.model.name()
                ),
            ));
        }
        positive("rate_hz", self.rate_hz)?;
        let period_secs = 1.0 / self.rate_hz;
        if self.terminal_time_secs * self.rate_hz < 10.0 || period_secs < 1e-6 {
            return Err(ConfigError::new(
                "rate_hz",
                self.rate_hz,
                Allowed::Range {
                    min: 10.0 / self.terminal_time_secs,
                    max: 1e6,
                },
            )
            .into());
        }
        let dt_secs = match self.dt_secs {
            Some(dt) => positive("dt_secs", dt)?,
            None => period_secs,
        };
        // The fastest link is at k_max; the RK4 stability bound ω·dt ≤ 2.8 and, for accuracy,
        // ω·dt ≤ 0.1 (RK4's phase error per step ≈ (ω dt)⁵/120).
        let w_max = (self.k_max_nm_per_rad / self.inertia_kg_m2).sqrt();
        if w_max * dt_secs > 0.1 {
            return Err(ConfigError::new(
                "dt_secs",
                dt_secs,
                Allowed::AtMost {
                    max: 0.1 / w_max,
                    reason: "ω_max·dt ≤ 0.1 for an accurate playback; dt_secs defaults to 1/rate_hz: set --dt or raise --rate",
                },
            )
            .into());
        }
        let out = self.out.clone().unwrap_or_else(|| "kick.mcap".into());
        let mut config = self.clone();
        config.stiffness_nm_per_rad = Some(k);
        config.dt_secs = Some(dt_secs);
        config.out = Some(out.clone());
        Ok(Resolved {
            config,
            sea_stiffness_nm_per_rad: k,
            out,
            dt_secs,
        })
    }
}

impl Resolved {
    /// The resolved configuration as an experiment file (its `experiment` key first): what
    /// `--print-config` prints, `vsa run` runs and the log's `config`
    /// record holds; loading it gives the same run.
    pub fn to_toml(&self) -> Result<String, toml::ser::Error> {
        Ok(header(ExperimentKind::Kick) + &toml::to_string(&self.config)?)
    }

    /// The simulator's settings for a motor range of `±motor_range_rad`.
    pub fn sim(&self, motor_range_rad: f64) -> SimConfig {
        SimConfig {
            dt_secs: self.dt_secs,
            counts_per_turn: None,
            max_deflection_rad: 0.0,
            motor_range_rad: Interval::new(-motor_range_rad, motor_range_rad),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::from_toml;

    #[test]
    fn the_defaults_are_the_fig_6_joint() {
        let r = KickConfig::default().resolve().expect("valid");
        assert_eq!(r.config.model, KickModel::Vsa);
        assert_eq!(r.sea_stiffness_nm_per_rad, 6.25);
        assert_eq!(r.config.theta_max_rad, core::f64::consts::PI);
        assert_eq!(
            (r.config.k_min_nm_per_rad, r.config.inertia_kg_m2),
            (1.0, 1.0)
        );
        assert_eq!(r.out, PathBuf::from("kick.mcap"));
    }

    #[test]
    fn the_printed_configuration_is_a_fixed_point() {
        for text in [
            "",
            "model = \"sea-speed\"\nstiffness_nm_per_rad = 4.0\n",
            "model = \"vsa\"\none_switch = true\nterminal_time_secs = 3.0\n",
        ] {
            let c: KickConfig = from_toml(text, "t").expect("parses");
            let r = c.resolve().expect("valid");
            let printed = r.to_toml().expect("toml");
            let again: KickConfig = crate::experiments::catalog::load(
                &printed,
                "printed",
                crate::experiments::catalog::ExperimentKind::Kick,
            )
            .expect("reloads");
            assert_eq!(
                again.resolve().expect("valid").config,
                r.config,
                "{printed}"
            );
        }
    }

    #[test]
    fn bad_values_name_their_key() {
        for (text, key) in [
            ("terminal_time_secs = 0.0", "terminal_time_secs"),
            ("terminal_time_secs = -1.0", "terminal_time_secs"),
            ("k_min_nm_per_rad = 7.0", "k_min_nm_per_rad"),
            ("k_min_nm_per_rad = 6.25", "k_min_nm_per_rad"),
            ("inertia_kg_m2 = 0.0", "inertia_kg_m2"),
            ("inertia_kg_m2 = -2.0", "inertia_kg_m2"),
            ("stiffness_nm_per_rad = 9.0", "stiffness_nm_per_rad"),
            ("reversals = 4", "reversals"),
            ("model = \"hammer\"\none_switch = true", "one_switch"),
            ("rate_hz = 1.0", "rate_hz"),
            ("dt_secs = 0.1", "dt_secs"),
            ("theta_max_rad = nan", "theta_max_rad"),
        ] {
            let c: KickConfig = from_toml(text, "t").expect("parses");
            let e = c.resolve().expect_err(text);
            assert_eq!(e.key, key, "{text}: {e}");
        }
        let e = from_toml::<KickConfig>("modle = \"vsa\"", "t").expect_err("unknown key");
        assert!(e.to_string().contains("modle"), "{e}");
    }

    #[test]
    fn the_grid_ends_on_the_terminal_time() {
        let g = Grid::new(2_000_000_000, 1000.0);
        assert_eq!(
            (g.period_ns, g.periods, g.end_ns()),
            (1_000_000, 2000, 2_000_000_000)
        );
        // 0.7777 s: 778 periods do not divide it, 800 of 972.125 µs do.
        let g = Grid::new(777_700_000, 1000.0);
        assert_eq!(
            (g.period_ns, g.periods, g.end_ns()),
            (972_125, 800, 777_700_000)
        );
        // A prime number of ns: the nearest grid, less than periods/2 ns off.
        let prime = 1_000_000_007;
        let g = Grid::new(prime, 1000.0);
        assert_eq!(g.periods, 1000);
        assert!(g.end_ns().abs_diff(prime) <= g.periods / 2, "{g:?}");
    }
}
