//! `-q` / `-v`: how much `vsa` says on stderr besides its results and errors.
//!
//! - `-q`: no progress bars, status lines or notes (`log: PATH`); results (stdout), warnings
//!   and errors stay.
//! - default: notes, and a progress bar on a terminal.
//! - `-v`: also the resolved configuration before a run and each topic's message count in the
//!   log after it (read back from the file).

use std::io::IsTerminal;
use std::sync::atomic::{AtomicI8, Ordering};

static LEVEL: AtomicI8 = AtomicI8::new(0);

/// Set the level from the flags: `-q` is -1, each `-v` adds 1.
pub fn set(verbose: u8, quiet: bool) {
    let level = if quiet { -1 } else { verbose.min(3) as i8 };
    LEVEL.store(level, Ordering::Relaxed);
}

/// `-q` was given.
pub fn quiet() -> bool {
    LEVEL.load(Ordering::Relaxed) < 0
}

/// `-v` was given.
pub fn verbose() -> bool {
    LEVEL.load(Ordering::Relaxed) > 0
}

/// Whether to draw progress: stderr is a terminal and `-q` was not given.
pub fn progress() -> bool {
    !quiet() && std::io::stderr().is_terminal()
}

/// A note on stderr, unless `-q`.
macro_rules! note {
    ($($arg:tt)*) => {
        if !$crate::verbosity::quiet() {
            eprintln!($($arg)*);
        }
    };
}
pub(crate) use note;

/// The log's path (unless `-q`) and, with `-v`, its topics with their message counts.
pub fn log_written(path: &std::path::Path) {
    note!("log: {}", path.display());
    if verbose() {
        match vsa_log::read_summary(path) {
            Ok(summary) => {
                for (topic, count) in summary.message_counts() {
                    eprintln!("  {topic}: {count} messages");
                }
            }
            Err(e) => eprintln!("warning: reading back {}: {e}", path.display()),
        }
    }
}

/// With `-v`, the resolved configuration on stderr before a run.
pub fn config(toml: &str) {
    if verbose() {
        eprintln!("configuration:\n{toml}");
    }
}
