//! The message types of the log, each a [`Message`](crate::Message): the well-known Foxglove
//! ones ([`foxglove`]) and our own `vsa.*` ones ([`vsa`]).
//!
//! | type | schema | schema file |
//! |---|---|---|
//! | [`JointStates`] | `foxglove.JointStates` | `schemas/foxglove/JointStates.json` (official) |
//! | [`Log`] | `foxglove.Log` | `schemas/foxglove/Log.json` (official) |
//! | [`Stiffness`] | `vsa.Stiffness` | `schemas/vsa/Stiffness.json` |
//! | [`StiffnessSwitch`] | `vsa.StiffnessSwitch` | `schemas/vsa/StiffnessSwitch.json` |
//! | [`Impact`] | `vsa.Impact` | `schemas/vsa/Impact.json` |
//! | [`DampSummary`] | `vsa.DampSummary` | `schemas/vsa/DampSummary.json` |
//! | [`KickPlanSample`] | `vsa.KickPlanSample` | `schemas/vsa/KickPlanSample.json` |
//! | [`KickSwitch`] | `vsa.KickSwitch` | `schemas/vsa/KickSwitch.json` |
//! | [`KickSummary`] | `vsa.KickSummary` | `schemas/vsa/KickSummary.json` |
//! | [`IlcSample`] | `vsa.IlcSample` | `schemas/vsa/IlcSample.json` |
//! | [`IlcIteration`] | `vsa.IlcIteration` | `schemas/vsa/IlcIteration.json` |
//! | [`EnergySample`] | `vsa.EnergySample` | `schemas/vsa/EnergySample.json` |
//! | [`EnergySummary`] | `vsa.EnergySummary` | `schemas/vsa/EnergySummary.json` (with [`EnergyJoint`]) |
//! | [`EnergyCostSample`] | `vsa.EnergyCostSample` | `schemas/vsa/EnergyCostSample.json` |
//! | [`ThrowPlanSample`] | `vsa.ThrowPlanSample` | `schemas/vsa/ThrowPlanSample.json` |
//! | [`ThrowSummary`] | `vsa.ThrowSummary` | `schemas/vsa/ThrowSummary.json` |
//! | [`LoopTiming`] | `vsa.LoopTiming` | `schemas/vsa/LoopTiming.json` |
//! | [`PlaySummary`] | `vsa.PlaySummary` | `schemas/vsa/PlaySummary.json` |
//!
//! The resolved configuration is not a message but a metadata record:
//! [`ConfigRecord`](crate::ConfigRecord).

pub mod foxglove;
pub mod loop_timing;
pub mod play;
pub mod vsa;

pub use foxglove::{JointState, JointStates, Log, LogLevel};
pub use loop_timing::LoopTiming;
pub use play::PlaySummary;
pub use vsa::{
    DampSummary, EnergyCostSample, EnergyJoint, EnergySample, EnergySummary, IlcIteration,
    IlcSample, Impact, ImpactKind, KickInput, KickPlanSample, KickSummary, KickSwitch, Stiffness,
    StiffnessSwitch, ThrowPlanSample, ThrowSummary,
};

/// Schema name and version of every message type of this crate, for readers that report what
/// they know (`vsa report`, Python).
pub const KNOWN_SCHEMAS: [(&str, u32); 18] = {
    use crate::Message;
    [
        (JointStates::SCHEMA_NAME, JointStates::SCHEMA_VERSION),
        (Log::SCHEMA_NAME, Log::SCHEMA_VERSION),
        (Stiffness::SCHEMA_NAME, Stiffness::SCHEMA_VERSION),
        (
            StiffnessSwitch::SCHEMA_NAME,
            StiffnessSwitch::SCHEMA_VERSION,
        ),
        (Impact::SCHEMA_NAME, Impact::SCHEMA_VERSION),
        (DampSummary::SCHEMA_NAME, DampSummary::SCHEMA_VERSION),
        (KickPlanSample::SCHEMA_NAME, KickPlanSample::SCHEMA_VERSION),
        (KickSwitch::SCHEMA_NAME, KickSwitch::SCHEMA_VERSION),
        (KickSummary::SCHEMA_NAME, KickSummary::SCHEMA_VERSION),
        (IlcSample::SCHEMA_NAME, IlcSample::SCHEMA_VERSION),
        (IlcIteration::SCHEMA_NAME, IlcIteration::SCHEMA_VERSION),
        (EnergySample::SCHEMA_NAME, EnergySample::SCHEMA_VERSION),
        (EnergySummary::SCHEMA_NAME, EnergySummary::SCHEMA_VERSION),
        (
            EnergyCostSample::SCHEMA_NAME,
            EnergyCostSample::SCHEMA_VERSION,
        ),
        (
            ThrowPlanSample::SCHEMA_NAME,
            ThrowPlanSample::SCHEMA_VERSION,
        ),
        (ThrowSummary::SCHEMA_NAME, ThrowSummary::SCHEMA_VERSION),
        (LoopTiming::SCHEMA_NAME, LoopTiming::SCHEMA_VERSION),
        (PlaySummary::SCHEMA_NAME, PlaySummary::SCHEMA_VERSION),
    ]
};
