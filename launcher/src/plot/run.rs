//! The figures of one run, from `trace.csv`: the paper's Figures 2–6 and roll/pitch; and
//! from `links.csv`, the link timeline ([`super::timeline`]).

use super::panel::{envelope, legend_line, tick, Mark, Panel, Series};
use super::style::{Style, BLUE, GREEN, GREY, INK, VERMILLION};
use super::table::Table;
use super::{figures_dir, render, Figure, Format};
use anyhow::{bail, Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// Points kept per line: about two per horizontal pixel of a panel.
const LINE_POINTS: usize = 2000;

/// Points kept of the 3-D path: enough for a smooth helix.
const PATH_POINTS: usize = 600;

/// Draw the run figures of the run folder `dir` (its `trace.csv`) into `dir/figures/`
/// at the default width, and return the files written.
pub fn plot_run(dir: &Path, format: Format) -> Result<Vec<PathBuf>> {
    plot_run_styled(dir, format, &Style::default())
}

/// [`plot_run`] at the size of `st`.
pub(super) fn plot_run_styled(dir: &Path, format: Format, st: &Style) -> Result<Vec<PathBuf>> {
    let path = dir.join("trace.csv");
    let trace = Table::read(&path)?;
    if trace.is_empty() {
        bail!("{}: no samples to plot", path.display());
    }
    let t = trace.f64s("t_s")?;
    let out = figures_dir(dir)?;
    let mut files = render(&path_figure(&trace)?, &out, format, st)?;
    let panels = [
        errors_figure(&trace, &t, st),
        nn_figure(&trace, &t, st),
        tau_figure(&trace, &t, st),
        events_figure(&trace, &t, st),
        attitude_figure(&trace, &t, st),
    ];
    for fig in panels {
        let fig = fig?;
        files.extend(render(&fig, &out, format, st).with_context(|| fig.stem.clone())?);
    }
    if let Some(fig) = super::timeline::TimelineFigure::of_run(dir)? {
        files.extend(render(&fig, &out, format, st).context("fig8_link_timeline")?);
    }
    Ok(files)
}

/// The columns `names` of `trace`.
fn columns(trace: &Table, names: &[&str]) -> Result<Vec<Vec<f64>>> {
    names.iter().map(|n| trace.f64s(n)).collect()
}

/// A figure made of 2-D panels on a `rows` × `cols` grid, filled row by row.
#[derive(Debug, Clone)]
struct PanelFigure {
    stem: String,
    size: (u32, u32),
    rows: usize,
    cols: usize,
    panels: Vec<Panel>,
}

impl Figure for PanelFigure {
    fn stem(&self) -> String {
        self.stem.clone()
    }

    fn base_size(&self) -> (u32, u32) {
        self.size
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, st: &Style) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        for (area, p) in root
            .split_evenly((self.rows, self.cols))
            .iter()
            .zip(&self.panels)
        {
            p.draw(area, st)?;
        }
        Ok(())
    }
}

fn tag(k: usize) -> String {
    format!("({})", char::from(b'a' + (k % 26) as u8))
}

/// 0 to the end of the last sample (its time plus one sample period).
fn time_range(t: &[f64]) -> std::ops::Range<f64> {
    let last = t
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    let dt = match t {
        [.., a, b] if (b - a).is_finite() && b > a => b - a,
        _ => 0.0,
    };
    // Round off the float noise of the sum, so a 60 s run ends at 60 and gets its tick.
    let end = ((last + dt) * 1e6).round() / 1e6;
    0.0..end.max(1e-3)
}

/// Fig. 3: s_i against −δ1,i μ_i and δ2,i μ_i.
fn errors_figure(trace: &Table, t: &[f64], st: &Style) -> Result<PanelFigure> {
    let sub = ['₁', '₂', '₃'];
    let mut panels = Vec::new();
    for (i, s) in sub.into_iter().enumerate() {
        let n = i + 1;
        let c = columns(
            trace,
            &[&format!("s{n}"), &format!("lower{n}"), &format!("upper{n}")],
        )?;
        panels.push(
            Panel::new(
                &tag(i),
                "t [s]",
                &format!("s{s} [m]"),
                vec![
                    Series::new(
                        envelope(t, &c[1], LINE_POINTS),
                        st.thin(VERMILLION),
                        Mark::Dashed,
                    )
                    .label(format!("−δ₁,{s}μ{s}")),
                    Series::new(
                        envelope(t, &c[2], LINE_POINTS),
                        st.thin(GREEN),
                        Mark::Dashed,
                    )
                    .label(format!("δ₂,{s}μ{s}")),
                    Series::new(envelope(t, &c[0], LINE_POINTS), st.line(BLUE), Mark::Line)
                        .label(format!("s{s}")),
                ],
            )
            .x_range(time_range(t)),
        );
    }
    Ok(PanelFigure {
        stem: "fig3_errors".into(),
        size: (1050, 1350),
        rows: 3,
        cols: 1,
        panels,
    })
}

/// Fig. 4: the six network outputs Ŵ_fᵀΩ_f (forces for f = 1..3, moments for 4..6).
fn nn_figure(trace: &Table, t: &[f64], st: &Style) -> Result<PanelFigure> {
    let sub = ['₁', '₂', '₃', '₄', '₅', '₆'];
    let mut panels = Vec::new();
    for (f, s) in sub.iter().enumerate() {
        let y = trace.f64s(&format!("nn{}", f + 1))?;
        let unit = if f < 3 { "N" } else { "N m" };
        panels.push(
            Panel::new(
                &tag(f),
                "t [s]",
                &format!("Ŵ{s}ᵀΩ{s} [{unit}]"),
                vec![Series::new(
                    envelope(t, &y, LINE_POINTS / 2),
                    st.thin(BLUE),
                    Mark::Line,
                )],
            )
            .x_range(time_range(t)),
        );
    }
    Ok(PanelFigure {
        stem: "fig4_nn".into(),
        size: (1050, 1200),
        rows: 3,
        cols: 2,
        panels,
    })
}

/// Fig. 5: the applied τX, τM, τN, with the law's τ̌ faint behind.
fn tau_figure(trace: &Table, t: &[f64], st: &Style) -> Result<PanelFigure> {
    let axes = [("X", "x", "N"), ("M", "m", "N m"), ("N", "n", "N m")];
    let mut panels = Vec::new();
    for (k, (name, col, unit)) in axes.iter().enumerate() {
        let c = columns(trace, &[&format!("tau_{col}"), &format!("tau_check_{col}")])?;
        panels.push(
            Panel::new(
                &tag(k),
                "t [s]",
                &format!("τ{name} [{unit}]"),
                vec![
                    Series::new(envelope(t, &c[1], LINE_POINTS), st.thin(GREY), Mark::Line)
                        .label(format!("τ{name} computed by the law")),
                    Series::new(envelope(t, &c[0], LINE_POINTS), st.line(BLUE), Mark::Line)
                        .label(format!("τ{name} applied")),
                ],
            )
            .x_range(time_range(t)),
        );
    }
    Ok(PanelFigure {
        stem: "fig5_tau".into(),
        size: (1050, 1350),
        rows: 3,
        cols: 1,
        panels,
    })
}

/// Fig. 6: inter-event times t_j − t_{j−1} at t_j, and the cumulative number of events.
fn events_figure(trace: &Table, t: &[f64], st: &Style) -> Result<PanelFigure> {
    let ev = trace.f64s("event")?;
    let times: Vec<f64> = t
        .iter()
        .zip(&ev)
        .filter(|(_, e)| **e != 0.0 && e.is_finite())
        .map(|(t, _)| *t)
        .collect();
    let gaps: Vec<(f64, f64)> = times.windows(2).map(|w| (w[1], w[1] - w[0])).collect();
    let range = time_range(t);
    let mut cum = vec![(0.0, 0.0)];
    for (j, &tj) in times.iter().enumerate() {
        cum.push((tj, j as f64));
        cum.push((tj, (j + 1) as f64));
    }
    cum.push((range.end, times.len() as f64));
    let samples = t.len();
    let pct = 100.0 * times.len() as f64 / samples as f64;
    let gap_note = gaps
        .iter()
        .map(|g| g.1)
        .fold(None, |m: Option<f64>, g| Some(m.map_or(g, |m| m.min(g))))
        .map_or_else(
            || "fewer than two events".to_string(),
            |m| format!("min {} s", tick(&m)),
        );
    Ok(PanelFigure {
        stem: "fig6_events".into(),
        size: (1050, 900),
        rows: 2,
        cols: 1,
        panels: vec![
            Panel::new(
                "(a)",
                "t [s]",
                "inter-event time [s]",
                vec![Series::new(gaps, st.thin(BLUE), Mark::Stems).label(gap_note)],
            )
            .x_range(range.clone()),
            Panel::new(
                "(b)",
                "t [s]",
                "cumulative events",
                vec![Series::new(cum, st.line(BLUE), Mark::Line).label(format!(
                    "{} events, {pct:.2} % of {samples} samples",
                    times.len()
                ))],
            )
            .x_range(range)
            .legend_at(SeriesLabelPosition::LowerRight),
        ],
    })
}

/// Roll φ and pitch θ in degrees (the paper shows neither).
fn attitude_figure(trace: &Table, t: &[f64], st: &Style) -> Result<PanelFigure> {
    let c = columns(trace, &["phi", "theta"])?;
    let deg = |v: &[f64]| v.iter().map(|r| r.to_degrees()).collect::<Vec<_>>();
    let peak = |v: &[f64]| {
        v.iter()
            .copied()
            .filter(|x| x.is_finite())
            .fold(0.0, |m: f64, x| m.max(x.abs()))
    };
    let (phi, theta) = (deg(&c[0]), deg(&c[1]));
    let (pp, pt) = (peak(&phi), peak(&theta));
    let range = time_range(t);
    Ok(PanelFigure {
        stem: "fig7_roll_pitch".into(),
        size: (1050, 900),
        rows: 2,
        cols: 1,
        panels: vec![
            Panel::new(
                "(a)",
                "t [s]",
                "roll φ [deg]",
                vec![
                    Series::new(envelope(t, &phi, LINE_POINTS), st.line(INK), Mark::Line)
                        .label(format!("peak |φ| {pp:.0}° ({:.1} turns)", pp / 360.0)),
                ],
            )
            .x_range(range.clone())
            .legend_at(SeriesLabelPosition::LowerRight),
            Panel::new(
                "(b)",
                "t [s]",
                "pitch θ [deg]",
                vec![
                    Series::new(envelope(t, &theta, LINE_POINTS), st.line(INK), Mark::Line)
                        .label(format!("peak |θ| {pt:.1}°")),
                ],
            )
            .x_range(range),
        ],
    })
}

/// Fig. 2: the 3-D path η against the reference η_d.
#[derive(Debug, Clone)]
struct PathFigure {
    /// Vehicle (x, y, z), m.
    eta: Vec<[f64; 3]>,
    /// Reference (x_d, y_d, z_d), m.
    eta_d: Vec<[f64; 3]>,
}

fn path_figure(trace: &Table) -> Result<PathFigure> {
    let c = columns(trace, &["x", "y", "z", "x_d", "y_d", "z_d"])?;
    let n = c[0].len();
    let stride = n.div_ceil(PATH_POINTS).max(1);
    let keep = |k: usize| k.is_multiple_of(stride) || k + 1 == n;
    let pick = |a: usize| {
        (0..n)
            .filter(|&k| keep(k))
            .map(|k| [c[a][k], c[a + 1][k], c[a + 2][k]])
            .filter(|p| p.iter().all(|v| v.is_finite()))
            .collect::<Vec<_>>()
    };
    Ok(PathFigure {
        eta: pick(0),
        eta_d: pick(3),
    })
}

impl PathFigure {
    fn extent(&self, k: usize) -> std::ops::Range<f64> {
        let (lo, hi) = self
            .eta
            .iter()
            .chain(&self.eta_d)
            .map(|p| p[k])
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            });
        super::panel::padded(lo, hi)
    }
}

impl Figure for PathFigure {
    fn stem(&self) -> String {
        "fig2_path".into()
    }

    fn base_size(&self) -> (u32, u32) {
        (1050, 1000)
    }

    /// Plotters' vertical 3-D axis is its y: it carries −z, so depth grows downward, and
    /// its labels print z (depth) itself.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, st: &Style) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let (xr, yr, zr) = (self.extent(0), self.extent(1), self.extent(2));
        let up = -zr.end..-zr.start;
        let mut chart = ChartBuilder::on(root)
            .margin(st.px(16.0))
            .build_cartesian_3d(xr.clone(), up.clone(), yr.clone())?;
        chart.with_projection(|mut pb| {
            pb.yaw = 0.75;
            pb.pitch = 0.4;
            pb.scale = 0.8;
            pb.into_matrix()
        });
        let depth = |v: &f64| tick(&-*v);
        chart
            .configure_axes()
            .label_style(st.tick_font())
            .tick_size(st.px(8.0))
            .x_labels(5)
            .y_labels(5)
            .z_labels(5)
            .x_formatter(&tick)
            .y_formatter(&depth)
            .z_formatter(&tick)
            .max_light_lines(0)
            .bold_grid_style(GREY.mix(0.35))
            .axis_panel_style(GREY.mix(0.06))
            .draw()?;
        let p3 = |p: &[f64; 3]| (p[0], -p[2], p[1]);
        let eta: Vec<_> = self.eta.iter().map(p3).collect();
        chart
            .draw_series(st.polyline(&eta, st.line(BLUE)))?
            .label("vehicle η")
            .legend(legend_line::<DB>(st, st.line(BLUE), Mark::Line));
        // The reference on top, thin and dashed, so both show where they coincide.
        chart
            .draw_series(DashedLineSeries::new(
                self.eta_d.iter().map(p3),
                st.px(14.0),
                st.px(9.0),
                st.thin(VERMILLION),
            ))?
            .label("reference η_d")
            .legend(legend_line::<DB>(st, st.thin(VERMILLION), Mark::Dashed));
        let r = st.px(7.0);
        chart.draw_series(
            self.eta
                .first()
                .map(|p| Circle::new(p3(p), r, BLUE.filled()))
                .into_iter()
                .chain(
                    self.eta_d
                        .first()
                        .map(|p| Circle::new(p3(p), r, VERMILLION.filled())),
                ),
        )?;
        // Axis names beside the edges that carry the tick labels, beyond the labels.
        let mid = |r: &std::ops::Range<f64>| 0.5 * (r.start + r.end);
        let span = |r: &std::ops::Range<f64>| r.end - r.start;
        let font = st.label_font();
        chart.draw_series([
            Text::new(
                "x [m]",
                (mid(&xr), up.start, yr.end + 0.3 * span(&yr)),
                font.clone(),
            ),
            Text::new(
                "y [m]",
                (xr.end + 0.3 * span(&xr), up.start, mid(&yr)),
                font.clone(),
            ),
            Text::new(
                "depth z [m] ↓",
                (xr.start, up.end + 0.12 * span(&up), yr.end),
                font,
            ),
        ])?;
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(st.legend_font())
            .legend_area_size(st.px(52.0))
            .background_style(WHITE.mix(0.85))
            .border_style(GREY)
            .draw()?;
        Ok(())
    }
}
