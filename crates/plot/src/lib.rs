//! Field plots for the keeper world: walls with cut corners, goals, beacons, particle clouds,
//! poses and trajectories, written as PNG or SVG with the shipped DejaVu Sans font.
//!
//! ```no_run
//! use rtqmdp_plot::FieldPlot;
//! use rtqmdp_world::{Pose, World};
//! let world = World::default();
//! let path = [Pose::from_degrees(2000.0, -1000.0, 0.0), Pose::from_degrees(2150.0, -200.0, 90.0)];
//! FieldPlot::new(&world, "Fig. 6(a), Δ = 50 mm")
//!     .add_trajectory(&path, "Δ = 50")
//!     .zoom((1000.0, 2400.0), (-1350.0, 1350.0))
//!     .save_png("fig6a.png")
//!     .unwrap();
//! ```

mod charts;
mod field;
mod geometry;
mod heatmap;
mod labels;
mod map;
mod output;
mod style;
#[cfg(test)]
mod tests;

pub use charts::{Interval, IntervalChart, LineChart};
pub use field::FieldPlot;
pub use heatmap::HeatMapGrid;
pub use map::MapPlot;
pub use output::PlotError;

pub(crate) use output::{Figure, write_png, write_svg};
pub(crate) use style::{FAMILY, PALETTE, register_font};
