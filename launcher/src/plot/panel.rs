//! One 2-D panel of lines, stems or points with labelled axes: the building block of the
//! run figures and the frontier.

use super::style::{Style, GREY};
use anyhow::Result;
use plotters::coord::Shift;
use plotters::element::ComposedElement;
use plotters::prelude::*;
use std::ops::Range;

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mark {
    /// A solid polyline.
    Line,
    /// A dashed polyline.
    Dashed,
    /// A polyline of short dashes, far apart.
    Dotted,
    /// A vertical line from 0 to each point, with a dot on top.
    Stems,
    /// A polyline with a dot on every point.
    LinePoints,
}

/// One series of a panel.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text (no legend entry when `None`).
    pub label: Option<String>,
    /// The points, in drawing order; non-finite points are skipped.
    pub pts: Vec<(f64, f64)>,
    /// Colour and width.
    pub style: ShapeStyle,
    /// How it is drawn.
    pub mark: Mark,
}

impl Series {
    /// An unlabelled series.
    pub fn new(pts: Vec<(f64, f64)>, style: ShapeStyle, mark: Mark) -> Self {
        Self {
            label: None,
            pts,
            style,
            mark,
        }
    }

    /// The same series with a legend entry.
    pub fn label(mut self, label: impl Into<String>) -> Self {
        self.label = Some(label.into());
        self
    }
}

/// A panel: axis descriptions, ranges and series.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Tag in the top-left corner, e.g. "(a)".
    pub tag: String,
    /// x-axis description with unit.
    pub x_desc: String,
    /// y-axis description with unit.
    pub y_desc: String,
    /// x range; from the data when `None`.
    pub x_range: Option<Range<f64>>,
    /// y range; from the data (with a margin) when `None`.
    pub y_range: Option<Range<f64>>,
    /// The series, drawn in order (the last on top).
    pub series: Vec<Series>,
    /// Where the legend goes, if any series is labelled.
    pub legend: SeriesLabelPosition,
}

impl Panel {
    /// A panel with data-driven ranges and the legend in the upper right.
    pub fn new(tag: &str, x_desc: &str, y_desc: &str, series: Vec<Series>) -> Self {
        Self {
            tag: tag.into(),
            x_desc: x_desc.into(),
            y_desc: y_desc.into(),
            x_range: None,
            y_range: None,
            series,
            legend: SeriesLabelPosition::UpperRight,
        }
    }

    /// The same panel with a fixed x range.
    pub fn x_range(mut self, r: Range<f64>) -> Self {
        self.x_range = Some(r);
        self
    }

    /// The same panel with its legend at `pos`.
    pub fn legend_at(mut self, pos: SeriesLabelPosition) -> Self {
        self.legend = pos;
        self
    }

    /// The smallest and largest finite coordinate picked by `pick` over all series.
    fn extent(&self, pick: impl Fn(&(f64, f64)) -> f64) -> (f64, f64) {
        self.series
            .iter()
            .flat_map(|s| s.pts.iter())
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .map(pick)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            })
    }

    /// Draw the panel into `area`.
    pub fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>, st: &Style) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let stems = self.series.iter().any(|s| s.mark == Mark::Stems);
        let xr = match &self.x_range {
            Some(r) => r.clone(),
            None => match self.extent(|p| p.0) {
                (lo, hi) if lo < hi => lo..hi,
                (lo, hi) => padded(lo, hi),
            },
        };
        let yr = match &self.y_range {
            Some(r) => r.clone(),
            None => {
                let (lo, hi) = self.extent(|p| p.1);
                if stems {
                    padded(lo.min(0.0), hi.max(0.0))
                } else {
                    padded(lo, hi)
                }
            }
        };
        let mut chart = ChartBuilder::on(area)
            .margin_top(st.px(44.0))
            .margin_right(st.px(28.0))
            .margin_left(st.px(8.0))
            .margin_bottom(st.px(12.0))
            .x_label_area_size(st.px(70.0))
            .y_label_area_size(st.px(118.0))
            .build_cartesian_2d(xr, yr)?;
        st.grid_mesh(
            chart
                .configure_mesh()
                .x_desc(self.x_desc.as_str())
                .y_desc(self.y_desc.as_str())
                .x_labels(7)
                .y_labels(6)
                .x_label_formatter(&tick)
                .y_label_formatter(&tick),
        )
        .draw()?;
        let mut labelled = false;
        for s in &self.series {
            let pts: Vec<(f64, f64)> = s
                .pts
                .iter()
                .copied()
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .collect();
            let style = s.style;
            let anno = match s.mark {
                Mark::Line => chart.draw_series(st.polyline(&pts, style))?,
                Mark::Dashed => {
                    chart.draw_series(DashedLineSeries::new(pts, st.px(14.0), st.px(9.0), style))?
                }
                Mark::Dotted => {
                    chart.draw_series(DashedLineSeries::new(pts, st.px(4.0), st.px(8.0), style))?
                }
                Mark::Stems => {
                    let r = st.px(4.0);
                    chart.draw_series(
                        pts.iter()
                            .map(|&(x, y)| PathElement::new(vec![(x, 0.0), (x, y)], style)),
                    )?;
                    chart.draw_series(
                        pts.iter()
                            .map(|&(x, y)| Circle::new((x, y), r, style.filled())),
                    )?
                }
                Mark::LinePoints => {
                    let r = st.px(6.0);
                    chart.draw_series(
                        pts.iter()
                            .map(|&(x, y)| Circle::new((x, y), r, style.filled())),
                    )?;
                    chart.draw_series(st.polyline(&pts, style))?
                }
            };
            if let Some(label) = &s.label {
                labelled = true;
                anno.label(label.as_str())
                    .legend(legend_line::<DB>(st, style, s.mark));
            }
        }
        if labelled {
            chart
                .configure_series_labels()
                .position(self.legend.clone())
                .label_font(st.legend_font())
                .legend_area_size(st.px(52.0))
                .margin(st.px(10.0))
                .background_style(WHITE.mix(0.85))
                .border_style(GREY.stroke_width(st.px(1.0)))
                .draw()?;
        }
        if !self.tag.is_empty() {
            area.draw(&Text::new(
                self.tag.clone(),
                (st.pxi(10.0), st.pxi(8.0)),
                st.title_font(),
            ))?;
        }
        Ok(())
    }
}

/// A line segment in pixel coordinates.
type Segment = PathElement<(i32, i32)>;

/// A legend sample of `mark`: a line, with a gap in the middle when dashed, or two short
/// dashes at its ends when dotted.
pub fn legend_line<DB: DrawingBackend>(
    st: &Style,
    style: ShapeStyle,
    mark: Mark,
) -> impl Fn((i32, i32)) -> ComposedElement<(i32, i32), DB, Segment, Segment> {
    let len = st.pxi(40.0);
    let (m0, m1) = match mark {
        Mark::Dashed => (len * 2 / 5, len * 3 / 5),
        Mark::Dotted => (len / 6, len * 5 / 6),
        _ => (len / 2, len / 2),
    };
    move |(x, y)| {
        EmptyElement::at((x, y))
            + PathElement::new(vec![(0, 0), (m0, 0)], style)
            + PathElement::new(vec![(m1, 0), (len, 0)], style)
    }
}

/// `lo..hi` with a 6 % margin each side (or ±1 around a constant; 0..1 with no data).
pub fn padded(lo: f64, hi: f64) -> Range<f64> {
    if !(lo.is_finite() && hi.is_finite()) {
        return 0.0..1.0;
    }
    if hi - lo <= f64::EPSILON * hi.abs().max(1.0) {
        let d = (lo.abs() * 0.1).max(1.0);
        return (lo - d)..(hi + d);
    }
    let m = 0.06 * (hi - lo);
    (lo - m)..(hi + m)
}

/// A short tick label: "0", "2.5", "-20", "1e-4", "3e+04".
pub fn tick(v: &f64) -> String {
    let v = *v;
    if v == 0.0 || !v.is_finite() {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        let s = format!("{v:.1e}");
        // 1.0e-4 → 1e-4
        return s.replace(".0e", "e");
    }
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

/// At most `n` points of `(x, y)` that keep the envelope: per bucket of consecutive
/// samples, the minimum and the maximum in their original order. Lines of thousands of
/// samples then draw the same at a fraction of the SVG size.
pub fn envelope(x: &[f64], y: &[f64], n: usize) -> Vec<(f64, f64)> {
    let len = x.len().min(y.len());
    let buckets = (n / 2).max(1);
    if len <= 2 * buckets {
        return x.iter().copied().zip(y.iter().copied()).collect();
    }
    let mut out = Vec::with_capacity(2 * buckets + 2);
    for b in 0..buckets {
        let (i0, i1) = (b * len / buckets, ((b + 1) * len / buckets).min(len));
        let mut lo = i0;
        let mut hi = i0;
        for i in i0..i1 {
            if y[i] < y[lo] || !y[lo].is_finite() {
                lo = i;
            }
            if y[i] > y[hi] || !y[hi].is_finite() {
                hi = i;
            }
        }
        let (a, b) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        out.push((x[a], y[a]));
        if b != a {
            out.push((x[b], y[b]));
        }
    }
    if let (Some(&lx), Some(&ly)) = (x.get(len - 1), y.get(len - 1)) {
        if out.last() != Some(&(lx, ly)) {
            out.push((lx, ly));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_short() {
        assert_eq!(tick(&0.0), "0");
        assert_eq!(tick(&2.5), "2.5");
        assert_eq!(tick(&-20.0), "-20");
        assert_eq!(tick(&0.0001), "1e-4");
        assert_eq!(tick(&0.125), "0.125");
        assert_eq!(tick(&250000.0), "2.5e5");
    }

    #[test]
    fn envelope_keeps_extremes_and_ends() {
        let x: Vec<f64> = (0..1000).map(f64::from).collect();
        let mut y = vec![0.0; 1000];
        y[500] = 7.0;
        y[123] = -3.0;
        let e = envelope(&x, &y, 100);
        assert!(e.len() <= 102);
        assert!(e.contains(&(500.0, 7.0)));
        assert!(e.contains(&(123.0, -3.0)));
        assert_eq!(e.first(), Some(&(0.0, 0.0)));
        assert_eq!(e.last(), Some(&(999.0, 0.0)));
        assert!(e.windows(2).all(|w| w[0].0 < w[1].0));
        let short = envelope(&x[..10], &y[..10], 100);
        assert_eq!(short.len(), 10);
    }

    #[test]
    fn padding_handles_constants_and_no_data() {
        assert_eq!(padded(f64::INFINITY, f64::NEG_INFINITY), 0.0..1.0);
        let r = padded(2.0, 2.0);
        assert!(r.start < 2.0 && r.end > 2.0);
        let r = padded(0.0, 100.0);
        assert!((r.start + 6.0).abs() < 1e-9 && (r.end - 106.0).abs() < 1e-9);
    }
}
