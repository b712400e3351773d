//! The figures of a sweep folder: heatmaps over two point columns (delay × loss by
//! default) from `grid.csv`, a scatter of success over the sampled keys for a
//! Monte-Carlo sweep ([`super::scatter`]), and the frontier (largest delay that holds the
//! funnel, against loss) from `frontier.csv`.
//!
//! Columns are read by header name; extra columns are ignored. `grid.csv` needs
//! `funnel_success_rate`, `median_mse_s1..3` and `median_event_ratio`, and its point
//! columns: `delay_s`, `loss`, the optional `bitrate_bps` and `range_m` (may be empty),
//! and the `--vary` / `--sample` key columns that the folder's `sweep.toml` names (without
//! a `sweep.toml`, the point columns are the first four alone).
//!
//! # Heatmap axes
//!
//! `--x KEY` and `--y KEY` pick any two point columns. By default a sweep without keys
//! draws delay (x) × loss (y), as it always has; a sweep with `--vary` keys draws the
//! first two point columns that take more than one value (in column order: link columns,
//! then keys), and a one-dimensional sweep gets a single row. Every other point column
//! splits the heatmaps into one per combination of its values (`_GROUP` in the file
//! name, e.g. `_5000bps`, `_5000bps_1000m`, `_controller.kappa_1=50`). `frontier.csv`
//! needs `loss` and `max_delay_s`, with an optional `bitrate_bps` (one curve per bitrate).

use super::panel::{padded, tick, Mark, Panel, Series};
use super::scatter;
use super::style::{Style, CYCLE, GREY, INK};
use super::table::Table;
use super::{figures_dir, render, Figure, Format};
use crate::experiments::sweep::{read_record, SweepRecord};
use anyhow::{bail, Result};
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::collections::BTreeMap;
use std::ops::Range;
use std::path::{Path, PathBuf};

/// The axes asked for with `murmur plot --x KEY --y KEY` (`None`: the default).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Axes {
    /// The x column.
    pub x: Option<String>,
    /// The y column.
    pub y: Option<String>,
}

/// Whether `dir` holds a sweep's `grid.csv` or `frontier.csv`.
pub(super) fn has_sweep(dir: &Path) -> bool {
    dir.join("grid.csv").is_file() || dir.join("frontier.csv").is_file()
}

/// Draw the sweep figures of `dir` (its `grid.csv` and/or `frontier.csv`) into
/// `dir/figures/` at the default width, and return the files written.
pub fn plot_sweep(dir: &Path, format: Format) -> Result<Vec<PathBuf>> {
    plot_sweep_styled(dir, format, &Style::default(), &Axes::default())
}

/// [`plot_sweep`] at the size of `st`, on `axes`.
pub(super) fn plot_sweep_styled(
    dir: &Path,
    format: Format,
    st: &Style,
    axes: &Axes,
) -> Result<Vec<PathBuf>> {
    if !has_sweep(dir) {
        bail!("{} has neither grid.csv nor frontier.csv", dir.display());
    }
    let record: Option<SweepRecord> = if dir.join("sweep.toml").is_file() {
        Some(read_record(dir)?)
    } else {
        None
    };
    let keys = record.as_ref().map(|r| r.sweep.keys()).unwrap_or_default();
    let sampled: Vec<String> = record
        .as_ref()
        .and_then(|r| r.sweep.sample.as_ref())
        .map(|s| s.keys.iter().map(|k| k.key.clone()).collect())
        .unwrap_or_default();
    let out = figures_dir(dir)?;
    let mut files = Vec::new();
    let grid = dir.join("grid.csv");
    if grid.is_file() {
        let table = Table::read(&grid)?;
        if sampled.is_empty() {
            for h in heatmaps(&table, &keys, axes)? {
                files.extend(render(&h, &out, format, st)?);
            }
        } else {
            let (figures, influence) = scatter::scatters(&table, &keys, &sampled, axes)?;
            files.push(scatter::write_influence(&out, &influence)?);
            for f in &figures {
                files.extend(render(f, &out, format, st)?);
            }
        }
    } else if axes.x.is_some() || axes.y.is_some() {
        bail!(
            "--x and --y pick the axes of grid.csv, and {} has none",
            dir.display()
        );
    }
    let frontier = dir.join("frontier.csv");
    if frontier.is_file() {
        files.extend(render(
            &frontier_figure(&Table::read(&frontier)?, st)?,
            &out,
            format,
            st,
        )?);
    }
    Ok(files)
}

/// The link columns of `grid.csv`, in order.
const LINK_COLUMNS: [&str; 4] = ["delay_s", "loss", "bitrate_bps", "range_m"];

/// The point columns of `grid`: the link columns it has, then the keys it has.
pub(super) fn point_columns(grid: &Table, keys: &[String]) -> Vec<String> {
    LINK_COLUMNS
        .iter()
        .map(|c| c.to_string())
        .chain(keys.iter().cloned())
        .filter(|c| grid.has(c))
        .collect()
}

/// An axis description for a point column.
pub(super) fn axis_desc(column: &str) -> String {
    match column {
        "delay_s" => "one-way delay [s]".into(),
        "loss" => "loss probability".into(),
        "bitrate_bps" => "bit rate [bit/s]".into(),
        "range_m" => "range [m]".into(),
        key => key.into(),
    }
}

/// Check that `--x`/`--y` name point columns, and different ones.
pub(super) fn check_axes(axes: &Axes, columns: &[String], path: &Path) -> Result<()> {
    for (flag, c) in [("--x", &axes.x), ("--y", &axes.y)] {
        if let Some(c) = c {
            if !columns.contains(c) {
                bail!(
                    "{flag} {c}: {} has no such point column; choose one of {}",
                    path.display(),
                    columns.join(", ")
                );
            }
        }
    }
    if axes.x.is_some() && axes.x == axes.y {
        bail!(
            "--x and --y name the same column {:?}",
            axes.x.as_deref().unwrap_or("")
        );
    }
    Ok(())
}

/// The text of column `c` (normalised numbers), or empty cells when absent.
pub(super) fn texts(grid: &Table, c: &str) -> Vec<String> {
    grid.strs(c)
        .unwrap_or_else(|| vec![String::new(); grid.len()])
        .iter()
        .map(|t| key_text(t))
        .collect()
}

/// Whether column `c` takes more than one value.
pub(super) fn varies(grid: &Table, c: &str) -> bool {
    let t = texts(grid, c);
    t.iter().any(|v| *v != t[0])
}

/// Rows of `grid` grouped by the values of `columns`, with each group's file-name suffix
/// and title note (see the module docs); suffixes only when there are several groups.
pub(super) fn groups(grid: &Table, columns: &[String]) -> Vec<(String, String, Vec<usize>)> {
    let cols: Vec<(String, Vec<String>, bool)> = columns
        .iter()
        .map(|c| (c.clone(), texts(grid, c), varies(grid, c)))
        .collect();
    let mut by: BTreeMap<Vec<String>, Vec<usize>> = BTreeMap::new();
    for k in 0..grid.len() {
        by.entry(cols.iter().map(|(_, t, _)| t[k].clone()).collect())
            .or_default()
            .push(k);
    }
    let several = by.len() > 1;
    by.into_iter()
        .map(|(values, rows)| {
            let mut suffix = String::new();
            let mut note = Vec::new();
            for ((c, _, varying), v) in cols.iter().zip(&values) {
                if v.is_empty() {
                    continue;
                }
                match c.as_str() {
                    "bitrate_bps" => {
                        suffix += &format!("_{v}bps");
                        note.push(format!("{v} bit/s"));
                    }
                    "range_m" => {
                        suffix += &format!("_{v}m");
                        note.push(format!("range {v} m"));
                    }
                    _ if !varying => {}
                    "delay_s" => {
                        suffix += &format!("_{v}s");
                        note.push(format!("delay {v} s"));
                    }
                    "loss" => {
                        suffix += &format!("_loss{v}");
                        note.push(format!("loss {v}"));
                    }
                    key => {
                        suffix += &format!("_{}", file_safe(&format!("{key}={v}")));
                        note.push(format!("{key} = {v}"));
                    }
                }
            }
            (
                if several { suffix } else { String::new() },
                note.join(", "),
                rows,
            )
        })
        .collect()
}

/// `text` with every character that is awkward in a file name replaced by `_`.
fn file_safe(text: &str) -> String {
    let s: String = text
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._=-".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    s.trim_end_matches('_').to_string()
}

/// A number from a CSV key column, printed without trailing zeros ("5000", "0.5").
fn key_text(raw: &str) -> String {
    raw.parse::<f64>()
        .map_or_else(|_| raw.to_string(), |v| v.to_string())
}

/// One level of a heatmap axis: a cell value's text, and its number if it is one.
#[derive(Debug, Clone, PartialEq)]
struct Level {
    text: String,
    value: Option<f64>,
}

impl Level {
    fn label(&self) -> String {
        self.value.map_or_else(|| self.text.clone(), |v| tick(&v))
    }
}

/// The distinct non-empty values of `texts`: sorted as numbers when they all are, else
/// in order of appearance.
fn levels(texts: &[&String]) -> Vec<Level> {
    let mut l: Vec<Level> = Vec::new();
    for t in texts {
        if !t.is_empty() && !l.iter().any(|x| x.text == **t) {
            l.push(Level {
                text: (*t).clone(),
                value: t.parse::<f64>().ok().filter(|v| v.is_finite()),
            });
        }
    }
    if l.iter().all(|x| x.value.is_some()) {
        l.sort_by(|a, b| a.value.unwrap_or(0.0).total_cmp(&b.value.unwrap_or(0.0)));
    }
    l
}

/// How cell values map to colours.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Scale {
    /// Linear between two fixed values.
    Linear(f64, f64),
    /// Logarithmic between two positive values.
    Log(f64, f64),
}

impl Scale {
    /// The position of `v` on the scale, clamped to 0..1; `None` for a value it cannot show.
    fn unit(self, v: f64) -> Option<f64> {
        let u = match self {
            Scale::Linear(lo, hi) => (v - lo) / (hi - lo),
            Scale::Log(lo, hi) if v > 0.0 => (v / lo).ln() / (hi / lo).ln(),
            Scale::Log(..) => return None,
        };
        u.is_finite().then(|| u.clamp(0.0, 1.0))
    }

    fn range(self) -> Range<f64> {
        match self {
            Scale::Linear(lo, hi) | Scale::Log(lo, hi) => lo..hi,
        }
    }
}

/// Viridis (matplotlib's perceptually uniform, colour-blind-safe map) at `u` in 0..1,
/// interpolated between nine of its colours.
fn viridis(u: f64) -> RGBColor {
    const V: [(u8, u8, u8); 9] = [
        (68, 1, 84),
        (72, 40, 120),
        (62, 73, 137),
        (49, 104, 142),
        (38, 130, 142),
        (31, 158, 137),
        (53, 183, 121),
        (110, 206, 88),
        (253, 231, 37),
    ];
    let x = u.clamp(0.0, 1.0) * (V.len() - 1) as f64;
    let i = (x.floor() as usize).min(V.len() - 2);
    let f = x - i as f64;
    let mix = |a: u8, b: u8| (f64::from(a) + f * (f64::from(b) - f64::from(a))).round() as u8;
    let (a, b) = (V[i], V[i + 1]);
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// One heatmap: a metric over two point columns (delay × loss by default) for one
/// combination of the other point columns.
#[derive(Debug, Clone)]
struct Heatmap {
    stem: String,
    title: String,
    /// What the colour shows, with unit.
    bar_desc: String,
    /// The x axis: its description and levels.
    x_desc: String,
    xs: Vec<Level>,
    /// The y axis (one empty level for a one-dimensional sweep).
    y_desc: String,
    ys: Vec<Level>,
    /// `cells[i][j]` at `xs[i]`, `ys[j]`; NaN where the grid has no value.
    cells: Vec<Vec<f64>>,
    scale: Scale,
    /// Cell annotation.
    fmt: fn(f64) -> String,
}

/// Which metric a heatmap shows.
struct Metric {
    stem: &'static str,
    title: &'static str,
    bar_desc: &'static str,
    fmt: fn(f64) -> String,
    log: bool,
}

const METRICS: [Metric; 3] = [
    Metric {
        stem: "heatmap_success",
        title: "funnel success rate",
        bar_desc: "funnel success rate",
        fmt: |v| format!("{v:.2}"),
        log: false,
    },
    Metric {
        stem: "heatmap_mse",
        title: "steady-state MSE, mean of s₁..s₃ medians",
        bar_desc: "MSE [m²]",
        fmt: |v| format!("{v:.1e}"),
        log: true,
    },
    Metric {
        stem: "heatmap_events",
        title: "median event ratio",
        bar_desc: "events / samples",
        fmt: |v| format!("{v:.2}"),
        log: false,
    },
];

/// The per-row value of each metric in [`METRICS`] order.
fn metric_values(grid: &Table) -> Result<[Vec<f64>; 3]> {
    grid.require(&[
        "funnel_success_rate",
        "median_mse_s1",
        "median_mse_s2",
        "median_mse_s3",
        "median_event_ratio",
    ])?;
    let m: Vec<Vec<f64>> = ["median_mse_s1", "median_mse_s2", "median_mse_s3"]
        .iter()
        .map(|c| grid.f64s(c))
        .collect::<Result<_>>()?;
    let mse = (0..grid.len())
        .map(|k| {
            let ok: Vec<f64> = m.iter().map(|c| c[k]).filter(|v| v.is_finite()).collect();
            if ok.is_empty() {
                f64::NAN
            } else {
                ok.iter().sum::<f64>() / ok.len() as f64
            }
        })
        .collect();
    Ok([
        grid.f64s("funnel_success_rate")?,
        mse,
        grid.f64s("median_event_ratio")?,
    ])
}

/// The heatmap axes of `grid`: the ones asked for, else the defaults (module docs).
fn heatmap_axes(grid: &Table, keys: &[String], axes: &Axes) -> Result<(String, Option<String>)> {
    let columns = point_columns(grid, keys);
    check_axes(axes, &columns, grid.path())?;
    if keys.is_empty() && axes.x.is_none() && axes.y.is_none() {
        grid.require(&["delay_s", "loss"])?;
        return Ok(("delay_s".into(), Some("loss".into())));
    }
    let mut candidates: Vec<&String> = columns.iter().filter(|c| varies(grid, c)).collect();
    // Without two varying columns, fall back on constant ones that have values.
    candidates.extend(
        columns
            .iter()
            .filter(|c| !varies(grid, c) && texts(grid, c).iter().any(|t| !t.is_empty())),
    );
    let x = match &axes.x {
        Some(x) => x.clone(),
        None => candidates
            .iter()
            .find(|c| Some(**c) != axes.y.as_ref())
            .map(|c| (*c).clone())
            .unwrap_or_else(|| "delay_s".into()),
    };
    let y = match &axes.y {
        Some(y) => Some(y.clone()),
        None => candidates
            .iter()
            .find(|c| ***c != x && varies(grid, c))
            .map(|c| (*c).clone()),
    };
    Ok((x, y))
}

/// One heatmap per metric and per combination of the point columns off the axes.
fn heatmaps(grid: &Table, keys: &[String], axes: &Axes) -> Result<Vec<Heatmap>> {
    let values = metric_values(grid)?;
    let (xc, yc) = heatmap_axes(grid, keys, axes)?;
    let xt = texts(grid, &xc);
    let yt = match &yc {
        Some(y) => texts(grid, y),
        None => vec!["-".to_string(); grid.len()],
    };
    let others: Vec<String> = point_columns(grid, keys)
        .into_iter()
        .filter(|c| *c != xc && Some(c) != yc.as_ref())
        .collect();
    let groups = groups(grid, &others);
    if groups.is_empty() {
        bail!("{}: no rows", grid.path().display());
    }
    let mut out = Vec::new();
    for (suffix, note, rows) in &groups {
        let xs = levels(&rows.iter().map(|&k| &xt[k]).collect::<Vec<_>>());
        let ys = levels(&rows.iter().map(|&k| &yt[k]).collect::<Vec<_>>());
        if xs.is_empty() || ys.is_empty() {
            bail!(
                "{}: no values of {xc}{} to draw",
                grid.path().display(),
                yc.as_ref().map_or(String::new(), |y| format!(" and {y}"))
            );
        }
        for (metric, vals) in METRICS.iter().zip(&values) {
            let mut cells = vec![vec![f64::NAN; ys.len()]; xs.len()];
            let mut seen = vec![vec![false; ys.len()]; xs.len()];
            for &k in rows {
                let i = xs.iter().position(|l| l.text == xt[k]);
                let j = ys.iter().position(|l| l.text == yt[k]);
                if let (Some(i), Some(j)) = (i, j) {
                    if seen[i][j] && metric.stem == METRICS[0].stem {
                        tracing::warn!(
                            "{}: several rows for {xc} = {}{}{}; the last one is drawn \
                             (use --x/--y, or the other point columns split the heatmaps)",
                            grid.path().display(),
                            xt[k],
                            yc.as_ref()
                                .map_or(String::new(), |y| format!(", {y} = {}", yt[k])),
                            suffix
                        );
                    }
                    seen[i][j] = true;
                    cells[i][j] = vals[k];
                }
            }
            let scale = if metric.log {
                let pos: Vec<f64> = cells
                    .iter()
                    .flatten()
                    .copied()
                    .filter(|v| v.is_finite() && *v > 0.0)
                    .collect();
                let lo = pos.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = pos.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                match (lo.is_finite(), hi > lo) {
                    (true, true) => Scale::Log(lo, hi),
                    (true, false) => Scale::Log(lo / 10.0, lo * 10.0),
                    _ => Scale::Log(1e-4, 1.0),
                }
            } else if metric.stem == "heatmap_success" {
                Scale::Linear(0.0, 1.0)
            } else {
                let hi = cells
                    .iter()
                    .flatten()
                    .copied()
                    .filter(|v| v.is_finite())
                    .fold(0.0, f64::max);
                Scale::Linear(0.0, if hi > 0.0 { hi } else { 1.0 })
            };
            out.push(Heatmap {
                stem: format!("{}{suffix}", metric.stem),
                title: if note.is_empty() {
                    metric.title.to_string()
                } else {
                    format!("{}, {note}", metric.title)
                },
                bar_desc: metric.bar_desc.to_string(),
                x_desc: axis_desc(&xc),
                xs: xs.clone(),
                y_desc: yc.as_deref().map_or(String::new(), axis_desc),
                ys: ys.clone(),
                cells,
                scale,
                fmt: metric.fmt,
            });
        }
    }
    Ok(out)
}

impl Figure for Heatmap {
    fn stem(&self) -> String {
        self.stem.clone()
    }

    fn base_size(&self) -> (u32, u32) {
        (1050, 900)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, st: &Style) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let (w, _) = root.dim_in_pixel();
        let (main, bar) = root.split_horizontally(w.saturating_sub(st.px(200.0)));
        let (nx, ny) = (self.xs.len(), self.ys.len());
        let mut chart = ChartBuilder::on(&main)
            .caption(self.title.as_str(), st.label_font())
            .margin(st.px(14.0))
            .x_label_area_size(st.px(80.0))
            .y_label_area_size(st.px(120.0))
            .build_cartesian_2d(Cells(nx), Cells(ny))?;
        // Cell i spans [i, i + 1]; its tick sits at i + 0.5 and prints the i-th level.
        let level = |levels: &[Level], v: f64| {
            levels
                .get(v.floor().max(0.0) as usize)
                .map_or(String::new(), |l| {
                    if l.text == "-" {
                        String::new()
                    } else {
                        l.label()
                    }
                })
        };
        let xl = |v: &f64| level(&self.xs, *v);
        let yl = |v: &f64| level(&self.ys, *v);
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(self.x_desc.as_str())
            .y_desc(self.y_desc.as_str())
            .x_labels(nx)
            .y_labels(ny)
            .x_label_formatter(&xl)
            .y_label_formatter(&yl)
            .label_style(st.tick_font())
            .axis_desc_style(st.label_font())
            .axis_style(BLACK.stroke_width(st.px(2.0)))
            .set_all_tick_mark_size(st.px(8.0))
            .draw()?;
        let annotate = nx <= 12 && ny <= 12;
        for (i, col) in self.cells.iter().enumerate() {
            for (j, &v) in col.iter().enumerate() {
                let colour = self.scale.unit(v).map(viridis);
                let (x, y) = (i as f64, j as f64);
                let cell = [(x, y), (x + 1.0, y + 1.0)];
                chart.draw_series([Rectangle::new(
                    cell,
                    colour.unwrap_or(RGBColor(225, 225, 225)).filled(),
                )])?;
                chart.draw_series([Rectangle::new(cell, WHITE.stroke_width(st.px(2.0)))])?;
                if annotate {
                    let (text, ink) = match colour {
                        Some(c) => ((self.fmt)(v), if luminance(c) > 0.5 { INK } else { WHITE }),
                        None => ("n/a".to_string(), GREY),
                    };
                    let font = st
                        .legend_font()
                        .color(&ink)
                        .pos(Pos::new(HPos::Center, VPos::Center));
                    chart.draw_series([Text::new(text, (x + 0.5, y + 0.5), font)])?;
                }
            }
        }
        self.draw_bar(&bar, st)
    }
}

/// A heatmap axis of `n` cells: cell i spans [i, i + 1], and the ticks (bold key points
/// only, so no light grid) sit at the centres i + 0.5.
#[derive(Debug, Clone, Copy)]
struct Cells(usize);

impl Ranged for Cells {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        let f = v / self.0.max(1) as f64;
        limit.0 + (f * f64::from(limit.1 - limit.0)).round() as i32
    }

    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            Vec::new()
        } else {
            (0..self.0).map(|i| i as f64 + 0.5).collect()
        }
    }

    fn range(&self) -> Range<f64> {
        0.0..self.0 as f64
    }
}

/// A logarithmic colour-bar axis from `.0` to `.1` (both > 0) whose ticks are round
/// numbers 1, 2, 5 × 10^k, or every m × 10^k when the range spans less than a decade.
#[derive(Debug, Clone, Copy)]
struct LogBar(f64, f64);

impl LogBar {
    fn ticks(&self) -> Vec<f64> {
        let (lo, hi) = (self.0, self.1);
        let (k0, k1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
        let within = |ms: &[f64]| -> Vec<f64> {
            (k0..=k1)
                .flat_map(|k| ms.iter().map(move |m| m * 10f64.powi(k)))
                .filter(|v| *v >= lo * (1.0 - 1e-9) && *v <= hi * (1.0 + 1e-9))
                .collect()
        };
        let coarse = within(&[1.0, 2.0, 5.0]);
        if coarse.len() >= 3 {
            coarse
        } else {
            within(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0])
        }
    }
}

impl Ranged for LogBar {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        let f = (v / self.0).ln() / (self.1 / self.0).ln();
        let f = if f.is_finite() { f } else { 0.0 };
        limit.0 + (f * f64::from(limit.1 - limit.0)).round() as i32
    }

    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            Vec::new()
        } else {
            self.ticks()
        }
    }

    fn range(&self) -> Range<f64> {
        self.0..self.1
    }
}

/// Relative luminance of `c`, 0 (black) to 1 (white), to pick a readable text colour.
fn luminance(c: RGBColor) -> f64 {
    (0.2126 * f64::from(c.0) + 0.7152 * f64::from(c.1) + 0.0722 * f64::from(c.2)) / 255.0
}

impl Heatmap {
    /// The colour bar, with its own axis (logarithmic for a log scale).
    fn draw_bar<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>, st: &Style) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let r = self.scale.range();
        let steps = 120;
        let top = st.px(70.0);
        let bottom = st.px(94.0);
        let builder = |b: &mut ChartBuilder<'_, '_, DB>| {
            b.margin_top(top)
                .margin_bottom(bottom)
                .margin_left(st.px(6.0))
                .margin_right(st.px(6.0))
                .set_label_area_size(LabelAreaPosition::Left, 0)
                .set_label_area_size(LabelAreaPosition::Right, st.px(120.0));
        };
        let band = |k: usize| r.start + (r.end - r.start) * k as f64 / steps as f64;
        match self.scale {
            Scale::Linear(..) => {
                let mut b = ChartBuilder::on(area);
                builder(&mut b);
                let mut c = b.build_cartesian_2d(0.0..1.0, r.clone())?;
                bar_mesh(&mut c, st, &self.bar_desc, &tick)?;
                c.draw_series((0..steps).map(|k| {
                    let (a, z) = (band(k), band(k + 1));
                    let col = viridis(self.scale.unit(0.5 * (a + z)).unwrap_or(0.0));
                    Rectangle::new([(0.0, a), (1.0, z)], col.filled())
                }))?;
            }
            Scale::Log(lo, hi) => {
                let mut b = ChartBuilder::on(area);
                builder(&mut b);
                let mut c = b.build_cartesian_2d(0.0..1.0, LogBar(lo, hi))?;
                bar_mesh(&mut c, st, &self.bar_desc, &|v| format!("{v:.0e}"))?;
                let ratio = (hi / lo).powf(1.0 / steps as f64);
                // Both sides of a band from the same expression, so bands abut exactly.
                let edge = |k: usize| lo * ratio.powi(k as i32);
                c.draw_series((0..steps).map(|k| {
                    let (a, z) = (edge(k), edge(k + 1));
                    let col = viridis(self.scale.unit((a * z).sqrt()).unwrap_or(0.0));
                    Rectangle::new([(0.0, a), (1.0, z)], col.filled())
                }))?;
            }
        }
        Ok(())
    }
}

fn bar_mesh<DB: DrawingBackend, Y: Ranged<ValueType = f64> + ValueFormatter<f64>>(
    c: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, Y>>,
    st: &Style,
    desc: &str,
    fmt: &dyn Fn(&f64) -> String,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    c.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(desc)
        .y_labels(6)
        .y_label_formatter(fmt)
        .set_all_tick_mark_size(st.px(8.0))
        .label_style(st.tick_font())
        .axis_desc_style(st.label_font())
        .draw()?;
    Ok(())
}

/// The frontier: one curve of largest delay against loss per bitrate.
fn frontier_figure(frontier: &Table, st: &Style) -> Result<FrontierFigure> {
    frontier.require(&["loss", "max_delay_s"])?;
    let loss = frontier.f64s("loss")?;
    let delay = frontier.f64s("max_delay_s")?;
    let bitrate = frontier
        .strs("bitrate_bps")
        .unwrap_or_else(|| vec![String::new(); frontier.len()]);
    let mut groups: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
    for k in 0..frontier.len() {
        groups
            .entry(key_text(&bitrate[k]))
            .or_default()
            .push((loss[k], delay[k]));
    }
    let mut series = Vec::new();
    let mut hi: f64 = 0.0;
    for (n, (b, mut pts)) in groups.into_iter().enumerate() {
        pts.retain(|p| p.0.is_finite() && p.1.is_finite());
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        hi = pts.iter().map(|p| p.1).fold(hi, f64::max);
        let colour = CYCLE[n % CYCLE.len()];
        let label = if b.is_empty() {
            "frontier".to_string()
        } else {
            format!("{b} bit/s")
        };
        series.push(Series::new(pts, st.line(colour), Mark::LinePoints).label(label));
    }
    let mut panel = Panel::new(
        "",
        "loss probability",
        "largest delay holding the funnel [s]",
        series,
    );
    panel.y_range = Some(0.0..padded(0.0, hi).end);
    Ok(FrontierFigure(panel))
}

/// `frontier.png`: a single panel.
#[derive(Debug, Clone)]
struct FrontierFigure(Panel);

impl Figure for FrontierFigure {
    fn stem(&self) -> String {
        "frontier".into()
    }

    fn base_size(&self) -> (u32, u32) {
        (1050, 750)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, st: &Style) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        self.0.draw(root, st)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scales_map_to_unit_interval() {
        assert_eq!(Scale::Linear(0.0, 1.0).unit(0.25), Some(0.25));
        assert_eq!(Scale::Linear(0.0, 1.0).unit(7.0), Some(1.0));
        assert_eq!(Scale::Linear(0.0, 1.0).unit(f64::NAN), None);
        let l = Scale::Log(1e-4, 1e-2);
        assert!((l.unit(1e-3).unwrap_or(-1.0) - 0.5).abs() < 1e-12);
        assert_eq!(l.unit(0.0), None);
    }

    #[test]
    fn log_bar_ticks_are_round_and_inside() {
        assert_eq!(
            LogBar(1e-4, 1e-2).ticks(),
            vec![1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2]
        );
        let narrow = LogBar(4.5e-3, 1e-2).ticks();
        assert_eq!(narrow.len(), 6, "{narrow:?}");
        assert!(narrow.iter().all(|v| (4.5e-3..=1e-2).contains(v)));
    }

    #[test]
    fn viridis_ends() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
        assert_eq!(viridis(2.0), RGBColor(253, 231, 37));
    }

    #[test]
    fn key_text_normalises_numbers() {
        assert_eq!(key_text("5000.0"), "5000");
        assert_eq!(key_text("0.5"), "0.5");
        assert_eq!(key_text(""), "");
        assert_eq!(key_text("fast"), "fast");
    }
}
