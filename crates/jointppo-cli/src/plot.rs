//! Learning curves as PNG: one metric of `metrics.jsonl` against `global_step`, one line per run;
//! and the drawing that these and the experiments' figures share: panels, lines told apart in
//! colour, dashes and markers, bands, and axis labels in k and M.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use plotters::coord::types::RangedCoordf64;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

/// Where Debian's `fonts-dejavu-core` (installed by scripts/setup) puts the font we draw with.
const FONT_PATHS: [&str; 2] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
];

pub fn ensure_font() -> Result<()> {
    static REGISTERED: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            let bytes = FONT_PATHS
                .iter()
                .find_map(|p| std::fs::read(p).ok())
                .ok_or_else(|| format!("no DejaVuSans.ttf in {FONT_PATHS:?}: install Debian's fonts-dejavu-core (scripts/setup does)"))?;
            // The registry keeps the font for the life of the process.
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            register_font("sans-serif", FontStyle::Normal, bytes).map_err(|_| "DejaVuSans.ttf is not a usable font".to_string())
        })
        .clone()
        .map_err(anyhow::Error::msg)
}

/// `(global_step, value)` points of `metric` in a run directory's metrics.jsonl.
fn series(dir: &Path, metric: &str) -> Result<Vec<(f64, f64)>> {
    let path = dir.join("metrics.jsonl");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let mut points = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let v: serde_json::Value = serde_json::from_str(line)
            .with_context(|| format!("{}:{}: not a JSON line", path.display(), i + 1))?;
        if v.get(metric).is_none() {
            bail!("{}:{}: no metric `{metric}`", path.display(), i + 1);
        }
        if let (Some(x), Some(y)) = (v["global_step"].as_f64(), v[metric].as_f64()) {
            points.push((x, y));
        }
    }
    Ok(points)
}

/// A chart over `f64` axes on a bitmap.
pub type Chart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Pixels to the right of a chart where its legend goes: outside the plot, so it hides no line.
const LEGEND_WIDTH: u32 = 300;

/// The area a figure's panels are drawn on.
pub type Area<'b> = DrawingArea<BitMapBackend<'b>, plotters::coord::Shift>;

/// Builds a chart titled `caption` over `x` and `y` on the left of `area` and gives it to
/// `draw`, with the area of its legend on the right (outside the plot, so it hides no line).
pub fn panel<'b>(
    area: &Area<'b>,
    caption: &str,
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
    draw: impl FnOnce(&mut Chart<'_, 'b>, &Area<'b>) -> Result<()>,
) -> Result<()> {
    let width = area.dim_in_pixel().0;
    let (plot_area, legend) = area.split_horizontally(width.saturating_sub(LEGEND_WIDTH));
    let mut chart = ChartBuilder::on(&plot_area)
        .caption(caption, ("sans-serif", 22))
        .margin(14)
        .x_label_area_size(40)
        .y_label_area_size(64)
        .build_cartesian_2d(x, y)
        .map_err(|e| anyhow::anyhow!("drawing a chart: {e:?}"))?;
    draw(&mut chart, &legend)
}

/// A line to draw: a mean, say, with the band of its 95% interval (`(x, low, high)`, or none)
/// and thin lines for the runs it summarises (or none).
pub struct Line {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub band: Vec<(f64, f64, f64)>,
    pub runs: Vec<Vec<(f64, f64)>>,
}

impl Line {
    /// A line on its own, without band or runs.
    pub fn plain(name: String, points: Vec<(f64, f64)>) -> Line {
        Line {
            name,
            points,
            band: Vec::new(),
            runs: Vec::new(),
        }
    }
}

/// Okabe and Ito's colour-blind-safe palette without its yellow (unreadable on white), in an
/// order whose first three also differ in grey (blue, orange, black).
const PALETTE: [RGBColor; 7] = [
    RGBColor(0x00, 0x72, 0xB2),
    RGBColor(0xE6, 0x9F, 0x00),
    RGBColor(0x00, 0x00, 0x00),
    RGBColor(0xCC, 0x79, 0xA7),
    RGBColor(0x00, 0x9E, 0x73),
    RGBColor(0xD5, 0x5E, 0x00),
    RGBColor(0x56, 0xB4, 0xE9),
];

/// Dash and gap lengths in pixels (`None`: solid): with the markers, lines differ in print
/// and greyscale as well as in colour.
const DASHES: [Option<(u32, u32)>; 3] = [None, Some((10, 6)), Some((2, 4))];

/// Markers drawn along a line that has a point per update.
const MARKERS_PER_LINE: usize = 8;

/// Evaluates `$body` with `$make`, a function from a point to marker `$kind` there (circle,
/// triangle, square, cross, in turn): the shapes are of different types, and plotters draws
/// trait objects of elements only with `'static` backends.
macro_rules! with_marker {
    ($kind:expr, $style:expr, |$make:ident| $body:expr) => {{
        let style: ShapeStyle = $style;
        match $kind % 4 {
            0 => {
                let $make = |p| EmptyElement::at(p) + Circle::new((0, 0), 4, style);
                $body
            }
            1 => {
                let $make = |p| EmptyElement::at(p) + TriangleMarker::new((0, 0), 5, style);
                $body
            }
            2 => {
                let $make = |p| EmptyElement::at(p) + Rectangle::new([(-4, -4), (4, 4)], style);
                $body
            }
            _ => {
                let $make = |p| EmptyElement::at(p) + Cross::new((0, 0), 4, style);
                $body
            }
        }
    }};
}

/// Draws `lines` in palette colours, dash patterns and markers (a marker at every point when
/// `markers`, else a few along the line): bands under the thin run lines under the lines, and
/// the legend in `legend` (from [`panel`]).
pub fn draw_lines<'b>(
    chart: &mut Chart<'_, 'b>,
    legend: &Area<'b>,
    lines: &[Line],
    markers: bool,
) -> Result<()> {
    let err = |e: DrawingAreaErrorKind<_>| anyhow::anyhow!("drawing a chart: {e:?}");
    let color = |i: usize| PALETTE[i % PALETTE.len()];
    for (i, line) in lines.iter().enumerate().filter(|(_, l)| !l.band.is_empty()) {
        let outline: Vec<(f64, f64)> = (line.band.iter().map(|&(x, lo, _)| (x, lo)))
            .chain(line.band.iter().rev().map(|&(x, _, hi)| (x, hi)))
            .collect();
        chart
            .draw_series(std::iter::once(Polygon::new(
                outline,
                color(i).mix(0.2).filled(),
            )))
            .map_err(err)?;
    }
    for (i, line) in lines.iter().enumerate() {
        for run in &line.runs {
            chart
                .draw_series(LineSeries::new(
                    run.iter().copied(),
                    color(i).mix(0.4).stroke_width(1),
                ))
                .map_err(err)?;
        }
    }
    for (i, line) in lines.iter().enumerate() {
        let style = color(i).stroke_width(2);
        let points = line.points.iter().copied();
        match DASHES[i % DASHES.len()] {
            None => chart.draw_series(LineSeries::new(points, style)),
            Some((dash, gap)) => chart.draw_series(DashedLineSeries::new(points, dash, gap, style)),
        }
        .map_err(err)?;
        let every = if markers {
            1
        } else {
            (line.points.len() / MARKERS_PER_LINE).max(1)
        };
        let along = line.points.iter().copied().skip(every / 2).step_by(every);
        with_marker!(i, color(i).filled(), |make| chart
            .draw_series(along.map(make))
            .map(|_| ()))
        .map_err(err)?;
        let y = 60 + 22 * i as i32;
        let sample = vec![(4, y), (40, y)];
        match DASHES[i % DASHES.len()] {
            None => legend.draw(&PathElement::new(sample, color(i).stroke_width(3))),
            Some((dash, gap)) => legend.draw(&DashedPathElement::new(
                sample,
                dash,
                gap,
                color(i).stroke_width(3),
            )),
        }
        .map_err(err)?;
        with_marker!(i, color(i).filled(), |make| legend.draw(&make((22, y)))).map_err(err)?;
        legend
            .draw(&Text::new(
                line.name.clone(),
                (46, y - 8),
                ("sans-serif", 14).into_font().color(&BLACK),
            ))
            .map_err(err)?;
    }
    Ok(())
}

/// A number as an axis label: 250k, 1M, 1.5k, 0.85.
pub fn si_label(x: &f64) -> String {
    let trim = |s: String| {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    };
    match x.abs() {
        a if a >= 1e6 => format!("{}M", trim(format!("{:.2}", x / 1e6))),
        a if a >= 1e3 => format!("{}k", trim(format!("{:.1}", x / 1e3))),
        _ => trim(format!("{x:.3}")),
    }
}

/// The largest x of `lines` (at least 1) and their y range (bands and runs included), padded
/// by 5%; `None` when they have no point.
pub fn extent(lines: &[Line]) -> Option<(f64, f64, f64)> {
    let points = lines.iter().flat_map(|l| {
        let band = l.band.iter().flat_map(|&(x, lo, hi)| [(x, lo), (x, hi)]);
        l.points
            .iter()
            .copied()
            .chain(band)
            .chain(l.runs.iter().flatten().copied())
    });
    let (mut x_max, mut lo, mut hi) = (1.0f64, f64::INFINITY, f64::NEG_INFINITY);
    for (x, y) in points.filter(|p| p.1.is_finite()) {
        x_max = x_max.max(x);
        lo = lo.min(y);
        hi = hi.max(y);
    }
    let pad = ((hi - lo) * 0.05).max(1e-6);
    lo.is_finite().then_some((x_max, lo - pad, hi + pad))
}

/// The axes' descriptions and labels (y in k/M; `x_label` for x), `x_labels` ticks on x.
pub fn draw_axes(
    chart: &mut Chart,
    x_desc: &str,
    y_desc: &str,
    x_label: &dyn Fn(&f64) -> String,
    x_labels: usize,
) -> Result<()> {
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_label_formatter(x_label)
        .y_label_formatter(&si_label)
        .x_labels(x_labels)
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|e| anyhow::anyhow!("drawing a chart's axes: {e:?}"))
}

/// Draws `metric` of each run in `dirs` into the PNG `out`.
pub fn plot(dirs: &[PathBuf], metric: &str, out: &Path) -> Result<()> {
    ensure_font()?;
    let runs: Vec<Line> = dirs
        .iter()
        .map(|d| {
            let name = d.file_name().map_or_else(
                || d.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            );
            Ok(Line::plain(name, series(d, metric)?))
        })
        .collect::<Result<_>>()?;
    let Some((x_max, y_min, y_max)) = extent(&runs) else {
        bail!("no finite values of `{metric}` to plot");
    };
    let root = BitMapBackend::new(out, (1100, 560)).into_drawing_area();
    let draw = |e: DrawingAreaErrorKind<_>| anyhow::anyhow!("drawing {}: {e:?}", out.display());
    root.fill(&WHITE).map_err(draw)?;
    let caption = format!("{metric} vs environment steps");
    panel(
        &root,
        &caption,
        0.0..x_max,
        y_min..y_max,
        |chart, legend| {
            draw_axes(chart, "global_step", metric, &si_label, 10)?;
            draw_lines(chart, legend, &runs, false)
        },
    )?;
    root.present().map_err(draw)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::si_label;

    #[test]
    fn axis_labels_are_in_k_and_m() {
        let labels: Vec<String> = [0.0, 250e3, 500e3, 1e6, 1.25e6, 1500.0, -2000.0, 0.85, 12.5]
            .iter()
            .map(si_label)
            .collect();
        assert_eq!(
            labels,
            ["0", "250k", "500k", "1M", "1.25M", "1.5k", "-2k", "0.85", "12.5"]
        );
    }
}
