//! Figures in the style of the paper's figures 5–13, as PNG and SVG, with an embedded font
//! (DejaVu Sans, `assets/`; no system fonts needed).
//!
//! - [`trajectory`]: height against time; [`lines`]: any labelled lines;
//! - [`rms`]: RMS error against time on a log scale for every variant (solid), with each
//!   filter's predicted sigma (dashed, same colour).

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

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

const WIDTH: u32 = 1000;
const HEIGHT: u32 = 620;

fn err(path: &Path) -> impl Fn(String) -> OutputError + '_ {
    move |message| OutputError::Plot {
        path: path.to_path_buf(),
        message,
    }
}

/// One line to draw.
struct Line<'a> {
    label: String,
    xs: &'a [f64],
    ys: &'a [f64],
    color: RGBColor,
    dashed: bool,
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

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    y_desc: &str,
    lines: &[Line],
    log: bool,
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let xmax = lines
        .iter()
        .flat_map(|l| l.xs.last().copied())
        .fold(1.0, f64::max);
    let finite = lines
        .iter()
        .flat_map(|l| l.ys.iter().copied())
        .filter(|y| y.is_finite() && (!log || *y > 0.0));
    let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
        (a.min(y), b.max(y))
    });
    let (lo, hi) = if lo.is_finite() && hi.is_finite() {
        (lo, hi)
    } else {
        (0.1, 1.0)
    };
    let stride = (lines.first().map_or(1, |l| l.xs.len()) / 1500).max(1);
    let mut chart_builder = ChartBuilder::on(&root);
    chart_builder
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70);
    macro_rules! body {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_desc("time [s]")
                .y_desc(y_desc)
                .label_style(("sans-serif", 14))
                .draw()
                .map_err(|e| e.to_string())?;
            for l in lines {
                let pts: Vec<(f64, f64)> =
                    l.xs.iter()
                        .zip(l.ys)
                        .step_by(stride)
                        .filter(|(_, y)| y.is_finite() && (!log || **y > 0.0))
                        .map(|(x, y)| (*x, *y))
                        .collect();
                let style = ShapeStyle::from(&l.color).stroke_width(2);
                let color = l.color;
                if l.dashed {
                    chart
                        .draw_series(DashedLineSeries::new(pts, 6, 4, style))
                        .map_err(|e| e.to_string())?
                        .label(l.label.clone())
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 8, y)], color.stroke_width(2))
                        });
                } else {
                    chart
                        .draw_series(LineSeries::new(pts, style))
                        .map_err(|e| e.to_string())?
                        .label(l.label.clone())
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                        });
                }
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .label_font(("sans-serif", 13))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .draw()
                .map_err(|e| e.to_string())?;
        }};
    }
    if log {
        let (lo, hi) = (lo * 0.8, hi * 1.25);
        body!(
            chart_builder
                .build_cartesian_2d(0.0..xmax, (lo..hi).log_scale())
                .map_err(|e| e.to_string())?
        );
    } else {
        let pad = 0.05 * (hi - lo).max(1.0);
        body!(
            chart_builder
                .build_cartesian_2d(0.0..xmax, (lo - pad)..(hi + pad))
                .map_err(|e| e.to_string())?
        );
    }
    root.present().map_err(|e| e.to_string())
}

fn both(
    dir: &Path,
    stem: &str,
    title: &str,
    y_desc: &str,
    lines: &[Line],
    log: bool,
) -> Result<(), OutputError> {
    register_font();
    let png = dir.join(format!("{stem}.png"));
    draw(
        BitMapBackend::new(&png, (WIDTH, HEIGHT)).into_drawing_area(),
        title,
        y_desc,
        lines,
        log,
    )
    .map_err(err(&png))?;
    let svg = dir.join(format!("{stem}.svg"));
    draw(
        SVGBackend::new(&svg, (WIDTH, HEIGHT)).into_drawing_area(),
        title,
        y_desc,
        lines,
        log,
    )
    .map_err(err(&svg))?;
    Ok(())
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
    let lines: Vec<Line> = series
        .iter()
        .enumerate()
        .map(|(i, (label, xs, ys))| Line {
            label: label.to_string(),
            xs,
            ys,
            color: colour(i),
            dashed: false,
        })
        .collect();
    both(dir, stem, title, y_desc, &lines, log)
}

/// RMS error (solid) and predicted sigma (dashed) of `channel` for the chosen variants.
///
/// # Errors
///
/// As [`trajectory`].
pub fn rms(
    dir: &Path,
    stem: &str,
    title: &str,
    summary: &Summary,
    channel: &str,
    unit: &str,
    variants: &[&str],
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
                dashed: false,
            });
            if s.sigma.iter().any(|x| x.is_finite()) {
                lines.push(Line {
                    label: format!("{v} σ (filter)"),
                    xs: times,
                    ys: &s.sigma,
                    color: colour(i),
                    dashed: true,
                });
            }
        }
    }
    both(
        dir,
        stem,
        title,
        &format!("RMS {channel} error [{unit}]"),
        &lines,
        true,
    )
}
