//! Shared figure style: sizes, the embedded font, font sizes, line widths and colours.
//!
//! Every figure is laid out for a single-column paper figure: 3.5 in wide at 300 dpi,
//! [`BASE_WIDTH_PX`] = 1050 px. Font sizes are in pixels at that width (26 px ≈ 6.2 pt,
//! 30 px ≈ 7.2 pt at 300 dpi), and everything scales with `--width-px`.
//!
//! # Font
//!
//! Text is rendered with plotters' `ab_glyph` feature, which never looks at the system's
//! fonts (no fontconfig, no installed font needed on CI): the font is compiled into the
//! binary. It is DejaVu Sans 2.37 from the `dejavu` crate (crates.io; the crate is
//! MIT/Apache-2.0, and the font files it ships are under the Bitstream Vera / Arev font
//! licences, with the DejaVu changes in the public domain — a permissive licence that
//! allows embedding and redistribution with its notice, which is kept in
//! `docs/fonts/DejaVu-LICENSE.txt`). DejaVu Sans covers the Greek and the combining marks
//! the labels use (τ, φ, θ, δ, μ, Ŵ, Ω, ᵀ).
//!
//! SVG files name the family `sans-serif` and leave the glyphs to the viewer.

use anyhow::{anyhow, bail, Result};
use plotters::chart::MeshStyle;
use plotters::coord::ranged1d::Ranged;
use plotters::element::PathElement;
use plotters::prelude::{DrawingBackend, BLACK, TRANSPARENT};
use plotters::style::Color;
use plotters::style::{register_font, FontStyle, RGBColor, ShapeStyle, TextStyle};
use std::sync::OnceLock;

/// Width of every figure at scale 1, px: 3.5 in at 300 dpi.
pub const BASE_WIDTH_PX: u32 = 1050;

/// The smallest width accepted by `--width-px`.
pub const MIN_WIDTH_PX: u32 = 300;

/// The font family every text element asks for; the embedded font is registered under it.
pub const FAMILY: &str = "sans-serif";

/// Okabe–Ito colour-blind-safe palette: blue.
pub const BLUE: RGBColor = RGBColor(0, 114, 178);
/// Okabe–Ito vermillion.
pub const VERMILLION: RGBColor = RGBColor(213, 94, 0);
/// Okabe–Ito bluish green.
pub const GREEN: RGBColor = RGBColor(0, 158, 115);
/// Okabe–Ito orange.
pub const ORANGE: RGBColor = RGBColor(230, 159, 0);
/// Okabe–Ito reddish purple.
pub const PURPLE: RGBColor = RGBColor(204, 121, 167);
/// Okabe–Ito sky blue.
pub const SKY: RGBColor = RGBColor(86, 180, 233);
/// Near-black for the main data line.
pub const INK: RGBColor = RGBColor(20, 20, 20);
/// Grey for grid lines, faint series and missing heatmap cells.
pub const GREY: RGBColor = RGBColor(150, 150, 150);

/// Colours for several series in one chart (frontier curves, one per bitrate).
pub const CYCLE: [RGBColor; 6] = [BLUE, VERMILLION, GREEN, ORANGE, PURPLE, SKY];

/// Register the embedded font under [`FAMILY`] once per process.
pub fn register_fonts() -> Result<()> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        register_font(FAMILY, FontStyle::Normal, dejavu::sans::regular()).is_ok()
            && register_font(FAMILY, FontStyle::Bold, dejavu::sans::bold()).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(anyhow!("the embedded DejaVu Sans font could not be parsed"))
    }
}

/// Pixel sizes and fonts of one rendering, scaled from the 1050 px reference width.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Style {
    scale: f64,
    bitmap: bool,
}

impl Default for Style {
    fn default() -> Self {
        Self {
            scale: 1.0,
            bitmap: false,
        }
    }
}

impl Style {
    /// The style for figures `width_px` wide (the reference width when `None`).
    pub fn new(width_px: Option<u32>) -> Result<Self> {
        let w = width_px.unwrap_or(BASE_WIDTH_PX);
        if w < MIN_WIDTH_PX {
            bail!("--width-px {w} is too small: figures need at least {MIN_WIDTH_PX} px");
        }
        Ok(Self {
            scale: f64::from(w) / f64::from(BASE_WIDTH_PX),
            bitmap: false,
        })
    }

    /// The same style for a bitmap (`true`) or a vector (`false`) backend.
    pub fn on_bitmap(self, bitmap: bool) -> Self {
        Self { bitmap, ..self }
    }

    /// The elements that draw the polyline `pts` with `style`.
    ///
    /// On a bitmap, plotters fills a wide polyline as one polygon, which breaks into
    /// spikes where a noisy line turns sharply; there the line is drawn segment by
    /// segment instead. Vector output keeps one polyline (the viewer joins it).
    pub fn polyline<C: Clone>(&self, pts: &[C], style: ShapeStyle) -> Vec<PathElement<C>> {
        if self.bitmap && style.stroke_width > 1 {
            pts.windows(2)
                .map(|w| PathElement::new(w.to_vec(), style))
                .collect()
        } else {
            vec![PathElement::new(pts.to_vec(), style)]
        }
    }

    /// A length given at the reference width, scaled, in whole pixels (at least 1).
    pub fn px(&self, base: f64) -> u32 {
        ((base * self.scale).round() as u32).max(1)
    }

    /// [`Style::px`] as a signed pixel coordinate.
    pub fn pxi(&self, base: f64) -> i32 {
        self.px(base) as i32
    }

    /// A figure size given at the reference width, scaled.
    pub fn size(&self, base: (u32, u32)) -> (u32, u32) {
        (self.px(f64::from(base.0)), self.px(f64::from(base.1)))
    }

    fn font(&self, base: f64) -> TextStyle<'static> {
        (FAMILY, base * self.scale).into()
    }

    /// Tick labels.
    pub fn tick_font(&self) -> TextStyle<'static> {
        self.font(26.0)
    }

    /// Axis descriptions (`t [s]`).
    pub fn label_font(&self) -> TextStyle<'static> {
        self.font(30.0)
    }

    /// Legends and in-plot notes.
    pub fn legend_font(&self) -> TextStyle<'static> {
        self.font(24.0)
    }

    /// Panel tags "(a)" and figure titles.
    pub fn title_font(&self) -> TextStyle<'static> {
        (FAMILY, 30.0 * self.scale, FontStyle::Bold).into()
    }

    /// The main data line.
    pub fn line(&self, c: RGBColor) -> ShapeStyle {
        ShapeStyle::from(c).stroke_width(self.px(3.0))
    }

    /// A secondary line (bounds, references).
    pub fn thin(&self, c: RGBColor) -> ShapeStyle {
        ShapeStyle::from(c).stroke_width(self.px(2.0))
    }

    /// The house axes of a chart with a major grid: tick and label fonts, a light grey
    /// major grid, no minor lines, 2 px axes and 8 px tick marks. Labels, descriptions and
    /// formatters stay the caller's.
    pub fn grid_mesh<'m, 'a, 'b, X: Ranged, Y: Ranged, DB: DrawingBackend>(
        &self,
        mesh: &'m mut MeshStyle<'a, 'b, X, Y, DB>,
    ) -> &'m mut MeshStyle<'a, 'b, X, Y, DB> {
        mesh.label_style(self.tick_font())
            .axis_desc_style(self.label_font())
            .bold_line_style(GREY.mix(0.35).stroke_width(self.px(1.0)))
            .light_line_style(TRANSPARENT)
            .axis_style(BLACK.stroke_width(self.px(2.0)))
            .set_all_tick_mark_size(self.px(8.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scales_from_the_reference_width() -> Result<()> {
        let s = Style::new(Some(2100))?;
        assert_eq!(s.size((1050, 900)), (2100, 1800));
        assert_eq!(s.px(3.0), 6);
        assert_eq!(Style::new(None)?.size((1050, 900)), (1050, 900));
        assert!(Style::new(Some(100)).is_err());
        Ok(())
    }

    #[test]
    fn embedded_font_registers() {
        assert!(register_fonts().is_ok());
        assert!(register_fonts().is_ok());
    }
}
