//! Line charts as SVG, for the evaluation figures: success rate, arrival rate or makespan
//! against team size, a line per policy, a panel per map size.
//!
//! Data in, text out: a [`Figure`] of [`Panel`]s, each with [`Series`] of `(x, y)` points, and
//! [`PlotOptions`] give an SVG document ([`svg`]). Nothing here reads or writes files.
//!
//! # Series across panels
//! A series is known by its label: the legend lists each distinct label once, in order of first
//! appearance over the panels, and a label has the same colour, marker shape and dash pattern in
//! every panel. Colours are the Okabe–Ito palette (safe for colour-blind readers); shapes and
//! dashes keep the lines apart in greyscale.
//!
//! # Values
//! A missing point is one that is not in the list. Points are joined in order of x. A coordinate
//! that is not finite, above [`MAX_ABS`] in magnitude, a non-positive x on a [`XScale::Log2`]
//! axis or a y outside a [`YRange::Fixed`] range is refused with [`PlotError::BadPoint`], which
//! names the panel, the series and the point: such a value is a bug upstream, and a chart that
//! silently leaves it out would hide it.
//!
//! # Output
//! The same input gives the same bytes: coordinates have two decimals, and nothing depends on
//! hashing or time. Elements carry classes for tests and tools: a `plot-area` rectangle per panel
//! (`data-panel`), a `series` polyline per series with points in a panel (`data-panel`, and
//! `data-series`, the series' index in the legend), a `marker` per point, and a `legend-label`
//! text per legend entry whose `data-width` is its estimated width in pixels. Text widths are
//! estimated from the characters and the font size (0.6 em a character, 1 em for wide ones).

use std::fmt::{self, Write as _};

use thiserror::Error;

/// Largest magnitude of a coordinate: far beyond any rate or makespan, and small enough that
/// ranges and tick steps stay finite.
pub const MAX_ABS: f64 = 1e100;

/// A figure: panels side by side, sharing axis labels, options and one legend below them.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Figure {
    /// Label under each panel's x axis, e.g. "agents".
    pub x_label: String,
    /// Label beside the first panel's y axis, e.g. "success rate".
    pub y_label: String,
    /// The panels, drawn left to right.
    pub panels: Vec<Panel>,
}

/// One panel: a titled plot area with its own axes, fitted to its own data.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Panel {
    /// Title above the plot area, e.g. "20 × 20".
    pub title: String,
    /// The lines drawn in this panel.
    pub series: Vec<Series>,
}

/// One line: a label (a policy's name, say) and its points.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Series {
    /// The legend's text for this line, and its identity across panels.
    pub label: String,
    /// The points `(x, y)`, in any order; an x without a value is simply absent.
    pub points: Vec<(f64, f64)>,
}

/// How x values map to horizontal positions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum XScale {
    /// Equal steps of x are equal distances; ticks at rounded steps.
    #[default]
    Linear,
    /// Each doubling of x is the same distance (team sizes 4, 8, …, 128); ticks at the panel's
    /// x values. Every x must be positive.
    Log2,
}

/// The range of the y axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum YRange {
    /// Exactly `min..=max` in every panel (0..1 for rates); a y outside it is refused.
    Fixed {
        /// Bottom of the axis.
        min: f64,
        /// Top of the axis.
        max: f64,
    },
    /// The panel's data, widened to rounded ticks.
    Data {
        /// Whether the axis reaches 0 even when the data does not (makespans, counts).
        include_zero: bool,
    },
}

/// How a figure is drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotOptions {
    /// The x axis' scale.
    pub x_scale: XScale,
    /// The y axis' range.
    pub y_range: YRange,
    /// Width of each panel's plot area, in pixels (at least [`MIN_PLOT_PX`]).
    pub plot_width: f64,
    /// Height of each panel's plot area, in pixels (at least [`MIN_PLOT_PX`]).
    pub plot_height: f64,
    /// Size of tick labels, axis labels and the legend, in pixels; titles are one pixel larger.
    pub font_px: f64,
    /// Longest legend label, in characters; a longer one ends in an ellipsis.
    pub max_label_chars: usize,
}

impl Default for PlotOptions {
    fn default() -> Self {
        Self {
            x_scale: XScale::Linear,
            y_range: YRange::Data { include_zero: true },
            plot_width: 240.0,
            plot_height: 180.0,
            font_px: 12.0,
            max_label_chars: 32,
        }
    }
}

/// Smallest plot area side, in pixels: below it, ticks and labels cannot be placed.
pub const MIN_PLOT_PX: f64 = 60.0;

/// Why a figure could not be drawn.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PlotError {
    /// A point that cannot be placed on the axes.
    #[error("panel {panel}, series {series:?}, point {point}: {problem}")]
    BadPoint {
        /// Index of the panel in the figure.
        panel: usize,
        /// Label of the series.
        series: String,
        /// Index of the point in the series.
        point: usize,
        /// What is wrong with it.
        problem: PointProblem,
    },
    /// An option out of its range.
    #[error("option {option}: {reason}")]
    BadOption {
        /// The option's field name in [`PlotOptions`].
        option: &'static str,
        /// What it must be.
        reason: &'static str,
    },
}

/// What is wrong with a refused point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum PointProblem {
    /// A coordinate is NaN or infinite.
    #[error("a coordinate is not finite")]
    NonFinite,
    /// A coordinate's magnitude is above [`MAX_ABS`].
    #[error("a coordinate's magnitude is above 1e100")]
    TooLarge,
    /// x is zero or negative on a [`XScale::Log2`] axis.
    #[error("x is not positive on a log2 axis")]
    NonPositiveLog2,
    /// y is outside the [`YRange::Fixed`] range.
    #[error("y is outside the fixed y range")]
    OutsideRange,
}

/// Draws `figure` as an SVG document.
///
/// An empty figure, or a panel without series or points, gives a valid (if empty) picture.
pub fn svg(figure: &Figure, options: &PlotOptions) -> Result<String, PlotError> {
    check_options(options)?;
    for (panel_index, panel) in figure.panels.iter().enumerate() {
        for series in &panel.series {
            for (point, &(x, y)) in series.points.iter().enumerate() {
                if let Some(problem) = point_problem(x, y, options) {
                    return Err(PlotError::BadPoint {
                        panel: panel_index,
                        series: series.label.clone(),
                        point,
                        problem,
                    });
                }
            }
        }
    }
    // Writing to a `String` cannot fail.
    Ok(draw(figure, options).unwrap_or_default())
}

fn check_options(options: &PlotOptions) -> Result<(), PlotError> {
    let bad = |option, reason| Err(PlotError::BadOption { option, reason });
    if !(options.plot_width >= MIN_PLOT_PX && options.plot_width <= 10_000.0) {
        return bad("plot_width", "between 60 and 10000 pixels");
    }
    if !(options.plot_height >= MIN_PLOT_PX && options.plot_height <= 10_000.0) {
        return bad("plot_height", "between 60 and 10000 pixels");
    }
    if !(options.font_px >= 6.0 && options.font_px <= 72.0) {
        return bad("font_px", "between 6 and 72 pixels");
    }
    if options.max_label_chars < 4 {
        return bad("max_label_chars", "at least 4");
    }
    if let YRange::Fixed { min, max } = options.y_range
        && !(min.abs() <= MAX_ABS && max.abs() <= MAX_ABS && min < max)
    {
        return bad("y_range", "finite, at most 1e100 in magnitude, with min below max");
    }
    Ok(())
}

fn point_problem(x: f64, y: f64, options: &PlotOptions) -> Option<PointProblem> {
    if !x.is_finite() || !y.is_finite() {
        return Some(PointProblem::NonFinite);
    }
    if x.abs() > MAX_ABS || y.abs() > MAX_ABS {
        return Some(PointProblem::TooLarge);
    }
    if options.x_scale == XScale::Log2 && x <= 0.0 {
        return Some(PointProblem::NonPositiveLog2);
    }
    if let YRange::Fixed { min, max } = options.y_range
        && !(min..=max).contains(&y)
    {
        return Some(PointProblem::OutsideRange);
    }
    None
}

/// Padding around the whole figure, in pixels.
const OUTER: f64 = 12.0;
/// Length of tick marks, in pixels.
const TICK: f64 = 4.0;
/// Gap between the plot area's sides and the first and last x positions, in pixels, so that
/// markers at the ends are not cut by the frame.
const X_PAD: f64 = 8.0;
/// Length of the line sample in a legend entry, in pixels.
const SWATCH: f64 = 28.0;
/// Radius of point markers, in pixels.
const MARKER_R: f64 = 3.5;
/// Width of series lines, in pixels.
const LINE_WIDTH: f64 = 1.8;
/// Colour of the frame, tick marks and text.
const INK: &str = "#303030";
/// Colour of grid lines.
const GRID: &str = "#e4e4e4";

/// Okabe–Ito colours, the weakest on white (yellow) last.
const PALETTE: [&str; 8] = [
    "#0072b2", "#d55e00", "#009e73", "#e69f00", "#cc79a7", "#56b4e9", "#000000", "#f0e442",
];
/// Dash patterns, cycled beside the palette.
const DASHES: [&str; 4] = ["", "6 3", "2 2", "8 3 2 3"];
/// Number of marker shapes (see [`marker`]).
const SHAPES: usize = 6;

/// A series' look, from its index in the legend.
struct Style {
    colour: &'static str,
    dash: &'static str,
    shape: usize,
}

fn style(index: usize) -> Style {
    Style {
        colour: PALETTE[index % PALETTE.len()],
        dash: DASHES[index % DASHES.len()],
        shape: index % SHAPES,
    }
}

/// One axis: its range (in log2 for [`XScale::Log2`]) and its ticks with their labels.
struct Axis {
    log2: bool,
    lo: f64,
    hi: f64,
    ticks: Vec<(f64, String)>,
}

impl Axis {
    /// Where `value` falls between the ends of the axis, from 0 to 1.
    fn fraction(&self, value: f64) -> f64 {
        let t = if self.log2 { value.log2() } else { value };
        ((t - self.lo) / (self.hi - self.lo)).clamp(0.0, 1.0)
    }
}

/// A rounded tick step near a raw one: 1, 2 or 5 times a power of ten (the nearest on a log
/// scale), with that power.
fn nice_step(raw: f64) -> (f64, i32) {
    let mut exponent = raw.log10().floor() as i32;
    let fraction = raw / 10f64.powi(exponent);
    let multiple = if fraction < 1.5 {
        1.0
    } else if fraction < 3.0 {
        2.0
    } else if fraction < 7.0 {
        5.0
    } else {
        exponent += 1;
        1.0
    };
    (multiple * 10f64.powi(exponent), exponent)
}

/// The multiples of `step` in `lo..=hi`, labelled with as many decimals as the step needs.
fn ticks_between(lo: f64, hi: f64, step: f64, exponent: i32) -> Vec<(f64, String)> {
    let slack = 1e-9;
    let first = (lo / step - slack).ceil();
    let last = (hi / step + slack).floor();
    let mut ticks = Vec::new();
    let mut k = first;
    while k <= last && ticks.len() < 100 {
        // Adding 0 turns -0 into 0.
        let value = k * step + 0.0;
        ticks.push((value, tick_label(value, exponent)));
        k += 1.0;
    }
    ticks
}

fn tick_label(value: f64, exponent: i32) -> String {
    if !(-6..=8).contains(&exponent) {
        format!("{value:.1e}")
    } else {
        let decimals = usize::try_from(-exponent).unwrap_or(0);
        format!("{value:.decimals$}")
    }
}

/// A data value as a tick label: an integer as it is, others with at most three decimals.
fn value_label(value: f64) -> String {
    if value.fract() == 0.0 && value.abs() < 1e15 {
        format!("{value:.0}")
    } else if (1e-3..1e9).contains(&value.abs()) {
        let text = format!("{value:.3}");
        text.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        format!("{value:.2e}")
    }
}

/// `lo..hi` widened when it is empty or too narrow to divide into ticks.
fn widen(lo: f64, hi: f64) -> (f64, f64) {
    let scale = lo.abs().max(hi.abs()).max(1e-90);
    if hi - lo > scale * 1e-9 {
        (lo, hi)
    } else {
        let pad = (scale * 0.5).max(0.5);
        (lo - pad, hi + pad)
    }
}

fn min_max(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.fold(None, |range, v| match range {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

fn x_axis(panel: &Panel, options: &PlotOptions) -> Axis {
    let xs = || panel.series.iter().flat_map(|s| s.points.iter().map(|p| p.0));
    match options.x_scale {
        XScale::Log2 => {
            let mut values: Vec<f64> = xs().collect();
            values.sort_by(f64::total_cmp);
            values.dedup();
            let (lo, hi) = match (values.first(), values.last()) {
                (Some(first), Some(last)) if last.log2() - first.log2() > 1e-9 => (first.log2(), last.log2()),
                (Some(only), _) => (only.log2() - 1.0, only.log2() + 1.0),
                _ => (0.0, 1.0),
            };
            let ticks = values.iter().map(|&v| (v, value_label(v))).collect();
            Axis {
                log2: true,
                lo,
                hi,
                ticks,
            }
        }
        XScale::Linear => {
            let (lo, hi) = min_max(xs()).unwrap_or((0.0, 1.0));
            let (lo, hi) = widen(lo, hi);
            let target = (options.plot_width / (options.font_px * 6.0)).clamp(2.0, 10.0);
            let (step, exponent) = nice_step((hi - lo) / target);
            let ticks = ticks_between(lo, hi, step, exponent);
            Axis {
                log2: false,
                lo,
                hi,
                ticks,
            }
        }
    }
}

fn y_axis(panel: &Panel, options: &PlotOptions) -> Axis {
    let target = (options.plot_height / (options.font_px * 3.0)).clamp(2.0, 10.0);
    let (lo, hi, step, exponent) = match options.y_range {
        YRange::Fixed { min, max } => {
            let (step, exponent) = nice_step((max - min) / target);
            (min, max, step, exponent)
        }
        YRange::Data { include_zero } => {
            let ys = panel.series.iter().flat_map(|s| s.points.iter().map(|p| p.1));
            let (mut lo, mut hi) = min_max(ys).unwrap_or((0.0, 1.0));
            if include_zero {
                lo = lo.min(0.0);
                hi = hi.max(0.0);
            }
            let (lo, hi) = widen(lo, hi);
            let (step, exponent) = nice_step((hi - lo) / target);
            ((lo / step).floor() * step, (hi / step).ceil() * step, step, exponent)
        }
    };
    Axis {
        log2: false,
        lo,
        hi,
        ticks: ticks_between(lo, hi, step, exponent),
    }
}

/// Estimated width of `c`, in em: 1 for East Asian wide characters, emoji and the ellipsis,
/// 0.6 for the rest (generous for Latin sans-serif text).
fn char_em(c: char) -> f64 {
    let wide = matches!(c,
        '…'
        | '\u{1100}'..='\u{115F}'
        | '\u{2E80}'..='\u{A4CF}'
        | '\u{AC00}'..='\u{D7A3}'
        | '\u{F900}'..='\u{FAFF}'
        | '\u{FE30}'..='\u{FE4F}'
        | '\u{FF00}'..='\u{FF60}'
        | '\u{FFE0}'..='\u{FFE6}'
        | '\u{1F300}'..='\u{1FAFF}'
        | '\u{20000}'..='\u{3FFFD}');
    if wide { 1.0 } else { 0.6 }
}

/// Estimated width of `text` at `font_px`, in pixels.
fn text_width(text: &str, font_px: f64) -> f64 {
    text.chars().map(char_em).sum::<f64>() * font_px
}

/// `text` cut to at most `max_chars` characters, the last of them an ellipsis when cut.
fn shorten(text: &str, max_chars: usize) -> String {
    if text.chars().count() <= max_chars {
        return text.to_owned();
    }
    let mut short: String = text.chars().take(max_chars - 1).collect();
    short.push('…');
    short
}

/// `text` cut to fit `max_width` pixels at `font_px`, ending in an ellipsis when cut.
fn fit(text: &str, max_width: f64, font_px: f64) -> String {
    if text_width(text, font_px) <= max_width {
        return text.to_owned();
    }
    let mut width = char_em('…') * font_px;
    let mut short = String::new();
    for c in text.chars() {
        width += char_em(c) * font_px;
        if width > max_width {
            break;
        }
        short.push(c);
    }
    short.push('…');
    short
}

/// `text` as XML character data: markup characters escaped, and characters that XML 1.0 does
/// not allow (control characters, U+FFFE, U+FFFF) replaced.
fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\u{FFFE}' | '\u{FFFF}' => out.push('\u{FFFD}'),
            c if c.is_control() => out.push(' '),
            c => out.push(c),
        }
    }
    out
}

/// The distinct series labels in order of first appearance: the legend, and the index that
/// picks each series' style.
fn legend_labels(figure: &Figure) -> Vec<&str> {
    let mut labels: Vec<&str> = Vec::new();
    for series in figure.panels.iter().flat_map(|p| &p.series) {
        if !labels.contains(&series.label.as_str()) {
            labels.push(&series.label);
        }
    }
    labels
}

/// Where a panel's plot area lies, in pixels.
struct Area {
    x: f64,
    y: f64,
    width: f64,
    height: f64,
    /// Width of the margin left of the plot area, where the y ticks and label go.
    margin: f64,
}

impl Area {
    fn point(&self, x_axis: &Axis, y_axis: &Axis, x: f64, y: f64) -> (f64, f64) {
        (self.x_at(x_axis, x), self.y + self.height * (1.0 - y_axis.fraction(y)))
    }

    fn x_at(&self, axis: &Axis, x: f64) -> f64 {
        self.x + X_PAD + axis.fraction(x) * (self.width - 2.0 * X_PAD)
    }
}

/// A legend entry placed in its row.
struct Entry {
    series: usize,
    text: String,
    text_width: f64,
    x: f64,
    row: usize,
}

fn draw(figure: &Figure, options: &PlotOptions) -> Result<String, fmt::Error> {
    let font = options.font_px;
    let labels = legend_labels(figure);
    let axes: Vec<(Axis, Axis)> = figure
        .panels
        .iter()
        .map(|p| (x_axis(p, options), y_axis(p, options)))
        .collect();

    let y_tick_width = axes
        .iter()
        .flat_map(|(_, y)| &y.ticks)
        .map(|(_, label)| text_width(label, font))
        .fold(0.0, f64::max);
    let left = (font * 1.8 + y_tick_width + TICK + 4.0).ceil();
    let title_height = (font * 2.2).ceil();
    let bottom_height = (TICK + font * 3.2).ceil();
    let gap = (font * 2.0).ceil();
    let plot_width = options.plot_width.round();
    let plot_height = options.plot_height.round();
    let panel_count = figure.panels.len() as f64;
    let panels_width = if figure.panels.is_empty() {
        0.0
    } else {
        panel_count * (left + plot_width) + (panel_count - 1.0) * gap
    };

    let spacing = font * 1.2;
    let mut entries: Vec<Entry> = labels
        .iter()
        .enumerate()
        .map(|(series, label)| {
            let text = shorten(label, options.max_label_chars);
            let text_width = text_width(&text, font);
            Entry {
                series,
                text,
                text_width,
                x: 0.0,
                row: 0,
            }
        })
        .collect();
    let entry_width = |e: &Entry| SWATCH + 6.0 + e.text_width;
    let widest_entry = entries.iter().map(entry_width).fold(0.0, f64::max);
    let inner_width = panels_width.max(widest_entry).ceil();

    let mut rows: Vec<f64> = Vec::new();
    for entry in &mut entries {
        let width = entry_width(entry);
        match rows.last_mut() {
            Some(row) if *row + spacing + width <= inner_width => {
                entry.x = *row + spacing;
                *row += spacing + width;
            }
            _ => rows.push(width),
        }
        entry.row = rows.len() - 1;
    }

    let width = OUTER * 2.0 + inner_width;
    let panels_height = if figure.panels.is_empty() {
        0.0
    } else {
        title_height + plot_height + bottom_height
    };
    let row_height = (font * 1.8).ceil();
    let legend_top = OUTER + panels_height + if rows.is_empty() { 0.0 } else { font * 0.5 };
    let height = (legend_top + rows.len() as f64 * row_height + OUTER).ceil();

    let mut out = String::new();
    writeln!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.2}" height="{height:.2}" viewBox="0 0 {width:.2} {height:.2}" font-family="DejaVu Sans, Helvetica, Arial, sans-serif" font-size="{font:.2}">"#
    )?;
    writeln!(
        out,
        r##"<rect width="{width:.2}" height="{height:.2}" fill="#ffffff"/>"##
    )?;

    let panels_x = (OUTER + (inner_width - panels_width) / 2.0).round();
    let shared = Shared {
        figure,
        labels: &labels,
        font,
    };
    for (index, (panel, (x_axis, y_axis))) in figure.panels.iter().zip(&axes).enumerate() {
        let area = Area {
            x: panels_x + index as f64 * (left + plot_width + gap) + left,
            y: OUTER + title_height,
            width: plot_width,
            height: plot_height,
            margin: left,
        };
        draw_panel(&mut out, &shared, index, panel, (x_axis, y_axis), &area)?;
    }

    if !entries.is_empty() {
        writeln!(out, r#"<g class="legend">"#)?;
        for entry in &entries {
            let row_width = rows[entry.row];
            let x = (OUTER + (inner_width - row_width) / 2.0).round() + entry.x;
            let y = legend_top + (entry.row as f64 + 0.5) * row_height;
            let s = style(entry.series);
            writeln!(out, r#"<g class="legend-entry" data-series="{}">"#, entry.series)?;
            writeln!(
                out,
                r#"<line x1="{x:.2}" y1="{y:.2}" x2="{:.2}" y2="{y:.2}" stroke="{}" stroke-width="{LINE_WIDTH:.2}"{}/>"#,
                x + SWATCH,
                s.colour,
                dash_attribute(s.dash)
            )?;
            marker(&mut out, &s, x + SWATCH / 2.0, y, "")?;
            writeln!(
                out,
                r#"<text class="legend-label" x="{:.2}" y="{:.2}" data-width="{:.2}" fill="{INK}">{}</text>"#,
                x + SWATCH + 6.0,
                y + font * 0.35,
                entry.text_width,
                escape(&entry.text)
            )?;
            writeln!(out, "</g>")?;
        }
        writeln!(out, "</g>")?;
    }
    writeln!(out, "</svg>")?;
    Ok(out)
}

fn dash_attribute(dash: &str) -> String {
    if dash.is_empty() {
        String::new()
    } else {
        format!(r#" stroke-dasharray="{dash}""#)
    }
}

/// What every panel draws with: the figure's labels, the legend's order and the font size.
struct Shared<'a> {
    figure: &'a Figure,
    labels: &'a [&'a str],
    font: f64,
}

fn draw_panel(
    out: &mut String,
    shared: &Shared<'_>,
    index: usize,
    panel: &Panel,
    (x_axis, y_axis): (&Axis, &Axis),
    area: &Area,
) -> fmt::Result {
    let Shared { figure, labels, font } = *shared;
    let Area {
        x, y, width, height, ..
    } = *area;
    let bottom = y + height;
    writeln!(out, r#"<g class="panel" data-panel="{index}">"#)?;
    writeln!(
        out,
        r#"<text class="panel-title" x="{:.2}" y="{:.2}" text-anchor="middle" font-size="{:.2}" font-weight="bold" fill="{INK}">{}</text>"#,
        x + width / 2.0,
        y - font * 0.7,
        font + 1.0,
        escape(&fit(&panel.title, width, (font + 1.0) * 1.05))
    )?;

    let x_ticks: Vec<(f64, &str)> = x_axis
        .ticks
        .iter()
        .map(|(v, label)| (area.x_at(x_axis, *v), label.as_str()))
        .collect();
    let y_ticks: Vec<(f64, &str)> = y_axis
        .ticks
        .iter()
        .map(|(v, label)| (bottom - height * y_axis.fraction(*v), label.as_str()))
        .collect();

    write!(
        out,
        r#"<path class="grid" stroke="{GRID}" stroke-width="1" fill="none" d=""#
    )?;
    for (px, _) in &x_ticks {
        write!(out, "M{px:.2} {y:.2}V{bottom:.2}")?;
    }
    for (py, _) in &y_ticks {
        write!(out, "M{x:.2} {py:.2}H{:.2}", x + width)?;
    }
    writeln!(out, r#""/>"#)?;
    writeln!(
        out,
        r#"<rect class="plot-area" data-panel="{index}" x="{x:.2}" y="{y:.2}" width="{width:.2}" height="{height:.2}" fill="none" stroke="{INK}" stroke-width="1"/>"#
    )?;
    write!(
        out,
        r#"<path class="ticks" stroke="{INK}" stroke-width="1" fill="none" d=""#
    )?;
    for (px, _) in &x_ticks {
        write!(out, "M{px:.2} {bottom:.2}v{TICK:.2}")?;
    }
    for (py, _) in &y_ticks {
        write!(out, "M{x:.2} {py:.2}h{:.2}", -TICK)?;
    }
    writeln!(out, r#""/>"#)?;

    // Labels left to right, each kept only when half an em or more clear of the last kept one.
    let mut last_right = f64::NEG_INFINITY;
    for (px, label) in &x_ticks {
        let half = text_width(label, font) / 2.0;
        if px - half < last_right + font * 0.6 {
            continue;
        }
        last_right = px + half;
        writeln!(
            out,
            r#"<text class="x-tick" x="{px:.2}" y="{:.2}" text-anchor="middle" fill="{INK}">{}</text>"#,
            bottom + TICK + font * 1.1,
            escape(label)
        )?;
    }
    for (py, label) in &y_ticks {
        writeln!(
            out,
            r#"<text class="y-tick" x="{:.2}" y="{:.2}" text-anchor="end" fill="{INK}">{}</text>"#,
            x - TICK - 3.0,
            py + font * 0.35,
            escape(label)
        )?;
    }
    writeln!(
        out,
        r#"<text class="x-label" x="{:.2}" y="{:.2}" text-anchor="middle" fill="{INK}">{}</text>"#,
        x + width / 2.0,
        bottom + TICK + font * 2.6,
        escape(&fit(&figure.x_label, width, font))
    )?;
    if index == 0 {
        let (lx, ly) = (x - area.margin + font * 1.1, y + height / 2.0);
        writeln!(
            out,
            r#"<text class="y-label" x="{lx:.2}" y="{ly:.2}" text-anchor="middle" transform="rotate(-90 {lx:.2} {ly:.2})" fill="{INK}">{}</text>"#,
            escape(&fit(&figure.y_label, height, font))
        )?;
    }

    for series in &panel.series {
        let Some(series_index) = labels.iter().position(|l| *l == series.label) else {
            continue;
        };
        if series.points.is_empty() {
            continue;
        }
        let mut points = series.points.clone();
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
        let pixels: Vec<(f64, f64)> = points
            .iter()
            .map(|&(px, py)| area.point(x_axis, y_axis, px, py))
            .collect();
        let s = style(series_index);
        write!(
            out,
            r#"<polyline class="series" data-panel="{index}" data-series="{series_index}" fill="none" stroke="{}" stroke-width="{LINE_WIDTH:.2}" stroke-linejoin="round"{} points=""#,
            s.colour,
            dash_attribute(s.dash)
        )?;
        for (i, (px, py)) in pixels.iter().enumerate() {
            let separator = if i == 0 { "" } else { " " };
            write!(out, "{separator}{px:.2},{py:.2}")?;
        }
        writeln!(out, r#""><title>{}</title></polyline>"#, escape(&series.label))?;
        let attributes = format!(r#" data-panel="{index}" data-series="{series_index}""#);
        for (px, py) in &pixels {
            marker(out, &s, *px, *py, &attributes)?;
        }
    }
    writeln!(out, "</g>")
}

/// A point marker of `style`'s shape centred on `(x, y)`: circle, square, triangle, diamond,
/// downward triangle or hollow circle.
fn marker(out: &mut String, style: &Style, x: f64, y: f64, attributes: &str) -> fmt::Result {
    let r = MARKER_R;
    let d = match style.shape {
        1 => format!(
            "M{:.2} {:.2}h{:.2}v{:.2}h{:.2}Z",
            x - r,
            y - r,
            2.0 * r,
            2.0 * r,
            -2.0 * r
        ),
        2 => format!(
            "M{x:.2} {:.2}L{:.2} {:.2}L{:.2} {:.2}Z",
            y - 1.2 * r,
            x + 1.1 * r,
            y + 0.9 * r,
            x - 1.1 * r,
            y + 0.9 * r
        ),
        3 => format!(
            "M{x:.2} {:.2}L{:.2} {y:.2}L{x:.2} {:.2}L{:.2} {y:.2}Z",
            y - 1.3 * r,
            x + 1.3 * r,
            y + 1.3 * r,
            x - 1.3 * r
        ),
        4 => format!(
            "M{x:.2} {:.2}L{:.2} {:.2}L{:.2} {:.2}Z",
            y + 1.2 * r,
            x + 1.1 * r,
            y - 0.9 * r,
            x - 1.1 * r,
            y - 0.9 * r
        ),
        _ => format!(
            "M{:.2} {y:.2}a{r:.2} {r:.2} 0 1 0 {:.2} 0a{r:.2} {r:.2} 0 1 0 {:.2} 0Z",
            x - r,
            2.0 * r,
            -2.0 * r
        ),
    };
    let (fill, stroke, stroke_width) = if style.shape == 5 {
        ("#ffffff", style.colour, 1.5)
    } else {
        (style.colour, "#ffffff", 0.8)
    };
    writeln!(
        out,
        r#"<path class="marker"{attributes} d="{d}" fill="{fill}" stroke="{stroke}" stroke-width="{stroke_width:.2}"/>"#
    )
}
