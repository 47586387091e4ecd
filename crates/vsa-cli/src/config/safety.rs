//! The safety envelope of hardware runs (the `[safety]` table): per joint, the shaft angle's
//! range, the largest shaft speed and the largest spring deflection `|q − r|`. A run on a
//! virtual or serial device that leaves it stops at once, motors off (see
//! [`crate::safety::Envelope`]). Each list holds one value for every joint or one per joint.

use serde::{Deserialize, Serialize};

use super::Invalid;

/// Largest shaft speed by default (rad/s): 10 turns per second. The qbmove protocol reports no
/// speed limit; the paper's impulse gives 21 rad/s right after the hit, and the damping laws
/// that settle on the virtual qbmove stay below 40 rad/s.
pub const DEFAULT_MAX_SHAFT_SPEED_RAD_PER_SEC: f64 = 20.0 * core::f64::consts::PI;

/// Largest spring deflection by default (rad): a quarter turn. The protocol reports none either;
/// the damping experiment's default impulse deflects a soft qbmove by about 1.3 rad.
pub const DEFAULT_MAX_DEFLECTION_RAD: f64 = core::f64::consts::FRAC_PI_2;

/// The envelope (the `[safety]` table); absent lists take the defaults: the shaft angle within the
/// device's motor range (the qbmove's position limits, read from each cube), the speed
/// [`DEFAULT_MAX_SHAFT_SPEED_RAD_PER_SEC`], the deflection [`DEFAULT_MAX_DEFLECTION_RAD`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(deny_unknown_fields, default)]
pub struct SafetyConfig {
    /// Lowest shaft angle per joint (rad), e.g. `-1.5` or `-1.5,-2`; default the device's motor range.
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "shaft-min",
            id = "safety.shaft_min_rad",
            value_name = "RAD",
            value_delimiter = ',',
            allow_hyphen_values = true
        )
    )]
    pub shaft_min_rad: Option<Vec<f64>>,
    /// Highest shaft angle per joint (rad); default the device's motor range.
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "shaft-max",
            id = "safety.shaft_max_rad",
            value_name = "RAD",
            value_delimiter = ',',
            allow_hyphen_values = true
        )
    )]
    pub shaft_max_rad: Option<Vec<f64>>,
    /// Largest shaft speed per joint (rad/s); default 20π (10 turns per second).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "max-shaft-speed",
            id = "safety.max_shaft_speed_rad_per_sec",
            value_name = "RAD_PER_SEC",
            value_delimiter = ','
        )
    )]
    pub max_shaft_speed_rad_per_sec: Option<Vec<f64>>,
    /// Largest spring deflection |q − r| per joint (rad); default π/2.
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "max-deflection",
            id = "safety.max_deflection_rad",
            value_name = "RAD",
            value_delimiter = ','
        )
    )]
    pub max_deflection_rad: Option<Vec<f64>>,
}

/// The value of `list` for joint `j` of `joints` (one value for all, or one per joint).
pub(crate) fn per_joint(list: Option<&[f64]>, j: usize) -> Option<f64> {
    list.map(|l| if l.len() == 1 { l[0] } else { l[j] })
}

impl SafetyConfig {
    /// Check the lists for `joints` joints: finite numbers, the limits positive, one value or one
    /// per joint, and `shaft_min_rad < shaft_max_rad` where both are given.
    pub fn validate(&self, joints: usize) -> Result<(), Invalid> {
        let lists: [(&str, &Option<Vec<f64>>, bool); 4] = [
            ("safety.shaft_min_rad", &self.shaft_min_rad, false),
            ("safety.shaft_max_rad", &self.shaft_max_rad, false),
            (
                "safety.max_shaft_speed_rad_per_sec",
                &self.max_shaft_speed_rad_per_sec,
                true,
            ),
            ("safety.max_deflection_rad", &self.max_deflection_rad, true),
        ];
        for (key, list, positive) in lists {
            let Some(l) = list else { continue };
            if l.len() != 1 && l.len() != joints {
                return Err(Invalid::new(
                    key,
                    format!("{l:?}"),
                    format!(
                        "has {} values: give one for every joint or one per joint ({joints})",
                        l.len()
                    ),
                ));
            }
            for &x in l {
                let ok = if positive {
                    x.is_finite() && x > 0.0
                } else {
                    x.is_finite()
                };
                if !ok {
                    let must = if positive {
                        "must be a finite number > 0"
                    } else {
                        "must be a finite number"
                    };
                    return Err(Invalid::new(key, x, format!("is out of range: {must}")));
                }
            }
        }
        for j in 0..joints {
            if let (Some(lo), Some(hi)) = (
                per_joint(self.shaft_min_rad.as_deref(), j),
                per_joint(self.shaft_max_rad.as_deref(), j),
            ) && lo >= hi
            {
                return Err(Invalid::new(
                    "safety.shaft_min_rad",
                    lo,
                    format!(
                        "is out of range: must be < safety.shaft_max_rad = {hi} (joint {})",
                        j + 1
                    ),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_are_one_value_or_one_per_joint_and_checked() {
        let ok = SafetyConfig {
            max_shaft_speed_rad_per_sec: Some(vec![10.0]),
            max_deflection_rad: Some(vec![1.0, 0.5]),
            ..SafetyConfig::default()
        };
        assert_eq!(ok.validate(2), Ok(()));
        assert_eq!(
            per_joint(ok.max_shaft_speed_rad_per_sec.as_deref(), 1),
            Some(10.0)
        );
        assert_eq!(per_joint(ok.max_deflection_rad.as_deref(), 1), Some(0.5));
        let e = ok.validate(3).expect_err("two for three");
        assert_eq!(e.key, "safety.max_deflection_rad");
        let neg = SafetyConfig {
            max_shaft_speed_rad_per_sec: Some(vec![-1.0]),
            ..SafetyConfig::default()
        };
        assert_eq!(
            neg.validate(1).expect_err("negative").to_string(),
            "safety.max_shaft_speed_rad_per_sec = -1 is out of range: must be a finite number > 0"
        );
        let crossed = SafetyConfig {
            shaft_min_rad: Some(vec![1.0]),
            shaft_max_rad: Some(vec![0.5]),
            ..SafetyConfig::default()
        };
        assert_eq!(
            crossed.validate(1).expect_err("crossed").key,
            "safety.shaft_min_rad"
        );
    }
}
