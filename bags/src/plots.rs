//! SVG plots of a comparison (plotters, SVG backend): response-surface contour maps of draught
//! and drawbar power over speed and frequency for each side (same colour scale, so the maps
//! compare by eye), field-vs-twin scatter with the 1:1 line, and time series of PLC bags.

use std::path::{Path, PathBuf};

use dem_core::rsm::{ModelOrder, SurfaceGrid};
use plotters::prelude::*;

use crate::compare::{Comparison, Dataset};
use crate::error::{BagError, Result};
use crate::stats::fit_order;

/// A fitted response surface on a grid, with the model's name.
type Surface = (SurfaceGrid, String);

fn plot_err<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> BagError + '_ {
    move |e| BagError::Plot {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}

/// Draws every plot that the data allow; returns (title, file) pairs.
pub(crate) fn draw_all(
    cmp: &Comparison,
    field: &Dataset,
    twin: &Dataset,
    out_dir: &Path,
) -> Result<Vec<(String, PathBuf)>> {
    let mut out = Vec::new();
    type Pick = fn(&crate::compare::OperatingPoint) -> f64;
    let responses: [(&str, &str, &str, Pick); 2] = [
        ("draught", "Draught", "N", |p| p.draught_n),
        ("drawbar", "Drawbar power", "kW", |p| p.drawbar_kw),
    ];
    for (key, title, unit, pick) in responses {
        let grids: Vec<(&str, Option<Surface>, &Dataset)> = [("field", field), ("twin", twin)]
            .into_iter()
            .map(|(side, d)| (side, surface(d, pick), d))
            .collect();
        let (zmin, zmax) = grids
            .iter()
            .filter_map(|(_, g, _)| g.as_ref())
            .flat_map(|(g, _)| g.z.iter().copied())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), z| {
                (a.min(z), b.max(z))
            });
        for (side, g, d) in &grids {
            let Some((grid, model)) = g else {
                tracing::info!(
                    "{side} {key}: no response surface (points do not span speed and frequency)"
                );
                continue;
            };
            let path = out_dir.join(format!("{key}_{side}_contour.svg"));
            let caption = format!("{title} ({unit}), {side} {model} model");
            contour(&path, &caption, grid, (zmin, zmax), d, pick)?;
            out.push((
                format!("{title}: {side} model over speed and frequency"),
                path,
            ));
        }
    }
    let path = out_dir.join("field_vs_twin.svg");
    scatter(&path, cmp)?;
    out.push(("Field vs twin (1:1 line)".to_string(), path));
    if !field.series.is_empty() || !twin.series.is_empty() {
        let path = out_dir.join("time_series.svg");
        series(&path, field, twin)?;
        out.push(("Time series".to_string(), path));
    }
    Ok(out)
}

/// The highest-order estimable model surface of one response, with its name.
fn surface(d: &Dataset, pick: fn(&crate::compare::OperatingPoint) -> f64) -> Option<Surface> {
    let pts: Vec<_> = d.points.iter().filter(|p| pick(p).is_finite()).collect();
    let xy: Vec<(f64, f64)> = pts.iter().map(|p| (p.speed_kmh, p.frequency_hz)).collect();
    let z: Vec<f64> = pts.iter().map(|p| pick(p)).collect();
    for order in [
        ModelOrder::Quadratic,
        ModelOrder::TwoFactorInteraction,
        ModelOrder::Linear,
    ] {
        if let Ok(fit) = fit_order(&xy, &z, order) {
            if let Ok(g) = fit.surface.surface_grid(0, 1, None, 41, 41) {
                return Some((g, order.name().to_string()));
            }
        }
    }
    None
}

/// Iso-line segments of a grid at `level` by marching squares.
fn isolines(g: &SurfaceGrid, level: f64) -> Vec<[(f64, f64); 2]> {
    let mut segs = Vec::new();
    for i in 0..g.x.len() - 1 {
        for j in 0..g.y.len() - 1 {
            let c = [
                (g.x[i], g.y[j], g.z[(i, j)]),
                (g.x[i + 1], g.y[j], g.z[(i + 1, j)]),
                (g.x[i + 1], g.y[j + 1], g.z[(i + 1, j + 1)]),
                (g.x[i], g.y[j + 1], g.z[(i, j + 1)]),
            ];
            let mut hits = Vec::with_capacity(4);
            for k in 0..4 {
                let (a, b) = (c[k], c[(k + 1) % 4]);
                if (a.2 < level) != (b.2 < level) {
                    let t = (level - a.2) / (b.2 - a.2);
                    hits.push((a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1)));
                }
            }
            // Two crossings: one segment; four (saddle): pair neighbours, which is one of
            // the two valid choices and fine at this resolution.
            for pair in hits.chunks_exact(2) {
                segs.push([pair[0], pair[1]]);
            }
        }
    }
    segs
}

fn contour(
    path: &Path,
    caption: &str,
    g: &SurfaceGrid,
    (zmin, zmax): (f64, f64),
    d: &Dataset,
    pick: fn(&crate::compare::OperatingPoint) -> f64,
) -> Result<()> {
    let e = plot_err(path);
    let root = SVGBackend::new(path, (780, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let (main, bar) = root.split_horizontally(650);
    let (x0, x1) = (g.x[0], g.x[g.x.len() - 1]);
    let (y0, y1) = (g.y[0], g.y[g.y.len() - 1]);
    let mut chart = ChartBuilder::on(&main)
        .caption(caption, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(&e)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("speed (km/h)")
        .y_desc("frequency (Hz)")
        .draw()
        .map_err(&e)?;
    let span = if zmax > zmin { zmax - zmin } else { 1.0 };
    let (dx, dy) = (g.x[1] - g.x[0], g.y[1] - g.y[0]);
    chart
        .draw_series(
            (0..g.x.len())
                .flat_map(|i| (0..g.y.len()).map(move |j| (i, j)))
                .map(|(i, j)| {
                    let t = ((g.z[(i, j)] - zmin) / span).clamp(0.0, 1.0);
                    Rectangle::new(
                        [
                            ((g.x[i] - dx / 2.0).max(x0), (g.y[j] - dy / 2.0).max(y0)),
                            ((g.x[i] + dx / 2.0).min(x1), (g.y[j] + dy / 2.0).min(y1)),
                        ],
                        ViridisRGB::get_color(t).filled(),
                    )
                }),
        )
        .map_err(&e)?;
    for k in 1..10 {
        let level = zmin + span * k as f64 / 10.0;
        let segs = isolines(g, level);
        if segs.is_empty() {
            continue;
        }
        chart
            .draw_series(
                segs.iter()
                    .map(|s| PathElement::new(vec![s[0], s[1]], BLACK.stroke_width(1))),
            )
            .map_err(&e)?;
        let mid = segs[segs.len() / 2][0];
        chart
            .draw_series(std::iter::once(Text::new(
                format_level(level),
                mid,
                ("sans-serif", 11).into_font().color(&WHITE),
            )))
            .map_err(&e)?;
    }
    chart
        .draw_series(
            d.points
                .iter()
                .filter(|p| pick(p).is_finite())
                .map(|p| Circle::new((p.speed_kmh, p.frequency_hz), 4, RED.filled())),
        )
        .map_err(&e)?;
    // Colour bar.
    let mut cb = ChartBuilder::on(&bar)
        .margin_top(40)
        .margin_bottom(52)
        .margin_right(8)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..1.0, zmin..zmin + span)
        .map_err(&e)?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(6)
        .y_label_style(("sans-serif", 12))
        .y_label_formatter(&|v| format_level(*v))
        .draw()
        .map_err(&e)?;
    cb.draw_series((0..100).map(|k| {
        let a = zmin + span * k as f64 / 100.0;
        let b = zmin + span * (k + 1) as f64 / 100.0;
        Rectangle::new(
            [(0.0, a), (1.0, b)],
            ViridisRGB::get_color(k as f64 / 99.0).filled(),
        )
    }))
    .map_err(&e)?;
    root.present().map_err(&e)?;
    Ok(())
}

fn format_level(v: f64) -> String {
    if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else {
        format!("{v:.2}")
    }
}

fn scatter(path: &Path, cmp: &Comparison) -> Result<()> {
    let e = plot_err(path);
    let root = SVGBackend::new(path, (1000, 480)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let panels = root.split_evenly((1, 2));
    let data: [(&str, Vec<(f64, f64)>); 2] = [
        (
            "Draught (N)",
            cmp.points
                .iter()
                .map(|p| (p.field_draught_n, p.twin_draught_n))
                .collect(),
        ),
        (
            "Drawbar power (kW)",
            cmp.points
                .iter()
                .map(|p| (p.field_drawbar_kw, p.twin_drawbar_kw))
                .collect(),
        ),
    ];
    for (area, (title, pts)) in panels.iter().zip(data) {
        let pts: Vec<(f64, f64)> = pts
            .into_iter()
            .filter(|(a, b)| a.is_finite() && b.is_finite())
            .collect();
        let (lo, hi) = pts
            .iter()
            .flat_map(|(a, b)| [*a, *b])
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                (l.min(v), h.max(v))
            });
        let (lo, hi) = if lo.is_finite() && hi > lo {
            let pad = 0.05 * (hi - lo);
            (lo - pad, hi + pad)
        } else if lo.is_finite() {
            (lo - 1.0, lo + 1.0)
        } else {
            (0.0, 1.0)
        };
        let mut chart = ChartBuilder::on(area)
            .caption(format!("{title}: twin vs field"), ("sans-serif", 16))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(64)
            .build_cartesian_2d(lo..hi, lo..hi)
            .map_err(&e)?;
        chart
            .configure_mesh()
            .x_desc("field")
            .y_desc("twin")
            .draw()
            .map_err(&e)?;
        chart
            .draw_series(LineSeries::new([(lo, lo), (hi, hi)], BLACK.stroke_width(1)))
            .map_err(&e)?
            .label("1:1")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLACK));
        // ±10 % band around the 1:1 line.
        let (band, color) = (0.1, RGBColor(160, 160, 160));
        chart
            .draw_series(LineSeries::new(
                [(lo, lo * (1.0 + band)), (hi, hi * (1.0 + band))],
                color.stroke_width(1),
            ))
            .map_err(&e)?
            .label("±10 %")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], color));
        chart
            .draw_series(LineSeries::new(
                [(lo, lo * (1.0 - band)), (hi, hi * (1.0 - band))],
                color.stroke_width(1),
            ))
            .map_err(&e)?;
        chart
            .draw_series(pts.iter().map(|p| Circle::new(*p, 4, BLUE.filled())))
            .map_err(&e)?;
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(&e)?;
    }
    root.present().map_err(&e)?;
    Ok(())
}

fn series(path: &Path, field: &Dataset, twin: &Dataset) -> Result<()> {
    let e = plot_err(path);
    let root = SVGBackend::new(path, (1000, 640)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let (top, bottom) = root.split_vertically(360);
    let sides = [("field", field, RED), ("twin", twin, BLUE)];
    let all = || sides.iter().flat_map(|(_, d, _)| d.series.iter());
    let (t0, t1) = all().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), s| {
        (a.min(s.t_s), b.max(s.t_s))
    });
    let (t0, t1) = if t1 > t0 { (t0, t1) } else { (t0, t0 + 1.0) };
    let range = |f: fn(&crate::compare::SeriesSample) -> f64| {
        let (a, b) = all()
            .map(f)
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
        if !a.is_finite() {
            (0.0, 1.0)
        } else if b > a {
            (a - 0.05 * (b - a), b + 0.05 * (b - a))
        } else {
            (a - 1.0, a + 1.0)
        }
    };
    let (d0, d1) = range(|s| s.draught_n);
    let mut chart = ChartBuilder::on(&top)
        .caption("Draught over time", ("sans-serif", 16))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(70)
        .build_cartesian_2d(t0..t1, d0..d1)
        .map_err(&e)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc("draught (N)")
        .draw()
        .map_err(&e)?;
    for (name, d, color) in &sides {
        if d.series.is_empty() {
            continue;
        }
        let c = *color;
        chart
            .draw_series(LineSeries::new(
                d.series
                    .iter()
                    .filter(|s| s.draught_n.is_finite())
                    .map(|s| (s.t_s, s.draught_n)),
                c.stroke_width(1),
            ))
            .map_err(&e)?
            .label(*name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], c));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(&e)?;
    let (f0, f1) = range(|s| s.frequency_hz);
    let (v0, v1) = range(|s| s.speed_kmh);
    let mut chart = ChartBuilder::on(&bottom)
        .caption("Operating point over time", ("sans-serif", 16))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(70)
        .right_y_label_area_size(70)
        .build_cartesian_2d(t0..t1, f0..f1)
        .map_err(&e)?
        .set_secondary_coord(t0..t1, v0..v1);
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc("frequency (Hz), solid")
        .draw()
        .map_err(&e)?;
    chart
        .configure_secondary_axes()
        .y_desc("speed (km/h), dashed")
        .draw()
        .map_err(&e)?;
    for (_, d, color) in &sides {
        let c = *color;
        chart
            .draw_series(LineSeries::new(
                d.series
                    .iter()
                    .filter(|s| s.frequency_hz.is_finite())
                    .map(|s| (s.t_s, s.frequency_hz)),
                c.stroke_width(1),
            ))
            .map_err(&e)?;
        chart
            .draw_secondary_series(DashedLineSeries::new(
                d.series
                    .iter()
                    .filter(|s| s.speed_kmh.is_finite())
                    .map(|s| (s.t_s, s.speed_kmh)),
                6,
                4,
                c.stroke_width(1),
            ))
            .map_err(&e)?;
    }
    root.present().map_err(&e)?;
    Ok(())
}
