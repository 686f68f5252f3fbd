//! Twin vs field: loads both sides (bags of `FieldObservation`, bags of `PlcStatus` time
//! series averaged per steady operating point, or CSVs of the same shapes), matches the
//! operating points on (frequency, speed), and reports per point the field and twin values
//! and relative errors, the mean relative error, and the study's response-surface statistics
//! for each side ([`crate::stats`]). [`write_report`] adds SVG plots and `report.md`.

use std::path::{Path, PathBuf};

use msgs::harvester_msgs::{FieldObservation, PlcStatus};
use msgs::RosMessage;
use serde::Serialize;

use crate::error::{io_err, BagError, Result};
use crate::field::{parse_csv, FieldData, ImportOptions};
use crate::reader::Bag;
use crate::stats::{mean_abs, relative_error, response_stats, ResponseStats};

/// One steady operating point with its measured (or simulated) means.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OperatingPoint {
    /// Vibration frequency, Hz.
    pub frequency_hz: f64,
    /// Forward speed, km/h.
    pub speed_kmh: f64,
    /// Mean draught, N.
    pub draught_n: f64,
    /// Mean drawbar power, kW.
    pub drawbar_kw: f64,
    /// Where the point comes from (observation label or time window).
    pub label: String,
    /// Samples averaged (1 for a steady observation).
    pub samples: usize,
    /// True when the drawbar power was computed as draught × speed.
    pub drawbar_derived: bool,
}

/// One sample of a time series, for plots.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SeriesSample {
    /// Time, s.
    pub t_s: f64,
    /// Draught, N.
    pub draught_n: f64,
    /// Frequency, Hz.
    pub frequency_hz: f64,
    /// Speed, km/h.
    pub speed_kmh: f64,
}

/// Whether a dataset came as steady points or as a time series.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum DatasetKind {
    /// Steady-state observations.
    Steady,
    /// A time series averaged per operating point.
    Series,
}

/// One side of a comparison.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Dataset {
    /// The input path.
    pub path: PathBuf,
    /// Steady or time series.
    pub kind: DatasetKind,
    /// The operating points.
    pub points: Vec<OperatingPoint>,
    /// The raw time series (empty for steady data).
    pub series: Vec<SeriesSample>,
}

/// How inputs are read.
#[derive(Debug, Clone)]
pub struct LoadOptions {
    /// CSV column to read the draught from instead of `draught_n` (e.g. `reference_dem_n`,
    /// the published DEM prediction); the drawbar power is then draught × speed.
    pub draught_column: Option<String>,
    /// Only messages on this topic (bags); `None` = every message of the type outside `/recorded/`.
    pub topic: Option<String>,
    /// Leading fraction of each constant-setpoint segment of a time series discarded as
    /// transient before averaging.
    pub settle_fraction: f64,
}

impl Default for LoadOptions {
    fn default() -> Self {
        LoadOptions {
            draught_column: None,
            topic: None,
            settle_fraction: 0.25,
        }
    }
}

/// Drawbar power, kW, of a draught (N) at a speed (km/h).
pub fn drawbar_kw(draught_n: f64, speed_kmh: f64) -> f64 {
    draught_n * speed_kmh / 3.6 / 1000.0
}

fn steady_point(o: &FieldObservation) -> OperatingPoint {
    let derived = !o.drawbar_power_kw.is_finite();
    OperatingPoint {
        frequency_hz: o.frequency_hz,
        speed_kmh: o.speed_kmh,
        draught_n: o.draught_n,
        drawbar_kw: if derived {
            drawbar_kw(o.draught_n, o.speed_kmh)
        } else {
            o.drawbar_power_kw
        },
        label: o.label.clone(),
        samples: 1,
        drawbar_derived: derived,
    }
}

/// Loads a bag (directory or `.mcap`) or a `.csv` as one side of a comparison.
pub fn load_dataset(path: impl AsRef<Path>, opts: &LoadOptions) -> Result<Dataset> {
    let path = path.as_ref();
    let is_csv = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("csv"));
    let (kind, points, series) = if is_csv {
        let parsed = parse_csv(path, &ImportOptions::default())?;
        match parsed.data {
            FieldData::Steady(mut obs) => {
                if let Some(col) = &opts.draught_column {
                    let col = col.to_ascii_lowercase();
                    let values = parsed
                        .extra_columns
                        .get(&col)
                        .ok_or_else(|| BagError::Csv {
                            path: path.to_path_buf(),
                            line: 1,
                            column: col.clone(),
                            reason: format!(
                                "no such extra column (have: {})",
                                parsed
                                    .extra_columns
                                    .keys()
                                    .cloned()
                                    .collect::<Vec<_>>()
                                    .join(", ")
                            ),
                        })?;
                    for (o, v) in obs.iter_mut().zip(values) {
                        o.draught_n = *v;
                        o.drawbar_power_kw = f64::NAN;
                    }
                }
                (
                    DatasetKind::Steady,
                    obs.iter().map(steady_point).collect(),
                    Vec::new(),
                )
            }
            FieldData::Series(s) => {
                let (points, series) = average_series(&s, opts.settle_fraction);
                (DatasetKind::Series, points, series)
            }
        }
    } else {
        let bag = Bag::open(path)?;
        // Without an explicit topic, copies of another recording (`twin replay --drive` puts
        // the recorded run under `/recorded/...`) are not this data set.
        let keep = |topic: &str| match opts.topic.as_deref() {
            Some(t) => t == topic,
            None => !topic.starts_with("/recorded/"),
        };
        let obs: Vec<FieldObservation> = bag
            .read_type::<FieldObservation>()?
            .into_iter()
            .filter(|(t, _, _)| keep(t))
            .map(|(_, _, o)| o)
            .collect();
        if !obs.is_empty() {
            (
                DatasetKind::Steady,
                obs.iter().map(steady_point).collect(),
                Vec::new(),
            )
        } else {
            let s: Vec<PlcStatus> = bag
                .read_type::<PlcStatus>()?
                .into_iter()
                .filter(|(t, _, _)| keep(t))
                .map(|(_, _, s)| s)
                .collect();
            if s.is_empty() {
                return Err(BagError::Compare(format!(
                    "{}: no {} or {} messages{}",
                    path.display(),
                    FieldObservation::TYPE_NAME,
                    PlcStatus::TYPE_NAME,
                    opts.topic
                        .as_ref()
                        .map_or(String::new(), |t| format!(" on {t}"))
                )));
            }
            let (points, series) = average_series(&s, opts.settle_fraction);
            (DatasetKind::Series, points, series)
        }
    };
    let points: Vec<OperatingPoint> = points
        .into_iter()
        .filter(|p| p.frequency_hz.is_finite() && p.speed_kmh.is_finite())
        .collect();
    if points.is_empty() {
        return Err(BagError::Compare(format!(
            "{}: no operating point with a finite frequency and speed",
            path.display()
        )));
    }
    Ok(Dataset {
        path: path.to_path_buf(),
        kind,
        points,
        series,
    })
}

/// The operating point a PLC sample belongs to: the setpoints when the PLC has them, else
/// the measured values rounded (0.25 Hz, 0.1 km/h) so that sensor noise does not split a
/// segment.
fn segment_key(s: &PlcStatus) -> (i64, i64) {
    let f = if s.vibration_frequency_setpoint_hz.is_finite() {
        s.vibration_frequency_setpoint_hz
    } else {
        (s.vibration_frequency_hz * 4.0).round() / 4.0
    };
    let v = if s.forward_speed_setpoint_kmh.is_finite() {
        s.forward_speed_setpoint_kmh
    } else {
        (s.forward_speed_kmh * 10.0).round() / 10.0
    };
    // Keys in micro-units: exact for setpoints, and NaN maps to i64::MIN (its own key).
    let q = |x: f64| {
        if x.is_finite() {
            (x * 1e6).round() as i64
        } else {
            i64::MIN
        }
    };
    (q(f), q(v))
}

/// Splits a PLC time series into constant-operating-point segments and averages the steady
/// part of each (the first `settle_fraction` of its duration dropped).
pub fn average_series(
    samples: &[PlcStatus],
    settle_fraction: f64,
) -> (Vec<OperatingPoint>, Vec<SeriesSample>) {
    let series: Vec<SeriesSample> = samples
        .iter()
        .map(|s| SeriesSample {
            t_s: s.header.stamp.as_secs_f64(),
            draught_n: s.draught_force_n,
            frequency_hz: s.vibration_frequency_hz,
            speed_kmh: s.forward_speed_kmh,
        })
        .collect();
    let settle = settle_fraction.clamp(0.0, 0.95);
    let mut points = Vec::new();
    let mut start = 0;
    while start < samples.len() {
        let key = segment_key(&samples[start]);
        let mut end = start + 1;
        while end < samples.len() && segment_key(&samples[end]) == key {
            end += 1;
        }
        let seg = &samples[start..end];
        let t0 = series[start].t_s;
        let t1 = series[end - 1].t_s;
        let cut = t0 + settle * (t1 - t0);
        let steady: Vec<&PlcStatus> = seg
            .iter()
            .zip(&series[start..end])
            .filter(|(_, x)| x.t_s >= cut)
            .map(|(s, _)| s)
            .collect();
        let mean = |f: &dyn Fn(&PlcStatus) -> f64| {
            let v: Vec<f64> = steady
                .iter()
                .map(|s| f(s))
                .filter(|x| x.is_finite())
                .collect();
            if v.is_empty() {
                f64::NAN
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        };
        let freq_sp = mean(&|s| s.vibration_frequency_setpoint_hz);
        let speed_sp = mean(&|s| s.forward_speed_setpoint_kmh);
        let frequency_hz = if freq_sp.is_finite() {
            freq_sp
        } else {
            mean(&|s| s.vibration_frequency_hz)
        };
        let speed_kmh = if speed_sp.is_finite() {
            speed_sp
        } else {
            mean(&|s| s.forward_speed_kmh)
        };
        let draught_n = mean(&|s| s.draught_force_n);
        // Power from the instantaneous product: speed and draught vary together.
        let power = mean(&|s| drawbar_kw(s.draught_force_n, s.forward_speed_kmh));
        // Skip idle segments (standing still, nothing to compare).
        if speed_kmh.is_finite() && speed_kmh > 0.0 && draught_n.is_finite() {
            points.push(OperatingPoint {
                frequency_hz,
                speed_kmh,
                draught_n,
                drawbar_kw: power,
                label: format!("t = {t0:.2}–{t1:.2} s (mean over {cut:.2}–{t1:.2} s)"),
                samples: steady.len(),
                drawbar_derived: true,
            });
        }
        start = end;
    }
    (points, series)
}

/// One matched operating point.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PointComparison {
    /// Frequency (field), Hz.
    pub frequency_hz: f64,
    /// Speed (field), km/h.
    pub speed_kmh: f64,
    /// Field draught, N.
    pub field_draught_n: f64,
    /// Twin draught, N.
    pub twin_draught_n: f64,
    /// (twin − field)/field of the draught.
    pub draught_rel_error: Option<f64>,
    /// Field drawbar power, kW.
    pub field_drawbar_kw: f64,
    /// Twin drawbar power, kW.
    pub twin_drawbar_kw: f64,
    /// (twin − field)/field of the drawbar power.
    pub drawbar_rel_error: Option<f64>,
}

/// Statistics of both sides for both responses.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SideStats {
    /// Draught models (`None` with the reason when the points do not span both factors).
    pub draught: std::result::Result<ResponseStats, String>,
    /// Drawbar-power models.
    pub drawbar: std::result::Result<ResponseStats, String>,
}

/// The result of [`compare`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comparison {
    /// Field input.
    pub field: PathBuf,
    /// Twin input.
    pub twin: PathBuf,
    /// Matched points in field order.
    pub points: Vec<PointComparison>,
    /// Field points without a twin point, (frequency, speed).
    pub unmatched_field: Vec<(f64, f64)>,
    /// Twin points without a field point.
    pub unmatched_twin: Vec<(f64, f64)>,
    /// Mean |relative error| of the draught.
    pub draught_mean_rel_error: Option<f64>,
    /// Mean signed relative error of the draught (bias).
    pub draught_mean_bias: Option<f64>,
    /// Mean |relative error| of the drawbar power.
    pub drawbar_mean_rel_error: Option<f64>,
    /// Mean signed relative error of the drawbar power.
    pub drawbar_mean_bias: Option<f64>,
    /// Response-surface statistics of the field data.
    pub field_stats: SideStats,
    /// Response-surface statistics of the twin data.
    pub twin_stats: SideStats,
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= (0.02 * a.abs().max(b.abs())).max(0.05)
}

fn side_stats(points: &[OperatingPoint]) -> SideStats {
    let xy: Vec<(f64, f64)> = points
        .iter()
        .map(|p| (p.speed_kmh, p.frequency_hz))
        .collect();
    let run = |name: &str, v: Vec<f64>| {
        let ok: Vec<usize> = (0..v.len()).filter(|&i| v[i].is_finite()).collect();
        let pts: Vec<(f64, f64)> = ok.iter().map(|&i| xy[i]).collect();
        let vals: Vec<f64> = ok.iter().map(|&i| v[i]).collect();
        response_stats(name, &pts, &vals).map_err(|e| e.to_string())
    };
    SideStats {
        draught: run("draught_n", points.iter().map(|p| p.draught_n).collect()),
        drawbar: run("drawbar_kw", points.iter().map(|p| p.drawbar_kw).collect()),
    }
}

fn mean(v: impl IntoIterator<Item = Option<f64>>) -> Option<f64> {
    let v: Vec<f64> = v.into_iter().flatten().collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// Matches the operating points of both sides (frequency and speed within 2 % or 0.05) and
/// computes errors and statistics.
pub fn compare(field: &Dataset, twin: &Dataset) -> Result<Comparison> {
    let mut used = vec![false; twin.points.len()];
    let mut points = Vec::new();
    let mut unmatched_field = Vec::new();
    for f in &field.points {
        let m = twin.points.iter().enumerate().find(|(i, t)| {
            !used[*i] && close(f.frequency_hz, t.frequency_hz) && close(f.speed_kmh, t.speed_kmh)
        });
        match m {
            Some((i, t)) => {
                used[i] = true;
                points.push(PointComparison {
                    frequency_hz: f.frequency_hz,
                    speed_kmh: f.speed_kmh,
                    field_draught_n: f.draught_n,
                    twin_draught_n: t.draught_n,
                    draught_rel_error: relative_error(f.draught_n, t.draught_n),
                    field_drawbar_kw: f.drawbar_kw,
                    twin_drawbar_kw: t.drawbar_kw,
                    drawbar_rel_error: relative_error(f.drawbar_kw, t.drawbar_kw),
                });
            }
            None => unmatched_field.push((f.frequency_hz, f.speed_kmh)),
        }
    }
    if points.is_empty() {
        return Err(BagError::Compare(format!(
            "no common operating point: field has {:?}, twin has {:?} (frequency Hz, speed km/h)",
            field
                .points
                .iter()
                .map(|p| (p.frequency_hz, p.speed_kmh))
                .collect::<Vec<_>>(),
            twin.points
                .iter()
                .map(|p| (p.frequency_hz, p.speed_kmh))
                .collect::<Vec<_>>()
        )));
    }
    let unmatched_twin = twin
        .points
        .iter()
        .zip(&used)
        .filter(|(_, u)| !**u)
        .map(|(p, _)| (p.frequency_hz, p.speed_kmh))
        .collect();
    Ok(Comparison {
        field: field.path.clone(),
        twin: twin.path.clone(),
        draught_mean_rel_error: mean_abs(points.iter().map(|p| p.draught_rel_error)),
        draught_mean_bias: mean(points.iter().map(|p| p.draught_rel_error)),
        drawbar_mean_rel_error: mean_abs(points.iter().map(|p| p.drawbar_rel_error)),
        drawbar_mean_bias: mean(points.iter().map(|p| p.drawbar_rel_error)),
        points,
        unmatched_field,
        unmatched_twin,
        field_stats: side_stats(&field.points),
        twin_stats: side_stats(&twin.points),
    })
}

/// Writes `report.md`, `comparison.json` and the SVG plots into `out_dir`; returns the
/// files written.
pub fn write_report(
    cmp: &Comparison,
    field: &Dataset,
    twin: &Dataset,
    out_dir: &Path,
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out_dir).map_err(io_err(out_dir))?;
    let mut written = Vec::new();
    let plots = crate::plots::draw_all(cmp, field, twin, out_dir)?;
    let json_path = out_dir.join("comparison.json");
    let json = serde_json::to_string_pretty(cmp).map_err(|e| BagError::Compare(e.to_string()))?;
    std::fs::write(&json_path, json).map_err(io_err(&json_path))?;
    let md_path = out_dir.join("report.md");
    std::fs::write(&md_path, markdown(cmp, field, twin, &plots)).map_err(io_err(&md_path))?;
    written.push(md_path);
    written.push(json_path);
    written.extend(plots.into_iter().map(|(_, p)| p));
    Ok(written)
}

fn pct(v: Option<f64>) -> String {
    v.map_or("–".to_string(), |e| format!("{:+.1} %", 100.0 * e))
}

fn num(v: Option<f64>, digits: usize) -> String {
    v.map_or("–".to_string(), |x| format!("{x:.digits$}"))
}

fn pval(v: Option<f64>) -> String {
    match v {
        Some(p) if p < 1e-4 => "< 0.0001".to_string(),
        Some(p) => format!("{p:.4}"),
        None => "–".to_string(),
    }
}

fn describe(d: &Dataset) -> String {
    match d.kind {
        DatasetKind::Steady => format!(
            "`{}`: {} steady operating points",
            d.path.display(),
            d.points.len()
        ),
        DatasetKind::Series => format!(
            "`{}`: time series of {} samples averaged into {} operating points",
            d.path.display(),
            d.series.len(),
            d.points.len()
        ),
    }
}

fn stats_section(out: &mut String, title: &str, s: &std::result::Result<ResponseStats, String>) {
    out.push_str(&format!("\n#### {title}\n\n"));
    let s = match s {
        Ok(s) => s,
        Err(e) => {
            out.push_str(&format!("Not fitted: {e}\n"));
            return;
        }
    };
    out.push_str(&format!(
        "{} points; suggested model (sequential F tests, α = 0.05): **{}**\n\n",
        s.n_points,
        s.suggested.as_deref().unwrap_or("–")
    ));
    out.push_str("| model | terms | resid. df | F | p | R² | adj. R² | pred. R² | PRESS |\n");
    out.push_str("|---|---|---|---|---|---|---|---|---|\n");
    for m in &s.models {
        if let Some(why) = &m.not_estimable {
            out.push_str(&format!(
                "| {} | {} | – | – | – | – | – | – | – (not estimable: {}) |\n",
                m.model, m.n_terms, why
            ));
            continue;
        }
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            m.model,
            m.n_terms,
            m.df_resid,
            num(m.f_value, 2),
            pval(m.p_value),
            num(m.r_squared, 4),
            num(m.adj_r_squared, 4),
            num(m.pred_r_squared, 4),
            m.press.map_or("–".into(), |p| format!("{p:.4e}")),
        ));
    }
    if let Some(q) = s.models.iter().rev().find(|m| m.not_estimable.is_none()) {
        out.push_str(&format!(
            "\n{} model terms (coded units, partial F):\n\n| term | coefficient | F | p |\n|---|---|---|---|\n",
            q.model
        ));
        for t in &q.terms {
            out.push_str(&format!(
                "| {} | {:.4} | {} | {} |\n",
                t.term,
                t.coefficient,
                num(t.f_value, 2),
                pval(t.p_value)
            ));
        }
        out.push_str(&format!("\nNatural units: `{}`\n", q.equation));
    }
}

fn markdown(
    cmp: &Comparison,
    field: &Dataset,
    twin: &Dataset,
    plots: &[(String, PathBuf)],
) -> String {
    let mut o = String::from("# Twin vs field\n\n");
    o.push_str(&format!(
        "- Field: {}\n- Twin: {}\n",
        describe(field),
        describe(twin)
    ));
    o.push_str(
        "\nRelative error = (twin − field) / field. Drawbar power marked * is draught × speed.\n",
    );
    o.push_str("\n## Per operating point\n\n");
    o.push_str("| frequency (Hz) | speed (km/h) | field draught (N) | twin draught (N) | rel. error | field drawbar (kW) | twin drawbar (kW) | rel. error |\n");
    o.push_str("|---|---|---|---|---|---|---|---|\n");
    let derived = |d: &Dataset, f: f64, v: f64| {
        d.points
            .iter()
            .find(|p| close(p.frequency_hz, f) && close(p.speed_kmh, v))
            .is_some_and(|p| p.drawbar_derived)
    };
    for p in &cmp.points {
        let star_f = if derived(field, p.frequency_hz, p.speed_kmh) {
            "*"
        } else {
            ""
        };
        let star_t = if derived(twin, p.frequency_hz, p.speed_kmh) {
            "*"
        } else {
            ""
        };
        o.push_str(&format!(
            "| {} | {} | {:.1} | {:.1} | {} | {:.3}{star_f} | {:.3}{star_t} | {} |\n",
            p.frequency_hz,
            p.speed_kmh,
            p.field_draught_n,
            p.twin_draught_n,
            pct(p.draught_rel_error),
            p.field_drawbar_kw,
            p.twin_drawbar_kw,
            pct(p.drawbar_rel_error)
        ));
    }
    let abs_pct = |v: Option<f64>| v.map_or("–".to_string(), |e| format!("{:.2} %", 100.0 * e));
    o.push_str(&format!(
        "\n**Mean relative error** (mean of |error| over {} points): draught {}, drawbar power {}. \
         Mean signed error (bias): draught {}, drawbar power {}.\n",
        cmp.points.len(),
        abs_pct(cmp.draught_mean_rel_error),
        abs_pct(cmp.drawbar_mean_rel_error),
        pct(cmp.draught_mean_bias),
        pct(cmp.drawbar_mean_bias)
    ));
    if !cmp.unmatched_field.is_empty() || !cmp.unmatched_twin.is_empty() {
        o.push_str(&format!(
            "\nUnmatched (frequency Hz, speed km/h): field {:?}; twin {:?}\n",
            cmp.unmatched_field, cmp.unmatched_twin
        ));
    }
    o.push_str("\n## Response-surface statistics\n\nModels in A = speed (km/h) and B = frequency (Hz), fitted in coded units (−1…1 over each side's range) with `dem_core::rsm`: ANOVA with partial sums of squares, predicted R² from PRESS.\n");
    for (side, s) in [("Field", &cmp.field_stats), ("Twin", &cmp.twin_stats)] {
        o.push_str(&format!("\n### {side}\n"));
        stats_section(&mut o, "Draught (N)", &s.draught);
        stats_section(&mut o, "Drawbar power (kW)", &s.drawbar);
    }
    if !plots.is_empty() {
        o.push_str("\n## Plots\n");
        for (title, path) in plots {
            let name = path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            o.push_str(&format!("\n### {title}\n\n![{title}]({name})\n"));
        }
    }
    o
}
