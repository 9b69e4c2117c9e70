//! The figure engine shared by every plot kind: one or more panels stacked on a shared x axis,
//! with a title, a legend, grids, tick labels, axis labels and vertical markers.

use crate::axis::{Axis, Scale};
use crate::font::text_widths;
use crate::svg::{Anchor, Document, num};
use crate::{Marker, PlotError, Rendered, Style};

/// Series colours, in the order series are given (Tableau 10: distinct, print-safe).
const PALETTE: [&str; 10] = [
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
    "#bcbd22", "#17becf",
];

const TITLE_SIZE: f64 = 18.0;
const LABEL_SIZE: f64 = 14.0;
const TICK_SIZE: f64 = 13.0;
const LEGEND_SIZE: f64 = 13.0;
const MARKER_LABEL_SIZE: f64 = 12.0;
const OUTER: f64 = 16.0;
const PANEL_GAP: f64 = 30.0;
const LEGEND_ROW: f64 = 22.0;
const LEGEND_SAMPLE: f64 = 28.0;
const LEGEND_SPACING: f64 = 22.0;
const MARKER_RADIUS: f64 = 4.0;

/// Smallest and largest accepted canvas edge in px.
const MIN_EDGE: u32 = 200;
const MAX_EDGE: u32 = 8000;

/// One series as the engine draws it in one panel.
pub(crate) struct Trace<'a> {
    pub name: &'a str,
    pub style: Style,
    pub points: Vec<(f64, f64)>,
}

/// How a panel's y axis is ticked.
#[derive(Clone, Copy)]
pub(crate) enum YTicks {
    /// Round decimal steps.
    Decimal,
    /// Angle steps (15, 45, 90, 180°).
    Degrees,
}

/// One panel: its y axis and the series drawn in it. Series at the same index in different
/// panels are the same series (same colour, one legend entry).
pub(crate) struct Panel<'a> {
    pub y_label: &'a str,
    pub y_ticks: YTicks,
    pub traces: Vec<Trace<'a>>,
}

/// A whole figure.
pub(crate) struct Figure<'a> {
    pub title: &'a str,
    pub width: u32,
    pub height: u32,
    pub x_log: bool,
    pub x_label: &'a str,
    pub panels: Vec<Panel<'a>>,
    pub markers: &'a [Marker],
}

/// A point on the canvas, or a break in a line where a point was skipped.
type Pixel = Option<(f64, f64)>;

/// The pixel rectangle of a panel's plotting area.
#[derive(Clone, Copy)]
struct Area {
    left: f64,
    top: f64,
    width: f64,
    height: f64,
}

impl Area {
    fn right(&self) -> f64 {
        self.left + self.width
    }
    fn bottom(&self) -> f64 {
        self.top + self.height
    }
    /// Whether a pixel lies inside the area (its edges included, to half a pixel).
    fn contains(&self, (x, y): (f64, f64)) -> bool {
        (self.left - 0.5..=self.right() + 0.5).contains(&x)
            && (self.top - 0.5..=self.bottom() + 0.5).contains(&y)
    }

    /// Maps data points to pixels; a point off either scale becomes a gap.
    fn pixels(&self, x_axis: &Axis, y_axis: &Axis, points: &[(f64, f64)]) -> Vec<Pixel> {
        points
            .iter()
            .map(|&(x, y)| {
                let fx = x_axis.scale.fraction(x)?;
                let fy = y_axis.scale.fraction(y)?;
                Some(self.pixel(fx, fy))
            })
            .collect()
    }

    /// Maps axis fractions to pixels, bounded so far-off points stay finite and harmless.
    fn pixel(&self, fx: f64, fy: f64) -> (f64, f64) {
        let fx = fx.clamp(-4.0, 5.0);
        let fy = fy.clamp(-4.0, 5.0);
        (
            self.left + fx * self.width,
            self.top + (1.0 - fy) * self.height,
        )
    }
}

/// Places a grid line on a pixel centre so 1 px lines rasterise crisply.
fn crisp(v: f64) -> f64 {
    v.floor() + 0.5
}

/// The axes of a figure and what was left out, found from its data.
struct Axes<'m> {
    x: Axis,
    /// One per panel.
    y: Vec<Axis>,
    /// The markers that can be placed on the x axis.
    markers: Vec<&'m Marker>,
    skipped: usize,
}

/// Where everything goes on the canvas.
struct Layout {
    /// One per panel.
    areas: Vec<Area>,
    legend_top: f64,
    legend_rows: Vec<Vec<usize>>,
    marker_label_widths: Vec<f64>,
}

/// One legend entry: a series's sample and name.
struct LegendEntry<'a> {
    name: &'a str,
    style: Style,
    colour: &'static str,
    /// Marker shape, counted among the marker series.
    shape: usize,
    text_width: f64,
}

impl Figure<'_> {
    /// Checks the figure, lays it out and writes the SVG.
    pub(crate) fn render(&self) -> Result<Rendered, PlotError> {
        self.check()?;
        let axes = self.axes()?;
        let mut legend = self.legend();
        let layout = self.layout(&axes, &mut legend)?;

        let mut doc = Document::new(self.width, self.height);
        let (first, last) = match (layout.areas.first(), layout.areas.last()) {
            (Some(first), Some(last)) => (*first, *last),
            _ => return Err(PlotError::NoSeries),
        };
        if !self.title.is_empty() {
            let centre = first.left + first.width / 2.0;
            doc.text(
                centre,
                OUTER + TITLE_SIZE * 0.8,
                TITLE_SIZE,
                Anchor::Middle,
                false,
                self.title,
            );
        }
        draw_legend(
            &mut doc,
            &legend,
            &layout.legend_rows,
            layout.legend_top,
            &first,
        );
        let panels = self.panels.iter().zip(&axes.y).zip(&layout.areas);
        for (i, ((panel, y_axis), area)) in panels.enumerate() {
            let x_labels = i + 1 == self.panels.len();
            draw_grid(&mut doc, area, &axes.x, y_axis, x_labels);
            draw_marker_lines(&mut doc, area, &axes.x, &axes.markers);
            let traces: Vec<(&LegendEntry<'_>, Vec<Pixel>)> = panel
                .traces
                .iter()
                .zip(&legend)
                .map(|(trace, entry)| (entry, area.pixels(&axes.x, y_axis, &trace.points)))
                .collect();
            // Lines are clipped to the plot area; markers are drawn whole when their centre is
            // inside it (a point on the frame stays visible) and on top of the lines.
            doc.begin_clip(area.left, area.top, area.width, area.height);
            for (entry, pixels) in traces.iter().filter(|(e, _)| e.style != Style::Markers) {
                draw_line(&mut doc, entry, pixels);
            }
            doc.end_group();
            let frame = "fill=\"none\" stroke=\"#444444\" stroke-width=\"1\"";
            doc.rect(area.left, area.top, area.width, area.height, frame);
            for (entry, pixels) in traces.iter().filter(|(e, _)| e.style == Style::Markers) {
                let inside = pixels
                    .iter()
                    .flatten()
                    .copied()
                    .filter(|&p| area.contains(p));
                draw_markers(&mut doc, entry, inside);
            }
            // The y label, centred on the panel, reading upwards.
            let middle = area.top + area.height / 2.0;
            doc.text(
                OUTER + LABEL_SIZE * 0.8,
                middle,
                LABEL_SIZE,
                Anchor::Middle,
                true,
                panel.y_label,
            );
        }
        draw_marker_labels(
            &mut doc,
            &first,
            &axes.x,
            &axes.markers,
            &layout.marker_label_widths,
        );
        let x_label_y = last.bottom() + 6.0 + TICK_SIZE + 10.0 + LABEL_SIZE;
        doc.text(
            last.left + last.width / 2.0,
            x_label_y,
            LABEL_SIZE,
            Anchor::Middle,
            false,
            self.x_label,
        );

        Ok(Rendered::new(
            doc.finish(self.title),
            self.width,
            self.height,
            axes.skipped,
        ))
    }

    /// Rejects figures that cannot be drawn at all.
    fn check(&self) -> Result<(), PlotError> {
        let size_error = PlotError::InvalidSize {
            width: self.width,
            height: self.height,
        };
        if ![self.width, self.height]
            .iter()
            .all(|e| (MIN_EDGE..=MAX_EDGE).contains(e))
        {
            return Err(size_error);
        }
        if self.panels.first().is_none_or(|p| p.traces.is_empty()) {
            return Err(PlotError::NoSeries);
        }
        let traces = self.panels.iter().flat_map(|p| &p.traces);
        if let Some(empty) = traces.into_iter().find(|t| t.points.is_empty()) {
            return Err(PlotError::EmptySeries {
                name: empty.name.to_owned(),
            });
        }
        Ok(())
    }

    /// Finds the drawable points' ranges and the axes that span them (and the markers).
    fn axes(&self) -> Result<Axes<'_>, PlotError> {
        let mut skipped = 0usize;
        let mut x_range = Range::default();
        let mut y_ranges = Vec::with_capacity(self.panels.len());
        for panel in &self.panels {
            let mut y_range = Range::default();
            for &(x, y) in panel.traces.iter().flat_map(|t| &t.points) {
                if Scale::accepts(self.x_log, x) && y.is_finite() {
                    x_range.include(x);
                    y_range.include(y);
                } else {
                    skipped += 1;
                }
            }
            y_ranges.push(y_range);
        }
        if x_range.bounds().is_none() {
            return Err(PlotError::NoFinitePoints);
        }
        let markers: Vec<&Marker> = self
            .markers
            .iter()
            .filter(|m| Scale::accepts(self.x_log, m.at))
            .collect();
        skipped += self.markers.len() - markers.len();
        for marker in &markers {
            x_range.include(marker.at);
        }
        let (x_min, x_max) = x_range.bounds().ok_or(PlotError::NoFinitePoints)?;
        let x = if self.x_log {
            Axis::log_decades(x_min, x_max)
        } else {
            Axis::linear(x_min, x_max, 8)
        };
        let y = self
            .panels
            .iter()
            .zip(&y_ranges)
            .map(|(panel, range)| {
                // A panel with nothing drawable still gets an axis, around zero.
                let (lo, hi) = range.bounds().unwrap_or((0.0, 0.0));
                match panel.y_ticks {
                    YTicks::Decimal => Axis::linear(lo, hi, 6),
                    YTicks::Degrees => Axis::degrees(lo, hi),
                }
            })
            .collect();
        Ok(Axes {
            x,
            y,
            markers,
            skipped,
        })
    }

    /// The legend entries, one per series, with colours and marker shapes assigned in order.
    fn legend(&self) -> Vec<LegendEntry<'_>> {
        let mut shapes = 0;
        let traces = self.panels.first().map_or(&[][..], |p| &p.traces[..]);
        traces
            .iter()
            .enumerate()
            .map(|(i, trace)| {
                let shape = shapes;
                shapes += usize::from(trace.style == Style::Markers);
                LegendEntry {
                    name: trace.name,
                    style: trace.style,
                    colour: PALETTE[i % PALETTE.len()],
                    shape,
                    text_width: 0.0,
                }
            })
            .collect()
    }

    /// Measures the texts that drive the layout (in one pass) and places the panels.
    fn layout(&self, axes: &Axes<'_>, legend: &mut [LegendEntry<'_>]) -> Result<Layout, PlotError> {
        let y_tick_labels = axes
            .y
            .iter()
            .flat_map(|a| a.ticks.iter().filter_map(|t| t.label.as_deref()));
        let last_x_label = axes
            .x
            .ticks
            .iter()
            .rev()
            .find_map(|t| t.label.as_deref())
            .unwrap_or("");
        let mut texts: Vec<(&str, f64)> = vec![(last_x_label, TICK_SIZE)];
        texts.extend(legend.iter().map(|e| (e.name, LEGEND_SIZE)));
        texts.extend(
            axes.markers
                .iter()
                .map(|m| (m.label.as_str(), MARKER_LABEL_SIZE)),
        );
        texts.extend(y_tick_labels.map(|l| (l, TICK_SIZE)));
        let widths = text_widths(&texts);
        let (last_x_width, rest) = widths.split_first().unwrap_or((&0.0, &[]));
        let (legend_widths, rest) = rest.split_at(legend.len());
        let (marker_label_widths, y_tick_widths) = rest.split_at(axes.markers.len());
        for (entry, width) in legend.iter_mut().zip(legend_widths) {
            entry.text_width = *width;
        }
        let widest_y_tick = y_tick_widths.iter().copied().fold(0.0, f64::max);

        let left = OUTER + LABEL_SIZE + 12.0 + widest_y_tick + 8.0;
        let right = f64::from(self.width) - OUTER.max(last_x_width / 2.0 + 6.0);
        let width = right - left;
        let legend_rows = legend_rows(legend, width);
        let legend_top = if self.title.is_empty() {
            OUTER
        } else {
            OUTER + TITLE_SIZE + 10.0
        };
        let top = legend_top + legend_rows.len() as f64 * LEGEND_ROW + 6.0;
        let bottom = f64::from(self.height) - OUTER - LABEL_SIZE - 10.0 - TICK_SIZE - 8.0;
        let count = self.panels.len() as f64;
        let height = (bottom - top - PANEL_GAP * (count - 1.0)) / count;
        if width < 40.0 || height < 40.0 {
            return Err(PlotError::InvalidSize {
                width: self.width,
                height: self.height,
            });
        }
        let areas = (0..self.panels.len())
            .map(|i| Area {
                left,
                top: top + i as f64 * (height + PANEL_GAP),
                width,
                height,
            })
            .collect();
        Ok(Layout {
            areas,
            legend_top,
            legend_rows,
            marker_label_widths: marker_label_widths.to_vec(),
        })
    }
}

/// The running minimum and maximum of some values.
#[derive(Default)]
struct Range {
    bounds: Option<(f64, f64)>,
}

impl Range {
    fn include(&mut self, v: f64) {
        self.bounds = Some(match self.bounds {
            Some((lo, hi)) => (lo.min(v), hi.max(v)),
            None => (v, v),
        });
    }
    fn bounds(&self) -> Option<(f64, f64)> {
        self.bounds
    }
}

/// Splits the legend entries into rows that fit `width`; each row lists entry indices.
fn legend_rows(entries: &[LegendEntry<'_>], width: f64) -> Vec<Vec<usize>> {
    let mut rows: Vec<Vec<usize>> = Vec::new();
    let mut row_width = 0.0;
    for (i, entry) in entries.iter().enumerate() {
        let entry_width = legend_entry_width(entry);
        match rows.last_mut() {
            Some(row) if row_width + entry_width <= width => {
                row.push(i);
                row_width += entry_width;
            }
            _ => {
                rows.push(vec![i]);
                row_width = entry_width;
            }
        }
    }
    rows
}

/// An entry's width including the space after it.
fn legend_entry_width(entry: &LegendEntry<'_>) -> f64 {
    LEGEND_SAMPLE + 6.0 + entry.text_width + LEGEND_SPACING
}

fn draw_grid(doc: &mut Document, area: &Area, x_axis: &Axis, y_axis: &Axis, x_labels: bool) {
    for major in [false, true] {
        let colour = if major { "#c8c8c8" } else { "#ebebeb" };
        let attrs = format!("stroke=\"{colour}\" stroke-width=\"1\"");
        for tick in x_axis.ticks.iter().filter(|t| t.major == major) {
            if let Some(f) = x_axis.scale.fraction(tick.value) {
                let x = crisp(area.left + f * area.width);
                doc.line(x, area.top, x, area.bottom(), &attrs);
            }
        }
        for tick in y_axis.ticks.iter().filter(|t| t.major == major) {
            if let Some(f) = y_axis.scale.fraction(tick.value) {
                let y = crisp(area.top + (1.0 - f) * area.height);
                doc.line(area.left, y, area.right(), y, &attrs);
            }
        }
    }
    for tick in &y_axis.ticks {
        if let (Some(label), Some(f)) = (&tick.label, y_axis.scale.fraction(tick.value)) {
            let y = area.top + (1.0 - f) * area.height;
            doc.text(
                area.left - 7.0,
                y + TICK_SIZE * 0.36,
                TICK_SIZE,
                Anchor::End,
                false,
                label,
            );
        }
    }
    if x_labels {
        for tick in &x_axis.ticks {
            if let (Some(label), Some(f)) = (&tick.label, x_axis.scale.fraction(tick.value)) {
                let x = area.left + f * area.width;
                doc.text(
                    x,
                    area.bottom() + 6.0 + TICK_SIZE,
                    TICK_SIZE,
                    Anchor::Middle,
                    false,
                    label,
                );
            }
        }
    }
}

fn marker_x(area: &Area, x_axis: &Axis, marker: &Marker) -> Option<f64> {
    x_axis
        .scale
        .fraction(marker.at)
        .map(|f| area.left + f * area.width)
}

fn draw_marker_lines(doc: &mut Document, area: &Area, x_axis: &Axis, markers: &[&Marker]) {
    for marker in markers {
        if let Some(x) = marker_x(area, x_axis, marker) {
            doc.line(
                x,
                area.top,
                x,
                area.bottom(),
                "stroke=\"#555555\" stroke-width=\"1.2\" stroke-dasharray=\"5 4\"",
            );
        }
    }
}

/// Writes the marker labels near the top of `area`, beside their lines, moving a label down a
/// row when it would overlap one already placed.
fn draw_marker_labels(
    doc: &mut Document,
    area: &Area,
    x_axis: &Axis,
    markers: &[&Marker],
    widths: &[f64],
) {
    let row_height = MARKER_LABEL_SIZE + 6.0;
    let mut placed: Vec<(usize, f64, f64)> = Vec::new();
    for (marker, &width) in markers.iter().zip(widths) {
        let Some(x) = marker_x(area, x_axis, marker) else {
            continue;
        };
        if marker.label.is_empty() {
            continue;
        }
        // Right of the line, unless that runs past the panel edge.
        let (start, anchor) = if x + 4.0 + width + 4.0 <= area.right() {
            (x + 4.0, Anchor::Start)
        } else {
            (x - 4.0 - width, Anchor::End)
        };
        let (lo, hi) = (start - 3.0, start + width + 3.0);
        let row = (0..)
            .find(|row| {
                !placed
                    .iter()
                    .any(|&(r, a, b)| r == *row && lo < b && a < hi)
            })
            .unwrap_or(0);
        placed.push((row, lo, hi));
        let baseline = area.top + 4.0 + MARKER_LABEL_SIZE + row as f64 * row_height;
        doc.rect(
            lo,
            baseline - MARKER_LABEL_SIZE,
            hi - lo,
            MARKER_LABEL_SIZE + 4.0,
            "fill=\"#ffffff\" fill-opacity=\"0.85\"",
        );
        let text_x = if anchor == Anchor::Start {
            start
        } else {
            start + width
        };
        doc.text(
            text_x,
            baseline,
            MARKER_LABEL_SIZE,
            anchor,
            false,
            &marker.label,
        );
    }
}

fn stroke_attrs(style: Style, colour: &str) -> String {
    let dash = if style == Style::DashedLine {
        " stroke-dasharray=\"8 5\""
    } else {
        ""
    };
    format!(
        "fill=\"none\" stroke=\"{colour}\" stroke-width=\"2\" stroke-linejoin=\"round\" stroke-linecap=\"round\"{dash}"
    )
}

/// Path data for a marker shape centred on (`x`, `y`); the shape follows the series index.
fn marker_shape(index: usize, x: f64, y: f64) -> String {
    let r = MARKER_RADIUS;
    match index % 4 {
        0 => format!(
            "M{} {}a{r} {r} 0 1 0 {} 0a{r} {r} 0 1 0 {} 0Z",
            num(x - r),
            num(y),
            num(2.0 * r),
            num(-2.0 * r)
        ),
        1 => {
            let s = r * 0.9;
            format!(
                "M{} {}h{}v{}h{}Z",
                num(x - s),
                num(y - s),
                num(2.0 * s),
                num(2.0 * s),
                num(-2.0 * s)
            )
        }
        2 => {
            let s = r * 1.2;
            format!(
                "M{} {}L{} {}L{} {}Z",
                num(x),
                num(y - s),
                num(x + s),
                num(y + s * 0.8),
                num(x - s),
                num(y + s * 0.8)
            )
        }
        _ => {
            let s = r * 1.25;
            format!(
                "M{} {}L{} {}L{} {}L{} {}Z",
                num(x),
                num(y - s),
                num(x + s),
                num(y),
                num(x),
                num(y + s),
                num(x - s),
                num(y)
            )
        }
    }
}

/// Draws a line through the pixels, broken where a point was skipped.
fn draw_line(doc: &mut Document, entry: &LegendEntry<'_>, pixels: &[Pixel]) {
    let mut d = String::new();
    let mut pen_down = false;
    for pixel in pixels {
        match pixel {
            Some((x, y)) => {
                d.push(if pen_down { 'L' } else { 'M' });
                d.push_str(&num(*x));
                d.push(' ');
                d.push_str(&num(*y));
                pen_down = true;
            }
            None => pen_down = false,
        }
    }
    if !d.is_empty() {
        doc.path(&d, &stroke_attrs(entry.style, entry.colour));
    }
}

/// Draws the entry's marker shape at each pixel.
fn draw_markers(
    doc: &mut Document,
    entry: &LegendEntry<'_>,
    pixels: impl Iterator<Item = (f64, f64)>,
) {
    let d: String = pixels
        .map(|(x, y)| marker_shape(entry.shape, x, y))
        .collect();
    if !d.is_empty() {
        doc.path(&d, &marker_attrs(entry.colour));
    }
}

fn marker_attrs(colour: &str) -> String {
    format!("fill=\"{colour}\" stroke=\"#ffffff\" stroke-width=\"0.8\"")
}

/// Draws the legend rows, each centred over the plot area, from `top` down.
fn draw_legend(
    doc: &mut Document,
    entries: &[LegendEntry<'_>],
    rows: &[Vec<usize>],
    top: f64,
    area: &Area,
) {
    for (r, row) in rows.iter().enumerate() {
        let row_width: f64 = row
            .iter()
            .map(|&i| legend_entry_width(&entries[i]))
            .sum::<f64>()
            - LEGEND_SPACING;
        let mut x = area.left + (area.width - row_width) / 2.0;
        let centre_y = top + r as f64 * LEGEND_ROW + LEGEND_ROW / 2.0;
        for entry in row.iter().map(|&i| &entries[i]) {
            match entry.style {
                Style::Line | Style::DashedLine => {
                    let d = format!(
                        "M{} {}h{}",
                        num(x + 2.0),
                        num(centre_y),
                        num(LEGEND_SAMPLE - 4.0)
                    );
                    doc.path(&d, &stroke_attrs(entry.style, entry.colour));
                }
                Style::Markers => {
                    let d = marker_shape(entry.shape, x + LEGEND_SAMPLE / 2.0, centre_y);
                    doc.path(&d, &marker_attrs(entry.colour));
                }
            }
            let baseline = centre_y + LEGEND_SIZE * 0.36;
            doc.text(
                x + LEGEND_SAMPLE + 6.0,
                baseline,
                LEGEND_SIZE,
                Anchor::Start,
                false,
                entry.name,
            );
            x += legend_entry_width(entry);
        }
    }
}
