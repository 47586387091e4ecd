//! Progress of a long run, reported to whoever wants it: the `vsa` binary draws a bar on a
//! terminal, vsa-py could call back into Python, tests and scripts pass `&mut ()` (nothing).

/// Receives a run's progress. Every method has an empty default.
pub trait Progress {
    /// A part of the run begins (e.g. one law), with the ticks it will take.
    fn begin(&mut self, _label: &str, _ticks: u64) {}
    /// One tick done.
    fn tick(&mut self) {}
    /// The whole run is over (also after a failure or an interrupt).
    fn finish(&mut self) {}
}

/// No progress reporting.
impl Progress for () {}
