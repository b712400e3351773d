//! The link timeline of a run, from `links.csv` (and `scenario.toml` for the TDMA slots,
//! the propagation delays and the speed of sound): `fig8_link_timeline`.
//!
//! Four lanes, top to bottom: the vehicle modem's transmissions (sensor messages) and
//! receptions (actuator messages), then the controller modem's transmissions (actuator)
//! and receptions (sensor). A transmission is a bar over its airtime; a reception is a
//! bar of the same length, coloured by what became of the message: delivered, lost to
//! deafness (the receiving modem was transmitting: its reception bar overlaps a bar on
//! the lane above it), lost to the SNR at the receiver, lost on the channel otherwise, or
//! never sent (a tick on the transmit lane where the queue dropped or replaced it). On a
//! TDMA pair the slots of each modem are shaded on its transmit lane.
//!
//! Where a reception bar sits depends on the link:
//!
//! - On a link with geometry (its rows carry `range_m`) each message has its own delay,
//!   as the vehicle moves: a message that arrived is drawn over
//!   `[arrive_s − airtime, arrive_s]` (airtime = `tx_end_s − tx_start_s`), one that did
//!   not over its airtime shifted by `range_m` / the link's speed of sound (from
//!   `scenario.toml`; 1500 m/s if the scenario does not say).
//! - On any other link (no `range_m`: fixed delays, and runs written before the column
//!   existed) every bar is `[tx_start + propagation, tx_end + propagation]` with the
//!   scenario's propagation delay (jitter aside), as it always was.
//!
//! When any row has a range or an SINR, panels over the same time window are added below
//! the lanes (and the figure grows by their height): the range in km of each transmitted
//! message against its `tx_start_s`, then, if present, the SINR at the receiver in dB;
//! one dot per message, one colour per link, filled if the message was delivered and open
//! if not. Without either column the figure is the lanes alone, at its old size.
//!
//! The window starts at 0 and ends where the 120th transmission starts (or at the end of
//! the run), so that bars stay readable on a busy link.

use super::panel::{padded, tick};
use super::style::{Style, BLUE, GREEN, GREY, INK, ORANGE, PURPLE, SKY, VERMILLION};
use super::table::Table;
use super::Figure;
use anyhow::{Context, Result};
use murmur_common::config::{LinkId, Medium, Scenario};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Transmissions shown at most (the window ends where the next one starts).
const MAX_TRANSMISSIONS: usize = 120;

/// Speed of sound when the scenario does not give one, m/s.
const SOUND_SPEED_M_S: f64 = 1500.0;

/// Height of the legend strip and the lanes, px at the reference width.
const LANES_HEIGHT: u32 = 420;

/// Height of each panel below the lanes (range, SINR), px at the reference width.
const PANEL_HEIGHT: u32 = 230;

/// Width of the lanes' label area (and so of every panel's), px at the reference width.
const LABEL_WIDTH: f64 = 270.0;

/// One message of `links.csv`, as drawn.
#[derive(Debug, Clone)]
struct Msg {
    sensor: bool,
    offered: f64,
    tx: Option<(f64, f64)>,
    fate: String,
    cause: String,
    /// When it arrived, s (`arrive_s`; `None` if it never did).
    arrive: Option<f64>,
    /// Range from the vehicle's modem to the station's, m (`range_m`; `None` on a link
    /// without geometry).
    range: Option<f64>,
    /// SINR at the receiver, dB (`sinr_db`; `None` without a physical layer).
    sinr: Option<f64>,
}

/// What a panel below the lanes shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Quantity {
    /// `range_m`, drawn in km.
    Range,
    /// `sinr_db`.
    Sinr,
}

impl Quantity {
    /// The value drawn for `m`, if it has one.
    fn of(self, m: &Msg) -> Option<f64> {
        match self {
            Quantity::Range => m.range.map(|r| r / 1000.0),
            Quantity::Sinr => m.sinr,
        }
    }

    fn desc(self) -> &'static str {
        match self {
            Quantity::Range => "range [km]",
            Quantity::Sinr => "SINR [dB]",
        }
    }
}

/// The timeline figure of one run.
pub struct TimelineFigure {
    msgs: Vec<Msg>,
    /// Propagation delay of the sensor and actuator links, s.
    prop: [f64; 2],
    /// Speed of sound of the sensor and actuator links, m/s.
    sound: [f64; 2],
    /// (sensor slot, actuator slot) lengths, s, on a TDMA pair.
    tdma: Option<(f64, f64)>,
    window: (f64, f64),
}

/// Column `name` of `t` as numbers, `None` for an empty field; all `None` if the file
/// has no such column (runs written before it existed).
fn optional(t: &Table, name: &str) -> Result<Vec<Option<f64>>> {
    if !t.has(name) {
        return Ok(vec![None; t.len()]);
    }
    Ok(t.f64s(name)?
        .into_iter()
        .map(|v| v.is_finite().then_some(v))
        .collect())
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
        let arrive = optional(&t, "arrive_s")?;
        let range = optional(&t, "range_m")?;
        let sinr = optional(&t, "sinr_db")?;
        let msgs: Vec<Msg> = (0..t.len())
            .map(|k| Msg {
                sensor: link[k] == "sensor",
                offered: offered[k],
                tx: (start[k].is_finite() && end[k].is_finite()).then(|| (start[k], end[k])),
                fate: fate[k].clone(),
                cause: cause[k].clone(),
                arrive: arrive[k],
                range: range[k],
                sinr: sinr[k],
            })
            .collect();
        let scenario = Scenario::from_file(dir.join("scenario.toml")).ok();
        let link_cfg = |id| scenario.as_ref().and_then(|s| s.link(id).ok());
        let prop = |id| link_cfg(id).map_or(0.0, |c| c.propagation.delay_s());
        let sound = |id| {
            link_cfg(id)
                .and_then(|c| c.propagation.sound_speed_m_s())
                .unwrap_or(SOUND_SPEED_M_S)
        };
        let tdma = scenario.as_ref().and_then(|s| match s.medium() {
            Ok(Medium::Tdma(t)) => {
                Some((t.sensor_slot.as_secs_f64(), t.actuator_slot.as_secs_f64()))
            }
            _ => None,
        });
        let mut fig = Self {
            msgs,
            prop: [prop(LinkId::Sensor), prop(LinkId::Actuator)],
            sound: [sound(LinkId::Sensor), sound(LinkId::Actuator)],
            tdma,
            window: (0.0, 1e-3),
        };
        let mut starts: Vec<f64> = fig.msgs.iter().filter_map(|m| m.tx.map(|x| x.0)).collect();
        starts.sort_by(f64::total_cmp);
        let last = fig
            .msgs
            .iter()
            .map(|m| m.tx.map_or(m.offered, |x| x.1))
            .fold(0.0, f64::max);
        // The longest delay drawn: the scenario's, or a message's own on a geometry link.
        let reach = fig
            .msgs
            .iter()
            .filter(|m| m.range.is_some())
            .map(|m| fig.delay(m))
            .fold(fig.prop[0].max(fig.prop[1]), f64::max);
        let end = starts
            .get(MAX_TRANSMISSIONS)
            .copied()
            .unwrap_or(last + reach);
        fig.window = (0.0, end.max(1e-3));
        Ok(Some(fig))
    }

    /// The delay from the start (and end) of `m`'s transmission to the start (and end)
    /// of its reception bar, s: its own on a geometry link (a row with `range_m`), from
    /// its arrival or else from its range; the scenario's propagation otherwise.
    fn delay(&self, m: &Msg) -> f64 {
        let k = usize::from(!m.sensor);
        match (m.range, m.arrive, m.tx) {
            (Some(_), Some(a), Some((_, e))) => a - e,
            (Some(r), _, _) => r / self.sound[k],
            _ => self.prop[k],
        }
    }

    /// The panels drawn below the lanes: the range and the SINR, for those some row has.
    fn panels(&self) -> Vec<Quantity> {
        [Quantity::Range, Quantity::Sinr]
            .into_iter()
            .filter(|q| self.msgs.iter().any(|m| q.of(m).is_some()))
            .collect()
    }

    /// Whether the legend names SNR losses: the run has a physical layer (some SINR) or
    /// lost a message to the SNR.
    fn snr_in_legend(&self) -> bool {
        self.msgs
            .iter()
            .any(|m| m.sinr.is_some() || (m.fate == "lost" && m.cause == "snr"))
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
        ("lost", "snr") => PURPLE,
        ("lost", _) => GREY,
        _ => ORANGE,
    }
}

/// The colour of a link's dots in the panels below the lanes.
fn link_colour(sensor: bool) -> RGBColor {
    if sensor {
        INK
    } else {
        SKY
    }
}

impl Figure for TimelineFigure {
    fn stem(&self) -> String {
        "fig8_link_timeline".into()
    }

    fn base_size(&self) -> (u32, u32) {
        let panels = self.panels().len() as u32;
        (1050, LANES_HEIGHT + PANEL_HEIGHT * panels)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, st: &Style) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let panels = self.panels();
        if panels.is_empty() {
            return self.draw_lanes(root, st);
        }
        let (lanes, below) = root.split_vertically(st.px(f64::from(LANES_HEIGHT)));
        self.draw_lanes(&lanes, st)?;
        let areas = below.split_evenly((panels.len(), 1));
        for (k, (area, q)) in areas.iter().zip(&panels).enumerate() {
            self.draw_panel(area, st, *q, k == 0, k + 1 == panels.len())?;
        }
        Ok(())
    }
}

impl TimelineFigure {
    /// The legend strip and the four lanes, into `root`.
    fn draw_lanes<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        st: &Style,
    ) -> Result<()>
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
        // The legend, one swatch per fate, in a strip above the chart (shorter names when
        // SNR losses make six).
        let legend: &[(RGBColor, &str)] = if self.snr_in_legend() {
            &[
                (BLUE, "transmission"),
                (GREEN, "received"),
                (VERMILLION, "lost: deaf"),
                (PURPLE, "lost: SNR"),
                (GREY, "lost: channel"),
                (ORANGE, "dropped: queue"),
            ]
        } else {
            &[
                (BLUE, "transmission"),
                (GREEN, "received"),
                (VERMILLION, "lost: deaf"),
                (GREY, "lost on the channel"),
                (ORANGE, "dropped in the queue"),
            ]
        };
        let sw = st.pxi(8.0);
        let mut x = st.pxi(24.0);
        let y = st.pxi(22.0);
        let font = st.legend_font();
        for &(c, name) in legend {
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
            .y_label_area_size(st.px(LABEL_WIDTH))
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
            let (tx_lane, rx_lane) = if m.sensor {
                (VEHICLE_TX, CONTROLLER_RX)
            } else {
                (CONTROLLER_TX, VEHICLE_RX)
            };
            match m.tx {
                Some((s, e)) if s < t1 => {
                    let e_vis = e.max(s + (t1 - t0) * 1e-3);
                    bars.push(Rectangle::new(
                        [(s, tx_lane - h), (e_vis.min(t1), tx_lane + h)],
                        BLUE.mix(0.85).filled(),
                    ));
                    let prop = self.delay(m);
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

    /// One panel below the lanes: `q` of each transmitted message against its
    /// `tx_start_s`, over the lanes' window and with their label width, so that the time
    /// axes line up. The link legend goes into the label area of the `first` panel; the
    /// time axis is described under the `last`.
    fn draw_panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        st: &Style,
        q: Quantity,
        first: bool,
        last: bool,
    ) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let (t0, t1) = self.window;
        // (t, value, sensor link, delivered)
        let pts: Vec<(f64, f64, bool, bool)> = self
            .msgs
            .iter()
            .filter_map(|m| {
                let (s, _) = m.tx?;
                let v = q.of(m)?;
                (s < t1).then_some((s, v, m.sensor, m.fate == "delivered"))
            })
            .collect();
        let (lo, hi) = pts
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p.1), hi.max(p.1))
            });
        let mut chart = ChartBuilder::on(area)
            .margin(st.px(12.0))
            .x_label_area_size(st.px(if last { 62.0 } else { 40.0 }))
            .y_label_area_size(st.px(LABEL_WIDTH))
            .build_cartesian_2d(t0..t1, padded(lo, hi))?;
        let mut mesh = chart.configure_mesh();
        mesh.disable_x_mesh()
            .y_desc(q.desc())
            .x_label_formatter(&tick)
            .y_labels(4)
            .y_label_formatter(&tick)
            .label_style(st.tick_font())
            .axis_desc_style(st.label_font())
            .bold_line_style(GREY.mix(0.2))
            .light_line_style(TRANSPARENT);
        if last {
            mesh.x_desc("t [s]");
        }
        mesh.draw()?;
        // A dot per message; a lost one is hollowed out to a ring.
        let (r, hole) = (st.px(5.0), st.px(3.0));
        chart.draw_series(
            pts.iter()
                .map(|&(t, v, sensor, _)| Circle::new((t, v), r, link_colour(sensor).filled())),
        )?;
        chart.draw_series(
            pts.iter()
                .filter(|p| !p.3)
                .map(|&(t, v, _, _)| Circle::new((t, v), hole, WHITE.filled())),
        )?;
        if first {
            // The link legend, in the label area between the axis description and the
            // tick labels: a filled dot per link, and an open one for a lost message.
            let lost = pts.iter().any(|p| !p.3);
            let mut entries = vec![
                (link_colour(true), false, "sensor"),
                (link_colour(false), false, "actuator"),
            ];
            if lost {
                entries.push((GREY, true, "not delivered"));
            }
            let font = st.legend_font();
            let x = st.pxi(72.0);
            let mut y = st.pxi(30.0);
            for (c, ring, name) in entries {
                area.draw(&Circle::new((x, y), r, c.filled()))?;
                if ring {
                    area.draw(&Circle::new((x, y), hole, WHITE.filled()))?;
                }
                area.draw(&Text::new(
                    name,
                    (x + st.pxi(14.0), y - st.pxi(12.0)),
                    font.clone(),
                ))?;
                y += st.pxi(30.0);
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use anyhow::anyhow;

    const OLD_HEADER: &str =
        "link,id,offered_s,tx_start_s,tx_end_s,fate,cause,arrive_s,latency_s,payload_bytes,air_bits";
    const NEW_COLUMNS: &str = ",range_m,rl_db,noise_db,sinr_db,per";

    /// The rows common to every file: delivered, lost to deafness, lost on the channel,
    /// dropped in the queue (old columns only).
    const OLD_ROWS: [&str; 4] = [
        "sensor,0,0.0,0.0,0.4,delivered,,1.5,1.5,133,2048",
        "actuator,0,1.2,1.2,1.6,lost,deaf,,,253,2048",
        "sensor,1,2.4,2.4,2.8,lost,channel,,,133,2048",
        "sensor,2,3.6,,,dropped,overflow,,,133,2048",
    ];

    /// A run folder holding `links` as its links.csv (no scenario.toml).
    fn run_dir(links: &str) -> Result<tempfile::TempDir> {
        let d = tempfile::tempdir()?;
        std::fs::write(d.path().join("links.csv"), links)?;
        Ok(d)
    }

    fn old_csv() -> String {
        format!("{OLD_HEADER}\n{}\n", OLD_ROWS.join("\n"))
    }

    /// The same rows with the new columns present and empty (a fixed-delay link).
    fn empty_new_csv() -> String {
        let rows: Vec<String> = OLD_ROWS.iter().map(|r| format!("{r},,,,,")).collect();
        format!("{OLD_HEADER}{NEW_COLUMNS}\n{}\n", rows.join("\n"))
    }

    /// A geometry link: ranges on every transmitted row, SINRs where `sinr`, and an SNR
    /// loss.
    fn geometry_csv(sinr: bool) -> String {
        let s = |v: &str| if sinr { v.to_string() } else { String::new() };
        let rows = [
            format!(
                "sensor,0,0.0,0.0,0.4,delivered,,2.4,2.4,133,2048,3000,115,82,{},0",
                s("31")
            ),
            "actuator,0,1.2,1.2,1.6,lost,deaf,,,253,2048,3003,115,82,,".to_string(),
            format!(
                "sensor,1,2.4,2.4,2.8,lost,snr,,,133,2048,3006,115,82,{},1",
                s("4")
            ),
            "sensor,2,3.6,,,dropped,overflow,,,133,2048,,,,,".to_string(),
        ];
        format!("{OLD_HEADER}{NEW_COLUMNS}\n{}\n", rows.join("\n"))
    }

    fn figure(links: &str) -> Result<TimelineFigure> {
        let d = run_dir(links)?;
        TimelineFigure::of_run(d.path())?.ok_or_else(|| anyhow!("no timeline"))
    }

    /// `fig` drawn at the default width into an RGB buffer, as `render` draws a PNG.
    fn pixels(fig: &TimelineFigure) -> Result<((u32, u32), Vec<u8>)> {
        super::super::style::register_fonts()?;
        let st = Style::default();
        let size = st.size(fig.base_size());
        let mut buf = vec![0u8; (size.0 * size.1 * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
            root.fill(&WHITE)?;
            fig.draw(&root, &st.on_bitmap(true))?;
            root.present()?;
        }
        Ok((size, buf))
    }

    fn has_colour(buf: &[u8], c: RGBColor) -> bool {
        buf.chunks_exact(3).any(|p| p == [c.0, c.1, c.2])
    }

    #[test]
    fn parses_links_with_and_without_the_new_columns() -> Result<()> {
        for csv in [old_csv(), empty_new_csv()] {
            let fig = figure(&csv)?;
            assert_eq!(fig.msgs.len(), 4);
            assert!(fig
                .msgs
                .iter()
                .all(|m| m.range.is_none() && m.sinr.is_none()));
            assert_eq!(fig.msgs[0].arrive, Some(1.5));
            assert_eq!(fig.msgs[1].arrive, None);
            assert_eq!(fig.msgs[3].tx, None);
            assert!(fig.panels().is_empty());
            assert!(!fig.snr_in_legend());
        }
        let fig = figure(&geometry_csv(true))?;
        assert_eq!(fig.msgs[0].range, Some(3000.0));
        assert_eq!(fig.msgs[0].sinr, Some(31.0));
        assert_eq!(fig.msgs[1].sinr, None);
        assert_eq!(fig.msgs[3].range, None);
        assert_eq!(fig.panels(), vec![Quantity::Range, Quantity::Sinr]);
        assert!(fig.snr_in_legend());
        assert_eq!(
            figure(&geometry_csv(false))?.panels(),
            vec![Quantity::Range]
        );
        Ok(())
    }

    #[test]
    fn fixed_links_keep_the_scenario_delay_and_geometry_links_their_own() -> Result<()> {
        // Without range_m, every bar is shifted by the scenario's delay (here none, as
        // there is no scenario.toml), whatever arrive_s says: the old code path.
        let fig = figure(&empty_new_csv())?;
        for m in &fig.msgs {
            assert_eq!(fig.delay(m), fig.prop[usize::from(!m.sensor)]);
        }
        assert_eq!(fig.delay(&fig.msgs[0]), 0.0);
        // With it, a delivered message's bar ends at its arrival, a lost one is shifted
        // by range / 1500 m/s.
        let fig = figure(&geometry_csv(true))?;
        assert_eq!(fig.sound, [SOUND_SPEED_M_S; 2]);
        let m = &fig.msgs[0];
        assert!((0.4 + fig.delay(m) - 2.4).abs() < 1e-12);
        assert!((fig.delay(&fig.msgs[1]) - 3003.0 / 1500.0).abs() < 1e-12);
        assert!((fig.delay(&fig.msgs[2]) - 3006.0 / 1500.0).abs() < 1e-12);
        // The window reaches the last reception.
        assert!(fig.window.1 >= 2.8 + 3006.0 / 1500.0);
        Ok(())
    }

    #[test]
    fn reads_the_sound_speed_of_the_scenario() -> Result<()> {
        let d = run_dir(&geometry_csv(true))?;
        let scenario = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/acoustic-range.toml"),
        )?
        .replace(
            "propagation = { kind = \"geometry\" }",
            "propagation = { kind = \"geometry\", sound_speed_m_s = 1480.0 }",
        );
        assert!(
            scenario.contains("1480"),
            "acoustic-range.toml changed its propagation"
        );
        std::fs::write(d.path().join("scenario.toml"), scenario)?;
        let fig = TimelineFigure::of_run(d.path())?.ok_or_else(|| anyhow!("no timeline"))?;
        assert_eq!(fig.sound, [1480.0; 2]);
        assert!(fig.tdma.is_some());
        assert!((fig.delay(&fig.msgs[1]) - 3003.0 / 1480.0).abs() < 1e-12);
        Ok(())
    }

    #[test]
    fn grows_only_with_range_data_and_draws() -> Result<()> {
        let old = figure(&old_csv())?;
        let empty = figure(&empty_new_csv())?;
        assert_eq!(old.base_size(), (1050, LANES_HEIGHT));
        assert_eq!(empty.base_size(), (1050, LANES_HEIGHT));
        let (size, old_px) = pixels(&old)?;
        let (_, empty_px) = pixels(&empty)?;
        assert_eq!(size, (1050, 420));
        // Empty new columns draw the very pixels of a file without them, and neither
        // names SNR losses.
        assert!(
            old_px == empty_px,
            "empty range/SINR columns changed the figure"
        );
        assert!(!has_colour(&old_px, PURPLE));
        assert!(has_colour(&old_px, VERMILLION) && !has_colour(&old_px, SKY));

        let range_only = figure(&geometry_csv(false))?;
        assert_eq!(range_only.base_size(), (1050, LANES_HEIGHT + PANEL_HEIGHT));
        let both = figure(&geometry_csv(true))?;
        assert_eq!(both.base_size(), (1050, LANES_HEIGHT + 2 * PANEL_HEIGHT));
        for fig in [&range_only, &both] {
            let (_, px) = pixels(fig)?;
            // The SNR swatch in the legend, and the links' dots below the lanes.
            assert!(has_colour(&px, PURPLE));
            assert!(has_colour(&px, INK) && has_colour(&px, SKY));
        }
        Ok(())
    }
}
