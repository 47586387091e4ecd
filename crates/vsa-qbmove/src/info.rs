//! The GET_INFO text: unframed ASCII, read until the line goes quiet (fact sheet §2, §4.1).
//!
//! The ADV firmware (`infoPrepare`) writes lines such as
//!
//! ```text
//! Firmware version: QBADV v6.1.2.
//! ID: 1
//! Position limit motor 1: inf -> -15000  sup -> 15000
//! Position limit motor 2: inf -> -15000  sup -> 15000
//! Max stiffness: 3000
//! Current limit: 1500
//! ```
//!
//! [`Info::parse`] picks these out and keeps the whole text. Missing lines are `None`; the
//! maximum stiffness then defaults to 3000 wire ticks, as qbdevice-ros does.

use crate::codec::Firmware;
use crate::units::DEFAULT_MAX_STIFFNESS_TICKS;

/// What GET_INFO says. See the [module docs](self).
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct Info {
    /// The text as received (lossy UTF-8).
    pub text: String,
    /// `"QBADV v6.1.2"` from the "Firmware version:" line.
    pub firmware_version: Option<String>,
    /// From the "ID:" line.
    pub id: Option<u8>,
    /// `[inf, sup]` per motor (wire ticks), from the "Position limit motor N:" lines.
    pub position_limits_ticks: [Option<[i32; 2]>; 2],
    /// From the "Max stiffness:" line (wire ticks at motor 1's resolution).
    pub max_stiffness_ticks: Option<i32>,
    /// From the "Current limit:" line (mA).
    pub current_limit_ma: Option<i32>,
}

fn after<'a>(line: &'a str, key: &str) -> Option<&'a str> {
    line.strip_prefix(key).map(str::trim)
}

fn int_after(s: &str, key: &str) -> Option<i32> {
    let i = s.find(key)? + key.len();
    let t = s[i..].trim_start();
    let end = t
        .char_indices()
        .find(|&(k, c)| !(c.is_ascii_digit() || (k == 0 && (c == '-' || c == '+'))))
        .map_or(t.len(), |(k, _)| k);
    t[..end].parse().ok()
}

impl Info {
    /// Parse the text (any line endings, any order, unknown lines ignored).
    pub fn parse(text: &str) -> Self {
        let mut info = Info {
            text: text.to_owned(),
            ..Info::default()
        };
        for line in text.lines().map(str::trim) {
            if let Some(v) = after(line, "Firmware version:") {
                info.firmware_version = Some(v.trim_end_matches('.').trim().to_owned());
            } else if let Some(v) = after(line, "ID:") {
                info.id = v.parse().ok();
            } else if let Some(v) = after(line, "Max stiffness:") {
                info.max_stiffness_ticks = int_after(v, "");
            } else if let Some(v) = after(line, "Current limit:") {
                info.current_limit_ma = int_after(v, "");
            } else if let Some(v) = after(line, "Position limit motor") {
                let motor = v.chars().next().and_then(|c| c.to_digit(10));
                if let (Some(m @ 1..=2), Some(inf), Some(sup)) =
                    (motor, int_after(v, "inf ->"), int_after(v, "sup ->"))
                {
                    info.position_limits_ticks[m as usize - 1] = Some([inf, sup]);
                }
            }
        }
        info
    }

    /// The maximum preset (wire ticks): the "Max stiffness:" value, or 3000 if the line is
    /// missing (qbdevice-ros does the same).
    pub fn max_stiffness_ticks_or_default(&self) -> i32 {
        self.max_stiffness_ticks
            .unwrap_or(DEFAULT_MAX_STIFFNESS_TICKS)
    }

    /// The firmware variant named by the version line (`QBADV` → advanced, `QBMMP` → maker
    /// pro), if recognized.
    pub fn firmware(&self) -> Option<Firmware> {
        let v = self.firmware_version.as_deref()?.to_ascii_uppercase();
        if v.contains("QBADV") {
            Some(Firmware::Advanced)
        } else if v.contains("QBMMP") {
            Some(Firmware::MakerPro)
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) const ADV_TEXT: &str = "\r\nFirmware version: QBADV v6.1.2.\r\n\r\nDEVICE INFO\r\nID: 1\r\n\
        Number of sensors: 3\r\nPWM Limit: 100\r\n\r\nMOTOR INFO\r\nMotor references - Position: 0 0 \r\n\
        Motor enabled: NO\r\n\r\nMEASUREMENTS INFO\r\nSensor value:\r\n1 -> 12\r\n2 -> -3\r\n3 -> 40\r\n\
        Position limit active: 1\r\n\
        Position limit motor 1: inf -> -15000  sup -> 15000\r\n\
        Position limit motor 2: inf -> -14000  sup -> 14500\r\n\
        Max stiffness: 2800\r\nCurrent limit: 1500\r\nMax pwm rate: 0\r\n";

    #[test]
    fn parses_the_adv_text() {
        let i = Info::parse(ADV_TEXT);
        assert_eq!(i.firmware_version.as_deref(), Some("QBADV v6.1.2"));
        assert_eq!(i.firmware(), Some(Firmware::Advanced));
        assert_eq!(i.id, Some(1));
        assert_eq!(
            i.position_limits_ticks,
            [Some([-15000, 15000]), Some([-14000, 14500])]
        );
        assert_eq!(i.max_stiffness_ticks, Some(2800));
        assert_eq!(i.max_stiffness_ticks_or_default(), 2800);
        assert_eq!(i.current_limit_ma, Some(1500));
    }

    #[test]
    fn missing_lines_give_defaults() {
        let i = Info::parse("garbage\n\u{fffd}\nFirmware version: QBMMP v6.1.0.\n");
        assert_eq!(i.max_stiffness_ticks, None);
        assert_eq!(i.max_stiffness_ticks_or_default(), 3000);
        assert_eq!(i.firmware(), Some(Firmware::MakerPro));
        assert_eq!(Info::parse("").firmware(), None);
        assert_eq!(Info::parse("Max stiffness: abc").max_stiffness_ticks, None);
    }
}
