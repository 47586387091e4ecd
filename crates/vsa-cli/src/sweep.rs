//! `vsa sweep`: an experiment file run over a grid of parameter values, on the simulator, in
//! parallel (rayon), with one CSV row per grid point and a PNG for 1-D and 2-D grids.
//!
//! Each point is the experiment file with the swept keys set (a key path as in the file,
//! `plant.inertia_kg_m2`), checked and run exactly as `vsa run` would run it, into its own log.
//! The points are independent and the simulator is deterministic, so the rows are the same
//! whatever the number of threads: the rows come back in grid order (the first parameter
//! varies slowest). A point that fails keeps its row, with the error in the `error` column.
//!
//! The CSV's columns are the parameters, then every number and flag of the experiment's
//! summary (`vsa <exp> --json`) flattened to dotted paths (`laws.switching.settling_time_secs`),
//! less the log's message counts and wall-clock times, then `completed` and `error`.

use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use rayon::prelude::*;
use serde_json::Value;

use crate::config::device::DeviceKind;
use crate::config::{FileError, Invalid, from_table, lookup_key, set_key};
use crate::experiments::catalog::{ExperimentKind, strip_experiment_key};

/// Largest grid `vsa sweep` runs (points).
pub const MAX_POINTS: usize = 100_000;

/// One swept key: `path=start:stop:n` (n values, both ends included) or `path=a,b,c`.
#[derive(Clone, Debug, PartialEq)]
pub struct Param {
    /// The key path, as in the experiment file (`plant.inertia_kg_m2`).
    pub path: String,
    /// The values, in order.
    pub values: Vec<f64>,
}

impl FromStr for Param {
    type Err = Invalid;
    fn from_str(s: &str) -> Result<Self, Invalid> {
        let bad = |problem: &str| Invalid::new("--param", s, problem.to_owned());
        let (path, spec) = s
            .split_once('=')
            .ok_or_else(|| bad("is not PATH=START:STOP:N or PATH=A,B,C"))?;
        let path = path.trim();
        if path.is_empty() || path.split('.').any(str::is_empty) {
            return Err(bad(
                "names no key: PATH is a key path, e.g. plant.inertia_kg_m2",
            ));
        }
        let number = |t: &str| -> Result<f64, Invalid> {
            t.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| bad(&format!("has `{}`, which is not a finite number", t.trim())))
        };
        let values = if spec.contains(':') {
            let parts: Vec<&str> = spec.split(':').collect();
            let [start, stop, n] = parts[..] else {
                return Err(bad("is not PATH=START:STOP:N (three fields)"));
            };
            let (start, stop) = (number(start)?, number(stop)?);
            let n: usize =
                n.trim().parse().ok().filter(|&n| n >= 1).ok_or_else(|| {
                    bad(&format!("has N = `{}`: must be an integer ≥ 1", n.trim()))
                })?;
            if n == 1 && start != stop {
                return Err(bad(
                    "has N = 1 with START ≠ STOP: give N ≥ 2, or START = STOP",
                ));
            }
            (0..n)
                .map(|k| {
                    if n == 1 {
                        start
                    } else {
                        start + (stop - start) * k as f64 / (n - 1) as f64
                    }
                })
                .collect()
        } else {
            spec.split(',').map(number).collect::<Result<Vec<_>, _>>()?
        };
        Ok(Self {
            path: path.to_owned(),
            values,
        })
    }
}

/// What to sweep.
#[derive(Clone, Debug)]
pub struct SweepSpec {
    /// The experiment.
    pub kind: ExperimentKind,
    /// The experiment file's keys (its `experiment` key dropped).
    pub base: toml::Table,
    /// Where the file came from (for errors).
    pub origin: String,
    /// The swept keys (the grid is their product, the first varying slowest).
    pub params: Vec<Param>,
    /// Keep each point's log here (`point_<k>.mcap`); `None`: a temporary directory, removed.
    pub logs: Option<PathBuf>,
    /// Threads; `None`: all cores.
    pub jobs: Option<usize>,
}

/// Why a sweep could not run.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// The file.
    #[error(transparent)]
    File(#[from] FileError),
    /// A value.
    #[error(transparent)]
    Config(#[from] Invalid),
    /// The logs' directory.
    #[error("the logs' directory {path}: {source}")]
    Logs {
        /// The directory.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The CSV or PNG.
    #[error("writing {path}: {message}")]
    Output {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// The thread pool.
    #[error("starting {jobs} threads: {message}")]
    Threads {
        /// Threads asked for.
        jobs: usize,
        /// Why.
        message: String,
    },
}

impl SweepSpec {
    /// Read an experiment file's text and the swept keys.
    pub fn from_text(text: &str, origin: &str, params: Vec<Param>) -> Result<Self, SweepError> {
        let (kind, rest) = strip_experiment_key(text, origin, None)?;
        let kind = kind.ok_or_else(|| Invalid::new("experiment", "", "missing"))?;
        let base: toml::Table = rest.parse().map_err(|e: toml::de::Error| FileError::Toml {
            origin: origin.to_owned(),
            key: ".".into(),
            message: e.message().to_owned(),
            line: None,
        })?;
        Ok(Self {
            kind,
            base,
            origin: origin.to_owned(),
            params,
            logs: None,
            jobs: None,
        })
    }

    /// The grid's points: one value per parameter, the first parameter varying slowest.
    pub fn points(&self) -> Vec<Vec<f64>> {
        let mut points = vec![Vec::new()];
        for p in &self.params {
            points = points
                .into_iter()
                .flat_map(|head| {
                    p.values.iter().map(move |&v| {
                        let mut point = head.clone();
                        point.push(v);
                        point
                    })
                })
                .collect();
        }
        points
    }

    /// The experiment file of one point: the base with the swept keys set (an integer key
    /// gets an integer, refused if the value is not one).
    pub fn point_table(&self, point: &[f64]) -> Result<toml::Table, Invalid> {
        let mut table = self.base.clone();
        let defaults = default_table(self.kind);
        for (p, &v) in self.params.iter().zip(point) {
            let integer = matches!(
                lookup_key(&defaults, &p.path),
                Some(toml::Value::Integer(_))
            ) || matches!(
                lookup_key(&self.base, &p.path),
                Some(toml::Value::Integer(_))
            );
            let value = if integer {
                if v.fract() != 0.0 || v.abs() > 2f64.powi(53) {
                    return Err(Invalid::new(
                        &p.path,
                        v,
                        "is not an integer: the key takes whole numbers",
                    ));
                }
                toml::Value::Integer(v as i64)
            } else {
                toml::Value::Float(v)
            };
            set_key(&mut table, &p.path, value).map_err(|why| Invalid::new(&p.path, v, why))?;
        }
        Ok(table)
    }

    /// Check everything before anything runs: the parameters, the grid's size, every point's
    /// configuration (keys, values, the device: the simulator only).
    pub fn check(&self) -> Result<(), SweepError> {
        if self.params.is_empty() {
            return Err(Invalid::new(
                "--param",
                "",
                "missing: give at least one PATH=START:STOP:N",
            )
            .into());
        }
        for (k, p) in self.params.iter().enumerate() {
            if self.params[..k].iter().any(|q| q.path == p.path) {
                return Err(Invalid::new("--param", &p.path, "is swept twice").into());
            }
        }
        let n = self
            .params
            .iter()
            .try_fold(1usize, |n, p| n.checked_mul(p.values.len()))
            .unwrap_or(usize::MAX);
        if n > MAX_POINTS {
            return Err(Invalid::new(
                "--param",
                n,
                format!("points are too many: a sweep runs at most {MAX_POINTS}"),
            )
            .into());
        }
        if self.jobs == Some(0) {
            return Err(Invalid::new("--jobs", 0, "is out of range: must be ≥ 1").into());
        }
        for point in self.points() {
            let table = self.point_table(&point)?;
            check_point(self.kind, table, &self.origin)?;
        }
        Ok(())
    }
}

/// One row: the point, the summary's numbers by column, whether it completed, and the error.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// The parameters' values.
    pub point: Vec<f64>,
    /// The summary's numbers and flags (`None`: absent in this point's summary).
    pub metrics: Vec<Option<f64>>,
    /// The run completed.
    pub completed: bool,
    /// Why it did not (empty when it did).
    pub error: String,
}

/// A finished sweep.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepResult {
    /// The experiment.
    pub kind: ExperimentKind,
    /// The parameters.
    pub params: Vec<Param>,
    /// The metric columns.
    pub metrics: Vec<String>,
    /// One row per point, in grid order.
    pub rows: Vec<Row>,
    /// The stop flag ended it: the rows are the points that ran.
    pub interrupted: bool,
}

impl SweepResult {
    /// The CSV text: a header, then one row per point (numbers in shortest round-trip form,
    /// flags as 1/0, absent values empty).
    pub fn csv(&self) -> String {
        let mut out = String::new();
        let header: Vec<&str> = self
            .params
            .iter()
            .map(|p| p.path.as_str())
            .chain(self.metrics.iter().map(String::as_str))
            .chain(["completed", "error"])
            .collect();
        out += &header.join(",");
        out.push('\n');
        for r in &self.rows {
            let mut cells: Vec<String> = r.point.iter().map(|&v| number(v)).collect();
            cells.extend(r.metrics.iter().map(|m| m.map_or(String::new(), number)));
            cells.push(u8::from(r.completed).to_string());
            cells.push(csv_text(&r.error));
            out += &cells.join(",");
            out.push('\n');
        }
        out
    }

    /// The column to plot by default: the experiment's headline number if the summary has it
    /// (damping: the switching law's settling time, else the first law's; kick: the final speed; ILC: the error
    /// reduction; energy: the saving; throw: the VSA's distance), else the first metric.
    pub fn default_metric(&self) -> Option<&str> {
        let preferred: &[&str] = match self.kind {
            ExperimentKind::Damp => &["laws.switching.settling_time_secs", "settling_time_secs"],
            ExperimentKind::Kick => &["final_speed_rad_per_sec"],
            ExperimentKind::Ilc => &["error_reduction"],
            ExperimentKind::Energy => &["saving_vs_rigid"],
            ExperimentKind::Throw => &["distance_m.vsa", "distance_m"],
        };
        preferred
            .iter()
            .find_map(|want| {
                self.metrics
                    .iter()
                    .find(|m| *m == want || m.ends_with(&format!(".{want}")))
            })
            .or(self.metrics.first())
            .map(String::as_str)
    }

    /// The values of column `metric`, by row.
    pub fn column(&self, metric: &str) -> Option<Vec<Option<f64>>> {
        let i = self.metrics.iter().position(|m| m == metric)?;
        Some(self.rows.iter().map(|r| r.metrics[i]).collect())
    }
}

/// A number in shortest round-trip form, with an exponent when very small or large
/// (`2.4e-17`, not `0.000000000000000024`).
fn number(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 || !v.is_finite() || (1e-4..1e16).contains(&a) {
        v.to_string()
    } else {
        format!("{v:e}")
    }
}

fn csv_text(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\"").replace('\n', " "))
    } else {
        s.to_owned()
    }
}

fn default_table(kind: ExperimentKind) -> toml::Table {
    use crate::experiments::{damp, energy, ilc, kick, throw};
    let t = match kind {
        ExperimentKind::Damp => toml::Table::try_from(damp::DampConfig::default()),
        ExperimentKind::Kick => toml::Table::try_from(kick::KickConfig::default()),
        ExperimentKind::Ilc => toml::Table::try_from(ilc::IlcConfig::default()),
        ExperimentKind::Energy => toml::Table::try_from(energy::EnergyConfig::default()),
        ExperimentKind::Throw => toml::Table::try_from(throw::ThrowConfig::default()),
    };
    t.unwrap_or_default()
}

/// Parse and resolve one point (nothing runs): the keys, the values, and that the device is the
/// simulator.
fn check_point(kind: ExperimentKind, table: toml::Table, origin: &str) -> Result<(), SweepError> {
    use crate::experiments::{damp, energy, ilc, kick, throw};
    let device = match kind {
        ExperimentKind::Damp => {
            let c: damp::DampConfig = from_table(table, origin)?;
            c.resolve(false)?.target.kind()
        }
        ExperimentKind::Kick => {
            from_table::<kick::KickConfig>(table, origin)?.resolve()?;
            DeviceKind::Sim
        }
        ExperimentKind::Ilc => {
            let r = from_table::<ilc::IlcConfig>(table, origin)?.resolve()?;
            match r.device {
                ilc::config::IlcDevice::Sim => DeviceKind::Sim,
                ilc::config::IlcDevice::Virtual => DeviceKind::Virtual,
            }
        }
        ExperimentKind::Energy => {
            from_table::<energy::EnergyConfig>(table, origin)?.resolve()?;
            DeviceKind::Sim
        }
        ExperimentKind::Throw => {
            from_table::<throw::ThrowConfig>(table, origin)?.resolve()?;
            DeviceKind::Sim
        }
    };
    if device != DeviceKind::Sim {
        return Err(Invalid::new(
            "device.kind",
            format!("\"{}\"", device.name()),
            "is not the simulator: a sweep runs simulated experiments only (kind = \"sim\")",
        )
        .into());
    }
    Ok(())
}

/// Run one point's experiment into `out` and return its summary (`vsa <exp> --json`'s object).
fn run_point(
    kind: ExperimentKind,
    mut table: toml::Table,
    origin: &str,
    out: &Path,
    stop: &AtomicBool,
) -> Result<Value, String> {
    let out_value = toml::Value::String(out.display().to_string());
    table.insert("out".into(), out_value);
    if kind == ExperimentKind::Throw {
        let png = out.with_extension("png").display().to_string();
        table.insert("plot".into(), toml::Value::String(png));
    }
    // A sweep's points are simulated (check_point): nothing to confirm.
    crate::experiments::any::run_table(kind, table, origin, false, stop).map_err(|e| e.to_string())
}

/// Keys of a summary that are not results: the log's message counts, the configuration,
/// wall-clock times (which differ between runs of the same point).
fn skipped(path: &str) -> bool {
    let leaf = path.rsplit('.').next().unwrap_or(path);
    path == "config"
        || path.starts_with("config.")
        || path == "messages"
        || path.starts_with("messages.")
        || matches!(
            leaf,
            "compute_secs" | "write_secs" | "interrupted" | "completed"
        )
}

/// The summary's numbers and flags by dotted path, in the summary's order.
fn flatten(prefix: &str, v: &Value, out: &mut Vec<(String, f64)>) {
    if skipped(prefix) {
        return;
    }
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                let path = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&path, x, out);
            }
        }
        Value::Number(n) => {
            if let Some(x) = n.as_f64() {
                out.push((prefix.to_owned(), x));
            }
        }
        Value::Bool(b) => out.push((prefix.to_owned(), f64::from(u8::from(*b)))),
        _ => {}
    }
}

/// Run the sweep: every point checked first ([`SweepSpec::check`]), then run on `jobs` threads;
/// `progress(done, total)` is called as points finish (from the worker threads). The stop flag
/// ends it after the running points.
pub fn run(
    spec: &SweepSpec,
    stop: &AtomicBool,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<SweepResult, SweepError> {
    spec.check()?;
    let points = spec.points();
    let (dir, temporary) = match &spec.logs {
        Some(d) => (d.clone(), false),
        None => (
            std::env::temp_dir().join(format!(
                "vsa-sweep-{}-{}",
                std::process::id(),
                std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0, |d| d.as_nanos())
            )),
            true,
        ),
    };
    std::fs::create_dir_all(&dir).map_err(|source| SweepError::Logs {
        path: dir.clone(),
        source,
    })?;
    let pool = {
        let mut b = rayon::ThreadPoolBuilder::new();
        if let Some(j) = spec.jobs {
            b = b.num_threads(j);
        }
        b.build().map_err(|e| SweepError::Threads {
            jobs: spec.jobs.unwrap_or(0),
            message: e.to_string(),
        })?
    };
    let done = AtomicUsize::new(0);
    let total = points.len();
    let outcomes: Vec<Option<Result<Value, String>>> = pool.install(|| {
        points
            .par_iter()
            .enumerate()
            .map(|(k, point)| {
                if stop.load(Ordering::Relaxed) {
                    return None;
                }
                let outcome =
                    spec.point_table(point)
                        .map_err(|e| e.to_string())
                        .and_then(|table| {
                            let out = dir.join(format!("point_{k}.mcap"));
                            run_point(spec.kind, table, &spec.origin, &out, stop)
                        });
                progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
                Some(outcome)
            })
            .collect()
    });
    if temporary {
        let _ = std::fs::remove_dir_all(&dir);
    }
    let mut metrics: Vec<String> = Vec::new();
    let mut flat_rows = Vec::new();
    let mut interrupted = false;
    for (point, outcome) in points.into_iter().zip(outcomes) {
        let Some(outcome) = outcome else {
            interrupted = true;
            continue;
        };
        let (flat, completed, error) = match outcome {
            Ok(v) => {
                let mut flat = Vec::new();
                flatten("", &v, &mut flat);
                let completed = v["completed"].as_bool().unwrap_or(false);
                if v["interrupted"].as_bool() == Some(true) {
                    interrupted = true;
                }
                let error = if completed {
                    String::new()
                } else {
                    "the run did not complete (see its log)".to_owned()
                };
                (flat, completed, error)
            }
            Err(e) => (Vec::new(), false, e),
        };
        for (name, _) in &flat {
            if !metrics.contains(name) {
                metrics.push(name.clone());
            }
        }
        flat_rows.push((point, flat, completed, error));
    }
    let rows = flat_rows
        .into_iter()
        .map(|(point, flat, completed, error)| Row {
            point,
            metrics: metrics
                .iter()
                .map(|m| flat.iter().find(|(n, _)| n == m).map(|&(_, v)| v))
                .collect(),
            completed,
            error,
        })
        .collect();
    Ok(SweepResult {
        kind: spec.kind,
        params: spec.params.clone(),
        metrics,
        rows,
        interrupted,
    })
}

/// Write the CSV.
pub fn write_csv(result: &SweepResult, path: &Path) -> Result<(), SweepError> {
    std::fs::write(path, result.csv()).map_err(|e| SweepError::Output {
        path: path.to_owned(),
        message: e.to_string(),
    })
}

/// Plot `metric` over a 1-D grid (a line with its points) or a 2-D grid (a heat map with a
/// colour bar) as the PNG `path`. Other grids are refused.
pub fn write_png(result: &SweepResult, metric: &str, path: &Path) -> Result<(), SweepError> {
    use plotters::prelude::*;

    use crate::plot::{SANS, colour_bar, draw_png, err, half_step, viridis};
    let fail = |message: String| SweepError::Output {
        path: path.to_owned(),
        message,
    };
    let values = result.column(metric).ok_or_else(|| {
        fail(format!(
            "no column `{metric}` in the summary: one of {}",
            result.metrics.join(", ")
        ))
    })?;
    let finite: Vec<f64> = values
        .iter()
        .flatten()
        .copied()
        .filter(|v| v.is_finite())
        .collect();
    if finite.is_empty() {
        return Err(fail(format!("`{metric}` has no value to plot")));
    }
    let (lo, hi) = finite
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let (lo, hi) = if hi > lo {
        (lo, hi)
    } else {
        (lo - 0.5 * lo.abs().max(1e-9), hi + 0.5 * hi.abs().max(1e-9))
    };
    let title = format!("vsa sweep: {} ({})", metric, result.kind);
    match result.params.as_slice() {
        [p] => {
            let xs = &p.values;
            let (x0, x1) = (xs[0].min(xs[xs.len() - 1]), xs[0].max(xs[xs.len() - 1]));
            let (x0, x1) = if x1 > x0 {
                (x0, x1)
            } else {
                (x0 - 1.0, x1 + 1.0)
            };
            let pad = 0.05 * (hi - lo);
            draw_png(path, (900, 560), |root| {
                let mut chart = ChartBuilder::on(root)
                    .caption(&title, (SANS, 18))
                    .margin(14)
                    .x_label_area_size(46)
                    .y_label_area_size(80)
                    .build_cartesian_2d(x0..x1, (lo - pad)..(hi + pad))
                    .map_err(err)?;
                chart
                    .configure_mesh()
                    .x_desc(p.path.as_str())
                    .y_desc(metric)
                    .label_style((SANS, 13))
                    .axis_desc_style((SANS, 14))
                    .draw()
                    .map_err(err)?;
                let pts: Vec<(f64, f64)> = xs
                    .iter()
                    .zip(&values)
                    .filter_map(|(&x, v)| v.filter(|v| v.is_finite()).map(|v| (x, v)))
                    .collect();
                chart
                    .draw_series(LineSeries::new(pts.iter().copied(), BLUE.stroke_width(2)))
                    .map_err(err)?
                    .label(metric)
                    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLUE));
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 4, BLUE.filled())))
                    .map_err(err)?;
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .label_font((SANS, 13))
                    .draw()
                    .map_err(err)
            })
            .map_err(fail)
        }
        [py, px] => {
            let (ys, xs) = (&py.values, &px.values);
            let (hx, hy) = (half_step(xs).abs(), half_step(ys).abs());
            let (hx, hy) = (
                if hx > 0.0 { hx } else { 0.5 },
                if hy > 0.0 { hy } else { 0.5 },
            );
            let span = |v: &[f64], h: f64| {
                let (a, b) = (v[0].min(v[v.len() - 1]), v[0].max(v[v.len() - 1]));
                (a - h)..(b + h)
            };
            draw_png(path, (980, 640), |root| {
                let (main, bar) = root.split_horizontally(860);
                let mut chart = ChartBuilder::on(&main)
                    .caption(&title, (SANS, 18))
                    .margin(14)
                    .x_label_area_size(46)
                    .y_label_area_size(80)
                    .build_cartesian_2d(span(xs, hx), span(ys, hy))
                    .map_err(err)?;
                chart
                    .configure_mesh()
                    .disable_mesh()
                    .x_desc(px.path.as_str())
                    .y_desc(py.path.as_str())
                    .label_style((SANS, 13))
                    .axis_desc_style((SANS, 14))
                    .draw()
                    .map_err(err)?;
                let n_x = xs.len();
                chart
                    .draw_series(values.iter().enumerate().filter_map(|(i, v)| {
                        let v = v.filter(|v| v.is_finite())?;
                        let (y, x) = (ys[i / n_x], xs[i % n_x]);
                        Some(Rectangle::new(
                            [(x - hx, y - hy), (x + hx, y + hy)],
                            viridis((v - lo) / (hi - lo)).filled(),
                        ))
                    }))
                    .map_err(err)?;
                colour_bar(&bar, lo, hi, metric)
            })
            .map_err(fail)
        }
        _ => Err(fail(format!(
            "a PNG shows 1-D and 2-D grids; this one has {} parameters (the CSV has every point)",
            result.params.len()
        ))),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_short_and_round_trip() {
        for v in [
            0.0,
            0.002,
            1.5,
            2.4214918354709195e-17,
            1e20,
            -3.5e-9,
            5001.0,
        ] {
            let t = number(v);
            assert_eq!(t.parse::<f64>().unwrap(), v, "{t}");
            assert!(t.len() <= 24, "{t}");
        }
        assert_eq!(number(2.4e-17), "2.4e-17");
        assert_eq!(number(0.002), "0.002");
    }

    #[test]
    fn params_parse_ranges_and_lists_and_name_what_is_wrong() {
        let p: Param = "plant.inertia_kg_m2=0.002:0.004:3".parse().unwrap();
        assert_eq!(p.path, "plant.inertia_kg_m2");
        assert_eq!(p.values, vec![0.002, 0.003, 0.004]);
        let p: Param = "law_k=1, 2,5".parse().unwrap();
        assert_eq!(p.values, vec![1.0, 2.0, 5.0]);
        let p: Param = "x=3:3:1".parse().unwrap();
        assert_eq!(p.values, vec![3.0]);
        for (bad, wanted) in [
            ("inertia", "is not PATH=START:STOP:N"),
            ("=1:2:3", "names no key"),
            ("a..b=1:2:3", "names no key"),
            ("x=1:2", "three fields"),
            ("x=1:2:0", "must be an integer ≥ 1"),
            ("x=1:2:1", "N = 1 with START ≠ STOP"),
            ("x=1:nan:3", "not a finite number"),
            ("x=1,b", "`b`, which is not a finite number"),
        ] {
            let e = bad.parse::<Param>().unwrap_err();
            assert_eq!(e.key, "--param", "{bad}");
            assert!(e.to_string().contains(wanted), "{bad}: {e}");
        }
    }

    fn spec(text: &str, params: &[&str]) -> SweepSpec {
        SweepSpec::from_text(
            text,
            "t.toml",
            params.iter().map(|p| p.parse().unwrap()).collect(),
        )
        .unwrap()
    }

    #[test]
    fn the_grid_varies_the_first_parameter_slowest_and_keeps_integer_keys_integers() {
        let s = spec(
            "experiment = \"ilc\"\n",
            &["iterations=2:3:2", "epsilon=0.5,0.9"],
        );
        assert_eq!(
            s.points(),
            vec![
                vec![2.0, 0.5],
                vec![2.0, 0.9],
                vec![3.0, 0.5],
                vec![3.0, 0.9]
            ]
        );
        let t = s.point_table(&[3.0, 0.5]).unwrap();
        assert_eq!(t["iterations"].as_integer(), Some(3));
        assert_eq!(t["epsilon"].as_float(), Some(0.5));
        let e = s.point_table(&[2.5, 0.5]).unwrap_err();
        assert_eq!(e.key, "iterations");
    }

    #[test]
    fn bad_sweeps_are_refused_before_anything_runs() {
        let e = spec("experiment = \"damp\"\n", &["plant.inertia=1:2:2"])
            .check()
            .unwrap_err();
        assert!(e.to_string().contains("unknown field `inertia`"), "{e}");
        let e = spec("experiment = \"damp\"\n", &["plant.inertia_kg_m2=-1:1:2"])
            .check()
            .unwrap_err();
        assert!(
            e.to_string()
                .contains("plant.inertia_kg_m2 = -1 is out of range"),
            "{e}"
        );
        let e = spec(
            "experiment = \"damp\"\n[device]\nkind = \"virtual\"\n",
            &["rate_hz=500:1000:2"],
        )
        .check()
        .unwrap_err();
        assert!(
            e.to_string()
                .contains("a sweep runs simulated experiments only"),
            "{e}"
        );
        let e = spec(
            "experiment = \"damp\"\n",
            &["rate_hz=1:2:2", "rate_hz=3:4:2"],
        )
        .check()
        .unwrap_err();
        assert!(e.to_string().contains("swept twice"), "{e}");
        let e = spec("experiment = \"damp\"\n", &[]).check().unwrap_err();
        assert!(e.to_string().contains("--param: missing"), "{e}");
    }
}
