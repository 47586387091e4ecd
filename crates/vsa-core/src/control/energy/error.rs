//! The errors of the coefficient pipeline: bad trajectories, bad buffers, torque beyond a
//! limit. Every variant names what was wrong, the value and what was allowed.

use core::fmt;

use crate::error::ConfigError;

/// Why coefficients could not be computed from a trajectory, a model or a sampled cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum EnergyError {
    /// A parameter out of range (a period `T ≤ 0`, a non-finite amplitude, …).
    Config(ConfigError),
    /// A cycle of fewer samples than the pipeline needs.
    TooFewSamples {
        /// Samples given.
        samples: usize,
        /// The least accepted.
        min: usize,
    },
    /// A buffer whose length does not match the cycle's.
    LengthMismatch {
        /// The buffer's (argument's) name.
        buffer: &'static str,
        /// Its length.
        len: usize,
        /// The length it had to have.
        expected: usize,
    },
    /// A cycle length the FFT does not handle: it must be `≥ 8` with no prime factor above 7
    /// (`2^a 3^b 5^c 7^d`, e.g. 1024 or 10 000).
    UnsupportedLength {
        /// The length given.
        len: usize,
    },
    /// A closed sampled cycle whose end does not meet its start.
    NotPeriodic {
        /// The signal's name.
        signal: &'static str,
        /// Its first sample.
        start: f64,
        /// Its last sample (one period after the first).
        end: f64,
        /// The allowed `|end − start|`.
        tolerance: f64,
    },
    /// The joints of a multi-joint trajectory do not share one period.
    PeriodMismatch {
        /// The joint (0-based) whose period differs from joint 0's.
        joint: usize,
        /// Its period (s).
        period_secs: f64,
        /// Joint 0's period (s).
        expected_secs: f64,
    },
    /// The inverse dynamics need more torque than the configured limit.
    TorqueLimit {
        /// The joint (0-based).
        joint: usize,
        /// The sample (0-based) where `|f|` first exceeded the limit.
        sample: usize,
        /// `f` there (N m).
        torque_nm: f64,
        /// The limit (N m).
        limit_nm: f64,
    },
    /// A sample that is NaN or infinite.
    NonFinite {
        /// The quantity's name (`"f"`, `"q"`, …).
        quantity: &'static str,
        /// The joint (0-based).
        joint: usize,
        /// The sample (0-based).
        sample: usize,
    },
}

impl From<ConfigError> for EnergyError {
    fn from(e: ConfigError) -> Self {
        Self::Config(e)
    }
}

impl fmt::Display for EnergyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Config(e) => write!(f, "{e}"),
            Self::TooFewSamples { samples, min } => {
                write!(f, "a cycle of {samples} samples: at least {min} needed")
            }
            Self::LengthMismatch {
                buffer,
                len,
                expected,
            } => write!(f, "{buffer} has {len} entries, must have {expected}"),
            Self::UnsupportedLength { len } => write!(
                f,
                "a cycle of {len} samples: the FFT needs ≥ 8 samples with no prime factor above 7"
            ),
            Self::NotPeriodic {
                signal,
                start,
                end,
                tolerance,
            } => write!(
                f,
                "{signal} is not periodic: it starts at {start} and ends at {end}, \
                 more than {tolerance} apart"
            ),
            Self::PeriodMismatch {
                joint,
                period_secs,
                expected_secs,
            } => write!(
                f,
                "joint {joint}'s period is {period_secs} s, joint 0's is {expected_secs} s"
            ),
            Self::TorqueLimit {
                joint,
                sample,
                torque_nm,
                limit_nm,
            } => write!(
                f,
                "joint {joint} needs {torque_nm} N m at sample {sample}, beyond the limit \
                 {limit_nm} N m"
            ),
            Self::NonFinite {
                quantity,
                joint,
                sample,
            } => write!(
                f,
                "{quantity} of joint {joint} is not finite at sample {sample}"
            ),
        }
    }
}

impl core::error::Error for EnergyError {}

/// `Ok(())` if `len == expected`, else [`EnergyError::LengthMismatch`].
pub(crate) fn check_len(
    buffer: &'static str,
    len: usize,
    expected: usize,
) -> Result<(), EnergyError> {
    if len == expected {
        Ok(())
    } else {
        Err(EnergyError::LengthMismatch {
            buffer,
            len,
            expected,
        })
    }
}

/// The fewest samples of a cycle the pipeline accepts.
pub const MIN_SAMPLES: usize = 8;

/// `Ok(())` if `samples ≥` [`MIN_SAMPLES`].
pub(crate) fn check_samples(samples: usize) -> Result<(), EnergyError> {
    if samples >= MIN_SAMPLES {
        Ok(())
    } else {
        Err(EnergyError::TooFewSamples {
            samples,
            min: MIN_SAMPLES,
        })
    }
}
