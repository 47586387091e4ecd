//! Fault injection on the virtual bus's replies, each fault with a rate, all from one seed.
//!
//! For every reply, in order: with probability `drop` it is not sent; otherwise with probability
//! `corrupt` exactly one byte is XORed with a nonzero mask (byte and mask drawn from the RNG;
//! by default only bytes the checksum covers, so the codec always detects it); independently
//! with probability `delay` it leaves `delay` later (and the replies queued behind it with it).
//! Each reply takes the same number of draws whatever happens to it, so a seed and a request
//! sequence give the same faults every run. `disconnect` closes the pseudo-terminal's master
//! after a number of requests, after a time, or with a probability per request: the client sees
//! a hang-up (an I/O error).
//!
//! The `--faults` string is a comma-separated list of `key=value`:
//!
//! | key | value | meaning |
//! |---|---|---|
//! | `drop` | probability | reply dropped |
//! | `corrupt` | probability, optionally `:any` | one byte flipped (`:any`: header bytes too) |
//! | `delay` | `probability:duration` | extra latency, e.g. `0.02:5ms` |
//! | `disconnect` | `after:N`, `after:duration` or a probability | close the pty |
//! | `seed` | unsigned integer | RNG seed (default 0) |
//!
//! Durations take `ns`, `us` (or `µs`), `ms` or `s`, e.g. `500us`, `1.5ms`, `2s`.
//! Example: `drop=0.05,corrupt=0.01,delay=0.02:5ms,disconnect=after:1000,seed=7`.

use super::SplitMix64;
use super::firmware::ReplyFormat;
use core::time::Duration;
use thiserror::Error;

/// Which bytes a corruption may hit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum CorruptScope {
    /// Only bytes the checksum covers (command, payload, checksum; any byte of a text reply):
    /// every corrupted frame fails the checksum.
    #[default]
    Checksummed,
    /// Any byte, including `"::"`, the ID and LEN: a corrupted LEN may make a decoder wait for
    /// bytes that never come, or (rarely) accept a shorter frame whose checksum happens to hold.
    AnyByte,
}

/// When the pty is closed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Disconnect {
    /// Right after the N-th request has been received (it gets no reply).
    AfterRequests(u64),
    /// At this time after the server started.
    AfterTime(Duration),
    /// With this probability at each request.
    Rate(f64),
}

/// The faults to inject. [`Default`]: none.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct FaultConfig {
    /// Probability that a reply is dropped.
    pub drop_rate: f64,
    /// Probability that a (not dropped) reply has one byte flipped.
    pub corrupt_rate: f64,
    /// Which bytes a corruption may hit.
    pub corrupt_scope: CorruptScope,
    /// Probability that a reply is delayed by [`delay`](Self::delay).
    pub delay_rate: f64,
    /// The extra latency of a delayed reply.
    pub delay: Duration,
    /// When to disconnect, if ever.
    pub disconnect: Option<Disconnect>,
    /// RNG seed.
    pub seed: u64,
}

/// A `--faults` string that cannot be used: names the field, what was given and what is allowed.
#[derive(Clone, Debug, PartialEq, Eq, Error)]
#[error("--faults {field}={value}: {allowed}")]
pub struct FaultParseError {
    /// The key (`drop`, `corrupt`, `delay`, `disconnect`, `seed`, or the unknown key).
    pub field: String,
    /// The value given.
    pub value: String,
    /// What is allowed.
    pub allowed: &'static str,
}

const PROBABILITY: &str = "must be a probability in [0, 1]";
const DURATION: &str =
    "must be a duration ≥ 0 with a unit: ns, us (µs), ms or s (e.g. 5ms, 1.5ms, 200us)";

fn err(field: &str, value: &str, allowed: &'static str) -> FaultParseError {
    FaultParseError {
        field: field.to_owned(),
        value: value.to_owned(),
        allowed,
    }
}

fn probability(field: &str, s: &str) -> Result<f64, FaultParseError> {
    match s.trim().parse::<f64>() {
        Ok(p) if (0.0..=1.0).contains(&p) => Ok(p),
        _ => Err(err(field, s, PROBABILITY)),
    }
}

/// Parse a duration such as `5ms`, `1.5ms`, `200us`, `200µs`, `2s`, `100ns`.
pub fn parse_duration(s: &str) -> Option<Duration> {
    let s = s.trim();
    let (number, scale) = [
        ("ns", 1e-9),
        ("us", 1e-6),
        ("µs", 1e-6),
        ("ms", 1e-3),
        ("s", 1.0),
    ]
    .iter()
    .find_map(|(unit, scale)| s.strip_suffix(unit).map(|n| (n, *scale)))?;
    let x: f64 = number.trim().parse().ok()?;
    let secs = x * scale;
    (0.0..1e9)
        .contains(&secs)
        .then(|| Duration::from_secs_f64(secs))
}

impl FaultConfig {
    /// Whether no fault is configured.
    pub fn is_none(&self) -> bool {
        self.drop_rate == 0.0
            && self.corrupt_rate == 0.0
            && self.delay_rate == 0.0
            && self.disconnect.is_none()
    }

    /// Parse a `--faults` string (see the [module docs](self)); an empty string gives no faults.
    pub fn parse(s: &str) -> Result<Self, FaultParseError> {
        let mut f = Self::default();
        for item in s.split(',').map(str::trim).filter(|i| !i.is_empty()) {
            let (key, value) = item.split_once('=').ok_or_else(|| {
                err(
                    item,
                    "",
                    "each fault is key=value with key drop, corrupt, delay, disconnect or seed",
                )
            })?;
            let (key, value) = (key.trim(), value.trim());
            match key {
                "drop" => f.drop_rate = probability(key, value)?,
                "corrupt" => {
                    let (p, scope) = match value.split_once(':') {
                        None => (value, CorruptScope::Checksummed),
                        Some((p, "any")) => (p, CorruptScope::AnyByte),
                        Some((p, "body")) => (p, CorruptScope::Checksummed),
                        Some(_) => {
                            return Err(err(
                                key,
                                value,
                                "must be a probability in [0, 1], optionally followed by :any or :body",
                            ));
                        }
                    };
                    f.corrupt_rate = probability(key, p)?;
                    f.corrupt_scope = scope;
                }
                "delay" => {
                    let (p, d) = value.split_once(':').ok_or_else(|| {
                        err(
                            key,
                            value,
                            "must be probability:duration, e.g. 0.02:5ms (probability in [0, 1])",
                        )
                    })?;
                    f.delay_rate = probability(key, p)?;
                    f.delay = parse_duration(d).ok_or_else(|| err(key, value, DURATION))?;
                }
                "disconnect" => {
                    f.disconnect = Some(match value.strip_prefix("after:") {
                        Some(n) => match n.trim().parse::<u64>() {
                            Ok(0) => {
                                return Err(err(
                                    key,
                                    value,
                                    "after:N needs N ≥ 1 requests (or after:duration)",
                                ));
                            }
                            Ok(n) => Disconnect::AfterRequests(n),
                            Err(_) => Disconnect::AfterTime(parse_duration(n).ok_or_else(
                                || {
                                    err(
                                        key,
                                        value,
                                        "must be after:N (requests ≥ 1), after:duration (e.g. after:2s) or a probability in [0, 1]",
                                    )
                                },
                            )?),
                        },
                        None => Disconnect::Rate(value.parse::<f64>().ok().filter(|p| (0.0..=1.0).contains(p)).ok_or_else(|| {
                            err(
                                key,
                                value,
                                "must be after:N (requests ≥ 1), after:duration (e.g. after:2s) or a probability in [0, 1]",
                            )
                        })?),
                    });
                }
                "seed" => {
                    f.seed = value
                        .parse()
                        .map_err(|_| err(key, value, "must be an unsigned 64-bit integer"))?;
                }
                _ => {
                    return Err(err(
                        key,
                        value,
                        "unknown fault: use drop, corrupt, delay, disconnect or seed",
                    ));
                }
            }
        }
        Ok(f)
    }
}

/// What happens to one reply.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fate {
    /// Not sent.
    Dropped,
    /// Sent, maybe corrupted, maybe late.
    Sent {
        /// The flipped byte's index, if corrupted.
        corrupted_at: Option<usize>,
        /// Extra latency (ns).
        extra_delay_ns: u64,
    },
}

/// Draws the faults. See the [module docs](self).
#[derive(Clone, Debug)]
pub struct FaultInjector {
    config: FaultConfig,
    replies: SplitMix64,
    disconnects: SplitMix64,
}

impl FaultInjector {
    /// An injector for `config`.
    pub fn new(config: FaultConfig) -> Self {
        Self {
            config,
            replies: SplitMix64::new(config.seed),
            disconnects: SplitMix64::new(config.seed ^ 0xD15C_0AA1_D15C_0AA1),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &FaultConfig {
        &self.config
    }

    /// Decide `bytes`' fate and apply a corruption in place.
    pub fn apply(&mut self, bytes: &mut [u8], format: ReplyFormat) -> Fate {
        // Always five draws per reply, so one reply's fate never shifts another's.
        let drop = self.replies.chance(self.config.drop_rate);
        let corrupt = self.replies.chance(self.config.corrupt_rate);
        let delay = self.replies.chance(self.config.delay_rate);
        let position = self.replies.next_u64();
        let mask = (self.replies.below(255) + 1) as u8;
        if drop {
            return Fate::Dropped;
        }
        let corrupted_at = if corrupt && !bytes.is_empty() {
            let from = match self.config.corrupt_scope {
                CorruptScope::AnyByte => 0,
                CorruptScope::Checksummed => format.checksummed_from().unwrap_or(0),
            }
            .min(bytes.len() - 1);
            let at = from + (position % (bytes.len() - from) as u64) as usize;
            bytes[at] ^= mask;
            Some(at)
        } else {
            None
        };
        let extra_delay_ns = if delay {
            u64::try_from(self.config.delay.as_nanos()).unwrap_or(u64::MAX)
        } else {
            0
        };
        Fate::Sent {
            corrupted_at,
            extra_delay_ns,
        }
    }

    /// Whether to disconnect now, having seen `requests` requests in total (`new_requests` of
    /// them since the last call) at `elapsed` since the start.
    pub fn should_disconnect(
        &mut self,
        requests: u64,
        new_requests: u64,
        elapsed: Duration,
    ) -> bool {
        match self.config.disconnect {
            None => false,
            Some(Disconnect::AfterRequests(n)) => requests >= n,
            Some(Disconnect::AfterTime(t)) => elapsed >= t,
            Some(Disconnect::Rate(p)) => (0..new_requests).any(|_| self.disconnects.chance(p)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_example_string_parses() {
        let f = FaultConfig::parse(
            "drop=0.05,corrupt=0.01,delay=0.02:5ms,disconnect=after:1000,seed=7",
        )
        .expect("valid");
        assert_eq!(
            f,
            FaultConfig {
                drop_rate: 0.05,
                corrupt_rate: 0.01,
                corrupt_scope: CorruptScope::Checksummed,
                delay_rate: 0.02,
                delay: Duration::from_millis(5),
                disconnect: Some(Disconnect::AfterRequests(1000)),
                seed: 7,
            }
        );
        assert!(FaultConfig::parse("").expect("empty").is_none());
        let f = FaultConfig::parse("corrupt=0.5:any, disconnect=after:2.5s").expect("valid");
        assert_eq!(f.corrupt_scope, CorruptScope::AnyByte);
        assert_eq!(
            f.disconnect,
            Some(Disconnect::AfterTime(Duration::from_millis(2500)))
        );
        let f = FaultConfig::parse("disconnect=0.001,delay=1:200µs").expect("valid");
        assert_eq!(f.disconnect, Some(Disconnect::Rate(0.001)));
        assert_eq!(f.delay, Duration::from_micros(200));
    }

    #[test]
    fn errors_name_the_field_and_the_allowed_range() {
        let e = FaultConfig::parse("drop=1.5").expect_err("p > 1");
        assert_eq!(e.field, "drop");
        assert!(
            e.to_string()
                .contains("drop=1.5: must be a probability in [0, 1]"),
            "{e}"
        );
        let e = FaultConfig::parse("delay=0.1").expect_err("no duration");
        assert_eq!(e.field, "delay");
        assert!(e.to_string().contains("probability:duration"), "{e}");
        let e = FaultConfig::parse("delay=0.1:5parsecs").expect_err("bad unit");
        assert!(e.to_string().contains("ns, us"), "{e}");
        let e = FaultConfig::parse("disconnect=after:0").expect_err("zero");
        assert_eq!(e.field, "disconnect");
        let e = FaultConfig::parse("flip=0.1").expect_err("unknown");
        assert_eq!(e.field, "flip");
        assert!(e.to_string().contains("unknown fault"), "{e}");
        let e = FaultConfig::parse("seed=-1").expect_err("negative");
        assert_eq!(e.field, "seed");
        assert!(FaultConfig::parse("drop").is_err());
    }

    #[test]
    fn corruption_flips_exactly_one_checksummed_byte() {
        let mut inj = FaultInjector::new(FaultConfig {
            corrupt_rate: 1.0,
            seed: 3,
            ..FaultConfig::default()
        });
        let clean = [
            0x3A, 0x3A, 0x01, 0x08, 0x84, 0x03, 0xE8, 0xFC, 0x18, 0x00, 0x64, 0xEF,
        ];
        for _ in 0..500 {
            let mut b = clean;
            let fate = inj.apply(&mut b, ReplyFormat::Frame);
            let Fate::Sent {
                corrupted_at: Some(at),
                extra_delay_ns: 0,
            } = fate
            else {
                panic!("{fate:?}");
            };
            assert!(at >= 4);
            let diff: Vec<usize> = (0..b.len()).filter(|&i| b[i] != clean[i]).collect();
            assert_eq!(diff, [at]);
        }
    }

    #[test]
    fn rates_are_met_and_seeds_reproduce() {
        let cfg = FaultConfig {
            drop_rate: 0.05,
            corrupt_rate: 0.01,
            delay_rate: 0.02,
            delay: Duration::from_millis(5),
            seed: 11,
            ..FaultConfig::default()
        };
        let run = || {
            let mut inj = FaultInjector::new(cfg);
            (0..100_000)
                .map(|_| inj.apply(&mut [0x3A, 0x3A, 1, 2, 0, 0], ReplyFormat::Frame))
                .collect::<Vec<_>>()
        };
        let fates = run();
        assert_eq!(fates, run());
        let dropped = fates.iter().filter(|f| **f == Fate::Dropped).count();
        let corrupted = fates
            .iter()
            .filter(|f| {
                matches!(
                    f,
                    Fate::Sent {
                        corrupted_at: Some(_),
                        ..
                    }
                )
            })
            .count();
        let delayed = fates
            .iter()
            .filter(|f| {
                matches!(
                    f,
                    Fate::Sent {
                        extra_delay_ns: 5_000_000,
                        ..
                    }
                )
            })
            .count();
        // Binomial: 5000 ± 69, 950 ± 31, 1900 ± 43; allow 5 σ.
        assert!((5000 - 345..=5000 + 345).contains(&dropped), "{dropped}");
        assert!((950 - 155..=950 + 155).contains(&corrupted), "{corrupted}");
        assert!((1900 - 215..=1900 + 215).contains(&delayed), "{delayed}");
    }

    #[test]
    fn disconnect_triggers() {
        let mut inj = FaultInjector::new(FaultConfig::parse("disconnect=after:3").expect("ok"));
        assert!(!inj.should_disconnect(2, 1, Duration::ZERO));
        assert!(inj.should_disconnect(3, 1, Duration::ZERO));
        let mut inj = FaultInjector::new(FaultConfig::parse("disconnect=after:1s").expect("ok"));
        assert!(!inj.should_disconnect(100, 1, Duration::from_millis(999)));
        assert!(inj.should_disconnect(100, 0, Duration::from_secs(1)));
        let mut inj = FaultInjector::new(FaultConfig::parse("disconnect=1").expect("ok"));
        assert!(!inj.should_disconnect(5, 0, Duration::ZERO));
        assert!(inj.should_disconnect(6, 1, Duration::ZERO));
    }
}
