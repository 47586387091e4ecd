//! The experiments by name, the experiment file's `experiment` key, and which experiment runs on
//! which device (the matrix of `docs/experiments.md`).
//!
//! An experiment file is one experiment's configuration (the TOML `vsa <exp> --print-config`
//! prints) with a top-level `experiment = "<name>"` naming it, so `vsa run FILE` knows which
//! experiment it is and `vsa <exp> --config FILE` can check it was given the right one.
//! [`strip_experiment_key`] reads that key and blanks it out of the text (the line stays, empty,
//! so the experiment's own parser names the file's lines as they are).

use std::fmt;

use serde::Deserialize;

use crate::config::device::DeviceKind;
use crate::config::{FileError, Invalid};

/// One of the papers' experiments.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ExperimentKind {
    /// Oscillation damping by stiffness switching (D3.2.2 §2).
    Damp,
    /// The VSA kick: the fastest link speed at a fixed time (the VSA Kick paper).
    Kick,
    /// Anticipatory control by ILC on a chain of qbmoves (D3.2.2 §4).
    Ilc,
    /// Energy-optimal springs for cyclic tasks (D3.2.2 §3).
    Energy,
    /// Throwing a ball with two qbmoves (Braun et al. §VII).
    Throw,
}

impl ExperimentKind {
    /// Every experiment, in the order of the docs.
    pub const ALL: [ExperimentKind; 5] = [
        ExperimentKind::Damp,
        ExperimentKind::Kick,
        ExperimentKind::Ilc,
        ExperimentKind::Energy,
        ExperimentKind::Throw,
    ];

    /// The name in files and on the command line (`vsa <name>`).
    pub const fn name(self) -> &'static str {
        match self {
            ExperimentKind::Damp => "damp",
            ExperimentKind::Kick => "kick",
            ExperimentKind::Ilc => "ilc",
            ExperimentKind::Energy => "energy",
            ExperimentKind::Throw => "throw",
        }
    }

    /// The experiment called `name`.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    /// Whether this experiment runs on `device`: `Ok` with how, or `Err` with why not.
    pub fn support(self, device: DeviceKind) -> Result<&'static str, &'static str> {
        use DeviceKind::{Serial, Sim, Virtual};
        use ExperimentKind::*;
        match (self, device) {
            (Damp, Sim) => {
                Ok("the simulated joint (linear or qbmove spring, servo or ideal stiffness)")
            }
            (Damp, Virtual) => Ok(
                "a virtual qbmove bus in this process, in real time, its cubes given the plant's link; the impact is applied by the virtual cube",
            ),
            (Damp, Serial) => Ok(
                "real cubes (or `vsa serve`, also `vsa serve --arm` for a chain: the experiment runs on the first ID's joint)",
            ),
            (Ilc, Sim) => {
                Ok("the simulated chain of 1-3 qbmoves (servo motors, friction, encoders, gravity)")
            }
            (Ilc, Virtual) => Ok(
                "the same chain behind the emulated qbmove firmware, through the driver, in virtual time (the virtual chain)",
            ),
            (Ilc, Serial) => Err(
                "ILC's trials reset the chain to its start between trials and run in virtual time; a real-time trial loop with a homing move between trials on real cubes is not built",
            ),
            (Kick, Sim) => Ok("the kick joint m q̈ = k(θ − q) with the model's motor"),
            (Kick, Virtual | Serial) => Err(
                "the kick joint (m = 1 kg m², a linear spring of 1-6.25 N m/rad, a motor range of π rad) is not a qbmove: no cube has that link or spring, so the paper's optimum would not be what a cube does",
            ),
            (Energy, Sim) => Ok("the simulated SEA or PEA arm with the optimal spring"),
            (Energy, Virtual | Serial) => Err(
                "energy runs on a simulated SEA/PEA: the optimal spring is a series or parallel spring of a chosen stiffness and pre-load, which a qbmove cannot mount",
            ),
            (Throw, Sim) => Ok("the simulated two-qbmove arm with the ball's release"),
            (Throw, Virtual | Serial) => Err(
                "a throw needs a release: letting go of the ball at T is a model event, and no qbmove, virtual or real, has a gripper to open",
            ),
        }
    }

    /// [`Self::support`] as a configuration error naming `device.kind`.
    pub fn check_device(self, device: DeviceKind) -> Result<(), Invalid> {
        self.support(device).map(|_| ()).map_err(|why| {
            Invalid::new(
                "device.kind",
                format!("\"{}\"", device.name()),
                format!(
                    "is not supported by `{}`: {why} (the experiment × device matrix: docs/experiments.md)",
                    self.name()
                ),
            )
        })
    }
}

impl fmt::Display for ExperimentKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The names, for messages: `damp, kick, ilc, energy, throw`.
pub fn names() -> String {
    ExperimentKind::ALL.map(ExperimentKind::name).join(", ")
}

/// A file's top-level `experiment` key, with where it is.
#[derive(Deserialize)]
struct Head {
    experiment: Option<toml::Spanned<toml::Value>>,
}

/// Read the top-level `experiment = "<name>"` of an experiment file and return it with the text
/// the key's line blanked out (same lines, so the experiment's parser names the file's lines).
///
/// `expected` is the experiment the caller runs (`vsa <exp> --config FILE`): a key naming another
/// is an error; a missing key is then fine. Without `expected` (`vsa run FILE`) the key is
/// required. Errors name the key, the value, the allowed names and the line.
pub fn strip_experiment_key(
    text: &str,
    origin: &str,
    expected: Option<ExperimentKind>,
) -> Result<(Option<ExperimentKind>, String), FileError> {
    let line_of = |at: usize| text[..at.min(text.len())].matches('\n').count() + 1;
    let err = |message: String, line: Option<usize>| FileError::Toml {
        origin: origin.to_owned(),
        key: "experiment".into(),
        message,
        line,
    };
    // Malformed TOML is reported by the experiment's own parser, with its line.
    let head: Head = match toml::from_str(text) {
        Ok(h) => h,
        Err(e) => {
            return Err(FileError::Toml {
                origin: origin.to_owned(),
                key: ".".into(),
                message: e.message().to_owned(),
                line: e.span().map(|s| line_of(s.start)),
            });
        }
    };
    let Some(value) = head.experiment else {
        return match expected {
            Some(_) => Ok((None, text.to_owned())),
            None => Err(err(
                format!(
                    "missing: an experiment file names its experiment on its first line, e.g. `experiment = \"damp\"` (one of {})",
                    names()
                ),
                None,
            )),
        };
    };
    let span = value.span();
    let line = line_of(span.start);
    let kind = match value.get_ref() {
        toml::Value::String(name) => ExperimentKind::from_name(name).ok_or_else(|| {
            err(
                format!("unknown experiment \"{name}\": must be one of {}", names()),
                Some(line),
            )
        })?,
        toml::Value::Integer(n) if expected == Some(ExperimentKind::Ilc) => {
            return Err(err(
                format!(
                    "= {n}: the ILC experiment's number (1-3) is the key `case` (`case = {n}`); `experiment` names the experiment, `experiment = \"ilc\"`"
                ),
                Some(line),
            ));
        }
        other => {
            return Err(err(
                format!(
                    "= {other} is not an experiment's name: must be a string, one of {}",
                    names()
                ),
                Some(line),
            ));
        }
    };
    if let Some(want) = expected
        && want != kind
    {
        return Err(err(
            format!(
                "= \"{kind}\" but this is `vsa {want}`: run the file with `vsa run {origin}` or `vsa {kind} --config {origin}`"
            ),
            Some(line),
        ));
    }
    // Blank the key from its line's start to the value's end: a top-level key and its value
    // share a line (a comment after it stays a comment).
    let start = text[..span.start].rfind('\n').map_or(0, |i| i + 1);
    let mut out = String::with_capacity(text.len());
    out.push_str(&text[..start]);
    out.extend(
        text[start..span.end]
            .chars()
            .map(|c| if c == '\n' { '\n' } else { ' ' }),
    );
    out.push_str(&text[span.end..]);
    Ok((Some(kind), out))
}

/// Load experiment `kind`'s configuration `T` from an experiment file's `text` (from `origin`):
/// its `experiment` key checked and dropped ([`strip_experiment_key`]), the rest parsed with
/// [`crate::config::from_toml`] (errors name the key and the file's line).
pub fn load<T: serde::de::DeserializeOwned>(
    text: &str,
    origin: &str,
    kind: ExperimentKind,
) -> Result<T, FileError> {
    let (_, rest) = strip_experiment_key(text, origin, Some(kind))?;
    crate::config::from_toml(&rest, origin)
}

/// The experiment file's first line for `kind`, followed by a blank line.
pub fn header(kind: ExperimentKind) -> String {
    format!("experiment = \"{}\"\n\n", kind.name())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_key_is_read_and_blanked_keeping_the_lines() {
        let text = "# a run\nexperiment = \"damp\" # the damping\nlaw = \"kmin\"\n[device]\nkind = \"sim\"\n";
        let (kind, rest) = strip_experiment_key(text, "f.toml", None).expect("parses");
        assert_eq!(kind, Some(ExperimentKind::Damp));
        assert_eq!(rest.lines().count(), text.lines().count());
        assert!(!rest.contains("experiment"), "{rest}");
        assert!(rest.contains("# the damping"), "{rest}");
        let t: toml::Table = rest.parse().expect("still TOML");
        assert_eq!(t["law"].as_str(), Some("kmin"));
    }

    #[test]
    fn a_missing_wrong_or_unknown_key_is_named_with_its_line() {
        let e = strip_experiment_key("law = \"kmin\"\n", "f.toml", None).expect_err("missing");
        assert!(e.to_string().contains("experiment: missing"), "{e}");
        assert!(
            strip_experiment_key("law = \"kmin\"\n", "f.toml", Some(ExperimentKind::Damp)).is_ok()
        );
        let e = strip_experiment_key("\nexperiment = \"dampp\"\n", "f.toml", None)
            .expect_err("unknown");
        assert_eq!(
            e.to_string(),
            "f.toml: experiment: unknown experiment \"dampp\": must be one of damp, kick, ilc, energy, throw (line 2)"
        );
        let e = strip_experiment_key(
            "experiment = \"kick\"\n",
            "f.toml",
            Some(ExperimentKind::Damp),
        )
        .expect_err("another");
        assert!(e.to_string().contains("but this is `vsa damp`"), "{e}");
        let e = strip_experiment_key("experiment = 2\n", "f.toml", Some(ExperimentKind::Ilc))
            .expect_err("old ILC key");
        assert!(e.to_string().contains("`case = 2`"), "{e}");
        let e = strip_experiment_key("experiment = 2\n", "f.toml", None).expect_err("integer");
        assert!(e.to_string().contains("must be a string"), "{e}");
        let e = strip_experiment_key("experiment = \n", "f.toml", None).expect_err("malformed");
        assert!(e.to_string().contains("(line 1)"), "{e}");
    }

    #[test]
    fn the_matrix_has_a_reason_for_every_unsupported_pair() {
        for kind in ExperimentKind::ALL {
            assert!(
                kind.support(DeviceKind::Sim).is_ok(),
                "{kind} on the simulator"
            );
            for device in [DeviceKind::Virtual, DeviceKind::Serial] {
                match kind.check_device(device) {
                    Ok(()) => assert!(matches!(kind, ExperimentKind::Damp | ExperimentKind::Ilc)),
                    Err(e) => {
                        assert_eq!(e.key, "device.kind");
                        assert!(e.to_string().contains("docs/experiments.md"), "{e}");
                    }
                }
            }
        }
        assert!(
            ExperimentKind::Ilc
                .check_device(DeviceKind::Virtual)
                .is_ok()
        );
        assert!(
            ExperimentKind::Ilc
                .check_device(DeviceKind::Serial)
                .is_err()
        );
        assert!(
            ExperimentKind::Damp
                .check_device(DeviceKind::Serial)
                .is_ok()
        );
    }
}
