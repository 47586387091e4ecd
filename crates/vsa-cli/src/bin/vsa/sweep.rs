//! `vsa sweep`: flags, the progress bar and printing around [`vsa_cli::sweep`].

use std::path::PathBuf;

use clap::Args;
use vsa_cli::sweep::{self, Param, SweepSpec};

use crate::{Failure, failure, usage};

/// Flags of `vsa sweep`.
#[derive(Args)]
pub struct SweepArgs {
    /// The experiment file (TOML, as `vsa run` takes).
    #[arg(value_name = "EXPERIMENT.toml")]
    pub file: PathBuf,
    /// A swept key: `PATH=START:STOP:N` (N values, both ends included) or `PATH=A,B,C`, the key
    /// path as in the file (e.g. `plant.inertia_kg_m2`). Repeat for a grid (the first varies
    /// slowest).
    #[arg(
        long = "param",
        value_name = "PATH=START:STOP:N",
        required = true,
        allow_hyphen_values = true
    )]
    pub params: Vec<String>,
    /// Output CSV, one row per grid point.
    #[arg(long, value_name = "PATH", default_value = "sweep.csv")]
    pub out: PathBuf,
    /// Output PNG (1-D and 2-D grids); default the CSV's path with `.png`.
    #[arg(long, value_name = "PATH")]
    pub png: Option<PathBuf>,
    /// Do not write a PNG.
    #[arg(long, conflicts_with = "png")]
    pub no_png: bool,
    /// The summary's column to plot (default: the experiment's headline number, e.g. the
    /// first law's settling time).
    #[arg(long, value_name = "COLUMN")]
    pub metric: Option<String>,
    /// Keep each point's MCAP log in this directory (`point_<k>.mcap`, k the CSV's row from 0);
    /// by default they are written to a temporary directory and removed.
    #[arg(long, value_name = "DIR")]
    pub logs: Option<PathBuf>,
    /// Threads (default: all cores). `--jobs 1` is the serial run.
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Check the file and every point's configuration and exit without running.
    #[arg(long)]
    pub check: bool,
}

/// Check, run, write the CSV and the PNG, print where they are.
pub fn run(args: &SweepArgs) -> Result<u8, Failure> {
    let origin = args.file.display().to_string();
    let text = std::fs::read_to_string(&args.file)
        .map_err(|e| usage(anyhow::anyhow!("reading the experiment file {origin}: {e}")))?;
    let params = args
        .params
        .iter()
        .map(|p| p.parse::<Param>())
        .collect::<Result<Vec<_>, _>>()
        .map_err(usage)?;
    let mut spec = SweepSpec::from_text(&text, &origin, params).map_err(usage)?;
    spec.logs.clone_from(&args.logs);
    spec.jobs = args.jobs;
    spec.check().map_err(usage)?;
    let total = spec.points().len();
    if args.check {
        println!(
            "ok: {} over {total} points, would write {}",
            spec.kind,
            args.out.display()
        );
        return Ok(0);
    }
    let stop = crate::interrupt::stop_flag();
    let bar = crate::verbosity::progress().then(|| {
        let b = indicatif::ProgressBar::new(total as u64);
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "{msg} [{bar:40}] {pos}/{len} points, {elapsed} (eta {eta})",
        ) {
            b.set_style(style.progress_chars("=> "));
        }
        b.set_message(format!("sweep {}", spec.kind));
        b
    });
    let progress = |done: usize, _total: usize| {
        if let Some(b) = &bar {
            b.set_position(done as u64);
        }
    };
    let result = sweep::run(&spec, stop, &progress);
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let result = result.map_err(|e| match e {
        sweep::SweepError::Config(_) | sweep::SweepError::File(_) => usage(e),
        other => failure(other),
    })?;
    sweep::write_csv(&result, &args.out).map_err(failure)?;
    crate::verbosity::note!("csv: {}", args.out.display());
    if !args.no_png && matches!(result.params.len(), 1 | 2) {
        let png = args
            .png
            .clone()
            .unwrap_or_else(|| args.out.with_extension("png"));
        let metric = match &args.metric {
            Some(m) => m.clone(),
            None => result
                .default_metric()
                .ok_or_else(|| failure(anyhow::anyhow!("the summaries have no number to plot")))?
                .to_owned(),
        };
        sweep::write_png(&result, &metric, &png).map_err(|e| match &args.metric {
            Some(_) => usage(e),
            None => failure(e),
        })?;
        crate::verbosity::note!("png: {} ({metric})", png.display());
    }
    let failed = result.rows.iter().filter(|r| !r.completed).count();
    println!(
        "{}: {} points, {} completed, {failed} did not",
        spec.kind,
        result.rows.len(),
        result.rows.len() - failed
    );
    if result.interrupted {
        eprintln!("interrupted: the CSV holds the points that ran");
        return Ok(3);
    }
    Ok(if failed > 0 { 1 } else { 0 })
}
