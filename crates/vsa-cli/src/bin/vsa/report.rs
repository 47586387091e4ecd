//! `vsa report`: an experiment's log read back, its summary printed, its plots written
//! (`vsa_cli::report`; docs/report.md).

use std::path::{Path, PathBuf};

use clap::Args;
use vsa_cli::report;

use crate::{Failure, failure, usage};

/// `vsa report`'s arguments.
#[derive(Args)]
pub struct ReportArgs {
    /// The MCAP log of an experiment (`vsa damp`, `kick`, `ilc`, `energy`, `throw`).
    #[arg(value_name = "RUN.mcap")]
    pub log: PathBuf,
    /// Directory for the PNGs (and `report.html`), created if missing [default: the log's path
    /// without its extension, plus `_report`: `run.mcap` → `run_report/`].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Also write one self-contained HTML page, `DIR/report.html` (plots embedded, the summary
    /// tables, the warnings).
    #[arg(long)]
    pub html: bool,
    /// Print one JSON object (the tables, the summary messages as logged, the warnings, the
    /// files written with their plotting areas) instead of the tables.
    #[arg(long)]
    pub json: bool,
}

/// `run.mcap` → `run_report`.
fn default_out(log: &Path) -> PathBuf {
    let stem = log.with_extension("");
    let mut name = stem
        .file_name()
        .map(|s| s.to_os_string())
        .unwrap_or_default();
    name.push("_report");
    stem.with_file_name(name)
}

fn fail(e: report::ReportError) -> Failure {
    if e.is_usage() { usage(e) } else { failure(e) }
}

/// Runs `vsa report`: exit 0 when the report was written (also for a log cut short, which is
/// reported with a warning), 1 on an error, 2 for a file that is not an experiment's log.
pub fn run(args: &ReportArgs) -> Result<u8, Failure> {
    let r = report::load(&args.log).map_err(fail)?;
    let dir = args.out.clone().unwrap_or_else(|| default_out(&args.log));
    let pngs = report::write_pngs(&r, &dir).map_err(fail)?;
    let html = if args.html {
        let path = dir.join("report.html");
        let layout = report::write_html(&r, &pngs, &path).map_err(fail)?;
        Some((path, layout))
    } else {
        None
    };
    for w in &r.warnings {
        eprintln!("warning: {w}");
    }
    if args.json {
        let mut v = serde_json::to_value(&r).map_err(failure)?;
        if let serde_json::Value::Object(m) = &mut v {
            m.insert("out".into(), serde_json::json!(dir));
            m.insert(
                "files".into(),
                serde_json::to_value(&pngs).map_err(failure)?,
            );
            m.insert(
                "html".into(),
                serde_json::json!(html.as_ref().map(|(p, _)| p)),
            );
            m.insert(
                "html_layout".into(),
                serde_json::to_value(html.as_ref().map(|(_, l)| l)).map_err(failure)?,
            );
        }
        println!("{v}");
    } else {
        print!("{}", r.tables_text());
        for p in &pngs {
            eprintln!("plot: {}", p.path.display());
        }
        if let Some((p, _)) = &html {
            eprintln!("html: {}", p.display());
        }
    }
    Ok(0)
}
