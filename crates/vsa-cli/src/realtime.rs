//! `--realtime`: what the operating system offers a control loop, asked for through safe APIs
//! (the workspace forbids `unsafe`): the `SCHED_FIFO` real-time policy for the calling thread
//! (crate `thread-priority`), so the loop is not preempted by ordinary processes, and
//! `mlockall(MCL_CURRENT | MCL_FUTURE)` (crate `nix`), so no page of the process is swapped out
//! or faulted in mid-tick. Each part is reported as enabled or refused with the OS error (a
//! process without `CAP_SYS_NICE` and with `RLIMIT_RTPRIO` 0 may not take `SCHED_FIFO`; one
//! without `CAP_IPC_LOCK` may lock at most `RLIMIT_MEMLOCK`); off Linux both are unsupported.
//! Nothing here fails a run: the caller prints and logs [`RealtimeStatus`] and goes on.

use std::fmt;

use serde::Serialize;

/// The `SCHED_FIFO` priority asked for (1-99; 80 is above ordinary real-time helpers such as
/// IRQ threads at 50, below the kernel's own watchdogs at 99).
pub const FIFO_PRIORITY: u8 = 80;

/// What became of one part of [`enable`].
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum Part {
    /// In effect.
    Enabled,
    /// The operating system refused it; `error` is its message, `os_error` the errno if known
    /// (1 = EPERM: not permitted).
    Refused {
        /// The OS error's text (`Operation not permitted (os error 1)`).
        error: String,
        /// The errno, if the OS gave one.
        os_error: Option<i32>,
    },
    /// Not available on this operating system.
    Unsupported,
}

impl Part {
    /// Whether it is in effect.
    pub fn enabled(&self) -> bool {
        matches!(self, Part::Enabled)
    }

    #[cfg(target_os = "linux")]
    fn refused(errno: i32) -> Self {
        Part::Refused {
            error: std::io::Error::from_raw_os_error(errno).to_string(),
            os_error: Some(errno),
        }
    }
}

/// `enabled`, `not permitted (…)` (EPERM, or EACCES / ENOMEM from the limits),
/// `failed (…)`, `unsupported on this OS`.
impl fmt::Display for Part {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Part::Enabled => f.write_str("enabled"),
            Part::Refused { error, os_error } => {
                // EPERM, EACCES; ENOMEM is mlockall's answer to RLIMIT_MEMLOCK.
                if matches!(os_error, Some(1 | 12 | 13)) {
                    write!(f, "not permitted ({error})")
                } else {
                    write!(f, "failed ({error})")
                }
            }
            Part::Unsupported => f.write_str("unsupported on this OS"),
        }
    }
}

/// What [`enable`] got.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct RealtimeStatus {
    /// `SCHED_FIFO` at [`Self::priority`] for the calling thread.
    pub sched_fifo: Part,
    /// The priority asked for.
    pub priority: u8,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)`.
    pub mlockall: Part,
}

impl RealtimeStatus {
    /// Whether both parts are in effect.
    pub fn all_enabled(&self) -> bool {
        self.sched_fifo.enabled() && self.mlockall.enabled()
    }
}

/// One line: `realtime: SCHED_FIFO priority 80: enabled; mlockall(MCL_CURRENT|MCL_FUTURE): not
/// permitted (Operation not permitted (os error 1))`.
impl fmt::Display for RealtimeStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "realtime: SCHED_FIFO priority {}: {}; mlockall(MCL_CURRENT|MCL_FUTURE): {}",
            self.priority, self.sched_fifo, self.mlockall
        )
    }
}

/// Ask for `SCHED_FIFO` at [`FIFO_PRIORITY`] for the calling thread (call it from the thread
/// that runs the loop) and lock the process's memory. Never fails: each part says what it got.
pub fn enable() -> RealtimeStatus {
    RealtimeStatus {
        sched_fifo: sched_fifo(FIFO_PRIORITY),
        priority: FIFO_PRIORITY,
        mlockall: lock_memory(),
    }
}

#[cfg(target_os = "linux")]
fn sched_fifo(priority: u8) -> Part {
    use thread_priority::{
        RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
        set_thread_priority_and_policy, thread_native_id,
    };
    let value = match ThreadPriorityValue::try_from(priority) {
        Ok(v) => v,
        Err(e) => {
            return Part::Refused {
                error: e,
                os_error: None,
            };
        }
    };
    match set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    ) {
        Ok(()) => Part::Enabled,
        Err(thread_priority::Error::OS(errno)) => Part::refused(errno),
        Err(e) => Part::Refused {
            error: e.to_string(),
            os_error: None,
        },
    }
}

#[cfg(not(target_os = "linux"))]
fn sched_fifo(_priority: u8) -> Part {
    Part::Unsupported
}

#[cfg(target_os = "linux")]
fn lock_memory() -> Part {
    use nix::sys::mman::{MlockAllFlags, mlockall};
    match mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE) {
        Ok(()) => Part::Enabled,
        Err(errno) => Part::refused(errno as i32),
    }
}

#[cfg(not(target_os = "linux"))]
fn lock_memory() -> Part {
    Part::Unsupported
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_line_names_each_part_and_what_it_got() {
        let s = RealtimeStatus {
            sched_fifo: Part::Enabled,
            priority: 80,
            mlockall: Part::Refused {
                error: "Operation not permitted (os error 1)".into(),
                os_error: Some(1),
            },
        };
        assert_eq!(
            s.to_string(),
            "realtime: SCHED_FIFO priority 80: enabled; mlockall(MCL_CURRENT|MCL_FUTURE): not \
             permitted (Operation not permitted (os error 1))"
        );
        assert!(!s.all_enabled());
        let other = Part::Refused {
            error: "Invalid argument (os error 22)".into(),
            os_error: Some(22),
        };
        assert_eq!(other.to_string(), "failed (Invalid argument (os error 22))");
    }

    /// In this process, whatever the OS permits: each part is enabled or refused with an OS
    /// error, never silently nothing (on Linux).
    #[cfg(target_os = "linux")]
    #[test]
    fn enable_reports_each_part_with_the_os_error_when_refused() {
        // In a thread of its own, so the test harness's other threads keep their policy.
        let s = std::thread::spawn(enable).join().expect("thread");
        for part in [&s.sched_fifo, &s.mlockall] {
            match part {
                Part::Enabled => {}
                Part::Refused { error, os_error } => {
                    assert!(os_error.is_some(), "{error}");
                    assert!(error.contains("os error"), "{error}");
                }
                Part::Unsupported => panic!("Linux supports both: {s}"),
            }
        }
        assert!(
            s.to_string()
                .starts_with("realtime: SCHED_FIFO priority 80: ")
        );
        if s.mlockall.enabled() {
            // Undo it for the rest of the test process.
            let _ = nix::sys::mman::munlockall();
        }
    }
}
