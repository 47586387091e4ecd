//! The progress bar on a terminal (indicatif), behind the library's `Progress` sink.

use vsa_cli::progress::Progress;

/// A bar per law while stderr is a terminal; nothing otherwise.
pub struct Bar {
    bar: Option<indicatif::ProgressBar>,
    on: bool,
}

impl Bar {
    /// A bar if `on`.
    pub fn new(on: bool) -> Self {
        Self { bar: None, on }
    }
}

impl Progress for Bar {
    fn begin(&mut self, label: &str, ticks: u64) {
        if !self.on {
            return;
        }
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
        let b = indicatif::ProgressBar::new(ticks);
        b.set_style(
            indicatif::ProgressStyle::with_template("{msg:12} [{bar:40}] {percent:>3}% {eta}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b.set_message(label.to_owned());
        self.bar = Some(b);
    }

    fn tick(&mut self) {
        if let Some(b) = &self.bar {
            b.inc(1);
        }
    }

    fn finish(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }
}
