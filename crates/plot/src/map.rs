//! Trajectories over an occupancy-grid map (metres), as PNG or SVG.

use crate::{FAMILY, PALETTE, PlotError, register_font};
use plotters::coord::Shift;
use plotters::prelude::*;
use rtqmdp_world::{Occupancy, OccupancyMap};
use std::path::Path;

/// A map with paths drawn over it: occupied cells dark, unknown cells light grey, each path a
/// coloured polyline with a circle at its start; the goal a black cross.
///
/// ```no_run
/// use rtqmdp_plot::MapPlot;
/// # let map: rtqmdp_world::OccupancyMap = unimplemented!();
/// MapPlot::new(&map, "three trials")
///     .goal(8.5, 6.0)
///     .add_path(&[(1.0, 1.0), (2.0, 1.5)], "rtqmdp, seed 1")
///     .save_png("trajectories.png")
///     .unwrap();
/// ```
#[derive(Debug, Clone)]
pub struct MapPlot {
    map: OccupancyMap,
    title: String,
    goal: Option<(f64, f64)>,
    paths: Vec<(Vec<(f64, f64)>, String)>,
    width: u32,
}

impl MapPlot {
    /// A plot of `map` titled `title`, 900 px wide.
    pub fn new(map: &OccupancyMap, title: &str) -> Self {
        Self {
            map: map.clone(),
            title: title.into(),
            goal: None,
            paths: Vec::new(),
            width: 900,
        }
    }
    /// Marks the goal at `(x, y)` \[m\].
    pub fn goal(&mut self, x: f64, y: f64) -> &mut Self {
        self.goal = Some((x, y));
        self
    }
    /// Adds a path of points \[m\] with its legend label.
    pub fn add_path(&mut self, points: &[(f64, f64)], label: &str) -> &mut Self {
        self.paths.push((points.to_vec(), label.into()));
        self
    }

    fn ranges(&self) -> ((f64, f64), (f64, f64)) {
        let [ox, oy] = self.map.origin();
        let r = self.map.resolution();
        (
            (ox, ox + self.map.width() as f64 * r),
            (oy, oy + self.map.height() as f64 * r),
        )
    }

    fn size(&self) -> (u32, u32) {
        let ((xl, xr), (yl, yr)) = self.ranges();
        let plot_w = self.width.saturating_sub(70) as f64;
        let h = plot_w * (yr - yl) / (xr - xl).max(1e-9) + 150.0;
        (self.width, h.round().clamp(200.0, 4000.0) as u32)
    }

    /// Writes the plot as a PNG file.
    pub fn save_png<P: AsRef<Path>>(&self, path: P) -> Result<(), PlotError> {
        register_font();
        let path = path.as_ref();
        let root = BitMapBackend::new(path, self.size()).into_drawing_area();
        self.draw(root).map_err(|message| PlotError::Backend {
            path: path.display().to_string(),
            message,
        })
    }

    /// Writes the plot as an SVG file.
    pub fn save_svg<P: AsRef<Path>>(&self, path: P) -> Result<(), PlotError> {
        register_font();
        let path = path.as_ref();
        let root = SVGBackend::new(path, self.size()).into_drawing_area();
        self.draw(root).map_err(|message| PlotError::Backend {
            path: path.display().to_string(),
            message,
        })
    }

    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
        root.fill(&WHITE).map_err(e)?;
        let ((xl, xr), (yl, yr)) = self.ranges();
        let mut chart = ChartBuilder::on(&root)
            .caption(&self.title, (FAMILY, 18))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(45)
            .build_cartesian_2d(xl..xr, yl..yr)
            .map_err(e)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x [m]")
            .y_desc("y [m]")
            .label_style((FAMILY, 12))
            .draw()
            .map_err(e)?;
        // cells, as vertical runs of equal occupancy per column
        let r = self.map.resolution();
        let [ox, oy] = self.map.origin();
        let mut runs = Vec::new();
        for ix in 0..self.map.width() {
            let mut iy = 0;
            while iy < self.map.height() {
                let c = self.map.get(ix, iy);
                let start = iy;
                while iy < self.map.height() && self.map.get(ix, iy) == c {
                    iy += 1;
                }
                let color = match c {
                    Occupancy::Occupied => RGBColor(60, 60, 60),
                    Occupancy::Unknown => RGBColor(205, 205, 205),
                    Occupancy::Free => continue,
                };
                let x0 = ox + ix as f64 * r;
                runs.push(Rectangle::new(
                    [(x0, oy + start as f64 * r), (x0 + r, oy + iy as f64 * r)],
                    color.filled(),
                ));
            }
        }
        chart.draw_series(runs).map_err(e)?;
        for (k, (pts, label)) in self.paths.iter().enumerate() {
            let c = PALETTE[k % PALETTE.len()];
            chart
                .draw_series(std::iter::once(PathElement::new(
                    pts.clone(),
                    c.stroke_width(2),
                )))
                .map_err(e)?
                .label(label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                });
            if let Some(&p) = pts.first() {
                chart
                    .draw_series(std::iter::once(Circle::new(p, 5, c.filled())))
                    .map_err(e)?;
            }
        }
        if let Some((gx, gy)) = self.goal {
            chart
                .draw_series(std::iter::once(Cross::new(
                    (gx, gy),
                    8,
                    BLACK.stroke_width(3),
                )))
                .map_err(e)?
                .label("goal")
                .legend(|(x, y)| Cross::new((x + 9, y), 5, BLACK.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .label_font((FAMILY, 12))
            .position(SeriesLabelPosition::LowerRight)
            .draw()
            .map_err(e)?;
        root.present().map_err(e)?;
        Ok(())
    }
}
