//! `capacity.png` of `murmur capacity` ([`crate::capacity`]): two panels side by side,
//! 2100 × 850 px.
//!
//! - (a) vehicles held (the mean over the seeds) against fleet size, one line per rule and MAC
//!   (a colour per rule; the first MAC solid with points, the second dashed, the others
//!   dotted),
//!   with the dashed diagonal where every vehicle holds (lines that coincide stay visible:
//!   each is drawn wider than the next);
//! - (b) transmit energy per vehicle (its modem and its controller's) against fleet size,
//!   one line per rule and MAC (absent without a modem power).

use super::panel::{Mark, Panel, Series};
use super::style::{Style, CYCLE, GREY};
use super::{render, Figure, Format};
use crate::capacity::Capacity;
use anyhow::{Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// The figure's file name without extension.
pub const STEM: &str = "capacity";

/// One line: its name, (N, vehicles held), (N, J per vehicle), its rule's colour index and
/// its MAC's mark (the first MAC solid with points, the second dashed, the others dotted).
type RuleLine = (String, Vec<(f64, f64)>, Vec<(f64, f64)>, usize, Mark);

#[derive(Debug, Clone)]
struct CapacityFigure {
    title: String,
    lines: Vec<RuleLine>,
    largest: f64,
}

/// The index of `x` in `seen`, appended if new.
fn index_of<'a>(seen: &mut Vec<&'a str>, x: &'a str) -> usize {
    match seen.iter().position(|s| *s == x) {
        Some(i) => i,
        None => {
            seen.push(x);
            seen.len() - 1
        }
    }
}

/// Draw `c` into `out/capacity.png`; returns the file written.
pub fn plot_capacity(out: &Path, c: &Capacity, scenario: &str, st: &Style) -> Result<PathBuf> {
    let mut lines: Vec<RuleLine> = Vec::new();
    let (mut rules, mut macs) = (Vec::new(), Vec::new());
    for cell in &c.cells {
        let name = c.line_name(&cell.rule, cell.mac);
        let k = match lines.iter().position(|l| l.0 == name) {
            Some(k) => k,
            None => {
                let colour = index_of(&mut rules, cell.rule.as_str());
                let mark = match index_of(&mut macs, cell.mac) {
                    0 => Mark::LinePoints,
                    1 => Mark::Dashed,
                    _ => Mark::Dotted,
                };
                lines.push((name, Vec::new(), Vec::new(), colour, mark));
                lines.len() - 1
            }
        };
        let n = cell.vehicles as f64;
        lines[k].1.push((n, cell.held_share * n));
        if let Some(e) = cell.tx_energy_per_vehicle_j {
            lines[k].2.push((n, e));
        }
    }
    let largest = c.cells.iter().map(|c| c.vehicles).max().unwrap_or(1) as f64;
    // Each line's name carries its largest fleet held (the title would not hold them all).
    for l in &c.largest_held {
        let name = c.line_name(&l.rule, l.mac);
        if let Some(line) = lines.iter_mut().find(|x| x.0 == name) {
            line.0 = format!("{name} (largest held {})", l.vehicles);
        }
    }
    let fig = CapacityFigure {
        title: format!("How many vehicles one channel carries: {scenario}"),
        lines,
        largest,
    };
    let files = render(&fig, out, Format::Png, st)?;
    files
        .into_iter()
        .next()
        .context("the figure was not written")
}

impl CapacityFigure {
    fn panels(&self, st: &Style) -> (Panel, Panel) {
        let x = 0.5..self.largest + 0.5;
        let mut held = vec![Series::new(
            vec![(0.5, 0.5), (self.largest + 0.5, self.largest + 0.5)],
            st.thin(GREY),
            Mark::Dashed,
        )
        .label("every vehicle held")];
        let mut energy = Vec::new();
        for (rule, h, e, colour, mark) in &self.lines {
            let (c, mark) = (CYCLE[colour % CYCLE.len()], *mark);
            held.push(Series::new(h.clone(), st.line(c), mark).label(rule.clone()));
            if !e.is_empty() {
                energy.push(Series::new(e.clone(), st.line(c), mark).label(rule.clone()));
            }
        }
        let mut a = Panel::new("(a)", "vehicles in the fleet", "vehicles held (mean)", held)
            .x_range(x.clone())
            .legend_at(SeriesLabelPosition::UpperLeft);
        a.y_range = Some(0.0..self.largest + 0.5);
        let b = Panel::new(
            "(b)",
            "vehicles in the fleet",
            "transmit energy per vehicle [J]",
            energy,
        )
        .x_range(x);
        (a, b)
    }
}

impl Figure for CapacityFigure {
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
        let (a, b) = self.panels(st);
        a.draw(&left, st)?;
        b.draw(&right, st)?;
        Ok(())
    }
}
