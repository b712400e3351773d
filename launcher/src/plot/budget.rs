//! `link_budget.png` of `murmur budget` ([`crate::budget`]): two panels side by side,
//! 2100 × 850 px (two paper columns at 300 dpi).
//!
//! - (a) the PER of one packet against range, one line per preset, on a log axis from
//!   1e−12 to 1 (a PER below 1e−12, including 0, is drawn at 1e−12, labelled ≤1e-12);
//! - (b) the one-way delay range / sound speed against range, one line per preset (the
//!   same for every preset: the lines coincide, each drawn wider than the next).
//!
//! The title names the wind, the shipping and how the noise was taken over the band.

use super::panel::{legend_line, padded, tick, Mark, Panel, Series};
use super::style::{Style, CYCLE, GREY};
use super::{render, Figure, Format};
use crate::budget::BudgetRow;
use anyhow::{Context, Result};
use murmur_common::channel::phy::{NoiseBand, WaterConfig};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// The smallest PER drawn (log axis floor).
pub const PER_FLOOR: f64 = 1e-12;

/// The figure's file name without extension.
pub const STEM: &str = "link_budget";

/// One preset's points: (range km, PER) and (range km, delay s).
#[derive(Debug, Clone)]
struct Line {
    preset: String,
    per: Vec<(f64, f64)>,
    delay: Vec<(f64, f64)>,
}

/// The figure.
#[derive(Debug, Clone)]
struct BudgetFigure {
    title: String,
    sound_speed_m_s: f64,
    lines: Vec<Line>,
}

/// Draw `rows` (their delays at `sound_speed_m_s`) into `out/link_budget.png`; returns
/// the file written.
pub fn plot_budget(
    out: &Path,
    rows: &[BudgetRow],
    water: &WaterConfig,
    sound_speed_m_s: f64,
    st: &Style,
) -> Result<PathBuf> {
    let mut lines: Vec<Line> = Vec::new();
    for r in rows {
        let k = match lines.iter().position(|l| l.preset == r.preset) {
            Some(k) => k,
            None => {
                lines.push(Line {
                    preset: r.preset.clone(),
                    per: Vec::new(),
                    delay: Vec::new(),
                });
                lines.len() - 1
            }
        };
        let l = &mut lines[k];
        l.per.push((r.range_km, r.budget.per.clamp(PER_FLOOR, 1.0)));
        l.delay.push((r.range_km, r.delay_s));
    }
    for l in &mut lines {
        l.per.sort_by(|a, b| a.0.total_cmp(&b.0));
        l.delay.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    let noise = match water.noise_band {
        NoiseBand::Integrated => "noise integrated over the band",
        NoiseBand::Carrier => "noise at the carrier × band (ns-3)",
    };
    let fig = BudgetFigure {
        title: format!(
            "Link budget against range: wind {} m/s, shipping {}, {noise}; mean SNR, no fading",
            water.wind_m_s, water.shipping
        ),
        sound_speed_m_s,
        lines,
    };
    let files = render(&fig, out, Format::Png, st)?;
    files
        .into_iter()
        .next()
        .context("the figure was not written")
}

/// A tick of the PER axis (which is log10 PER): `1`, `1e-3`, … every third decade,
/// `≤1e-12` at the floor, nothing between (those decades get a grid line only).
fn per_tick(v: &f64) -> String {
    let e = v.round();
    if (v - e).abs() > 1e-6 || e % 3.0 != 0.0 {
        String::new()
    } else if e >= 0.0 {
        "1".into()
    } else if e <= PER_FLOOR.log10() {
        format!("≤1e{e}")
    } else {
        format!("1e{e}")
    }
}

impl BudgetFigure {
    fn x_range(&self) -> std::ops::Range<f64> {
        let (lo, hi) = self
            .lines
            .iter()
            .flat_map(|l| l.per.iter().map(|p| p.0))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(x), b.max(x))
            });
        let lo = if lo.is_finite() { lo.min(0.0) } else { 0.0 };
        padded(lo, hi)
    }

    /// Panel (a): PER on a log axis.
    fn draw_per<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>, st: &Style) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let mut chart = ChartBuilder::on(area)
            .margin_top(st.px(44.0))
            .margin_right(st.px(28.0))
            .margin_left(st.px(8.0))
            .margin_bottom(st.px(12.0))
            .x_label_area_size(st.px(70.0))
            .y_label_area_size(st.px(118.0))
            .build_cartesian_2d(self.x_range(), (PER_FLOOR.log10() - 0.4)..0.4)?;
        st.grid_mesh(
            chart
                .configure_mesh()
                .x_desc("range [km]")
                .y_desc("PER of one packet (mean SNR)")
                .x_labels(7)
                // One key point per decade: 13 decades, labelled every third.
                .y_labels(14)
                .x_label_formatter(&tick)
                .y_label_formatter(&per_tick),
        )
        .draw()?;
        for (n, l) in self.lines.iter().enumerate() {
            let style = st.line(CYCLE[n % CYCLE.len()]);
            let r = st.px(6.0);
            let pts: Vec<(f64, f64)> = l.per.iter().map(|&(x, p)| (x, p.log10())).collect();
            chart.draw_series(
                pts.iter()
                    .map(|&(x, y)| Circle::new((x, y), r, style.filled())),
            )?;
            chart
                .draw_series(st.polyline(&pts, style))?
                .label(l.preset.as_str())
                .legend(legend_line::<DB>(st, style, Mark::Line));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .label_font(st.legend_font())
            .legend_area_size(st.px(52.0))
            .margin(st.px(10.0))
            .background_style(WHITE.mix(0.85))
            .border_style(GREY.stroke_width(st.px(1.0)))
            .draw()?;
        area.draw(&Text::new(
            "(a)",
            (st.pxi(10.0), st.pxi(8.0)),
            st.title_font(),
        ))?;
        Ok(())
    }

    /// Panel (b): one-way delay. The presets' lines coincide, so each is drawn wider than
    /// the next (the first widest) and all stay visible.
    fn delay_panel(&self, st: &Style) -> Panel {
        let n_lines = self.lines.len();
        let series = self
            .lines
            .iter()
            .enumerate()
            .map(|(n, l)| {
                let width = 3.0 + 2.5 * (n_lines - 1 - n) as f64;
                let style = ShapeStyle::from(CYCLE[n % CYCLE.len()]).stroke_width(st.px(width));
                Series::new(l.delay.clone(), style, Mark::Line).label(l.preset.as_str())
            })
            .collect();
        let hi = self
            .lines
            .iter()
            .flat_map(|l| l.delay.iter().map(|p| p.1))
            .fold(0.0, f64::max);
        let mut p = Panel::new(
            "(b)",
            "range [km]",
            &format!("one-way delay = range / {} m/s [s]", self.sound_speed_m_s),
            series,
        )
        .x_range(self.x_range())
        .legend_at(SeriesLabelPosition::UpperLeft);
        p.y_range = Some(0.0..padded(0.0, hi).end);
        p
    }
}

impl Figure for BudgetFigure {
    fn stem(&self) -> String {
        STEM.into()
    }

    fn base_size(&self) -> (u32, u32) {
        (2100, 850)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, st: &Style) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let body = root.titled(&self.title, st.title_font())?;
        let (left, right) = body.split_horizontally(body.dim_in_pixel().0 / 2);
        self.draw_per(&left, st)?;
        self.delay_panel(st).draw(&right, st)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn per_ticks_are_powers_of_ten() {
        assert_eq!(per_tick(&0.0), "1");
        assert_eq!(per_tick(&-3.0), "1e-3");
        assert_eq!(per_tick(&-4.0), "");
        assert_eq!(per_tick(&-3.5), "");
        assert_eq!(per_tick(&-12.0), "≤1e-12");
    }
}
