//! The link timeline of a run, from `links.csv` (and `scenario.toml` for the TDMA slots and
//! the propagation delays): `fig8_link_timeline`.
//!
//! Four lanes, top to bottom: the vehicle modem's transmissions (sensor messages) and
//! receptions (actuator messages), then the controller modem's transmissions (actuator)
//! and receptions (sensor). A transmission is a bar over its airtime; a reception is a
//! bar over `[tx_start + propagation, tx_end + propagation]` (jitter aside), coloured by
//! what became of the message: delivered, lost to deafness (the receiving modem was
//! transmitting: its reception bar overlaps a bar on the lane above it), lost on the
//! channel, or never sent (a tick on the transmit lane where the queue dropped or
//! replaced it). On a TDMA pair the slots of each modem are shaded on its transmit lane.
//!
//! The window starts at 0 and ends where the 120th transmission starts (or at the end of
//! the run), so that bars stay readable on a busy link.

use super::panel::tick;
use super::style::{Style, BLUE, GREEN, GREY, ORANGE, VERMILLION};
use super::table::Table;
use super::Figure;
use anyhow::{Context, Result};
use murmur_common::config::{LinkId, Medium, Scenario};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Transmissions shown at most (the window ends where the next one starts).
const MAX_TRANSMISSIONS: usize = 120;

/// One message of `links.csv`, as drawn.
#[derive(Debug, Clone)]
struct Msg {
    sensor: bool,
    offered: f64,
    tx: Option<(f64, f64)>,
    fate: String,
    cause: String,
}

/// The timeline figure of one run.
pub struct TimelineFigure {
    msgs: Vec<Msg>,
    /// Propagation delay of the sensor and actuator links, s.
    prop: [f64; 2],
    /// (sensor slot, actuator slot) lengths, s, on a TDMA pair.
    tdma: Option<(f64, f64)>,
    window: (f64, f64),
}

impl TimelineFigure {
    /// The timeline of the run folder `dir`, or `None` if it has no `links.csv` or no
    /// message at all.
    pub fn of_run(dir: &Path) -> Result<Option<Self>> {
        let path = dir.join("links.csv");
        if !path.is_file() {
            return Ok(None);
        }
        let t = Table::read(&path)?;
        if t.is_empty() {
            return Ok(None);
        }
        let link = t.strs("link").context("links.csv: no link column")?;
        let fate = t.strs("fate").context("links.csv: no fate column")?;
        let cause = t
            .strs("cause")
            .unwrap_or_else(|| vec![String::new(); t.len()]);
        let offered = t.f64s("offered_s")?;
        let start = t.f64s("tx_start_s")?;
        let end = t.f64s("tx_end_s")?;
        let msgs: Vec<Msg> = (0..t.len())
            .map(|k| Msg {
                sensor: link[k] == "sensor",
                offered: offered[k],
                tx: (start[k].is_finite() && end[k].is_finite()).then(|| (start[k], end[k])),
                fate: fate[k].clone(),
                cause: cause[k].clone(),
            })
            .collect();
        let scenario = Scenario::from_file(dir.join("scenario.toml")).ok();
        let prop = |id| {
            scenario
                .as_ref()
                .and_then(|s| s.link(id).ok())
                .map_or(0.0, |c| c.propagation.delay_s())
        };
        let tdma = scenario.as_ref().and_then(|s| match s.medium() {
            Ok(Medium::Tdma(t)) => {
                Some((t.sensor_slot.as_secs_f64(), t.actuator_slot.as_secs_f64()))
            }
            _ => None,
        });
        let mut starts: Vec<f64> = msgs.iter().filter_map(|m| m.tx.map(|x| x.0)).collect();
        starts.sort_by(f64::total_cmp);
        let last = msgs
            .iter()
            .map(|m| m.tx.map_or(m.offered, |x| x.1))
            .fold(0.0, f64::max);
        let end = starts
            .get(MAX_TRANSMISSIONS)
            .copied()
            .unwrap_or(last + prop(LinkId::Sensor).max(prop(LinkId::Actuator)));
        Ok(Some(Self {
            msgs,
            prop: [prop(LinkId::Sensor), prop(LinkId::Actuator)],
            tdma,
            window: (0.0, end.max(1e-3)),
        }))
    }
}

/// Lanes, top (3) to bottom (0).
const VEHICLE_TX: f64 = 3.0;
const VEHICLE_RX: f64 = 2.0;
const CONTROLLER_TX: f64 = 1.0;
const CONTROLLER_RX: f64 = 0.0;

fn fate_colour(fate: &str, cause: &str) -> RGBColor {
    match (fate, cause) {
        ("delivered", _) => GREEN,
        ("lost", "deaf") => VERMILLION,
        ("lost", _) => GREY,
        _ => ORANGE,
    }
}

impl Figure for TimelineFigure {
    fn stem(&self) -> String {
        "fig8_link_timeline".into()
    }

    fn base_size(&self) -> (u32, u32) {
        (1050, 420)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, st: &Style) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let (t0, t1) = self.window;
        let lanes = [
            (VEHICLE_TX, "vehicle TX (sensor)"),
            (VEHICLE_RX, "vehicle RX (actuator)"),
            (CONTROLLER_TX, "controller TX (actuator)"),
            (CONTROLLER_RX, "controller RX (sensor)"),
        ];
        let (top, body) = root.split_vertically(st.px(44.0));
        // The legend, one swatch per fate, in a strip above the chart.
        let legend = [
            (BLUE, "transmission"),
            (GREEN, "received"),
            (VERMILLION, "lost: deaf"),
            (GREY, "lost on the channel"),
            (ORANGE, "dropped in the queue"),
        ];
        let sw = st.pxi(8.0);
        let mut x = st.pxi(24.0);
        let y = st.pxi(22.0);
        let font = st.legend_font();
        for (c, name) in legend {
            top.draw(&Rectangle::new(
                [(x, y - sw), (x + 2 * sw, y + sw)],
                c.filled(),
            ))?;
            top.draw(&Text::new(name, (x + 3 * sw, y - sw - 2), font.clone()))?;
            let (w, _) = top.estimate_text_size(name, &font)?;
            x += 4 * sw + w as i32 + st.pxi(18.0);
        }
        let mut chart = ChartBuilder::on(&body)
            .margin(st.px(12.0))
            .x_label_area_size(st.px(62.0))
            .y_label_area_size(st.px(270.0))
            .build_cartesian_2d(t0..t1, -0.6f64..3.6f64)?;
        chart
            .configure_mesh()
            .disable_y_mesh()
            .x_desc("t [s]")
            .x_label_formatter(&tick)
            .y_labels(8)
            .y_label_formatter(&|y| {
                lanes
                    .iter()
                    .find(|(l, _)| (l - y).abs() < 1e-9)
                    .map_or(String::new(), |(_, name)| (*name).to_string())
            })
            .label_style(st.tick_font())
            .axis_desc_style(st.label_font())
            .bold_line_style(GREY.mix(0.2))
            .light_line_style(TRANSPARENT)
            .draw()?;
        let h = 0.32;
        // TDMA slots of each modem, shaded on its transmit lane.
        if let Some((s, a)) = self.tdma {
            let cycle = s + a;
            let mut k = 0.0;
            let mut shades = Vec::new();
            while k * cycle < t1 {
                let c0 = k * cycle;
                shades.push(Rectangle::new(
                    [
                        (c0, VEHICLE_TX - h - 0.08),
                        ((c0 + s).min(t1), VEHICLE_TX + h + 0.08),
                    ],
                    BLUE.mix(0.08).filled(),
                ));
                shades.push(Rectangle::new(
                    [
                        ((c0 + s).min(t1), CONTROLLER_TX - h - 0.08),
                        ((c0 + cycle).min(t1), CONTROLLER_TX + h + 0.08),
                    ],
                    BLUE.mix(0.08).filled(),
                ));
                k += 1.0;
            }
            chart.draw_series(shades)?;
        }
        let mut bars = Vec::new();
        let mut ticks = Vec::new();
        for m in &self.msgs {
            let (tx_lane, rx_lane, prop) = if m.sensor {
                (VEHICLE_TX, CONTROLLER_RX, self.prop[0])
            } else {
                (CONTROLLER_TX, VEHICLE_RX, self.prop[1])
            };
            match m.tx {
                Some((s, e)) if s < t1 => {
                    let e_vis = e.max(s + (t1 - t0) * 1e-3);
                    bars.push(Rectangle::new(
                        [(s, tx_lane - h), (e_vis.min(t1), tx_lane + h)],
                        BLUE.mix(0.85).filled(),
                    ));
                    let (rs, re) = (s + prop, e_vis + prop);
                    if rs < t1 {
                        bars.push(Rectangle::new(
                            [(rs, rx_lane - h), (re.min(t1), rx_lane + h)],
                            fate_colour(&m.fate, &m.cause).mix(0.85).filled(),
                        ));
                    }
                }
                None if m.offered < t1 && m.fate != "unsent" => {
                    ticks.push(PathElement::new(
                        vec![(m.offered, tx_lane + h), (m.offered, tx_lane + h + 0.18)],
                        st.thin(ORANGE),
                    ));
                }
                _ => {}
            }
        }
        chart.draw_series(bars)?;
        chart.draw_series(ticks)?;
        Ok(())
    }
}
