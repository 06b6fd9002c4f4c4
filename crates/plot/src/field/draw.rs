//! The drawing of a [`FieldPlot`](super::FieldPlot), layer by layer: the axes, the field
//! (carpet, goals, walls, lines), the landmark markers, each data layer in the order added
//! (particles, trajectories, poses, scatters, points), then the legend and the landmark names
//! placed clear of the data. The data layers themselves are drawn by `layers.rs`.

use super::layers::{draw_particles, draw_point, draw_pose, draw_scatter, draw_trajectory};
use super::{FieldPlot, Layer};
use crate::geometry::{Pt, Px, Window, split_sharp_turns};
use crate::labels::{InkMap, PxBox, layout};
use crate::style::{FAMILY, LABEL_FONT, LANDMARK_RADIUS, LEGEND_AREA, LEGEND_FONT, LEGEND_MARGIN};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

/// The field frame's coordinates on the chart \[mm\].
pub(super) type Coord = Cartesian2d<RangedCoordf64, RangedCoordf64>;
/// The chart every layer draws on.
pub(super) type Chart<'a, DB> = ChartContext<'a, DB, Coord>;

/// A drawing error as text.
pub(super) fn err<E: std::error::Error + Send + Sync>(x: DrawingAreaErrorKind<E>) -> String {
    x.to_string()
}

/// What every layer draws with: the zoom window, the chart's coordinates and the arrow
/// length `al` \[mm\].
pub(super) struct View {
    pub(super) win: Window,
    coord: Coord,
    pub(super) al: f64,
}

impl View {
    /// The pixel of field point `p`.
    pub(super) fn px(&self, p: &Pt) -> Px {
        self.coord.translate(p)
    }

    /// `pts` as drawable strokes: clipped to the window and cut at sharp turns.
    ///
    /// Plotters snaps every point outside the plotting area onto its border, so anything that
    /// may leave the zoom window is clipped here first, in field coordinates.
    pub(super) fn strokes(&self, pts: &[Pt]) -> Vec<Vec<Pt>> {
        self.win
            .clip_polyline(pts)
            .into_iter()
            .flat_map(|run| {
                let pixels: Vec<Px> = run.iter().map(|p| self.px(p)).collect();
                split_sharp_turns(&run, &pixels)
            })
            .collect()
    }
}

impl FieldPlot {
    /// Draws the plot onto `root`.
    pub(crate) fn draw<DB: DrawingBackend>(
        &self,
        root: DrawingArea<DB, Shift>,
    ) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE).map_err(err)?;
        let mut chart = self.axes(&root)?;
        let view = View {
            win: Window::new(self.x_range, self.y_range),
            coord: chart.as_coord_spec().clone(),
            al: self.arrow_length,
        };
        let (plot_xs, plot_ys) = chart.plotting_area().get_pixel_range();
        let plot_box = PxBox {
            x0: plot_xs.start,
            y0: plot_ys.start,
            x1: plot_xs.end,
            y1: plot_ys.end,
        };
        self.draw_field(&mut chart, &view)?;
        let landmarks = self.draw_landmarks(&mut chart, &view)?;
        // pixels covered by data, so the legend and the landmark names can avoid them
        let mut ink: Vec<Px> = Vec::new();
        for layer in &self.layers {
            draw_layer(&mut chart, &view, layer, &mut ink)?;
        }
        self.draw_legend_and_names(&root, &mut chart, &view, plot_box, &landmarks, &ink)?;
        root.present().map_err(err)?;
        Ok(())
    }

    /// The title, the axes and their labels, over the zoom window.
    fn axes<'a, DB: DrawingBackend>(
        &self,
        root: &'a DrawingArea<DB, Shift>,
    ) -> Result<Chart<'a, DB>, String>
    where
        DB::ErrorType: 'static,
    {
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, (FAMILY, 20))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(
                self.x_range.0..self.x_range.1,
                self.y_range.0..self.y_range.1,
            )
            .map_err(err)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x [mm]")
            .y_desc("y [mm]")
            .label_style((FAMILY, 12))
            .draw()
            .map_err(err)?;
        Ok(chart)
    }

    /// The field carpet, the goals, the walls, the goal mouths and the centre line.
    fn draw_field<DB: DrawingBackend>(
        &self,
        chart: &mut Chart<'_, DB>,
        view: &View,
    ) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let win = &view.win;
        let outline: Vec<Pt> = self.field.outline().to_vec();
        let carpet = win.clip_polygon(&outline);
        if carpet.len() >= 3 {
            chart
                .draw_series(std::iter::once(Polygon::new(
                    carpet,
                    RGBColor(232, 244, 232).filled(),
                )))
                .map_err(err)?;
        }
        let (l, g, d) = (
            self.field.half_length(),
            self.field.goal_half_width(),
            self.field.goal_depth(),
        );
        let goals = [
            ((l, -g), (l + d, g), RGBColor(135, 206, 250)),
            ((-l - d, -g), (-l, g), RGBColor(255, 215, 0)),
        ];
        chart
            .draw_series(goals.iter().filter_map(|&(a, b, c)| {
                win.clip_rect(a, b)
                    .map(|(a, b)| Rectangle::new([a, b], c.mix(0.6).filled()))
            }))
            .map_err(err)?;
        let mut closed = outline;
        closed.push(closed[0]);
        chart
            .draw_series(
                view.strokes(&closed)
                    .into_iter()
                    .map(|s| PathElement::new(s, BLACK.stroke_width(2))),
            )
            .map_err(err)?;
        // goal mouths and centre line (thin)
        let hw = self.field.half_width();
        let thin = [
            ([(l, -g), (l, g)], BLACK.mix(0.3)),
            ([(-l, -g), (-l, g)], BLACK.mix(0.3)),
            ([(0.0, -hw), (0.0, hw)], BLACK.mix(0.2)),
        ];
        chart
            .draw_series(thin.iter().flat_map(|(pts, c)| {
                view.strokes(pts)
                    .into_iter()
                    .map(move |s| PathElement::new(s, c.stroke_width(1)))
            }))
            .map_err(err)?;
        Ok(())
    }

    /// The landmark markers inside the window; returns those landmarks (their names are
    /// placed last, clear of the legend, the data and each other).
    fn draw_landmarks<DB: DrawingBackend>(
        &self,
        chart: &mut Chart<'_, DB>,
        view: &View,
    ) -> Result<Vec<&(String, f64, f64)>, String>
    where
        DB::ErrorType: 'static,
    {
        let landmarks: Vec<&(String, f64, f64)> = self
            .landmarks
            .iter()
            .filter(|(_, x, y)| view.win.contains((*x, *y)))
            .collect();
        chart
            .draw_series(landmarks.iter().map(|(_, x, y)| {
                Circle::new((*x, *y), LANDMARK_RADIUS, RGBColor(90, 90, 90).filled())
            }))
            .map_err(err)?;
        Ok(landmarks)
    }

    /// The legend and the landmark names: laid out together inside the plotting area
    /// `plot_box` (never over the title or the axes), clear of the markers and of each other,
    /// over as little data (`ink`) as possible.
    fn draw_legend_and_names<'a, DB: DrawingBackend + 'a>(
        &self,
        root: &DrawingArea<DB, Shift>,
        chart: &mut Chart<'a, DB>,
        view: &View,
        plot_box: PxBox,
        landmarks: &[&(String, f64, f64)],
        ink: &[Px],
    ) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let markers: Vec<Px> = landmarks
            .iter()
            .map(|(_, x, y)| view.px(&(*x, *y)))
            .collect();
        let label_style: TextStyle = (FAMILY, LABEL_FONT).into_font().color(&BLACK.mix(0.7));
        let mut requests = Vec::with_capacity(landmarks.len());
        for ((name, _, _), &m) in landmarks.iter().copied().zip(&markers) {
            let (w, h) = root.estimate_text_size(name, &label_style).map_err(err)?;
            requests.push((m, (w as i32, h as i32)));
        }
        let lines = self.legend_lines();
        let legend_font: TextStyle = (FAMILY, LEGEND_FONT).into();
        let legend_size = if lines.is_empty() {
            None
        } else {
            let mut text = MultiLineText::<Px, String>::new((0, 0), &legend_font);
            for line in &lines {
                text.push_line(line.clone());
            }
            let (w, h) = text.estimate_dimension().map_err(|err| err.to_string())?;
            // as plotters lays the legend out: symbol column, padding on both sides
            Some((w + LEGEND_AREA + 2 * LEGEND_MARGIN, h + 2 * LEGEND_MARGIN))
        };
        let (legend, placed) = layout(
            plot_box,
            legend_size,
            &requests,
            &InkMap::new(plot_box, ink),
        );
        if let Some(legend) = legend {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::Coordinate(
                    legend.x0 - plot_box.x0,
                    legend.y0 - plot_box.y0,
                ))
                .legend_area_size(LEGEND_AREA)
                .margin(LEGEND_MARGIN)
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK.mix(0.5))
                .label_font(legend_font)
                .draw()
                .map_err(err)?;
        }
        for ((name, _, _), spot) in landmarks.iter().copied().zip(placed) {
            if let Some(b) = spot {
                root.draw(&Text::new(name.clone(), (b.x0, b.y0), label_style.clone()))
                    .map_err(err)?;
            }
        }
        Ok(())
    }
}

/// Draws one data layer, adding the pixels it covers to `ink`.
fn draw_layer<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    view: &View,
    layer: &Layer,
    ink: &mut Vec<Px>,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    match layer {
        Layer::Particles {
            poses,
            label,
            color,
            headings,
        } => draw_particles(chart, view, poses, label, *color, *headings, ink),
        Layer::Trajectory {
            poses,
            label,
            color,
            arrow_every,
        } => draw_trajectory(chart, view, poses, label, *color, *arrow_every, ink),
        Layer::Pose { pose, label, color } => draw_pose(chart, view, pose, label, *color, ink),
        Layer::Scatter {
            points,
            label,
            color,
        } => draw_scatter(chart, view, points, label, *color, ink),
        Layer::Point { x, y, label, color } => {
            draw_point(chart, view, (*x, *y), label, *color, ink)
        }
    }
}
