//! `murmur plot DIR`: figures of a run folder or of a sweep folder, as PNG and SVG.
//!
//! A **run folder** (`trace.csv`, as written by [`crate::output::write_run`]) gets the
//! paper's Figures 2–6 and a roll/pitch figure the paper does not show, in
//! `DIR/figures/` (sizes in px at the default width; `--width-px` scales all of them):
//!
//! | file | content | size |
//! |---|---|---|
//! | `fig2_path` | 3-D path of the vehicle against the reference (depth down) | 1050 × 1000 |
//! | `fig3_errors` | s1..s3 with the funnel bounds −δ1μ and δ2μ, three panels | 1050 × 1350 |
//! | `fig4_nn` | the six network outputs Ŵ_fᵀΩ_f, 3 × 2 panels | 1050 × 1200 |
//! | `fig5_tau` | applied τX, τM, τN (the law's τ̌ faint), three panels | 1050 × 1350 |
//! | `fig6_events` | inter-event times (stems) and the cumulative event count | 1050 × 900 |
//! | `fig7_roll_pitch` | roll φ and pitch θ in degrees, two panels | 1050 × 900 |
//!
//! A **sweep folder** (`grid.csv` and/or `frontier.csv`) gets, also in `DIR/figures/`:
//!
//! | file | content | size |
//! |---|---|---|
//! | `heatmap_success[_GROUP]` | funnel success rate over delay × loss (or `--x` × `--y`) | 1050 × 900 |
//! | `heatmap_mse[_GROUP]` | mean of median_mse_s1..3, log colour scale | 1050 × 900 |
//! | `heatmap_events[_GROUP]` | median event ratio | 1050 × 900 |
//! | `scatter_success[_GROUP]` | a Monte-Carlo sweep instead of heatmaps: each draw over the two most influential sampled keys (or `--x`/`--y`), held / left / invalid | 1050 × 900 |
//! | `influence.csv` | a Monte-Carlo sweep's sampled keys ranked by influence on success | – |
//! | `frontier` | largest delay that holds the funnel, against loss, per bitrate | 1050 × 750 |
//!
//! `GROUP` (e.g. `_5000bps`, `_5000bps_1000m`, `_controller.kappa_1=50`) is added when
//! `grid.csv` holds several values of a point column off the axes: one figure per
//! combination ([`sweep`] says how axes are chosen, [`scatter`] how influence is ranked).
//!
//! `murmur budget` draws `link_budget.png` ([`budget`]) into its own output folder.
//!
//! 1050 px is 3.5 in, a single paper column, at 300 dpi; fonts are sized for that
//! ([`style`]). Text uses an embedded font, so no system font is needed.

pub mod budget;
pub mod capacity;
pub mod fleet;
mod panel;
mod run;
pub mod scatter;
pub mod style;
pub mod sweep;
mod table;
mod timeline;

pub use run::plot_run;
pub use sweep::{plot_sweep, Axes};

use anyhow::{bail, Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use style::Style;

/// Which files each figure is written as.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Format {
    /// PNG only.
    Png,
    /// SVG only.
    Svg,
    /// Both PNG and SVG.
    #[default]
    Both,
}

impl Format {
    fn png(self) -> bool {
        matches!(self, Format::Png | Format::Both)
    }

    fn svg(self) -> bool {
        matches!(self, Format::Svg | Format::Both)
    }
}

/// Arguments of `murmur plot`.
#[derive(Debug, Clone, clap::Args)]
pub struct PlotArgs {
    /// A run folder (with trace.csv) or a sweep folder (with grid.csv and/or
    /// frontier.csv); figures go to DIR/figures/.
    pub dir: PathBuf,
    /// Write PNG, SVG or both.
    #[arg(long, value_enum, default_value_t = Format::Both)]
    pub format: Format,
    /// Width of every figure in px; heights, fonts and lines scale with it
    /// [default: 1050, 3.5 in at 300 dpi].
    #[arg(long, value_name = "PX")]
    pub width_px: Option<u32>,
    /// A sweep's x axis: a point column of grid.csv (delay_s, loss, bitrate_bps,
    /// range_m or a --vary/--sample key) [default: delay_s, or the first that varies;
    /// a Monte-Carlo sweep: its most influential sampled key].
    #[arg(long, value_name = "KEY")]
    pub x: Option<String>,
    /// A sweep's y axis, as --x [default: loss, or the next that varies; a Monte-Carlo
    /// sweep: the next most influential sampled key].
    #[arg(long, value_name = "KEY")]
    pub y: Option<String>,
}

/// `murmur plot`: draw every figure that `args.dir` has data for and print the files
/// written. A folder with neither `trace.csv` nor `grid.csv`/`frontier.csv` is an error.
pub fn cmd_plot(args: &PlotArgs) -> Result<()> {
    let st = Style::new(args.width_px)?;
    let axes = Axes {
        x: args.x.clone(),
        y: args.y.clone(),
    };
    let files = plot_dir(&args.dir, args.format, &st, &axes)?;
    for f in &files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

/// Draw whatever `dir` holds: run figures for `trace.csv`, sweep figures for `grid.csv`
/// and `frontier.csv`.
fn plot_dir(dir: &Path, format: Format, st: &Style, axes: &Axes) -> Result<Vec<PathBuf>> {
    if !dir.is_dir() {
        bail!("{} is not a folder", dir.display());
    }
    let run = dir.join("trace.csv").is_file();
    let sweep = sweep::has_sweep(dir);
    if !run && !sweep {
        bail!(
            "{} holds nothing to plot: expected trace.csv (a run folder) or grid.csv / \
             frontier.csv (a sweep folder)",
            dir.display()
        );
    }
    if !sweep && (axes.x.is_some() || axes.y.is_some()) {
        bail!(
            "--x and --y pick a sweep's axes, and {} is a run folder",
            dir.display()
        );
    }
    let mut files = Vec::new();
    if run {
        files.extend(run::plot_run_styled(dir, format, st)?);
    }
    if sweep {
        files.extend(sweep::plot_sweep_styled(dir, format, st, axes)?);
    }
    Ok(files)
}

/// One figure: a file name and a size, drawn the same way on any backend.
trait Figure {
    /// File name without extension, e.g. `fig3_errors`.
    fn stem(&self) -> String;

    /// Size at the reference width [`style::BASE_WIDTH_PX`], px.
    fn base_size(&self) -> (u32, u32);

    /// Draw onto a white `root` of the scaled size.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, st: &Style) -> Result<()>
    where
        DB::ErrorType: 'static;
}

/// The figures folder of `dir`, created if needed.
fn figures_dir(dir: &Path) -> Result<PathBuf> {
    let out = dir.join("figures");
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    Ok(out)
}

/// Write `fig` into `out` in the requested formats; returns the files written.
fn render(fig: &impl Figure, out: &Path, format: Format, st: &Style) -> Result<Vec<PathBuf>> {
    style::register_fonts()?;
    let size = st.size(fig.base_size());
    let mut files = Vec::new();
    if format.png() {
        let path = out.join(format!("{}.png", fig.stem()));
        {
            let root = BitMapBackend::new(&path, size).into_drawing_area();
            draw_and_present(fig, &root, &st.on_bitmap(true))
                .with_context(|| format!("drawing {}", path.display()))?;
        }
        files.push(path);
    }
    if format.svg() {
        let path = out.join(format!("{}.svg", fig.stem()));
        {
            let root = SVGBackend::new(&path, size).into_drawing_area();
            draw_and_present(fig, &root, &st.on_bitmap(false))
                .with_context(|| format!("drawing {}", path.display()))?;
        }
        files.push(path);
    }
    Ok(files)
}

fn draw_and_present<DB: DrawingBackend>(
    fig: &impl Figure,
    root: &DrawingArea<DB, Shift>,
    st: &Style,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    fig.draw(root, st)?;
    root.present()?;
    Ok(())
}
