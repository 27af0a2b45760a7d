//! `glimpse chart`: error against time of CSV logs, per-system time bars of `--stats-json`
//! reports, and generic x/y sweeps — each written as `OUT.svg` and `OUT.png` (the PNG drawn with
//! the embedded DejaVu Sans, so no system fonts or libraries are needed).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use plotters::{
    coord::{Shift, ranged1d::AsRangedCoord, ranged1d::ValueFormatter},
    prelude::*,
    style::text_anchor::{HPos, Pos, VPos},
};

use crate::{
    image::{write_atomically, write_png_rgb8},
    timing::TimingReport,
};

/// DejaVu Sans (Bitstream Vera licence, `assets/fonts/LICENSE-DejaVu.txt`).
pub(crate) static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Line colours, distinguishable on white (Tableau 10).
const COLOURS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

fn colour(i: usize) -> RGBColor {
    COLOURS[i % COLOURS.len()]
}

/// Where a chart goes and how it looks.
#[derive(Clone, Debug, PartialEq)]
pub struct ChartOutput {
    /// Output path without extension: writes OUT.svg and OUT.png (a given .svg/.png extension
    /// is dropped).
    pub output: PathBuf,
    /// Size in pixels.
    pub size: (u32, u32),
    /// Title above the chart.
    pub title: Option<String>,
}

// ---------------------------------------------------------------------------------------------
// CSV input

/// A CSV file with a header line, read by the `csv` crate (quoted fields may hold commas,
/// quotes and line breaks; fields are trimmed, blank lines skipped).
#[derive(Clone, Debug)]
pub struct Csv {
    pub path: PathBuf,
    pub header: Vec<String>,
    /// (1-based line number of the row's start, fields).
    pub rows: Vec<(usize, Vec<String>)>,
}

impl Csv {
    /// Reads `path`; a missing header, a malformed field, or a row whose field count differs
    /// from the header's, is an error naming the file and line.
    pub fn read(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path)
            .with_context(|| format!("cannot read {} (a CSV file)", path.display()))?;
        let mut reader = csv::ReaderBuilder::new()
            .flexible(true)
            .trim(csv::Trim::All)
            .from_reader(bytes.as_slice());
        let bad = |e: csv::Error| anyhow::anyhow!("{}: {e}", path.display());
        // The line a record starts on: the csv crate's position is where reading it began,
        // which may be before the line break (or blank lines) that precede it.
        let mut counted = (0usize, 1usize);
        let mut line_at = |byte: usize| -> usize {
            let (from, line) = &mut counted;
            let byte = byte.min(bytes.len());
            *line += bytes[*from..byte].iter().filter(|&&b| b == b'\n').count();
            *from = byte;
            let skipped = bytes[byte..]
                .iter()
                .take_while(|b| matches!(b, b'\r' | b'\n'))
                .filter(|&&b| b == b'\n')
                .count();
            *line + skipped
        };
        let header: Vec<String> = reader
            .headers()
            .map_err(bad)?
            .iter()
            .map(str::to_string)
            .collect();
        if header.iter().all(String::is_empty) {
            bail!(
                "{}: empty; a CSV file needs a header line naming its columns",
                path.display()
            );
        }
        let mut rows = Vec::new();
        for record in reader.records() {
            let record = record.map_err(bad)?;
            let n = record.position().map_or(0, |p| line_at(p.byte() as usize));
            if record.len() != header.len() {
                bail!(
                    "{}:{n}: {} fields, but the header has {} ({})",
                    path.display(),
                    record.len(),
                    header.len(),
                    header.join(",")
                );
            }
            rows.push((n, record.iter().map(str::to_string).collect()));
        }
        Ok(Self {
            path: path.to_path_buf(),
            header,
            rows,
        })
    }

    /// Index of column `name`, or an error naming the file and the columns it has.
    pub fn column(&self, name: &str, hint: &str) -> Result<usize> {
        self.header.iter().position(|h| h == name).with_context(|| {
            format!(
                "{}:1: no column '{name}' (the header has: {}){hint}",
                self.path.display(),
                self.header.join(", ")
            )
        })
    }

    /// The number in column `col` of the row at `line`; empty is `None`, anything else that is
    /// not a finite number is an error naming the file and line.
    pub fn number(&self, (line, fields): &(usize, Vec<String>), col: usize) -> Result<Option<f64>> {
        let v = fields[col].as_str();
        if v.is_empty() {
            return Ok(None);
        }
        match v.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(Some(x)),
            _ => bail!(
                "{}:{line}: column '{}' is '{v}', not a finite number",
                self.path.display(),
                self.header[col]
            ),
        }
    }

    /// The file's stem (the run's name when the log has no `method` column).
    pub fn stem(&self) -> String {
        self.path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| self.path.display().to_string())
    }
}

// ---------------------------------------------------------------------------------------------
// Chart model

/// One line of a panel.
#[derive(Clone, Debug, Default)]
pub struct Series {
    pub name: String,
    /// (x, y) in drawing order.
    pub points: Vec<(f64, f64)>,
    /// Per point an optional label drawn beside it.
    pub labels: Vec<Option<String>>,
}

/// An x/y panel with one line per series.
#[derive(Clone, Debug, Default)]
pub struct Panel {
    pub title: Option<String>,
    pub x_desc: String,
    pub y_desc: String,
    pub log_x: bool,
    pub log_y: bool,
    pub series: Vec<Series>,
    /// Font size in pixels (set from the whole chart's size when drawn).
    pub font: f64,
}

/// Something drawable on any plotters backend.
pub(crate) trait Chart {
    fn draw_svg(&self, root: &DrawingArea<SVGBackend<'_>, Shift>) -> Result<()>;
    fn draw_bitmap(&self, root: &DrawingArea<BitMapBackend<'_>, Shift>) -> Result<()>;
}

/// Implements [`Chart`] for a type with a generic `fn draw<DB>(&self, &DrawingArea<DB, Shift>)`.
macro_rules! chart_via_draw {
    ($t:ty) => {
        impl Chart for $t {
            fn draw_svg(&self, root: &DrawingArea<SVGBackend<'_>, Shift>) -> Result<()> {
                self.draw(root)
            }
            fn draw_bitmap(&self, root: &DrawingArea<BitMapBackend<'_>, Shift>) -> Result<()> {
                self.draw(root)
            }
        }
    };
}

fn plot_err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow::anyhow!("cannot draw the chart: {e:?}")
}

/// `OUT` without a `.svg`/`.png` extension.
fn output_stem(out: &Path) -> PathBuf {
    match out.extension().and_then(|e| e.to_str()) {
        Some("svg" | "png") => out.with_extension(""),
        _ => out.to_path_buf(),
    }
}

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        if plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_err() {
            tracing::warn!("the embedded chart font could not be loaded");
        }
    });
}

/// Draws `chart` at `(w, h)` pixels: the SVG text and the RGB bytes of the bitmap.
pub(crate) fn render_chart((w, h): (u32, u32), chart: &dyn Chart) -> Result<(String, Vec<u8>)> {
    register_font();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        chart.draw_svg(&root)?;
        root.present().map_err(plot_err)?;
    }
    let mut pixels = vec![0u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        chart.draw_bitmap(&root)?;
        root.present().map_err(plot_err)?;
    }
    Ok((svg, pixels))
}

/// Draws `chart` to `OUT.svg` and `OUT.png` (each atomically); returns both paths.
pub(crate) fn write_chart(out: &ChartOutput, chart: &dyn Chart) -> Result<(PathBuf, PathBuf)> {
    let (w, h) = out.size;
    let stem = output_stem(&out.output);
    let name = stem
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let svg_path = stem.with_file_name(format!("{name}.svg"));
    let png_path = stem.with_file_name(format!("{name}.png"));
    let (svg, pixels) = render_chart((w, h), chart)?;
    write_atomically(&svg_path, |tmp| {
        std::fs::write(tmp, &svg).with_context(|| format!("cannot write {}", svg_path.display()))
    })?;
    write_png_rgb8(&png_path, w as usize, h as usize, &pixels)?;
    Ok((svg_path, png_path))
}

/// Axis range of `values` with some room; `log` keeps it positive.
fn axis_range(values: impl Iterator<Item = f64>, log: bool, from_zero: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite() && (!log || *v > 0.0)) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return if log { (0.1, 10.0) } else { (0.0, 1.0) };
    }
    if log {
        if hi <= lo * 1.01 {
            return (lo / 2.0, hi * 2.0);
        }
        let pad = (hi / lo).powf(0.05).max(1.05);
        (lo / pad, hi * pad)
    } else {
        if from_zero && lo >= 0.0 {
            lo = 0.0;
        }
        if hi - lo <= 1e-12 * hi.abs().max(1.0) {
            return (lo - 0.5 * lo.abs().max(1e-3), hi + 0.5 * hi.abs().max(1e-3));
        }
        let pad = 0.05 * (hi - lo);
        (
            if from_zero && lo == 0.0 {
                0.0
            } else {
                lo - pad
            },
            hi + pad,
        )
    }
}

/// Tick labels: short, without float noise (0.001, 2.5, 1e-5).
fn tick(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 {
        "0".into()
    } else if !(1e-3..1e5).contains(&a) {
        format!("{v:.0e}")
    } else {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    }
}

impl Panel {
    /// Draws the panel into `area`.
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<()> {
        let xs = || {
            self.series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.0))
        };
        let ys = || {
            self.series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.1))
        };
        let (x0, x1) = axis_range(xs(), self.log_x, false);
        let (y0, y1) = axis_range(ys(), self.log_y, true);
        let log = |lo, hi| LogAxis { lo, hi };
        match (self.log_x, self.log_y) {
            (false, false) => self.draw_in(area, x0..x1, y0..y1),
            (true, false) => self.draw_in(area, log(x0, x1), y0..y1),
            (false, true) => self.draw_in(area, x0..x1, log(y0, y1)),
            (true, true) => self.draw_in(area, log(x0, x1), log(y0, y1)),
        }
    }

    fn draw_in<DB: DrawingBackend, X, Y>(
        &self,
        area: &DrawingArea<DB, Shift>,
        x: X,
        y: Y,
    ) -> Result<()>
    where
        X: AsRangedCoord<Value = f64>,
        Y: AsRangedCoord<Value = f64>,
        X::CoordDescType: ValueFormatter<f64>,
        Y::CoordDescType: ValueFormatter<f64>,
    {
        let font = self.font;
        let mut builder = ChartBuilder::on(area);
        builder
            .margin(font as u32)
            .x_label_area_size((font * 3.2) as u32)
            .y_label_area_size((font * 5.0) as u32);
        if let Some(t) = &self.title {
            builder.caption(t, ("sans-serif", font * 1.25));
        }
        let mut chart = builder.build_cartesian_2d(x, y).map_err(plot_err)?;
        let fmt = |v: &f64| tick(*v);
        chart
            .configure_mesh()
            .x_desc(&self.x_desc)
            .y_desc(&self.y_desc)
            .x_label_formatter(&fmt)
            .y_label_formatter(&fmt)
            .label_style(("sans-serif", font * 0.85))
            .axis_desc_style(("sans-serif", font))
            .x_max_light_lines(4)
            .y_max_light_lines(4)
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(205, 205, 205))
            .draw()
            .map_err(plot_err)?;
        let keep = |p: &(f64, f64)| (!self.log_x || p.0 > 0.0) && (!self.log_y || p.1 > 0.0);
        for (i, s) in self.series.iter().enumerate() {
            let c = colour(i);
            let style = ShapeStyle::from(&c).stroke_width(2);
            let pts: Vec<(f64, f64)> = s.points.iter().copied().filter(keep).collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), style))
                .map_err(plot_err)?
                .label(&s.name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
            let r = if pts.len() > 30 { 2 } else { 4 };
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, r, c.filled())))
                .map_err(plot_err)?;
            let labelled = s.points.iter().zip(&s.labels).filter(|(p, _)| keep(p));
            chart
                .draw_series(labelled.filter_map(|(&p, l)| {
                    l.as_ref().map(|l| {
                        Text::new(
                            l.clone(),
                            p,
                            ("sans-serif", font * 0.75).into_font().color(&c),
                        )
                    })
                }))
                .map_err(plot_err)?;
        }
        chart
            .configure_series_labels()
            .label_font(("sans-serif", font * 0.85))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(plot_err)?;
        Ok(())
    }
}

/// A logarithmic axis over `[lo, hi]` (positive) with ticks at 1, 2, 5 × 10^k (or only
/// 10^k when those are too many) and light lines at every integer × 10^k.
#[derive(Clone, Copy, Debug)]
struct LogAxis {
    lo: f64,
    hi: f64,
}

impl LogAxis {
    /// Every `m × 10^k` in range for the mantissas `ms`.
    fn ticks(&self, ms: &[f64]) -> Vec<f64> {
        let (k0, k1) = (
            self.lo.log10().floor() as i32,
            self.hi.log10().ceil() as i32,
        );
        let mut out = Vec::new();
        for k in k0..=k1 {
            for m in ms {
                let v = m * 10f64.powi(k);
                if v >= self.lo && v <= self.hi {
                    out.push(v);
                }
            }
        }
        out
    }
}

impl Ranged for LogAxis {
    type FormatOption = plotters::coord::ranged1d::NoDefaultFormatting;
    type ValueType = f64;
    fn map(&self, value: &f64, (a, b): (i32, i32)) -> i32 {
        let t = (value.max(f64::MIN_POSITIVE).ln() - self.lo.ln()) / (self.hi.ln() - self.lo.ln());
        a + (t * f64::from(b - a)).round() as i32
    }
    fn key_points<Hint: plotters::coord::ranged1d::KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        let max = hint.max_num_points();
        let light = hint.weight().allow_light_points();
        let all = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0];
        let candidates: [&[f64]; 4] = if light {
            [&all, &[1.0, 2.0, 5.0], &[1.0], &[1.0]]
        } else {
            [&[1.0, 2.0, 5.0], &[1.0], &[1.0], &[1.0]]
        };
        for ms in candidates {
            let t = self.ticks(ms);
            if t.len() <= max.max(2) && t.len() >= 2 {
                return t;
            }
        }
        // A range within one decade with too few round values: its ends.
        let t = self.ticks(&[1.0]);
        if t.len() >= 2 {
            t
        } else {
            vec![self.lo, self.hi]
        }
    }
    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }
}

impl ValueFormatter<f64> for LogAxis {
    fn format_ext(&self, value: &f64) -> String {
        tick(*value)
    }
}

/// Panels stacked top to bottom.
pub(crate) struct Panels(pub Vec<Panel>);

impl Panels {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let (w, h) = root.dim_in_pixel();
        let font = (f64::from(w.min(h)) / 45.0).clamp(12.0, 24.0);
        let areas = root.split_evenly((self.0.len().max(1), 1));
        for (panel, area) in self.0.iter().zip(&areas) {
            let mut panel = panel.clone();
            panel.font = font;
            panel.draw(area)?;
        }
        Ok(())
    }
}
chart_via_draw!(Panels);

// ---------------------------------------------------------------------------------------------
// chart error

/// HDR-FLIP and relMSE against log time, one line per (name, run log).
pub(crate) fn error_chart(runs: &[(String, Csv)], title: Option<String>) -> Result<Panels> {
    let hint = "; render with --reference REF.exr to log relmse,flip";
    let mut flip = Vec::new();
    let mut rel = Vec::new();
    for (name, csv) in runs {
        let path = &csv.path;
        let name = name.clone();
        let (ts, fs, rs) = (
            csv.column("seconds", hint)?,
            csv.column("flip", hint)?,
            csv.column("relmse", hint)?,
        );
        let mut f = Series {
            name: name.clone(),
            ..Default::default()
        };
        let mut r = Series {
            name,
            ..Default::default()
        };
        for row in &csv.rows {
            let Some(t) = csv.number(row, ts)? else {
                continue;
            };
            // Step 0 of a pt log can be at 0 s, which a log axis cannot show.
            if t <= 0.0 {
                continue;
            }
            if let Some(v) = csv.number(row, fs)? {
                f.points.push((t, v));
                f.labels.push(None);
            }
            if let Some(v) = csv.number(row, rs)? {
                r.points.push((t, v));
                r.labels.push(None);
            }
        }
        if f.points.is_empty() && r.points.is_empty() {
            bail!(
                "{}: no row has a time and relmse or flip values{hint}",
                path.display()
            );
        }
        flip.push(f);
        rel.push(r);
    }
    let panel = |title: Option<String>, y_desc: &str, log_y, series| Panel {
        title,
        x_desc: "time [s] (log scale)".into(),
        y_desc: y_desc.into(),
        log_x: true,
        log_y,
        series,
        font: 0.0,
    };
    Ok(Panels(vec![
        panel(
            Some(title.unwrap_or_else(|| "Error against the reference over time".into())),
            "HDR-FLIP (mean)",
            false,
            flip,
        ),
        panel(None, "relMSE (log scale)", true, rel),
    ]))
}

// ---------------------------------------------------------------------------------------------
// chart sweep

/// What `chart sweep` draws: one panel per y column, sharing x, series and labels.
pub(crate) struct SweepSpec<'a> {
    pub x: &'a str,
    pub ys: &'a [String],
    pub series: Option<&'a str>,
    pub label: Option<&'a str>,
    pub log_x: bool,
    pub log_y: bool,
    pub x_title: Option<&'a str>,
    /// Per y column its axis title (the column name where missing).
    pub y_titles: &'a [String],
    /// Above the first panel.
    pub title: Option<String>,
}

/// The panels of a sweep, stacked.
pub(crate) fn sweep_panels(files: &[Csv], spec: &SweepSpec) -> Result<Panels> {
    let mut panels = Vec::new();
    for (i, y) in spec.ys.iter().enumerate() {
        let mut panel = sweep_panel(files, spec.x, y, spec.series, spec.label)?;
        panel.log_x = spec.log_x;
        panel.log_y = spec.log_y;
        panel.x_desc = spec.x_title.unwrap_or(spec.x).to_string();
        panel.y_desc = spec.y_titles.get(i).unwrap_or(y).clone();
        panel.title = if i == 0 { spec.title.clone() } else { None };
        panels.push(panel);
    }
    Ok(Panels(panels))
}

/// A generic x/y panel from CSV files: one series per `series` value (or per file), its points
/// in file order (the order of the sweep).
fn sweep_panel(
    files: &[Csv],
    x: &str,
    y: &str,
    series: Option<&str>,
    label: Option<&str>,
) -> Result<Panel> {
    let mut out: Vec<Series> = Vec::new();
    for csv in files {
        let (xc, yc) = (
            csv.column(x, "; choose with --x")?,
            csv.column(y, "; choose with --y")?,
        );
        let sc = series
            .map(|s| csv.column(s, "; choose with --series"))
            .transpose()?;
        let lc = label
            .map(|l| csv.column(l, "; choose with --label"))
            .transpose()?;
        for row in &csv.rows {
            let (Some(xv), Some(yv)) = (csv.number(row, xc)?, csv.number(row, yc)?) else {
                continue;
            };
            let name = match sc {
                Some(c) => format!("{} = {}", csv.header[c], row.1[c]),
                None => csv.stem(),
            };
            let i = match out.iter().position(|s| s.name == name) {
                Some(i) => i,
                None => {
                    out.push(Series {
                        name,
                        ..Default::default()
                    });
                    out.len() - 1
                }
            };
            out[i].points.push((xv, yv));
            // The value alone (the legend or axis title names the column): short labels
            // stay readable where points crowd.
            out[i].labels.push(
                lc.filter(|&c| !row.1[c].is_empty())
                    .map(|c| row.1[c].clone()),
            );
        }
    }
    if out.is_empty() {
        bail!(
            "{}: no row has numbers in both '{x}' and '{y}'",
            files
                .iter()
                .map(|f| f.path.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    Ok(Panel {
        series: out,
        ..Default::default()
    })
}

// ---------------------------------------------------------------------------------------------
// chart timing

/// Horizontal per-system time bars of several runs.
pub(crate) struct TimingBars {
    title: String,
    /// Run names, in legend order.
    runs: Vec<String>,
    /// (category, seconds per run; `None` where the run has no such system).
    rows: Vec<(String, Vec<Option<f64>>)>,
}

/// Reads a `--stats-json` report; a malformed one is an error naming the file and line.
pub fn read_timing_report(path: &Path) -> Result<TimingReport> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).map_err(|e| {
        anyhow::anyhow!(
            "{}:{}: not a --stats-json report ({e}); write one with `glimpse render --stats-json FILE`",
            path.display(),
            e.line()
        )
    })
}

pub(crate) fn timing_chart(
    files: &[PathBuf],
    min_fraction: f64,
    out: &ChartOutput,
) -> Result<TimingBars> {
    let reports = files
        .iter()
        .map(|p| read_timing_report(p))
        .collect::<Result<Vec<_>>>()?;
    timing_bars(&reports, min_fraction, out.title.clone())
}

/// Per-system time bars of `reports` (one bar per report and system).
pub(crate) fn timing_bars(
    reports: &[TimingReport],
    min_fraction: f64,
    title: Option<String>,
) -> Result<TimingBars> {
    let one_scene = reports.windows(2).all(|w| w[0].scene == w[1].scene);
    let runs: Vec<String> = reports
        .iter()
        .map(|r| {
            if one_scene {
                r.method.clone()
            } else {
                format!("{} {}", r.scene, r.method)
            }
        })
        .collect();
    // Categories in pipeline order (each report's rows are sorted so), first seen first.
    let mut cats: Vec<String> = Vec::new();
    for r in reports {
        for s in &r.systems {
            let fraction = s.seconds / r.wall_seconds.max(1e-12);
            let name = format!("{} · {}", s.stage, s.system);
            if fraction >= min_fraction && !cats.contains(&name) {
                cats.push(name);
            }
        }
    }
    // Pipeline order: by stage, then as first seen (longest first within a report).
    let rank = |c: &String| {
        crate::model::stages::PipelineSystems::ALL
            .iter()
            .position(|s| c.starts_with(&format!("{s:?} · ")))
            .unwrap_or(usize::MAX)
    };
    cats.sort_by_key(|c| rank(c));
    let mut rows: Vec<(String, Vec<Option<f64>>)> = cats
        .into_iter()
        .map(|c| {
            let t = reports
                .iter()
                .map(|r| {
                    let mut found = r
                        .systems
                        .iter()
                        .filter(|s| format!("{} · {}", s.stage, s.system) == c)
                        .peekable();
                    found
                        .peek()
                        .is_some()
                        .then(|| found.map(|s| s.seconds).sum())
                })
                .collect();
            (c, t)
        })
        .collect();
    rows.push((
        "total (wall clock)".into(),
        reports.iter().map(|r| Some(r.wall_seconds)).collect(),
    ));
    let size = reports
        .first()
        .map_or(String::new(), |r| format!(", {}×{}", r.width, r.height));
    let title = title.unwrap_or_else(|| {
        if one_scene {
            format!(
                "Time per system: {}{size}",
                reports.first().map_or("", |r| r.scene.as_str())
            )
        } else {
            "Time per system".into()
        }
    });
    Ok(TimingBars { title, runs, rows })
}

impl TimingBars {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let (w, h) = root.dim_in_pixel();
        let font = (f64::from(w.min(h)) / 40.0).clamp(11.0, 20.0);
        let n = self.rows.len();
        let k = self.runs.len().max(1);
        let max = self
            .rows
            .iter()
            .flat_map(|r| r.1.iter().flatten().copied())
            .fold(0.0f64, f64::max)
            .max(1e-9);
        let names: Vec<String> = self.rows.iter().map(|r| r.0.clone()).collect();
        let longest = names.iter().map(|n| n.chars().count()).max().unwrap_or(8);
        let label_area = ((longest as f64 * font * 0.55) as u32 + 10).min(w / 2);
        // Category i occupies y in [n − 1 − i, n − i] (the first at the top).
        let centres: Vec<f64> = (0..n).map(|i| n as f64 - 0.5 - i as f64).collect();
        let mut chart = ChartBuilder::on(root)
            .margin(font as u32)
            .caption(&self.title, ("sans-serif", font * 1.3))
            .x_label_area_size((font * 3.2) as u32)
            .y_label_area_size(label_area)
            .build_cartesian_2d(
                0.0..max * 1.3,
                Categories {
                    names,
                    centres,
                    inner: (0.0..n as f64).into(),
                },
            )
            .map_err(plot_err)?;
        let fmt = |v: &f64| tick(*v);
        chart
            .configure_mesh()
            .disable_y_mesh()
            .x_desc("wall time [s]")
            .x_label_formatter(&fmt)
            .label_style(("sans-serif", font * 0.85))
            .axis_desc_style(("sans-serif", font))
            .x_max_light_lines(4)
            .y_max_light_lines(4)
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(205, 205, 205))
            .draw()
            .map_err(plot_err)?;
        let band = 0.8 / k as f64;
        for (r, run) in self.runs.iter().enumerate() {
            let c = colour(r);
            let bars = self.rows.iter().enumerate().filter_map(|(i, row)| {
                let top = n as f64 - i as f64 - 0.1 - band * r as f64;
                row.1[r].map(|t| Rectangle::new([(0.0, top - band), (t, top)], c.filled()))
            });
            chart
                .draw_series(bars)
                .map_err(plot_err)?
                .label(run)
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 16, y + 5)], c.filled()));
            let values = self.rows.iter().enumerate().filter_map(|(i, row)| {
                let t = row.1[r]?;
                let mid = n as f64 - i as f64 - 0.1 - band * (r as f64 + 0.5);
                let text = if t >= 0.1 {
                    format!(" {t:.2} s")
                } else {
                    format!(" {:.1} ms", t * 1e3)
                };
                Some(Text::new(
                    text,
                    (t, mid),
                    ("sans-serif", font * 0.7)
                        .into_font()
                        .color(&BLACK)
                        .pos(Pos::new(HPos::Left, VPos::Center)),
                ))
            });
            chart.draw_series(values).map_err(plot_err)?;
        }
        chart
            .configure_series_labels()
            .label_font(("sans-serif", font * 0.85))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(plot_err)?;
        Ok(())
    }
}
chart_via_draw!(TimingBars);

/// A y axis of named categories: category i is the band [n − 1 − i, n − i], labelled at its
/// centre with its name.
struct Categories {
    names: Vec<String>,
    centres: Vec<f64>,
    inner: plotters::coord::types::RangedCoordf64,
}

impl Ranged for Categories {
    type FormatOption = plotters::coord::ranged1d::NoDefaultFormatting;
    type ValueType = f64;
    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        self.inner.map(value, limit)
    }
    fn key_points<Hint: plotters::coord::ranged1d::KeyPointHint>(&self, _: Hint) -> Vec<f64> {
        self.centres.clone()
    }
    fn range(&self) -> std::ops::Range<f64> {
        self.inner.range()
    }
}

impl ValueFormatter<f64> for Categories {
    fn format_ext(&self, value: &f64) -> String {
        let i = (self.names.len() as f64 - value).floor();
        if i < 0.0 {
            return String::new();
        }
        self.names.get(i as usize).cloned().unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axis_ranges_and_ticks() {
        let (lo, hi) = axis_range([0.01, 10.0].into_iter(), true, false);
        assert!(lo < 0.01 && lo > 0.0 && hi > 10.0);
        // Non-positive values are ignored on a log axis.
        assert_eq!(
            axis_range([0.0, -1.0].into_iter(), true, false),
            (0.1, 10.0)
        );
        let (lo, hi) = axis_range([2.0, 4.0].into_iter(), false, true);
        assert_eq!(lo, 0.0);
        assert!(hi > 4.0);
        let (lo, hi) = axis_range([3.0, 3.0].into_iter(), false, false);
        assert!(lo < 3.0 && hi > 3.0);
        assert_eq!(tick(0.25), "0.25");
        assert_eq!(tick(100.0), "100");
        assert_eq!(tick(1e-5), "1e-5");
    }

    #[test]
    fn csv_errors_name_file_and_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.csv");
        std::fs::write(&p, "x,y\n1,2\n3\n").unwrap();
        let e = Csv::read(&p).err().unwrap().to_string();
        assert!(e.contains("a.csv:3") && e.contains("1 fields"), "{e}");
        std::fs::write(&p, "x,y\n1,2\nz,4\n").unwrap();
        let csv = Csv::read(&p).unwrap();
        assert_eq!(csv.number(&csv.rows[0], 1).unwrap(), Some(2.0));
        let e = csv.number(&csv.rows[1], 0).unwrap_err().to_string();
        assert!(e.contains("a.csv:3") && e.contains("'z'"), "{e}");
        let e = csv.column("w", "").unwrap_err().to_string();
        assert!(e.contains("no column 'w'") && e.contains("x, y"), "{e}");
        std::fs::write(&p, "\n").unwrap();
        assert!(Csv::read(&p).err().unwrap().to_string().contains("empty"));
        std::fs::write(&p, "").unwrap();
        assert!(Csv::read(&p).err().unwrap().to_string().contains("empty"));
    }

    /// Quoted fields keep their commas, quotes and line breaks; CRLF, blank lines and spaces
    /// around fields do not matter; the line of a row is where it starts.
    #[test]
    fn csv_fields_may_be_quoted() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("q.csv");
        std::fs::write(
            &p,
            "step, component ,x\r\n1,\"3 caustic, object 2 \"\"glass\"\"\",5\r\n\r\n2,\"two\nlines\",6\r\n3,plain,7\n",
        )
        .unwrap();
        let csv = Csv::read(&p).unwrap();
        assert_eq!(csv.header, ["step", "component", "x"]);
        let fields: Vec<&str> = csv.rows.iter().map(|r| r.1[1].as_str()).collect();
        assert_eq!(
            fields,
            ["3 caustic, object 2 \"glass\"", "two\nlines", "plain"]
        );
        let lines: Vec<usize> = csv.rows.iter().map(|r| r.0).collect();
        assert_eq!(lines, [2, 4, 6]);
        assert_eq!(csv.number(&csv.rows[2], 2).unwrap(), Some(7.0));
        // A quoted comma separates nothing.
        std::fs::write(&p, "a,b\n\"1,2\"\n3,4\n").unwrap();
        let e = Csv::read(&p).err().unwrap().to_string();
        assert!(e.contains("q.csv:2") && e.contains("1 fields"), "{e}");
    }
}
