//! The figure of a Monte-Carlo sweep: each point of `grid.csv` (one draw of the sampled
//! keys) as a dot over two sampled keys, coloured by whether the funnel held.
//!
//! # Which two keys
//!
//! `--x KEY` / `--y KEY` pick them (any point column). Otherwise the two sampled keys
//! with the most **influence** on success, ranked by the spread of the success rate
//! over the key's quintiles: the valid points (those that ran) are sorted by the key's
//! value and cut into 5 bins of equal count (fewer with under 50 points, at least 10
//! points a bin, never fewer than 2 bins), the success rate of each bin is taken, and the
//! influence is the largest minus the smallest of those rates, 0 (no effect at this
//! resolution) to 1 (success in one bin, failure in another). Unlike a correlation it
//! also sees an effect that is not monotonic (failure at both ends of an initial error,
//! or at both sides of a heading). Ties keep the keys' order. The ranking is written to
//! `figures/influence.csv` (`key`, `influence`, `bins`, `points`) and the figure's axes
//! show each key's influence.
//!
//! # The figure
//!
//! `scatter_success[_GROUP]` (1050 × 900; one per combination of the sweep's grid
//! columns, named as the heatmaps are): a filled blue dot where the funnel held in every
//! seed, a vermillion cross where it was left in every seed, an orange dot where the
//! seeds disagree, and a small grey ring where the draw is not a valid scenario (e.g. an
//! initial error outside the funnel at t = 0). With a single sampled key and no `--y`,
//! the y axis is the success rate itself.

use super::panel::{padded, tick};
use super::style::{Style, BLUE, GREY, ORANGE, VERMILLION};
use super::sweep::{axis_desc, check_axes, groups, point_columns, varies, Axes};
use super::table::Table;
use super::Figure;
use anyhow::{bail, Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// How much one sampled key moves the success rate (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Influence {
    /// The key.
    pub key: String,
    /// Largest minus smallest success rate over its bins (NaN with too few points).
    pub influence: f64,
    /// Bins used.
    pub bins: usize,
    /// Valid points used.
    pub points: usize,
}

/// The spread of the success rate over equal-count bins of `x` (see the module docs),
/// with the number of bins; `None` with fewer than 4 points.
pub fn influence(x: &[f64], success: &[f64]) -> Option<(f64, usize)> {
    let mut pts: Vec<(f64, f64)> = x
        .iter()
        .zip(success)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(a, b)| (*a, *b))
        .collect();
    let n = pts.len();
    if n < 4 {
        return None;
    }
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let bins = (n / 10).clamp(2, 5);
    let rates: Vec<f64> = (0..bins)
        .map(|b| {
            let (lo, hi) = (b * n / bins, (b + 1) * n / bins);
            pts[lo..hi].iter().map(|p| p.1).sum::<f64>() / (hi - lo) as f64
        })
        .collect();
    let max = rates.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let min = rates.iter().copied().fold(f64::INFINITY, f64::min);
    Some((max - min, bins))
}

/// Rank the sampled keys of `grid` by influence, most first (ties in key order).
fn rank(grid: &Table, sampled: &[String]) -> Result<Vec<Influence>> {
    let success = grid.f64s("funnel_success_rate")?;
    let mut out = Vec::new();
    for key in sampled {
        let x = grid.f64s(key)?;
        let points = x
            .iter()
            .zip(&success)
            .filter(|(a, b)| a.is_finite() && b.is_finite())
            .count();
        let (influence, bins) = influence(&x, &success).unwrap_or((f64::NAN, 0));
        out.push(Influence {
            key: key.clone(),
            influence,
            bins,
            points,
        });
    }
    // A stable sort keeps the keys' order among equals; NaN (too few points) last.
    out.sort_by(|a, b| {
        let (x, y) = (a.influence, b.influence);
        match (x.is_nan(), y.is_nan()) {
            (false, false) => y.total_cmp(&x),
            (a, b) => a.cmp(&b),
        }
    });
    Ok(out)
}

/// Write the ranking to `out/influence.csv`.
pub(super) fn write_influence(out: &Path, ranking: &[Influence]) -> Result<PathBuf> {
    let path = out.join("influence.csv");
    let mut w =
        csv::Writer::from_path(&path).with_context(|| format!("writing {}", path.display()))?;
    w.write_record(["key", "influence", "bins", "points"])?;
    for r in ranking {
        let inf = if r.influence.is_finite() {
            format!("{:.4}", r.influence)
        } else {
            String::new()
        };
        w.write_record([r.key.clone(), inf, r.bins.to_string(), r.points.to_string()])?;
    }
    w.flush()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}

/// A point's outcome over its seeds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Outcome {
    Held,
    Left,
    Mixed,
    Invalid,
}

/// One scatter figure.
#[derive(Debug, Clone)]
pub(super) struct Scatter {
    stem: String,
    title: String,
    x_desc: String,
    y_desc: String,
    /// The points with their outcome.
    pts: Vec<(f64, f64, Outcome)>,
}

/// The scatters of a Monte-Carlo `grid` (one per combination of its grid columns) and
/// the influence ranking of its `sampled` keys.
pub(super) fn scatters(
    grid: &Table,
    keys: &[String],
    sampled: &[String],
    axes: &Axes,
) -> Result<(Vec<Scatter>, Vec<Influence>)> {
    grid.require(&["runs", "funnel_success_rate"])?;
    let columns = point_columns(grid, keys);
    check_axes(axes, &columns, grid.path())?;
    let missing: Vec<&String> = sampled.iter().filter(|k| !grid.has(k)).collect();
    if !missing.is_empty() {
        bail!(
            "{}: the sampled keys {missing:?} named by sweep.toml have no column",
            grid.path().display()
        );
    }
    let ranking = rank(grid, sampled)?;
    let influence_of = |k: &str| {
        ranking
            .iter()
            .find(|r| r.key == k)
            .filter(|r| r.influence.is_finite())
            .map(|r| r.influence)
    };
    let ranked: Vec<&String> = ranking.iter().map(|r| &r.key).collect();
    let x = match &axes.x {
        Some(x) => x.clone(),
        None => ranked
            .iter()
            .find(|k| Some(**k) != axes.y.as_ref())
            .map(|k| (*k).clone())
            .context("no sampled key to draw")?,
    };
    let y = match &axes.y {
        Some(y) => Some(y.clone()),
        None => ranked.iter().find(|k| ***k != x).map(|k| (*k).clone()),
    };
    let desc = |c: &str| match influence_of(c) {
        Some(i) => format!("{} (influence {i:.2})", axis_desc(c)),
        None => axis_desc(c),
    };
    let xs = grid.f64s(&x)?;
    let success = grid.f64s("funnel_success_rate")?;
    let ys = match &y {
        Some(y) => grid.f64s(y)?,
        None => success.clone(),
    };
    let runs = grid.f64s("runs")?;
    let outcome = |k: usize| {
        if runs[k] == 0.0 || !success[k].is_finite() {
            Outcome::Invalid
        } else if success[k] >= 1.0 {
            Outcome::Held
        } else if success[k] <= 0.0 {
            Outcome::Left
        } else {
            Outcome::Mixed
        }
    };
    // The grid columns (link grid, --vary keys) split the figure; the sampled keys do not.
    let split: Vec<String> = columns
        .iter()
        .filter(|c| !sampled.contains(c) && **c != x && Some(*c) != y.as_ref() && varies(grid, c))
        .cloned()
        .collect();
    let chosen = axes.x.is_some() || axes.y.is_some();
    let mut out = Vec::new();
    for (suffix, note, rows) in groups(grid, &split) {
        let pts = rows
            .iter()
            .map(|&k| (xs[k], ys[k], outcome(k)))
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        let what = if chosen {
            "funnel success"
        } else {
            "funnel success over the most influential sampled keys"
        };
        out.push(Scatter {
            stem: format!("scatter_success{suffix}"),
            title: if note.is_empty() {
                what.to_string()
            } else {
                format!("{what}, {note}")
            },
            x_desc: desc(&x),
            y_desc: y.as_deref().map_or("funnel success rate".into(), desc),
            pts,
        });
    }
    Ok((out, ranking))
}

impl Figure for Scatter {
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
        let extent = |f: fn(&(f64, f64, Outcome)) -> f64| {
            self.pts
                .iter()
                .map(f)
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                    (lo.min(v), hi.max(v))
                })
        };
        let (x0, x1) = extent(|p| p.0);
        let (y0, y1) = extent(|p| p.1);
        // Headroom above the points for the legend, so it hides none of them.
        let yr = padded(y0, y1);
        let yr = yr.start..yr.end + 0.22 * (yr.end - yr.start);
        let mut chart = ChartBuilder::on(root)
            .caption(self.title.as_str(), st.label_font())
            .margin(st.px(14.0))
            .margin_right(st.px(28.0))
            .x_label_area_size(st.px(80.0))
            .y_label_area_size(st.px(118.0))
            .build_cartesian_2d(padded(x0, x1), yr)?;
        st.grid_mesh(
            chart
                .configure_mesh()
                .x_desc(self.x_desc.as_str())
                .y_desc(self.y_desc.as_str())
                .x_labels(7)
                .y_labels(7)
                .x_label_formatter(&tick)
                .y_label_formatter(&tick),
        )
        .draw()?;
        let r = if self.pts.len() > 3000 {
            st.pxi(3.0)
        } else if self.pts.len() > 500 {
            st.pxi(4.0)
        } else {
            st.pxi(6.0)
        };
        let of = |o: Outcome| self.pts.iter().filter(move |p| p.2 == o);
        let count = |o: Outcome| of(o).count();
        // Invalid first (underneath), then held, mixed, left.
        let invalid = ShapeStyle::from(GREY).stroke_width(st.px(1.5));
        chart
            .draw_series(of(Outcome::Invalid).map(|p| Circle::new((p.0, p.1), r * 2 / 3, invalid)))?
            .label(format!("invalid scenario ({})", count(Outcome::Invalid)))
            .legend(move |(x, y)| Circle::new((x, y), r, invalid));
        let held = BLUE.mix(0.85).filled();
        chart
            .draw_series(of(Outcome::Held).map(|p| Circle::new((p.0, p.1), r, held)))?
            .label(format!("funnel held ({})", count(Outcome::Held)))
            .legend(move |(x, y)| Circle::new((x, y), r, held));
        let mixed = ORANGE.filled();
        if count(Outcome::Mixed) > 0 {
            chart
                .draw_series(of(Outcome::Mixed).map(|p| Circle::new((p.0, p.1), r, mixed)))?
                .label(format!("seeds disagree ({})", count(Outcome::Mixed)))
                .legend(move |(x, y)| Circle::new((x, y), r, mixed));
        }
        let left = ShapeStyle::from(VERMILLION).stroke_width(st.px(2.5));
        chart
            .draw_series(of(Outcome::Left).map(|p| Cross::new((p.0, p.1), r, left)))?
            .label(format!("funnel left ({})", count(Outcome::Left)))
            .legend(move |(x, y)| Cross::new((x, y), r, left));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(st.legend_font())
            .legend_area_size(st.px(40.0))
            .margin(st.px(10.0))
            .background_style(WHITE.mix(0.85))
            .border_style(GREY.stroke_width(st.px(1.0)))
            .draw()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn influence_sees_monotonic_and_two_sided_effects_and_not_noise() {
        let x: Vec<f64> = (0..100).map(f64::from).collect();
        // Success below 50: a monotonic effect.
        let step: Vec<f64> = x.iter().map(|v| f64::from(u8::from(*v < 50.0))).collect();
        assert_eq!(influence(&x, &step), Some((1.0, 5)));
        // Success only in the middle: no correlation, but a strong effect.
        let middle: Vec<f64> = x
            .iter()
            .map(|v| f64::from(u8::from((30.0..70.0).contains(v))))
            .collect();
        let (inf, _) = influence(&x, &middle).unwrap();
        assert!(inf >= 0.9, "{inf}");
        // Success on every other point: no effect of x.
        let alternate: Vec<f64> = (0..100).map(|i| f64::from(i % 2)).collect();
        assert_eq!(influence(&x, &alternate), Some((0.0, 5)));
        // Too few points, and NaN (invalid points) left out.
        assert_eq!(influence(&x[..3], &step[..3]), None);
        let mut with_nan = step.clone();
        with_nan[0] = f64::NAN;
        assert_eq!(influence(&x[..12], &with_nan[..12]).map(|r| r.1), Some(2));
    }
}
