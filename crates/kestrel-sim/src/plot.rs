//! Figures in the style of the paper's figures 5–13, as PNG and SVG, with an embedded font
//! (DejaVu Sans, `assets/`; no system fonts needed).
//!
//! - [`trajectory`]: height against time; [`lines`]: any labelled lines; [`windows`]:
//!   per-window values as steps;
//! - [`rms`]: RMS error against time on a log scale for every variant (solid), with each
//!   filter's predicted sigma (dashed, a darker shade of the same colour, drawn on top) and
//!   the true height on a secondary axis.
//!
//! The legend sits in its own panel right of the data; log axes carry 1-2-5 ticks, and tick
//! labels have no trailing `.0`.

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::output::OutputError;
use crate::stats::Summary;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        // The embedded font is a valid TrueType file; a failure here would leave text
        // unrendered, which the plot tests would catch (they check the PNG is non-trivial).
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

const WIDTH: u32 = 1200;
/// The x axis of the time-series figures.
const TIME: &str = "time [s]";
const HEIGHT: u32 = 620;
/// The legend's panel, right of the plotting area (the legend never covers data).
const LEGEND_WIDTH: u32 = 290;

/// Draws one figure twice, as `dir/stem.png` and `dir/stem.svg`: `$draw` is run with `$root`
/// bound to each backend's drawing area (two backend types, hence a macro, not a closure).
macro_rules! png_and_svg {
    ($dir:expr, $stem:expr, $size:expr, |$root:ident| $draw:expr) => {{
        register_font();
        let png = $dir.join(format!("{}.png", $stem));
        {
            let $root = BitMapBackend::new(&png, $size).into_drawing_area();
            $draw
        }
        .map_err(err(&png))?;
        let svg = $dir.join(format!("{}.svg", $stem));
        {
            let $root = SVGBackend::new(&svg, $size).into_drawing_area();
            $draw
        }
        .map_err(err(&svg))?;
        Ok(())
    }};
}

fn err(path: &Path) -> impl Fn(String) -> OutputError + '_ {
    move |message| OutputError::Plot {
        path: path.to_path_buf(),
        message,
    }
}

/// How a line is drawn.
#[derive(Clone, Copy, PartialEq)]
enum Stroke {
    /// Solid, thin: a Monte Carlo RMS (noisy; drawn first).
    Solid,
    /// Dashed, thicker and darker, drawn over the solid lines: a filter's predicted σ, which
    /// must stay visible where it coincides with its RMS.
    Dashed,
    /// Horizontal segments over `[x_i, x_{i+1})`: values that hold over a window.
    Steps,
}

/// One line to draw.
struct Line<'a> {
    label: String,
    xs: &'a [f64],
    ys: &'a [f64],
    color: RGBColor,
    stroke: Stroke,
    /// An interval `[lo, hi]` per point, drawn as an error bar (a solid line's).
    bars: Option<(&'a [f64], &'a [f64])>,
}

/// A band of acceptable values, shaded across the time axis (a χ² band).
struct Band {
    lo: f64,
    hi: f64,
    label: String,
}

/// A context trace on a secondary axis (the true height on the error figures).
struct Context<'a> {
    label: &'a str,
    xs: &'a [f64],
    ys: &'a [f64],
}

fn colour(i: usize) -> RGBColor {
    const C: [RGBColor; 8] = [
        RGBColor(0, 114, 178),
        RGBColor(213, 94, 0),
        RGBColor(0, 158, 115),
        RGBColor(204, 121, 167),
        RGBColor(86, 86, 86),
        RGBColor(230, 159, 0),
        RGBColor(86, 180, 233),
        RGBColor(240, 228, 66),
    ];
    C[i % C.len()]
}

/// The colour darkened by mixing in black (for a σ line over its RMS line).
fn darker(c: RGBColor) -> RGBColor {
    let f = |v: u8| (f64::from(v) * 0.6).round() as u8;
    RGBColor(f(c.0), f(c.1), f(c.2))
}

/// An x tick's label: the name of abscissa `v` on a categorical axis (none between
/// them), else [`tick_label`].
fn x_label(v: f64, names: &[String]) -> String {
    if names.is_empty() {
        return tick_label(v);
    }
    let i = v.round();
    if (v - i).abs() <= 1e-9 && i >= 0.0 && i < names.len() as f64 {
        names[i as usize].clone()
    } else {
        String::new()
    }
}

/// A tick label: the fewest decimals that represent the tick (to `1e-9` relative), so integers
/// have no decimal point and no label carries a trailing zero (`2`, `0.2`, `0.05`, `999.96`).
fn tick_label(v: f64) -> String {
    if !v.is_finite() {
        return String::new();
    }
    let tol = 1e-9 * v.abs().max(1e-300);
    if v != 0.0 && !(1e-3..1e6).contains(&v.abs()) {
        // Scientific notation, with the fewest mantissa digits that represent the tick.
        let digits = (0..=6)
            .find(|&d| {
                let text = format!("{v:.d$e}");
                text.parse::<f64>()
                    .is_ok_and(|back| (back - v).abs() <= tol)
            })
            .unwrap_or(6);
        return format!("{v:.digits$e}");
    }
    let decimals = (0..=15)
        .find(|&d| {
            let p = 10f64.powi(d);
            ((v * p).round() / p - v).abs() <= tol
        })
        .unwrap_or(15) as usize;
    let text = format!("{v:.decimals$}");
    if text == "-0" { "0".to_string() } else { text }
}

/// Nice linear ticks over `[lo, hi]`: a step of 1, 2 or 5 times a power of ten, about six
/// ticks.
fn linear_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = (hi - lo).max(f64::MIN_POSITIVE);
    let raw = span / 6.0;
    let p = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * p)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * p);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

/// Log ticks over `[lo, hi]` (`0 < lo < hi`), as `log10` values: `1, 2, 5` times each power of
/// ten while the range spans at most four decades (the powers of ten alone above); on a range
/// too narrow for three of those, every integer mantissa `1..9`; narrower still, linear ticks.
fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let (a, b) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let with = |mantissas: &[f64]| -> Vec<f64> {
        (a..=b)
            .flat_map(|e| mantissas.iter().map(move |m| m * 10f64.powi(e)))
            .filter(|v| *v >= lo && *v <= hi)
            .collect()
    };
    let mut ticks = if b - a <= 4 {
        with(&[1.0, 2.0, 5.0])
    } else {
        with(&[1.0])
    };
    if ticks.len() < 3 {
        ticks = with(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
    }
    if ticks.len() < 3 {
        ticks = linear_ticks(lo, hi);
    }
    ticks.into_iter().map(f64::log10).collect()
}

#[allow(clippy::too_many_arguments)]
fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    lines: &[Line],
    (log_x, log): (bool, bool),
    context: Option<&Context>,
    band: Option<&Band>,
    x_names: &[String],
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    // The whole figure, in backend pixels (the y tick labels are placed on it).
    let full = root.clone();
    let root = root
        .titled(title, ("sans-serif", 22))
        .map_err(|e| e.to_string())?;
    let (plot_area, legend_area) = root.split_horizontally(WIDTH - LEGEND_WIDTH);
    // The x axis starts at the first abscissa (0 for a time series).
    let xmin = lines
        .iter()
        .flat_map(|l| l.xs.first().copied())
        .filter(|x| x.is_finite())
        .fold(f64::INFINITY, f64::min);
    let xmin = if xmin.is_finite() { xmin } else { 0.0 };
    let xmax = lines
        .iter()
        .flat_map(|l| {
            let n = l.xs.len();
            // A step line's last value holds for one more window.
            match (l.stroke, n) {
                (Stroke::Steps, n) if n > 1 => Some(2.0 * l.xs[n - 1] - l.xs[n - 2]),
                _ => l.xs.last().copied(),
            }
        })
        .fold(f64::NEG_INFINITY, f64::max);
    // A single abscissa (or none) still gets an axis of width 1.
    let xmax = if xmax.is_finite() && xmax > xmin {
        xmax
    } else {
        xmin + 1.0
    };
    // Error bars at the first and last abscissae stay clear of the axes.
    let barred = lines.iter().filter(|l| l.bars.is_some()).count();
    let (xmin, xmax) = if barred > 0 {
        // Wide enough for the dodge below too (at most `0.6% (n - 1)` either side).
        let pad = (0.03 + 0.006 * barred as f64) * (xmax - xmin);
        (xmin - pad, xmax + pad)
    } else {
        (xmin, xmax)
    };
    let keep = |y: f64| y.is_finite() && (!log || y > 0.0);
    let (lo, hi) = lines
        .iter()
        .flat_map(|l| {
            let bars = l.bars.into_iter().flat_map(|(a, b)| a.iter().chain(b));
            l.ys.iter().chain(bars).copied()
        })
        .filter(|y| keep(*y))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
            (a.min(y), b.max(y))
        });
    let (lo, hi) = match band {
        Some(b) if b.lo.is_finite() && b.hi.is_finite() && (!log || b.lo > 0.0) => {
            (lo.min(b.lo), hi.max(b.hi))
        }
        _ => (lo, hi),
    };
    let (lo, hi) = if lo.is_finite() && hi.is_finite() && lo < hi {
        (lo, hi)
    } else if lo.is_finite() {
        (lo * 0.5, lo * 2.0 + 1.0)
    } else {
        (0.1, 1.0)
    };
    // The y axis is linear in the plotted value: the value itself, or its log10.
    let (ylo, yhi, yticks) = if log {
        let (l, h) = (lo / 1.15, hi * 1.15);
        (l.log10(), h.log10(), log_ticks(l, h))
    } else {
        let pad = 0.05 * (hi - lo);
        (lo - pad, hi + pad, linear_ticks(lo - pad, hi + pad))
    };
    let to_y = |y: f64| if log { y.log10() } else { y };
    let mut chart = ChartBuilder::on(&plot_area)
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .right_y_label_area_size(if context.is_some() { 70 } else { 0 })
        .build_cartesian_2d(xmin..xmax, ylo..yhi)
        .map_err(|e| e.to_string())?
        .set_secondary_coord(xmin..xmax, {
            let (a, b) = context.map_or((0.0, 1.0), |c| {
                c.ys.iter()
                    .filter(|v| v.is_finite())
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                        (a.min(*v), b.max(*v))
                    })
            });
            // A flat trace (a level flight) gets a range of 10% of its level around it.
            let pad = if b - a > 1e-3 * b.abs().max(a.abs()) {
                0.05 * (b - a)
            } else {
                0.05 * b.abs().max(a.abs()).max(1.0)
            };
            (a - pad)..(b + pad)
        });
    // The y ticks are this module's own (1-2-5 on a log axis): plotters' mesh draws the x
    // grid and labels and the axes; the y grid lines and labels are drawn here.
    // An axis of a few integer abscissae (an index) gets one tick per integer.
    let index_axis = (!x_names.is_empty() || xmax - xmin <= 12.0)
        && lines.iter().all(|l| l.xs.iter().all(|x| x.fract() == 0.0));
    let mut mesh = chart.configure_mesh();
    if log_x {
        // The x grid and labels of a log axis are drawn below, like the y ones.
        mesh.x_labels(0).disable_x_mesh();
    } else if index_axis {
        mesh.x_labels((xmax - xmin) as usize + 1);
    }
    mesh.x_desc(x_desc)
        .y_desc(y_desc)
        .x_label_formatter(&|v| x_label(*v, x_names))
        .disable_y_mesh()
        .y_labels(0)
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|e| e.to_string())?;
    let grid = RGBColor(200, 200, 200);
    // The plotting rectangle in backend pixels: the y axis maps [ylo, yhi] onto it linearly.
    let (px_range, py_range) = chart.plotting_area().get_pixel_range();
    for &t in &yticks {
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(xmin, t), (xmax, t)],
                grid.stroke_width(1),
            )))
            .map_err(|e| e.to_string())?;
        let frac = (yhi - t) / (yhi - ylo);
        let py = py_range.start + (frac * f64::from(py_range.end - py_range.start)).round() as i32;
        let label = tick_label(if log { 10f64.powf(t) } else { t });
        let style = ("sans-serif", 14)
            .into_font()
            .into_text_style(&full)
            .pos(Pos::new(HPos::Right, VPos::Center));
        full.draw(&Text::new(label, (px_range.start - 8, py), style))
            .map_err(|e| e.to_string())?;
    }
    // A log x axis: the abscissae are `log10` of the values; 1-2-5 ticks labelled with the
    // values.
    let xticks = if log_x {
        log_ticks(10f64.powf(xmin), 10f64.powf(xmax))
    } else {
        Vec::new()
    };
    for &t in &xticks {
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(t, ylo), (t, yhi)],
                grid.stroke_width(1),
            )))
            .map_err(|e| e.to_string())?;
        let frac = (t - xmin) / (xmax - xmin);
        let px = px_range.start + (frac * f64::from(px_range.end - px_range.start)).round() as i32;
        let style = ("sans-serif", 14)
            .into_font()
            .into_text_style(&full)
            .pos(Pos::new(HPos::Center, VPos::Top));
        full.draw(&Text::new(
            tick_label(10f64.powf(t)),
            (px, py_range.end + 8),
            style,
        ))
        .map_err(|e| e.to_string())?;
    }
    let grey = RGBColor(160, 160, 160);
    if let Some(c) = context {
        chart
            .configure_secondary_axes()
            .y_desc(c.label)
            .y_label_formatter(&|v| tick_label(*v))
            .label_style(("sans-serif", 14).into_font().color(&grey))
            .draw()
            .map_err(|e| e.to_string())?;
        let pts: Vec<(f64, f64)> =
            c.xs.iter()
                .zip(c.ys)
                .filter(|(_, y)| y.is_finite())
                .map(|(x, y)| (*x, *y))
                .collect();
        chart
            .draw_secondary_series(LineSeries::new(pts, grey.stroke_width(1)))
            .map_err(|e| e.to_string())?;
    }
    let band_fill = RGBColor(225, 225, 225);
    if let Some(b) = band.filter(|b| b.lo.is_finite() && b.hi.is_finite() && (!log || b.lo > 0.0)) {
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(xmin, to_y(b.lo)), (xmax, to_y(b.hi))],
                band_fill.filled(),
            )))
            .map_err(|e| e.to_string())?;
    }
    let stride = (lines.first().map_or(1, |l| l.xs.len()) / 1500).max(1);
    // Series with error bars are dodged: the `i`-th of `n` shifted by `(i - (n - 1)/2) · 1.2%`
    // of the axis span, so estimates at the same abscissa stay visible side by side.
    let mut dodged = 0;
    let mut dodge = |l: &Line| {
        if l.bars.is_none() || barred < 2 {
            return 0.0;
        }
        dodged += 1;
        ((dodged - 1) as f64 - (barred - 1) as f64 / 2.0) * 0.012 * (xmax - xmin)
    };
    // Solid lines first, the dashed σ lines over them.
    for pass in [Stroke::Solid, Stroke::Steps, Stroke::Dashed] {
        for l in lines.iter().filter(|l| l.stroke == pass) {
            let shift = dodge(l);
            let pts: Vec<(f64, f64)> =
                l.xs.iter()
                    .zip(l.ys)
                    .step_by(stride)
                    .filter(|(x, y)| x.is_finite() && keep(**y))
                    .map(|(x, y)| (*x + shift, to_y(*y)))
                    .collect();
            match l.stroke {
                Stroke::Solid => {
                    // Thin for a noisy Monte Carlo series, thicker for a few points.
                    let width = if l.xs.len() > 200 { 1 } else { 2 };
                    chart
                        .draw_series(LineSeries::new(pts, l.color.stroke_width(width)))
                        .map_err(|e| e.to_string())?;
                    if let Some((blo, bhi)) = l.bars {
                        let cap = 0.006 * (xmax - xmin);
                        let style = l.color.stroke_width(1);
                        let bars = (0..l.xs.len().min(blo.len()).min(bhi.len()))
                            .filter(|&i| l.xs[i].is_finite() && keep(blo[i]) && keep(bhi[i]))
                            .flat_map(|i| {
                                let (x, a, b) = (l.xs[i] + shift, to_y(blo[i]), to_y(bhi[i]));
                                [
                                    PathElement::new(vec![(x, a), (x, b)], style),
                                    PathElement::new(vec![(x - cap, a), (x + cap, a)], style),
                                    PathElement::new(vec![(x - cap, b), (x + cap, b)], style),
                                ]
                            });
                        chart.draw_series(bars).map_err(|e| e.to_string())?;
                    }
                }
                Stroke::Dashed => {
                    let style = darker(l.color).stroke_width(3);
                    chart
                        .draw_series(DashedLineSeries::new(pts, 9, 5, style))
                        .map_err(|e| e.to_string())?;
                }
                Stroke::Steps => {
                    // Each value over its window [x_i, x_{i+1}); the last one over as long as
                    // the one before it.
                    let style = l.color.stroke_width(3);
                    let n = l.xs.len();
                    let segments = (0..n).filter(|&i| keep(l.ys[i])).map(|i| {
                        let x0 = l.xs[i];
                        let x1 = if i + 1 < n {
                            l.xs[i + 1]
                        } else if n > 1 {
                            x0 + (x0 - l.xs[n - 2])
                        } else {
                            xmax
                        };
                        PathElement::new(vec![(x0, to_y(l.ys[i])), (x1, to_y(l.ys[i]))], style)
                    });
                    chart.draw_series(segments).map_err(|e| e.to_string())?;
                }
            }
        }
    }
    legend(
        &legend_area,
        lines,
        context,
        band.map(|b| (b.label.as_str(), band_fill)),
    )?;
    root.present().map_err(|e| e.to_string())
}

/// The legend, in its own panel: a sample of each line and its label.
fn legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    lines: &[Line],
    context: Option<&Context>,
    band: Option<(&str, RGBColor)>,
) -> Result<(), String> {
    let font = ("sans-serif", 14).into_font();
    let row = 22;
    let mut y = 40;
    let mut entry = |sample: &dyn Fn(i32) -> Result<(), String>, label: &str| {
        sample(y)?;
        area.draw(&Text::new(label.to_string(), (48, y - 8), font.clone()))
            .map_err(|e| e.to_string())?;
        y += row;
        Ok::<(), String>(())
    };
    for l in lines {
        let (color, stroke) = (l.color, l.stroke);
        entry(
            &|y| {
                let draw = |from: i32, to: i32, c: RGBColor, w: u32| {
                    area.draw(&PathElement::new(
                        vec![(from, y), (to, y)],
                        c.stroke_width(w),
                    ))
                    .map_err(|e| e.to_string())
                };
                match stroke {
                    Stroke::Solid => draw(8, 40, color, 2),
                    Stroke::Steps => draw(8, 40, color, 3),
                    Stroke::Dashed => {
                        draw(8, 19, darker(color), 3)?;
                        draw(26, 38, darker(color), 3)
                    }
                }
            },
            &l.label,
        )?;
    }
    if let Some(c) = context {
        let grey = RGBColor(160, 160, 160);
        entry(
            &|y| {
                area.draw(&PathElement::new(
                    vec![(8, y), (40, y)],
                    grey.stroke_width(1),
                ))
                .map_err(|e| e.to_string())
            },
            &format!("{} (right axis)", c.label),
        )?;
    }
    if let Some((label, fill)) = band {
        entry(
            &|y| {
                area.draw(&Rectangle::new([(8, y - 6), (40, y + 6)], fill.filled()))
                    .map_err(|e| e.to_string())
            },
            label,
        )?;
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn both(
    dir: &Path,
    stem: &str,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    lines: &[Line],
    axes: Axes,
    context: Option<&Context>,
    band: Option<&Band>,
    x_names: &[String],
) -> Result<(), OutputError> {
    let logs = (
        matches!(axes, Axes::LogX | Axes::LogLog),
        matches!(axes, Axes::LogY | Axes::LogLog),
    );
    png_and_svg!(dir, stem, (WIDTH, HEIGHT), |root| draw(
        root, title, x_desc, y_desc, lines, logs, context, band, x_names
    ))
}

/// Which axes of a figure are logarithmic: a log axis carries 1-2-5 ticks labelled with the
/// values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axes {
    /// Both linear.
    Linear,
    /// A log y axis.
    LogY,
    /// A log x axis (the abscissae must be positive).
    LogX,
    /// Both log (the abscissae must be positive).
    LogLog,
}

impl Axes {
    /// Linear, or a log y axis.
    pub fn log_y(log: bool) -> Axes {
        if log { Axes::LogY } else { Axes::Linear }
    }
}

/// Height against time.
///
/// # Errors
///
/// [`OutputError::Plot`] if the figure cannot be drawn or written (`dir/stem.png` and `.svg`).
pub fn trajectory(
    dir: &Path,
    stem: &str,
    title: &str,
    times: &[f64],
    height: &[f64],
) -> Result<(), OutputError> {
    lines(
        dir,
        stem,
        title,
        "height [m]",
        &[("true height", times, height)],
        false,
    )
}

/// Any set of labelled lines `(label, x, y)` against time, linear or log y-scale.
///
/// # Errors
///
/// As [`trajectory`].
pub fn lines(
    dir: &Path,
    stem: &str,
    title: &str,
    y_desc: &str,
    series: &[(&str, &[f64], &[f64])],
    log: bool,
) -> Result<(), OutputError> {
    curves(dir, stem, title, TIME, y_desc, series, Axes::log_y(log))
}

/// The abscissae as plotted: `log10 x` on a log x axis (a non-positive `x` becomes NaN and
/// its point is left out), `x` itself otherwise.
fn abscissae(xs: &[f64], axes: Axes) -> Vec<f64> {
    if matches!(axes, Axes::LogX | Axes::LogLog) {
        xs.iter()
            .map(|x| if *x > 0.0 { x.log10() } else { f64::NAN })
            .collect()
    } else {
        xs.to_vec()
    }
}

/// Labelled lines `(label, x, y)` against any abscissa `x_desc`.
///
/// # Errors
///
/// As [`trajectory`].
pub fn curves(
    dir: &Path,
    stem: &str,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    series: &[(&str, &[f64], &[f64])],
    axes: Axes,
) -> Result<(), OutputError> {
    let xs: Vec<Vec<f64>> = series.iter().map(|(_, x, _)| abscissae(x, axes)).collect();
    let lines: Vec<Line> = series
        .iter()
        .zip(&xs)
        .enumerate()
        .map(|(i, ((label, _, ys), xs))| Line {
            label: label.to_string(),
            xs,
            ys,
            color: colour(i),
            stroke: Stroke::Solid,
            bars: None,
        })
        .collect();
    both(
        dir,
        stem,
        title,
        x_desc,
        y_desc,
        &lines,
        axes,
        None,
        None,
        &[],
    )
}

/// Estimates with intervals: `y` at `x`, each with its interval `[lo, hi]`.
#[derive(Debug, Clone, Copy)]
pub struct Estimates<'a> {
    /// The legend's label.
    pub label: &'a str,
    /// Abscissae.
    pub x: &'a [f64],
    /// Estimates.
    pub y: &'a [f64],
    /// Lower ends of the intervals.
    pub lo: &'a [f64],
    /// Upper ends of the intervals.
    pub hi: &'a [f64],
}

/// Labelled estimates with intervals: a line through the estimates and an error bar
/// `[lo, hi]` at each point, against any abscissa `x_desc`.
///
/// The series are drawn side by side (dodged): series `i` of `n` is shifted by
/// `(i - (n - 1)/2) · 1.2%` of the axis span, so estimates that coincide — variants a swept
/// key does not separate — stay visible instead of hiding one another.
///
/// `x_names`: the names of the abscissae `0, 1, 2, …` for a categorical axis (the values of
/// a swept key that is not a number), written at their ticks instead of the numbers; empty
/// for a numeric axis.
///
/// # Errors
///
/// As [`trajectory`].
#[allow(clippy::too_many_arguments)]
pub fn intervals(
    dir: &Path,
    stem: &str,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    series: &[Estimates],
    axes: Axes,
    x_names: &[String],
) -> Result<(), OutputError> {
    let xs: Vec<Vec<f64>> = series.iter().map(|e| abscissae(e.x, axes)).collect();
    let lines: Vec<Line> = series
        .iter()
        .zip(&xs)
        .enumerate()
        .map(|(i, (e, xs))| Line {
            label: e.label.to_string(),
            xs,
            ys: e.y,
            color: colour(i),
            stroke: Stroke::Solid,
            bars: Some((e.lo, e.hi)),
        })
        .collect();
    both(
        dir, stem, title, x_desc, y_desc, &lines, axes, None, None, x_names,
    )
}

/// Values that hold over windows, `(label, window starts, values)`: each value drawn as a
/// horizontal segment from its window's start to the next one's (the last as long as the one
/// before it), so that a per-window statistic is not read as a curve through window starts.
///
/// # Errors
///
/// As [`trajectory`].
pub fn windows(
    dir: &Path,
    stem: &str,
    title: &str,
    y_desc: &str,
    series: &[(&str, &[f64], &[f64])],
) -> Result<(), OutputError> {
    let lines: Vec<Line> = series
        .iter()
        .enumerate()
        .map(|(i, (label, xs, ys))| Line {
            label: label.to_string(),
            xs,
            ys,
            color: colour(i),
            stroke: Stroke::Steps,
            bars: None,
        })
        .collect();
    both(
        dir,
        stem,
        title,
        TIME,
        y_desc,
        &lines,
        Axes::Linear,
        None,
        None,
        &[],
    )
}

/// RMS error (solid) and predicted sigma (dashed, darker, drawn over the RMS lines) of
/// `channel` for the chosen variants, on a log scale with 1-2-5 ticks; `height`, if given, is
/// the true height drawn in grey on a secondary axis, so that errors can be read against the
/// manoeuvres.
///
/// # Errors
///
/// As [`trajectory`].
#[allow(clippy::too_many_arguments)]
pub fn rms(
    dir: &Path,
    stem: &str,
    title: &str,
    summary: &Summary,
    channel: &str,
    unit: &str,
    variants: &[&str],
    height: Option<&[f64]>,
) -> Result<(), OutputError> {
    let times = &summary.layout.times;
    let mut lines = Vec::new();
    for (i, v) in variants.iter().enumerate() {
        if let Some(s) = summary.series(v, channel) {
            lines.push(Line {
                label: format!("{v} RMS"),
                xs: times,
                ys: &s.rms,
                color: colour(i),
                stroke: Stroke::Solid,
                bars: None,
            });
            if s.sigma.iter().any(|x| x.is_finite()) {
                lines.push(Line {
                    label: format!("{v} σ (filter)"),
                    xs: times,
                    ys: &s.sigma,
                    color: colour(i),
                    stroke: Stroke::Dashed,
                    bars: None,
                });
            }
        }
    }
    let context = height.map(|ys| Context {
        label: "true height [m]",
        xs: times,
        ys,
    });
    both(
        dir,
        stem,
        title,
        TIME,
        &format!("RMS {channel} error [{unit}]"),
        &lines,
        Axes::LogY,
        context.as_ref(),
        None,
        &[],
    )
}

/// The ANEES of the chosen variants against time (log scale) with the two-sided 95% χ² band
/// of the average over the runs shaded (Bar-Shalom, Li & Kirubarajan, *Estimation with
/// Applications to Tracking and Navigation*, §5.4): a consistent filter's ANEES stays in the
/// band about 95% of the time. The variants must share their state dimension (one band);
/// variants without a NEES are left out. Returns whether a figure was drawn.
///
/// # Errors
///
/// As [`trajectory`].
pub fn anees(
    dir: &Path,
    stem: &str,
    title: &str,
    summary: &Summary,
    variants: &[&str],
) -> Result<bool, OutputError> {
    let times = &summary.layout.times;
    let stats: Vec<_> = variants
        .iter()
        .filter_map(|v| summary.consistency.iter().find(|c| c.variant == *v))
        .collect();
    let Some(first) = stats.first() else {
        return Ok(false);
    };
    let lines: Vec<Line> = stats
        .iter()
        .filter(|c| c.dof == first.dof)
        .enumerate()
        .filter_map(|(i, c)| {
            let s = summary.series.iter().find(|s| s.variant == c.variant)?;
            Some(Line {
                label: c.variant.clone(),
                xs: times,
                ys: &s.anees,
                color: colour(i),
                stroke: Stroke::Solid,
                bars: None,
            })
        })
        .collect();
    let band = Band {
        lo: first.band.0,
        hi: first.band.1,
        label: format!("95% band, {} states, {} runs", first.dof, summary.runs),
    };
    both(
        dir,
        stem,
        title,
        TIME,
        &format!("ANEES ({} states: {} if consistent)", first.dof, first.dof),
        &lines,
        Axes::LogY,
        None,
        Some(&band),
        &[],
    )?;
    Ok(true)
}

/// The average NIS of the chosen variants' updates against time (at the epochs with an
/// update), with the 95% χ² band of that average over the runs shaded: a consistent filter's
/// stays in it about 95% of the time, and one whose innovations are larger than it predicts
/// sits above it. The variants must share their measurement dimension (one band). Returns
/// whether a figure was drawn.
///
/// # Errors
///
/// As [`trajectory`].
pub fn anis(
    dir: &Path,
    stem: &str,
    title: &str,
    summary: &Summary,
    variants: &[&str],
) -> Result<bool, OutputError> {
    let times = &summary.layout.times;
    let series: Vec<_> = variants
        .iter()
        .filter_map(|v| summary.series.iter().find(|s| s.variant == *v))
        .filter(|s| s.nis_band.is_some())
        .collect();
    let Some(band) = series.first().and_then(|s| s.nis_band) else {
        return Ok(false);
    };
    let lines: Vec<Line> = series
        .iter()
        .filter(|s| s.nis_band == Some(band))
        .enumerate()
        .map(|(i, s)| Line {
            label: s.variant.clone(),
            xs: times,
            ys: &s.anis,
            color: colour(i),
            stroke: Stroke::Solid,
            bars: None,
        })
        .collect();
    let band = Band {
        lo: band.0,
        hi: band.1,
        label: format!("95% band, {} runs", summary.runs),
    };
    both(
        dir,
        stem,
        title,
        TIME,
        "average NIS (1 if consistent)",
        &lines,
        Axes::Linear,
        None,
        Some(&band),
        &[],
    )?;
    Ok(true)
}

/// The normalised singular values `σ_i / σ_1` of one or more matrices against their index
/// (log scale), with a dashed line at a rank tolerance: the values below it are the
/// directions the data do not resolve. `(label, singular values in decreasing order)`; a zero
/// is drawn at `1e-17` (below any tolerance in `f64`).
///
/// # Errors
///
/// As [`trajectory`].
pub fn spectrum(
    dir: &Path,
    stem: &str,
    title: &str,
    series: &[(&str, &[f64])],
    tolerance: Option<(f64, &str)>,
) -> Result<(), OutputError> {
    let normalised: Vec<(String, Vec<f64>, Vec<f64>)> = series
        .iter()
        .map(|(label, sv)| {
            let top = sv.first().copied().unwrap_or(1.0);
            let xs = (1..=sv.len()).map(|i| i as f64).collect();
            let ys = sv.iter().map(|v| (v / top).max(1e-17)).collect();
            (label.to_string(), xs, ys)
        })
        .collect();
    let n = series
        .iter()
        .map(|(_, sv)| sv.len())
        .max()
        .unwrap_or(1)
        .max(2);
    let tol_x: Vec<f64> = vec![1.0, n as f64];
    let tol_y: Vec<f64> = tolerance.map_or(Vec::new(), |(t, _)| vec![t, t]);
    let mut lines: Vec<Line> = normalised
        .iter()
        .enumerate()
        .map(|(i, (label, xs, ys))| Line {
            label: label.clone(),
            xs,
            ys,
            color: colour(i),
            stroke: Stroke::Solid,
            bars: None,
        })
        .collect();
    if let Some((_, label)) = tolerance {
        lines.push(Line {
            label: label.to_string(),
            xs: &tol_x,
            ys: &tol_y,
            color: RGBColor(120, 120, 120),
            stroke: Stroke::Dashed,
            bars: None,
        });
    }
    both(
        dir,
        stem,
        title,
        "singular value index",
        "σ_i / σ_1 (an exact zero drawn at 1e-17)",
        &lines,
        Axes::LogY,
        None,
        None,
        &[],
    )
}

/// One row of a forest plot: a label, an estimate and its interval.
#[derive(Debug, Clone, PartialEq)]
pub struct ForestRow {
    /// What is compared.
    pub label: String,
    /// The estimate.
    pub estimate: f64,
    /// The interval's lower end.
    pub lo: f64,
    /// The interval's upper end.
    pub hi: f64,
}

/// A forest plot: one row per comparison, its estimate as a dot and its interval as a bar,
/// against a vertical line at zero (no difference). Rows with a non-finite estimate are drawn
/// as their label alone.
///
/// # Errors
///
/// As [`trajectory`].
pub fn forest(
    dir: &Path,
    stem: &str,
    title: &str,
    x_desc: &str,
    rows: &[ForestRow],
) -> Result<(), OutputError> {
    let height = (120 + 30 * rows.len() as u32).max(260);
    png_and_svg!(dir, stem, (WIDTH, height), |root| draw_forest(
        root, title, x_desc, rows
    ))
}

fn draw_forest<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    x_desc: &str,
    rows: &[ForestRow],
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let full = root.clone();
    let root = root
        .titled(title, ("sans-serif", 20))
        .map_err(|e| e.to_string())?;
    let finite = |v: f64| v.is_finite();
    let (lo, hi) = rows
        .iter()
        .flat_map(|r| [r.lo, r.hi, r.estimate])
        .filter(|v| finite(*v))
        .fold((0.0f64, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
    let pad = 0.05 * (hi - lo).max(f64::MIN_POSITIVE);
    let (xlo, xhi) = (lo - pad, hi + pad);
    let n = rows.len().max(1) as f64;
    let mut chart = ChartBuilder::on(&root)
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(520)
        .build_cartesian_2d(xlo..xhi, -0.5..(n - 0.5))
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .x_label_formatter(&|v| tick_label(*v))
        .disable_y_mesh()
        .y_labels(0)
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|e| e.to_string())?;
    chart
        .draw_series(std::iter::once(PathElement::new(
            vec![(0.0, -0.5), (0.0, n - 0.5)],
            BLACK.stroke_width(1),
        )))
        .map_err(|e| e.to_string())?;
    let (px_range, py_range) = chart.plotting_area().get_pixel_range();
    let color = colour(0);
    for (k, r) in rows.iter().enumerate() {
        // The first row at the top.
        let y = n - 1.0 - k as f64;
        if finite(r.lo) && finite(r.hi) {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(r.lo, y), (r.hi, y)],
                    color.stroke_width(2),
                )))
                .map_err(|e| e.to_string())?;
        }
        if finite(r.estimate) {
            chart
                .draw_series(std::iter::once(Circle::new(
                    (r.estimate, y),
                    4,
                    color.filled(),
                )))
                .map_err(|e| e.to_string())?;
        }
        let frac = (n - 0.5 - y) / n;
        let py = py_range.start + (frac * f64::from(py_range.end - py_range.start)).round() as i32;
        let style = ("sans-serif", 13)
            .into_font()
            .into_text_style(&full)
            .pos(Pos::new(HPos::Right, VPos::Center));
        full.draw(&Text::new(r.label.clone(), (px_range.start - 8, py), style))
            .map_err(|e| e.to_string())?;
    }
    full.present().map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels_have_no_useless_decimals() {
        for (v, want) in [
            (10.0, "10"),
            (0.2, "0.2"),
            (0.05, "0.05"),
            (999.96, "999.96"),
            (600.0, "600"),
            (-0.0, "0"),
            (1e-4, "1e-4"),
            (2e-10, "2e-10"),
            (1.5e7, "1.5e7"),
            (0.001, "0.001"),
        ] {
            assert_eq!(tick_label(v), want, "{v}");
        }
    }

    /// A categorical axis names its abscissae 0, 1, 2, … at their ticks and nothing between
    /// or beyond them; a numeric axis keeps its numbers.
    #[test]
    fn categorical_ticks_carry_the_names() {
        let names = ["joseph".to_string(), "ud".to_string(), "srif".to_string()];
        assert_eq!(x_label(0.0, &names), "joseph");
        assert_eq!(x_label(2.0 + 1e-12, &names), "srif");
        for v in [0.5, -1.0, 3.0, f64::NAN] {
            assert_eq!(x_label(v, &names), "", "{v}");
        }
        assert_eq!(x_label(0.5, &[]), "0.5");
    }

    #[test]
    fn log_ticks_are_one_two_five_per_decade() {
        let t: Vec<String> = log_ticks(0.3, 12.0)
            .into_iter()
            .map(|l| tick_label(10f64.powf(l)))
            .collect();
        assert_eq!(t, ["0.5", "1", "2", "5", "10"]);
        // Over more than four decades, the powers of ten alone.
        assert_eq!(log_ticks(1e-3, 1e3).len(), 7);
        // Within a decade, every integer mantissa; within an integer step, linear ticks.
        let narrow: Vec<String> = log_ticks(3.5, 8.2)
            .into_iter()
            .map(|l| tick_label(10f64.powf(l)))
            .collect();
        assert_eq!(narrow, ["4", "5", "6", "7", "8"]);
        assert!(log_ticks(4.2, 4.8).len() >= 3);
        let lin: Vec<String> = linear_ticks(0.0, 600.0)
            .into_iter()
            .map(tick_label)
            .collect();
        assert_eq!(lin, ["0", "100", "200", "300", "400", "500", "600"]);
    }
}
