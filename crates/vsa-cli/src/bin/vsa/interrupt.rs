//! Ctrl-C for the `vsa` binary (the library only takes a stop flag): the first press asks the running experiment to stop at the next tick (the log is
//! finalized and the motors switched off); a second press exits at once with code 3.

use std::sync::atomic::{AtomicBool, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);

/// Install the handler (once; later calls return the same flag) and return the stop flag.
pub fn stop_flag() -> &'static AtomicBool {
    static INSTALLED: std::sync::Once = std::sync::Once::new();
    INSTALLED.call_once(|| {
        // If a handler cannot be installed (another one exists) the flag still works for
        // callers that set it themselves; Ctrl-C then keeps its default behaviour.
        let _ = ctrlc::set_handler(|| {
            if STOP.swap(true, Ordering::SeqCst) {
                std::process::exit(3);
            }
        });
    });
    &STOP
}
