//! The simulated 1-DoF joint (the `[plant]` table): D3.2.2 §2.4.1's link on an ideal linear VSA
//! (eq. (2)) or the qbmove spring (eq. (87)), with its stiffness actuation.

use serde::{Deserialize, Serialize};
use vsa_core::model::joint::JointParams;
use vsa_core::model::spring::{LinearSpring, QbmoveSpring};

/// The spring model of the simulated joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum SpringKind {
    /// The ideal VSA of D3.2.2 eq. (2): stiffness set directly in [k_min, k_max].
    Linear,
    /// The qbmove spring of D3.2.2 eq. (87): stiffness set through the preset.
    Qbmove,
}

/// How the stiffness follows its command.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum ActuationKind {
    /// Instantaneous (the paper's §2.4.1 simulation).
    Instant,
    /// A rate limit crossing the range in the stiffness change time.
    Rate,
    /// Braun et al.'s critically damped servo: 95 % of a step in the stiffness change time.
    Servo,
}

/// Constants of the qbmove spring, D3.2.2 eq. (87) (the `[plant.qbmove]` table).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QbmoveConstants {
    /// `a` (1/rad).
    pub a_per_rad: f64,
    /// `k` (N m).
    pub k_nm: f64,
    /// `m` (N m/rad).
    pub m_nm_per_rad: f64,
    /// Largest preset (rad).
    pub preset_max_rad: f64,
}

impl Default for QbmoveConstants {
    fn default() -> Self {
        let s = QbmoveSpring::PAPER_EQ_87;
        Self {
            a_per_rad: s.a_per_rad,
            k_nm: s.k_nm,
            m_nm_per_rad: s.m_nm_per_rad,
            preset_max_rad: s.preset_max_rad,
        }
    }
}

impl QbmoveConstants {
    /// Whether both are the same constants, compared by value ([`super::approx_eq`]).
    pub fn approx_eq(&self, o: &Self) -> bool {
        use super::approx_eq as eq;
        eq(self.a_per_rad, o.a_per_rad)
            && eq(self.k_nm, o.k_nm)
            && eq(self.m_nm_per_rad, o.m_nm_per_rad)
            && eq(self.preset_max_rad, o.preset_max_rad)
    }

    /// The checked spring.
    pub fn spring(&self) -> Result<QbmoveSpring, vsa_core::ConfigError> {
        QbmoveSpring::new(
            self.a_per_rad,
            self.k_nm,
            self.m_nm_per_rad,
            self.preset_max_rad,
        )
    }
}

/// The simulated joint (the `[plant]` table).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// Spring model of the simulated joint; default linear on the simulator, qbmove on a bus
    /// (the only one a bus device has).
    #[cfg_attr(
        feature = "cli",
        arg(long = "spring", id = "plant.spring", value_enum, value_name = "MODEL")
    )]
    pub spring: Option<SpringKind>,
    /// Link inertia about the joint (kg m²); D3.2.2 §2.4.1: 0.001 + 0.226·0.1².
    #[cfg_attr(
        feature = "cli",
        arg(long = "inertia", id = "plant.inertia_kg_m2", value_name = "KG_M2")
    )]
    pub inertia_kg_m2: f64,
    /// Viscous friction (N m s/rad).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "damping",
            id = "plant.damping_nm_s_per_rad",
            value_name = "NMS_PER_RAD"
        )
    )]
    pub damping_nm_s_per_rad: f64,
    /// Minimum stiffness (N m/rad). Linear spring: its range (default 0.3); qbmove: the law's
    /// soft value (default the spring's minimum, 0.80).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "k-min",
            id = "plant.k_min_nm_per_rad",
            value_name = "NM_PER_RAD"
        )
    )]
    pub k_min_nm_per_rad: Option<f64>,
    /// Maximum stiffness (N m/rad). Linear spring: its range (default 1.0); qbmove: the law's
    /// stiff value (default the spring's maximum, 7.69).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "k-max",
            id = "plant.k_max_nm_per_rad",
            value_name = "NM_PER_RAD"
        )
    )]
    pub k_max_nm_per_rad: Option<f64>,
    /// Constants of the qbmove spring (used with the qbmove spring; TOML only).
    #[cfg_attr(feature = "cli", arg(skip))]
    pub qbmove: QbmoveConstants,
    /// How the stiffness follows its command.
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "stiffness-actuation",
            id = "plant.stiffness_actuation",
            value_enum,
            value_name = "MODEL"
        )
    )]
    pub stiffness_actuation: ActuationKind,
    /// Time from minimum to maximum stiffness for `rate` and `servo` (s); the qbmove's is 0.1.
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "stiffness-change-time",
            id = "plant.stiffness_change_time_secs",
            value_name = "SECS"
        )
    )]
    pub stiffness_change_time_secs: f64,
    /// Encoder resolution of reported positions (counts per turn); absent: exact.
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "counts-per-turn",
            id = "plant.counts_per_turn",
            value_name = "N"
        )
    )]
    pub counts_per_turn: Option<u32>,
    /// Encoder noise on every reading, in counts (the virtual qbmove's sensor: 1 gives −1, 0, +1
    /// count with ¼, ½, ¼; at most 8); absent: none on the simulator (which then needs
    /// counts_per_turn), the virtual cube's 1 count on a virtual bus.
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "encoder-noise",
            id = "plant.encoder_noise_counts",
            value_name = "COUNTS"
        )
    )]
    pub encoder_noise_counts: Option<u8>,
    /// Largest deflection the RK4 stability check assumes (rad; the qbmove spring stiffens
    /// with it; TOML only).
    #[cfg_attr(feature = "cli", arg(skip = PlantConfig::default().max_deflection_rad))]
    pub max_deflection_rad: f64,
}

impl Default for PlantConfig {
    fn default() -> Self {
        let p = JointParams::<LinearSpring>::PAPER_2_4_1;
        Self {
            spring: None,
            inertia_kg_m2: p.inertia_kg_m2,
            damping_nm_s_per_rad: p.damping_nm_s_per_rad,
            k_min_nm_per_rad: None,
            k_max_nm_per_rad: None,
            qbmove: QbmoveConstants::default(),
            stiffness_actuation: ActuationKind::Instant,
            stiffness_change_time_secs: 0.1,
            counts_per_turn: None,
            encoder_noise_counts: None,
            max_deflection_rad: 0.5,
        }
    }
}

impl PlantConfig {
    /// Whether both describe the same plant, numbers compared by value ([`super::approx_eq`]):
    /// a typed `0.00326` is the default inertia.
    pub fn approx_eq(&self, o: &Self) -> bool {
        use super::{approx_eq as eq, approx_eq_opt as eq_opt};
        self.spring == o.spring
            && eq(self.inertia_kg_m2, o.inertia_kg_m2)
            && eq(self.damping_nm_s_per_rad, o.damping_nm_s_per_rad)
            && eq_opt(self.k_min_nm_per_rad, o.k_min_nm_per_rad)
            && eq_opt(self.k_max_nm_per_rad, o.k_max_nm_per_rad)
            && self.qbmove.approx_eq(&o.qbmove)
            && self.stiffness_actuation == o.stiffness_actuation
            && eq(
                self.stiffness_change_time_secs,
                o.stiffness_change_time_secs,
            )
            && self.counts_per_turn == o.counts_per_turn
            && self.encoder_noise_counts == o.encoder_noise_counts
            && eq(self.max_deflection_rad, o.max_deflection_rad)
    }
}
