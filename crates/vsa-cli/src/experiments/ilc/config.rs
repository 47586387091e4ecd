//! `vsa ilc`'s configuration: [`IlcConfig`], the TOML file and (with the `cli` feature) the
//! flags; [`IlcConfig::resolve`] checks it and fills in each experiment's defaults.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use vsa_core::error::{Allowed, ConfigError, positive};

use super::spec::Experiment;
use crate::config::Invalid;
use crate::config::device::{DeviceConfig, DeviceKind};
use crate::experiments::catalog::{ExperimentKind, header};

/// Where the trials run (from the `[device]` table's `kind`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IlcDevice {
    /// The in-process simulated chain (`vsa_sim::qbmove::chain`).
    Sim,
    /// The same chain behind the emulated qbmove firmware, reached through the qbmove driver
    /// in virtual time (no pty, deterministic): the code path of real cubes.
    Virtual,
}

impl IlcDevice {
    /// The `device.kind` it came from.
    pub const fn name(self) -> &'static str {
        match self {
            IlcDevice::Sim => "sim",
            IlcDevice::Virtual => "virtual",
        }
    }
}

/// The whole experiment: the TOML file (every key optional) and the flags of `vsa ilc`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(deny_unknown_fields, default)]
pub struct IlcConfig {
    /// D3.2.2 §4.7's experiment (the TOML key `case`; `experiment = "ilc"` names the
    /// experiment in an experiment file): 1 (chains of 1-3 cubes, time-varying stiffness), 2 (one cube
    /// crossing the upright, constant stiffness), 3 (two cubes in a horizontal plane meet a
    /// bar after learning, at d = 0 and 0.44 rad unless --preset).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "experiment",
            visible_alias = "case",
            id = "case",
            value_name = "N"
        )
    )]
    pub case: u8,
    /// Cubes in the chain: 1, 2 or 3 for Experiment 1; Experiment 2 has one, Experiment 3 two
    /// (any other value is refused).
    #[cfg_attr(
        feature = "cli",
        arg(long = "chain", id = "chain", value_name = "CUBES")
    )]
    pub chain: Option<usize>,
    /// Learning iterations (trials).
    #[cfg_attr(
        feature = "cli",
        arg(long = "iterations", id = "iterations", value_name = "N")
    )]
    pub iterations: usize,
    /// The input weight R of eq. (78); default the paper's: 3 (Experiment 1), 1 (2), 2 (3).
    #[cfg_attr(feature = "cli", arg(long = "r", id = "r_weight", value_name = "R"))]
    pub r_weight: Option<f64>,
    /// ε of eq. (85), in [0, 1).
    #[cfg_attr(
        feature = "cli",
        arg(long = "epsilon", id = "epsilon", value_name = "EPS")
    )]
    pub epsilon: f64,
    /// The Q-filter's cut-off (Hz), a zero-phase low-pass on the learned feed-forward; 0 turns
    /// it off (the paper's literal law, which diverges with a servo motor).
    #[cfg_attr(
        feature = "cli",
        arg(long = "q-filter", id = "q_filter_hz", value_name = "HZ")
    )]
    pub q_filter_hz: f64,
    /// A constant stiffness preset d (rad) for every joint; default Experiment 1's profile
    /// d_i(t) = 0.22 + 0.15 sin(2πt/10 + 2πi/3), Experiment 2's 0 (low stiffness).
    #[cfg_attr(
        feature = "cli",
        arg(long = "preset", id = "preset_rad", value_name = "RAD")
    )]
    pub preset_rad: Option<f64>,
    /// The controller's inertia model as a multiple of the chain's (1.2: 20 % too large).
    #[cfg_attr(
        feature = "cli",
        arg(long = "inertia-scale", id = "inertia_scale", value_name = "FACTOR")
    )]
    pub inertia_scale: f64,
    /// Control rate (Hz).
    #[cfg_attr(feature = "cli", arg(long = "rate", id = "rate_hz", value_name = "HZ"))]
    pub rate_hz: f64,
    /// Where the trials run (the `[device]` table): `sim`, the simulated chain, or `virtual`,
    /// the same chain behind the emulated firmware through the driver in virtual time
    /// (Experiments 1 and 2; `device.ids` default 1..n). Real cubes (`serial`) are not
    /// supported (docs/experiments.md).
    #[cfg_attr(feature = "cli", command(flatten))]
    pub device: DeviceConfig,
    /// Output MCAP file; default ilc.mcap.
    #[cfg_attr(feature = "cli", arg(long = "out", id = "out", value_name = "PATH"))]
    pub out: Option<PathBuf>,
}

impl Default for IlcConfig {
    fn default() -> Self {
        Self {
            case: 1,
            chain: None,
            iterations: 150,
            r_weight: None,
            epsilon: vsa_core::control::ilc::DEFAULT_EPSILON,
            q_filter_hz: 1.0,
            preset_rad: None,
            inertia_scale: 1.0,
            rate_hz: 200.0,
            device: DeviceConfig::default(),
            out: None,
        }
    }
}

/// [`IlcConfig`] checked, with every default filled in.
#[derive(Clone, Debug)]
pub struct Resolved {
    /// The configuration as run (what `--print-config` prints).
    pub config: IlcConfig,
    /// The experiment.
    pub experiment: Experiment,
    /// Cubes in the chain.
    pub cubes: usize,
    /// `R`.
    pub r_weight: f64,
    /// The Q-filter's cut-off, `None` when off.
    pub q_filter_hz: Option<f64>,
    /// The control period (ns).
    pub period_ns: u64,
    /// Samples of a trial, `t_fin / period + 1`.
    pub samples: usize,
    /// The log.
    pub out: PathBuf,
    /// Where the trials run.
    pub device: IlcDevice,
    /// The cubes' IDs on the virtual chain (joint i is `ids[i]`).
    pub ids: Vec<u8>,
}

impl Resolved {
    /// The preset of joint `joint` at `t_secs` (rad).
    pub fn preset_rad(&self, joint: usize, t_secs: f64) -> f64 {
        match self.config.preset_rad {
            Some(d) => d,
            None => match self.experiment {
                Experiment::One => super::spec::experiment_1_preset_rad(joint, t_secs),
                _ => 0.0,
            },
        }
    }

    /// The resolved configuration as an experiment file (`experiment = "ilc"` first), what
    /// `--print-config` prints and `vsa run` runs.
    pub fn to_toml(&self) -> Result<String, toml::ser::Error> {
        Ok(header(ExperimentKind::Ilc) + &toml::to_string(&self.config)?)
    }
}

impl IlcConfig {
    /// Check everything and fill in the defaults; errors name the key, the value and the range.
    pub fn resolve(&self) -> Result<Resolved, Invalid> {
        let experiment = match self.case {
            1 => Experiment::One,
            2 => Experiment::Two,
            3 => Experiment::Three,
            other => {
                return Err(Invalid::new(
                    "case",
                    other,
                    "is not one of D3.2.2 §4.7's experiments run here: 1, 2 or 3",
                ));
            }
        };
        let cubes = match (experiment, self.chain) {
            (Experiment::One, None) => 1,
            (Experiment::One, Some(c @ 1..=3)) => c,
            (Experiment::One, Some(c)) => {
                return Err(Invalid::new(
                    "chain",
                    c,
                    "is out of range: Experiment 1 runs chains of 1, 2 or 3 cubes",
                ));
            }
            (Experiment::Two, None | Some(1)) => 1,
            (Experiment::Three, None | Some(2)) => 2,
            (Experiment::Two, Some(c)) => {
                return Err(Invalid::new(
                    "chain",
                    c,
                    "does not fit Experiment 2, which has one cube (drop --chain)",
                ));
            }
            (Experiment::Three, Some(c)) => {
                return Err(Invalid::new(
                    "chain",
                    c,
                    "does not fit Experiment 3, which has two cubes (drop --chain)",
                ));
            }
        };
        if self.iterations == 0 || self.iterations > 10_000 {
            return Err(ConfigError::new(
                "iterations",
                self.iterations as f64,
                Allowed::Range {
                    min: 1.0,
                    max: 10_000.0,
                },
            )
            .into());
        }
        let r_weight = positive(
            "r_weight",
            self.r_weight.unwrap_or(experiment.input_weight()),
        )?;
        if !(self.epsilon >= 0.0 && self.epsilon < 1.0) {
            return Err(Invalid::new(
                "epsilon",
                self.epsilon,
                "is out of range: must be in [0, 1) (eq. (85))",
            ));
        }
        positive("rate_hz", self.rate_hz)?;
        if self.rate_hz > 2000.0 || self.rate_hz < 20.0 {
            return Err(ConfigError::new(
                "rate_hz",
                self.rate_hz,
                Allowed::Range {
                    min: 20.0,
                    max: 2000.0,
                },
            )
            .into());
        }
        let nyquist = 0.5 * self.rate_hz;
        let q_filter_hz = if self.q_filter_hz == 0.0 {
            None
        } else if self.q_filter_hz > 0.0 && self.q_filter_hz < nyquist {
            Some(self.q_filter_hz)
        } else {
            return Err(ConfigError::new(
                "q_filter_hz",
                self.q_filter_hz,
                Allowed::Range {
                    min: 0.0,
                    max: nyquist,
                },
            )
            .into());
        };
        if let Some(d) = self.preset_rad
            && !(0.0..=vsa_core::model::spring::QbmoveSpring::PAPER_EQ_87.preset_max_rad)
                .contains(&d)
        {
            return Err(ConfigError::new(
                "preset_rad",
                d,
                Allowed::Range {
                    min: 0.0,
                    max: vsa_core::model::spring::QbmoveSpring::PAPER_EQ_87.preset_max_rad,
                },
            )
            .into());
        }
        if !(self.inertia_scale >= 0.2 && self.inertia_scale <= 5.0) {
            return Err(ConfigError::new(
                "inertia_scale",
                self.inertia_scale,
                Allowed::Range { min: 0.2, max: 5.0 },
            )
            .into());
        }
        let target = self.device.resolve()?;
        ExperimentKind::Ilc.check_device(target.kind())?;
        if self.device.clock == Some(crate::config::device::BusClock::Real) {
            return Err(Invalid::new(
                "device.clock",
                "real",
                "is not supported by 'ilc': its trials on the virtual bus run in virtual time \
                 (clock = \"virtual\", the default for ilc); a real-time trial loop with a \
                 homing move between trials is not built",
            ));
        }
        let device = match target.kind() {
            DeviceKind::Virtual => IlcDevice::Virtual,
            _ => IlcDevice::Sim,
        };
        // The virtual chain's cubes: `device.ids` when it names one per cube, 1..n when left
        // at its default.
        let ids: Vec<u8> = match self.device.ids.as_slice() {
            ids if ids.len() == cubes => ids.to_vec(),
            [1] => (1..=cubes as u8).collect(),
            ids => {
                return Err(Invalid::new(
                    "device.ids",
                    format!("{ids:?}"),
                    format!(
                        "does not fit the chain: give one ID per cube ({cubes}), or none for 1-{cubes}"
                    ),
                ));
            }
        };
        if device == IlcDevice::Virtual && experiment == Experiment::Three {
            return Err(Invalid::new(
                "device.kind",
                "\"virtual\"",
                "does not fit Experiment 3: the bar exists in the simulator only (use --device sim)",
            ));
        }
        let period_ns = (1e9 / self.rate_hz).round() as u64;
        let samples = (experiment.final_time_secs() * 1e9 / period_ns as f64).round() as usize + 1;
        let out = self.out.clone().unwrap_or_else(|| "ilc.mcap".into());
        let mut config = self.clone();
        config.chain = Some(cubes);
        config.r_weight = Some(r_weight);
        config.out = Some(out.clone());
        Ok(Resolved {
            config,
            experiment,
            cubes,
            r_weight,
            q_filter_hz,
            period_ns,
            samples,
            out,
            device,
            ids,
        })
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::config::from_toml;

    #[test]
    fn defaults_per_experiment_and_bad_combinations() {
        let r = IlcConfig::default().resolve().unwrap();
        assert_eq!((r.cubes, r.r_weight, r.samples), (1, 3.0, 4001));
        let two = IlcConfig {
            case: 2,
            ..IlcConfig::default()
        };
        let r = two.resolve().unwrap();
        assert_eq!((r.cubes, r.r_weight, r.samples), (1, 1.0, 6001));
        assert_eq!(r.preset_rad(0, 3.0), 0.0);
        for (text, key) in [
            ("case = 4", "case"),
            ("case = 3\nchain = 3", "chain"),
            ("chain = 4", "chain"),
            ("case = 2\nchain = 2", "chain"),
            (
                "[device]\nkind = \"serial\"\nport = \"/dev/ttyUSB0\"",
                "device.kind",
            ),
            ("case = 3\n[device]\nkind = \"virtual\"", "device.kind"),
            (
                "chain = 2\n[device]\nkind = \"virtual\"\nids = [4]",
                "device.ids",
            ),
            ("iterations = 0", "iterations"),
            ("r_weight = 0.0", "r_weight"),
            ("epsilon = 1.0", "epsilon"),
            ("epsilon = -0.1", "epsilon"),
            ("q_filter_hz = -1.0", "q_filter_hz"),
            ("q_filter_hz = 150.0", "q_filter_hz"),
            ("preset_rad = 0.9", "preset_rad"),
            ("inertia_scale = 0.0", "inertia_scale"),
            ("rate_hz = 5.0", "rate_hz"),
        ] {
            let c: IlcConfig = from_toml(text, "t").unwrap();
            assert_eq!(c.resolve().expect_err(text).key, key, "{text}");
        }
        let chain: IlcConfig =
            from_toml("chain = 2\n[device]\nkind = \"virtual\"\nids = [3, 4]", "t").unwrap();
        let r = chain.resolve().unwrap();
        assert_eq!((r.device, r.ids), (IlcDevice::Virtual, vec![3, 4]));
        let chain: IlcConfig = from_toml("chain = 3\n[device]\nkind = \"virtual\"", "t").unwrap();
        assert_eq!(chain.resolve().unwrap().ids, vec![1, 2, 3]);
        let off: IlcConfig = from_toml("q_filter_hz = 0.0", "t").unwrap();
        assert_eq!(off.resolve().unwrap().q_filter_hz, None);
    }

    #[test]
    fn the_printed_configuration_is_a_fixed_point() {
        let r = IlcConfig::default().resolve().unwrap();
        let printed = r.to_toml().unwrap();
        let again: IlcConfig = crate::experiments::catalog::load(
            &printed,
            "printed",
            crate::experiments::catalog::ExperimentKind::Ilc,
        )
        .unwrap();
        assert_eq!(again.resolve().unwrap().config, r.config);
    }
}
