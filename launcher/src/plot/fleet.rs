//! `fleet.png` of a fleet run ([`crate::fleet_run`]): 2100 × 1500 px, three panels.
//!
//! - (a) every vehicle's path over the north–east plane (east right, north up), with its
//!   reference dashed in the same colour;
//! - (b) each vehicle's funnel margin over time: the smallest distance from its error s to
//!   a bound of its funnel, over the three axes, m (below 0 it has left);
//! - (c) the channel's timeline: one lane per modem (each vehicle's and the station's), a
//!   bar over each transmission's airtime, green if its addressee received it, vermillion
//!   if not.

use super::panel::{tick, Mark, Panel, Series};
use super::style::{Style, CYCLE, GREEN, GREY, VERMILLION};
use super::{render, Figure, Format};
use crate::fleet_run::FleetRun;
use anyhow::{Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// The figure's file name without extension.
pub const STEM: &str = "fleet";

/// Every how many samples a trace row is drawn.
const EVERY: usize = 20;

/// Points (x, y) of one line.
type Line = Vec<(f64, f64)>;

#[derive(Debug, Clone)]
struct FleetFigure {
    title: String,
    /// Per vehicle: the path and the reference, (east, north), m.
    paths: Vec<(Line, Line)>,
    /// Per vehicle: (t, margin), s and m.
    margins: Vec<Line>,
    /// Transmissions: (modem, start, end, received), s.
    tx: Vec<(usize, f64, f64, bool)>,
    /// Per modem, its lane's name.
    lanes: Vec<String>,
    horizon_s: f64,
}

/// Each modem's lane name: `vehicle K`, and `station K` for controller K's own modem or
/// `station` for one shared by all (polling).
fn lane_names(s: &crate::fleet_run::FleetSummary) -> Vec<String> {
    let mut names = vec![String::new(); s.channel.modems.len()];
    for m in &s.members {
        let [v, st] = m.modems;
        let shared = s.members.iter().filter(|o| o.modems[1] == st).count() > 1;
        if let Some(n) = names.get_mut(v) {
            *n = format!("vehicle {}", m.vehicle);
        }
        if let Some(n) = names.get_mut(st) {
            *n = if shared {
                "station".into()
            } else {
                format!("station {}", m.vehicle)
            };
        }
    }
    names
}

/// Draw `run` into `out/fleet.png`; returns the file written.
pub fn plot_fleet(out: &Path, run: &FleetRun, st: &Style) -> Result<PathBuf> {
    let mut paths = Vec::new();
    let mut margins = Vec::new();
    let mut horizon_s: f64 = 0.0;
    for r in &run.runs {
        let rows = r.trace.iter().step_by(EVERY);
        let mut path = Vec::new();
        let mut reference = Vec::new();
        let mut margin = Vec::new();
        for row in rows {
            path.push((row.y, row.x));
            reference.push((row.y_d, row.x_d));
            let m = [
                (row.s1, row.lower1, row.upper1),
                (row.s2, row.lower2, row.upper2),
                (row.s3, row.lower3, row.upper3),
            ]
            .iter()
            .map(|&(s, lo, hi)| (s - lo).min(hi - s))
            .fold(f64::INFINITY, f64::min);
            margin.push((row.t_s, m));
            horizon_s = horizon_s.max(row.t_s);
        }
        paths.push((path, reference));
        margins.push(margin);
    }
    let tx = run
        .channel
        .iter()
        .filter_map(|c| Some((c.from, c.sent_start_s?, c.sent_end_s?, c.fate == "received")))
        .collect();
    let s = &run.summary;
    let fig = FleetFigure {
        title: format!(
            "{}: {} of {} vehicles held; {}, utilisation {:.2}",
            s.name,
            s.held,
            s.vehicles,
            crate::fleet_run::share(s),
            s.channel.utilisation
        ),
        paths,
        margins,
        tx,
        lanes: lane_names(s),
        horizon_s,
    };
    let files = render(&fig, out, Format::Png, st)?;
    files
        .into_iter()
        .next()
        .context("the figure was not written")
}

impl FleetFigure {
    fn path_panel(&self, st: &Style) -> Panel {
        let mut series = Vec::new();
        for (k, (path, reference)) in self.paths.iter().enumerate() {
            let c = CYCLE[k % CYCLE.len()];
            series.push(Series::new(reference.clone(), st.thin(c), Mark::Dashed));
            series.push(
                Series::new(path.clone(), st.line(c), Mark::Line).label(format!("vehicle {k}")),
            );
        }
        Panel::new("(a)", "east [m]", "north [m]", series)
    }

    fn margin_panel(&self, st: &Style) -> Panel {
        let mut series = vec![Series::new(
            vec![(0.0, 0.0), (self.horizon_s, 0.0)],
            st.thin(GREY),
            Mark::Dashed,
        )];
        for (k, m) in self.margins.iter().enumerate() {
            let c = CYCLE[k % CYCLE.len()];
            series
                .push(Series::new(m.clone(), st.line(c), Mark::Line).label(format!("vehicle {k}")));
        }
        Panel::new("(b)", "t [s]", "funnel margin [m]", series)
    }

    fn draw_channel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        st: &Style,
    ) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let lanes = self.lanes.len().max(1) as f64;
        let mut chart = ChartBuilder::on(area)
            .margin(st.px(12.0))
            .margin_top(st.px(44.0))
            .x_label_area_size(st.px(62.0))
            .y_label_area_size(st.px(200.0))
            .build_cartesian_2d(0.0..self.horizon_s.max(1e-9), -0.6..lanes - 0.4)?;
        let modems = self.lanes.len();
        chart
            .configure_mesh()
            .disable_y_mesh()
            .x_desc("t [s]")
            .x_label_formatter(&tick)
            .y_labels(modems.max(2))
            .y_label_formatter(&|y| {
                let m = y.round();
                if (y - m).abs() > 1e-6 || m < 0.0 || m as usize >= modems {
                    return String::new();
                }
                // Modem 0 on the top lane.
                self.lanes[modems - 1 - m as usize].clone()
            })
            .label_style(st.tick_font())
            .axis_desc_style(st.label_font())
            .bold_line_style(GREY.mix(0.2))
            .light_line_style(TRANSPARENT)
            .draw()?;
        let h = 0.32;
        chart.draw_series(
            self.tx
                .iter()
                .filter(|t| t.0 < modems)
                .map(|&(m, a, b, ok)| {
                    let y = (modems - 1 - m) as f64;
                    let c = if ok { GREEN } else { VERMILLION };
                    Rectangle::new([(a, y - h), (b, y + h)], c.filled())
                }),
        )?;
        area.draw(&Text::new(
            "(c)",
            (st.pxi(8.0), st.pxi(8.0)),
            st.label_font(),
        ))?;
        Ok(())
    }
}

impl Figure for FleetFigure {
    fn stem(&self) -> String {
        STEM.into()
    }

    fn base_size(&self) -> (u32, u32) {
        (2100, 1500)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, st: &Style) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let body = root.titled(&self.title, st.title_font())?;
        let (top, bottom) = body.split_vertically(body.dim_in_pixel().1 * 11 / 20);
        let (left, right) = top.split_horizontally(top.dim_in_pixel().0 / 2);
        self.path_panel(st).draw(&left, st)?;
        self.margin_panel(st).draw(&right, st)?;
        self.draw_channel(&bottom, st)
    }
}
