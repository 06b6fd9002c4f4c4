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

mod heatmap;
mod map;
pub use heatmap::HeatMapGrid;
pub use map::MapPlot;

use plotters::coord::Shift;
use plotters::prelude::*;
use rtqmdp_world::{Field, Pose, World};
use std::path::Path;
use std::sync::Once;

/// The shipped font (DejaVu Sans, see `assets/fonts/DejaVu-LICENSE.txt`).
const FONT: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");
/// Family name the font is registered under.
const FAMILY: &str = "sans-serif";

static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        // The shipped file is a valid TrueType font; a failure would only lose the text.
        let _ = plotters::style::register_font(FAMILY, FontStyle::Normal, FONT);
    });
}

/// Why a plot could not be written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The drawing backend failed (I/O, encoding).
    #[error("plot {path}: {message}")]
    Backend {
        /// Output path.
        path: String,
        /// The backend's message.
        message: String,
    },
}

/// Colours of successive trajectories and particle sets.
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

#[derive(Debug, Clone)]
enum Layer {
    Particles {
        poses: Vec<Pose>,
        label: String,
        color: RGBColor,
        headings: bool,
    },
    Trajectory {
        poses: Vec<Pose>,
        label: String,
        color: RGBColor,
        arrow_every: usize,
    },
    Pose {
        pose: Pose,
        label: String,
        color: RGBColor,
    },
    Point {
        x: f64,
        y: f64,
        label: String,
        color: RGBColor,
    },
    Scatter {
        points: Vec<(f64, f64)>,
        label: String,
        color: RGBColor,
    },
}

/// A plot of the field (mm, field frame; +x to the right) with layers drawn in the order added.
#[derive(Debug, Clone)]
pub struct FieldPlot {
    title: String,
    field: Field,
    landmarks: Vec<(String, f64, f64)>,
    layers: Vec<Layer>,
    width: u32,
    x_range: (f64, f64),
    y_range: (f64, f64),
    arrow_length: f64,
    next_color: usize,
}

impl FieldPlot {
    /// A plot of the whole field of `world` with the title `title`, 1000 px wide.
    pub fn new(world: &World, title: &str) -> Self {
        let (x0, x1, y0, y1) = world.field.bounds();
        let m = 250.0;
        FieldPlot {
            title: title.to_string(),
            field: world.field.clone(),
            landmarks: world
                .landmarks
                .iter()
                .map(|l| (l.name.clone(), l.x, l.y))
                .collect(),
            layers: Vec::new(),
            width: 1000,
            x_range: (x0 - m, x1 + m),
            y_range: (y0 - m, y1 + m),
            arrow_length: 150.0,
            next_color: 0,
        }
    }

    /// Shows only `x_range` × `y_range` \[mm\] (e.g. the keeper's half: (1000, 2400), (−1350, 1350)).
    pub fn zoom(&mut self, x_range: (f64, f64), y_range: (f64, f64)) -> &mut Self {
        self.x_range = x_range;
        self.y_range = y_range;
        self
    }

    /// Image width in pixels (the height follows from the ranges at equal scale).
    pub fn width(&mut self, px: u32) -> &mut Self {
        self.width = px.max(200);
        self
    }

    /// Length of heading arrows \[mm\] (150 by default).
    pub fn arrow_length(&mut self, mm: f64) -> &mut Self {
        self.arrow_length = mm;
        self
    }

    fn color(&mut self) -> RGBColor {
        let c = PALETTE[self.next_color % PALETTE.len()];
        self.next_color += 1;
        c
    }

    /// Adds a particle cloud (dots with short heading ticks).
    pub fn add_particles(&mut self, particles: &[Pose], label: &str) -> &mut Self {
        let color = self.color();
        self.layers.push(Layer::Particles {
            poses: particles.to_vec(),
            label: label.into(),
            color,
            headings: true,
        });
        self
    }

    /// Adds a trajectory: the path through the poses, a heading arrow every few poses (about 20
    /// arrows in all), a circle at the start and a cross at the end.
    pub fn add_trajectory(&mut self, poses: &[Pose], label: &str) -> &mut Self {
        let color = self.color();
        let arrow_every = (poses.len() / 20).max(1);
        self.layers.push(Layer::Trajectory {
            poses: poses.to_vec(),
            label: label.into(),
            color,
            arrow_every,
        });
        self
    }

    /// Adds a trajectory with a heading arrow at every `arrow_every`-th pose (0 = no arrows).
    pub fn add_trajectory_with_arrows(
        &mut self,
        poses: &[Pose],
        label: &str,
        arrow_every: usize,
    ) -> &mut Self {
        let color = self.color();
        self.layers.push(Layer::Trajectory {
            poses: poses.to_vec(),
            label: label.into(),
            color,
            arrow_every,
        });
        self
    }

    /// Adds one pose drawn as a filled circle with a heading arrow (e.g. the true pose, the
    /// estimate).
    pub fn add_pose(&mut self, pose: Pose, label: &str) -> &mut Self {
        let color = self.color();
        self.layers.push(Layer::Pose {
            pose,
            label: label.into(),
            color,
        });
        self
    }

    /// Adds a marker at field point (`x`, `y`) \[mm\] (a ball, say) in the colour of the layer
    /// added just before it (so a ball matches its trajectory); an empty label adds no legend
    /// entry.
    pub fn add_point(&mut self, x: f64, y: f64, label: &str) -> &mut Self {
        let color = match self.layers.last() {
            Some(
                Layer::Particles { color, .. }
                | Layer::Trajectory { color, .. }
                | Layer::Pose { color, .. }
                | Layer::Point { color, .. }
                | Layer::Scatter { color, .. },
            ) => *color,
            None => self.color(),
        };
        self.layers.push(Layer::Point {
            x,
            y,
            label: label.into(),
            color,
        });
        self
    }

    /// Adds a set of field points \[mm\] drawn as outlined dots in the next colour, with one
    /// legend entry `label (n)` (shot origins, say).
    pub fn add_scatter(&mut self, points: &[(f64, f64)], label: &str) -> &mut Self {
        let color = self.color();
        self.layers.push(Layer::Scatter {
            points: points.to_vec(),
            label: label.into(),
            color,
        });
        self
    }

    fn size(&self) -> (u32, u32) {
        let (xl, xr) = self.x_range;
        let (yl, yr) = self.y_range;
        let plot_w = self.width.saturating_sub(70) as f64;
        let h = plot_w * (yr - yl) / (xr - xl).max(1e-9) + 90.0;
        (self.width, h.round().clamp(150.0, 4000.0) as u32)
    }

    /// Writes the plot as a PNG file.
    pub fn save_png<P: AsRef<Path>>(&self, path: P) -> Result<(), PlotError> {
        write_png(self, path.as_ref())
    }

    /// Writes the plot as an SVG file.
    pub fn save_svg<P: AsRef<Path>>(&self, path: P) -> Result<(), PlotError> {
        write_svg(self, path.as_ref())
    }

    /// The plot as an SVG document in memory.
    pub fn to_svg_string(&self) -> Result<String, PlotError> {
        register_font();
        let mut s = String::new();
        {
            let root = SVGBackend::with_string(&mut s, self.size()).into_drawing_area();
            self.draw(root).map_err(|message| PlotError::Backend {
                path: "<string>".into(),
                message,
            })?;
        }
        Ok(s)
    }

    /// The legend lines in the order plotters draws them (a point with an empty label has none).
    fn legend_lines(&self) -> Vec<String> {
        self.layers
            .iter()
            .filter_map(|layer| match layer {
                Layer::Particles { poses, label, .. } => {
                    Some(format!("{label} ({} particles)", poses.len()))
                }
                Layer::Trajectory { label, .. } | Layer::Pose { label, .. } => Some(label.clone()),
                Layer::Point { label, .. } => (!label.is_empty()).then(|| label.clone()),
                Layer::Scatter { points, label, .. } => Some(format!("{label} ({})", points.len())),
            })
            .collect()
    }

    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
        root.fill(&WHITE).map_err(e)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(&self.title, (FAMILY, 20))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(
                self.x_range.0..self.x_range.1,
                self.y_range.0..self.y_range.1,
            )
            .map_err(e)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x [mm]")
            .y_desc("y [mm]")
            .label_style((FAMILY, 12))
            .draw()
            .map_err(e)?;

        // Plotters snaps every point outside the plotting area onto its border, so anything that
        // may leave the zoom window is clipped here first, in field coordinates.
        let win = Window::new(self.x_range, self.y_range);
        let coord = chart.as_coord_spec().clone();
        let px = |p: &Pt| coord.translate(p);
        let strokes = |pts: &[Pt]| -> Vec<Vec<Pt>> {
            win.clip_polyline(pts)
                .into_iter()
                .flat_map(|run| {
                    let pixels: Vec<Px> = run.iter().map(px).collect();
                    split_sharp_turns(&run, &pixels)
                })
                .collect()
        };
        let (plot_xs, plot_ys) = chart.plotting_area().get_pixel_range();
        let plot_box = PxBox {
            x0: plot_xs.start,
            y0: plot_ys.start,
            x1: plot_xs.end,
            y1: plot_ys.end,
        };

        // field carpet, goals, walls
        let outline: Vec<Pt> = self.field.outline().to_vec();
        let carpet = win.clip_polygon(&outline);
        if carpet.len() >= 3 {
            chart
                .draw_series(std::iter::once(Polygon::new(
                    carpet,
                    RGBColor(232, 244, 232).filled(),
                )))
                .map_err(e)?;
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
            .map_err(e)?;
        let mut closed = outline;
        closed.push(closed[0]);
        chart
            .draw_series(
                strokes(&closed)
                    .into_iter()
                    .map(|s| PathElement::new(s, BLACK.stroke_width(2))),
            )
            .map_err(e)?;
        // goal mouths and centre line (thin)
        let hw = self.field.half_width();
        let thin = [
            ([(l, -g), (l, g)], BLACK.mix(0.3)),
            ([(-l, -g), (-l, g)], BLACK.mix(0.3)),
            ([(0.0, -hw), (0.0, hw)], BLACK.mix(0.2)),
        ];
        chart
            .draw_series(thin.iter().flat_map(|(pts, c)| {
                strokes(pts)
                    .into_iter()
                    .map(move |s| PathElement::new(s, c.stroke_width(1)))
            }))
            .map_err(e)?;
        // landmark markers (the names are placed last, clear of the legend, the data and each other)
        let landmarks: Vec<&(String, f64, f64)> = self
            .landmarks
            .iter()
            .filter(|(_, x, y)| win.contains((*x, *y)))
            .collect();
        chart
            .draw_series(landmarks.iter().map(|(_, x, y)| {
                Circle::new((*x, *y), LANDMARK_RADIUS, RGBColor(90, 90, 90).filled())
            }))
            .map_err(e)?;

        let al = self.arrow_length;
        // pixels covered by data, so the legend and the landmark names can avoid them
        let mut ink: Vec<Px> = Vec::new();
        for layer in &self.layers {
            match layer {
                Layer::Particles {
                    poses,
                    label,
                    color,
                    headings,
                } => {
                    let c = *color;
                    let visible: Vec<&Pose> =
                        poses.iter().filter(|p| win.contains((p.x, p.y))).collect();
                    if *headings {
                        let ticks: Vec<Vec<Pt>> = visible
                            .iter()
                            .filter_map(|p| {
                                let (s, co) = p.theta.sin_cos();
                                win.clip_segment_points(
                                    (p.x, p.y),
                                    (p.x + 0.4 * al * co, p.y + 0.4 * al * s),
                                )
                            })
                            .map(|(a, b)| vec![a, b])
                            .collect();
                        chart
                            .draw_series(ticks.into_iter().map(|t| PathElement::new(t, c.mix(0.4))))
                            .map_err(e)?;
                    }
                    ink.extend(visible.iter().map(|p| px(&(p.x, p.y))));
                    chart
                        .draw_series(
                            visible
                                .iter()
                                .map(|p| Circle::new((p.x, p.y), 2, c.mix(0.7).filled())),
                        )
                        .map_err(e)?
                        .label(format!("{label} ({} particles)", poses.len()))
                        .legend(move |(x, y)| Circle::new((x + 10, y), 3, c.filled()));
                }
                Layer::Trajectory {
                    poses,
                    label,
                    color,
                    arrow_every,
                } => {
                    let c = *color;
                    let path: Vec<Pt> = poses.iter().map(|p| (p.x, p.y)).collect();
                    let path = strokes(&path);
                    for s in &path {
                        sample_ink(&s.iter().map(px).collect::<Vec<_>>(), &mut ink);
                    }
                    chart
                        .draw_series(
                            path.into_iter()
                                .map(|s| PathElement::new(s, c.stroke_width(2))),
                        )
                        .map_err(e)?
                        .label(label.clone())
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                        });
                    if *arrow_every > 0 {
                        let arrows: Vec<Vec<Pt>> = poses
                            .iter()
                            .step_by(*arrow_every)
                            .filter(|p| win.contains((p.x, p.y)))
                            .flat_map(|p| arrow_segments(p, al))
                            .filter_map(|[a, b]| win.clip_segment_points(a, b))
                            .map(|(a, b)| vec![a, b])
                            .collect();
                        for a in &arrows {
                            sample_ink(&a.iter().map(px).collect::<Vec<_>>(), &mut ink);
                        }
                        chart
                            .draw_series(
                                arrows
                                    .into_iter()
                                    .map(|a| PathElement::new(a, c.stroke_width(1))),
                            )
                            .map_err(e)?;
                    }
                    if let Some(first) = poses.first().filter(|p| win.contains((p.x, p.y))) {
                        chart
                            .draw_series([EmptyElement::at((first.x, first.y))
                                + Circle::new((0, 0), 5, c.stroke_width(2))])
                            .map_err(e)?;
                    }
                    if let Some(last) = poses.last().filter(|p| win.contains((p.x, p.y))) {
                        chart
                            .draw_series([Cross::new((last.x, last.y), 5, c.stroke_width(2))])
                            .map_err(e)?;
                    }
                }
                Layer::Pose { pose, label, color } => {
                    let c = *color;
                    let inside = win.contains((pose.x, pose.y));
                    let arrow: Vec<Vec<Pt>> = if inside {
                        arrow_segments(pose, 1.5 * al)
                            .into_iter()
                            .filter_map(|[a, b]| win.clip_segment_points(a, b))
                            .map(|(a, b)| vec![a, b])
                            .collect()
                    } else {
                        Vec::new()
                    };
                    for a in &arrow {
                        sample_ink(&a.iter().map(px).collect::<Vec<_>>(), &mut ink);
                    }
                    chart
                        .draw_series(
                            arrow
                                .into_iter()
                                .map(|a| PathElement::new(a, c.stroke_width(3))),
                        )
                        .map_err(e)?;
                    chart
                        .draw_series(inside.then(|| Circle::new((pose.x, pose.y), 6, c.filled())))
                        .map_err(e)?
                        .label(label.clone())
                        .legend(move |(x, y)| Circle::new((x + 10, y), 5, c.filled()));
                }
                Layer::Scatter {
                    points,
                    label,
                    color,
                } => {
                    let c = *color;
                    let visible: Vec<Pt> = points
                        .iter()
                        .copied()
                        .filter(|&p| win.contains(p))
                        .collect();
                    ink.extend(visible.iter().map(px));
                    chart
                        .draw_series(visible.iter().map(|&p| {
                            EmptyElement::at(p)
                                + Circle::new((0, 0), 5, c.mix(0.8).filled())
                                + Circle::new((0, 0), 5, BLACK.stroke_width(1))
                        }))
                        .map_err(e)?
                        .label(format!("{label} ({})", points.len()))
                        .legend(move |(x, y)| Circle::new((x + 10, y), 5, c.filled()));
                }
                Layer::Point { x, y, label, color } => {
                    let c = *color;
                    let p = (*x, *y);
                    let marks: Vec<Circle<Pt, i32>> = if win.contains(p) {
                        vec![
                            Circle::new(p, 7, c.filled()),
                            Circle::new(p, 7, BLACK.stroke_width(1)),
                        ]
                    } else {
                        Vec::new()
                    };
                    if win.contains(p) {
                        ink.push(px(&p));
                    }
                    let series = chart.draw_series(marks).map_err(e)?;
                    if !label.is_empty() {
                        series
                            .label(label.clone())
                            .legend(move |(x, y)| Circle::new((x + 10, y), 5, c.filled()));
                    }
                }
            }
        }

        // legend and landmark names: laid out together inside the plotting area (never over the
        // title or the axes), clear of the markers and of each other, over as little data as
        // possible
        let markers: Vec<Px> = landmarks.iter().map(|(_, x, y)| px(&(*x, *y))).collect();
        let label_style: TextStyle = (FAMILY, LABEL_FONT).into_font().color(&BLACK.mix(0.7));
        let mut requests = Vec::with_capacity(landmarks.len());
        for ((name, _, _), &m) in landmarks.iter().zip(&markers) {
            let (w, h) = root.estimate_text_size(name, &label_style).map_err(e)?;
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
            &InkMap::new(plot_box, &ink),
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
                .map_err(e)?;
        }
        for ((name, _, _), spot) in landmarks.iter().zip(placed) {
            if let Some(b) = spot {
                root.draw(&Text::new(name.clone(), (b.x0, b.y0), label_style.clone()))
                    .map_err(e)?;
            }
        }
        root.present().map_err(e)?;
        Ok(())
    }
}

/// A point in field coordinates \[mm\].
type Pt = (f64, f64);
/// A point in backend (pixel) coordinates.
type Px = (i32, i32);

/// Radius of a landmark marker \[px\].
const LANDMARK_RADIUS: i32 = 5;
/// Font size of the landmark names \[px\].
const LABEL_FONT: u32 = 10;
/// Font size of the legend \[px\].
const LEGEND_FONT: u32 = 12;
/// Width of the legend's symbol column \[px\] (plotters' default).
const LEGEND_AREA: i32 = 30;
/// Legend padding \[px\] (plotters' default).
const LEGEND_MARGIN: i32 = 10;
/// Gap between the legend and the border of the plotting area \[px\].
const LEGEND_GAP: i32 = 5;
/// Paths are split at vertices where they turn by more than 120° (cosine of the turn below
/// this): plotters joins thick lines with unlimited inner miters, which at a near reversal
/// reach far across the plot.
const SHARP_TURN_COS: f64 = -0.5;

/// The visible window in field coordinates (ranges normalised to min ≤ max).
#[derive(Debug, Clone, Copy)]
struct Window {
    x: (f64, f64),
    y: (f64, f64),
}

impl Window {
    fn new(x: (f64, f64), y: (f64, f64)) -> Self {
        Window {
            x: (x.0.min(x.1), x.0.max(x.1)),
            y: (y.0.min(y.1), y.0.max(y.1)),
        }
    }

    /// True when `p` is finite and inside the window (borders included).
    fn contains(&self, p: Pt) -> bool {
        p.0 >= self.x.0 && p.0 <= self.x.1 && p.1 >= self.y.0 && p.1 <= self.y.1
    }

    /// The parameters `t0 ≤ t1` in \[0, 1\] of the part of segment `a`–`b` inside the window
    /// (Liang–Barsky); `None` when none of it is, or a coordinate is not finite.
    fn clip_segment(&self, a: Pt, b: Pt) -> Option<(f64, f64)> {
        if ![a.0, a.1, b.0, b.1].iter().all(|v| v.is_finite()) {
            return None;
        }
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
        for (p, q) in [
            (-dx, a.0 - self.x.0),
            (dx, self.x.1 - a.0),
            (-dy, a.1 - self.y.0),
            (dy, self.y.1 - a.1),
        ] {
            if p == 0.0 {
                if q < 0.0 {
                    return None;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
                if t0 > t1 {
                    return None;
                }
            }
        }
        Some((t0, t1))
    }

    /// The end points of the visible part of segment `a`–`b`.
    fn clip_segment_points(&self, a: Pt, b: Pt) -> Option<(Pt, Pt)> {
        let (t0, t1) = self.clip_segment(a, b)?;
        let at = |t: f64| (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
        Some((
            if t0 == 0.0 { a } else { at(t0) },
            if t1 == 1.0 { b } else { at(t1) },
        ))
    }

    /// The visible runs of a polyline: one run per stretch inside the window, broken where the
    /// line leaves it or at a non-finite point. Each run has at least two points.
    fn clip_polyline(&self, pts: &[Pt]) -> Vec<Vec<Pt>> {
        let mut runs: Vec<Vec<Pt>> = Vec::new();
        let mut current: Vec<Pt> = Vec::new();
        for pair in pts.windows(2) {
            match self.clip_segment(pair[0], pair[1]) {
                Some((t0, t1)) => {
                    let (a, b) = self
                        .clip_segment_points(pair[0], pair[1])
                        .unwrap_or((pair[0], pair[1]));
                    if t0 > 0.0 || current.is_empty() {
                        if current.len() >= 2 {
                            runs.push(std::mem::take(&mut current));
                        }
                        current = vec![a];
                    }
                    current.push(b);
                    if t1 < 1.0 {
                        runs.push(std::mem::take(&mut current));
                    }
                }
                None => {
                    if current.len() >= 2 {
                        runs.push(std::mem::take(&mut current));
                    }
                    current.clear();
                }
            }
        }
        if current.len() >= 2 {
            runs.push(current);
        }
        runs
    }

    /// The part of polygon `pts` inside the window (Sutherland–Hodgman); fewer than three
    /// points when nothing of it is visible.
    fn clip_polygon(&self, pts: &[Pt]) -> Vec<Pt> {
        let mut poly: Vec<Pt> = pts
            .iter()
            .copied()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        // each window edge: axis (0 = x), bound, whether the inside is above the bound
        let edges = [
            (0, self.x.0, true),
            (0, self.x.1, false),
            (1, self.y.0, true),
            (1, self.y.1, false),
        ];
        for (axis, bound, above) in edges {
            let inside = |p: Pt| {
                let v = if axis == 0 { p.0 } else { p.1 };
                if above { v >= bound } else { v <= bound }
            };
            let cut = |a: Pt, b: Pt| {
                if axis == 0 {
                    (bound, a.1 + (b.1 - a.1) * (bound - a.0) / (b.0 - a.0))
                } else {
                    (a.0 + (b.0 - a.0) * (bound - a.1) / (b.1 - a.1), bound)
                }
            };
            let input = std::mem::take(&mut poly);
            for (i, &cur) in input.iter().enumerate() {
                let prev = input[(i + input.len() - 1) % input.len()];
                match (inside(prev), inside(cur)) {
                    (true, true) => poly.push(cur),
                    (true, false) => poly.push(cut(prev, cur)),
                    (false, true) => {
                        poly.push(cut(prev, cur));
                        poly.push(cur);
                    }
                    (false, false) => {}
                }
            }
        }
        poly
    }

    /// The visible part of the axis-parallel rectangle with corners `a` and `b`.
    fn clip_rect(&self, a: Pt, b: Pt) -> Option<(Pt, Pt)> {
        let (xa, xb) = (a.0.min(b.0).max(self.x.0), a.0.max(b.0).min(self.x.1));
        let (ya, yb) = (a.1.min(b.1).max(self.y.0), a.1.max(b.1).min(self.y.1));
        (xa < xb && ya < yb).then_some(((xa, ya), (xb, yb)))
    }
}

/// The three strokes of a heading arrow of length `len` \[mm\] at `p`: shaft and two barbs.
fn arrow_segments(p: &Pose, len: f64) -> [[Pt; 2]; 3] {
    let (s, c) = p.theta.sin_cos();
    let tip = (p.x + len * c, p.y + len * s);
    let h = 0.3 * len;
    let (s1, c1) = (p.theta + 2.6).sin_cos();
    let (s2, c2) = (p.theta - 2.6).sin_cos();
    [
        [(p.x, p.y), tip],
        [tip, (tip.0 + h * c1, tip.1 + h * s1)],
        [tip, (tip.0 + h * c2, tip.1 + h * s2)],
    ]
}

/// Splits a visible run (field points `run`, their pixels `pixels`) into pieces that plotters
/// can stroke thickly: consecutive points on the same pixel are merged, and the run is cut at
/// every vertex where it turns by more than 120° (see [`SHARP_TURN_COS`]); the pieces share
/// the cut vertex. Pieces shorter than two points are dropped.
fn split_sharp_turns(run: &[Pt], pixels: &[Px]) -> Vec<Vec<Pt>> {
    let mut pieces: Vec<Vec<Pt>> = Vec::new();
    let mut cur: Vec<Pt> = Vec::new();
    let mut cur_px: Vec<Px> = Vec::new();
    for (&p, &q) in run.iter().zip(pixels) {
        if cur_px.last() == Some(&q) {
            continue;
        }
        if let [.., a, b] = cur_px[..] {
            let v1 = (f64::from(b.0 - a.0), f64::from(b.1 - a.1));
            let v2 = (f64::from(q.0 - b.0), f64::from(q.1 - b.1));
            let cos = (v1.0 * v2.0 + v1.1 * v2.1) / (v1.0.hypot(v1.1) * v2.0.hypot(v2.1));
            if cos < SHARP_TURN_COS {
                let joint = *cur.last().unwrap_or(&p);
                pieces.push(std::mem::replace(&mut cur, vec![joint]));
                cur_px = vec![b];
            }
        }
        cur.push(p);
        cur_px.push(q);
    }
    pieces.push(cur);
    pieces.retain(|piece| piece.len() >= 2);
    pieces
}

/// Adds pixels along the polyline `pixels` (every few pixels) to `ink`.
fn sample_ink(pixels: &[Px], ink: &mut Vec<Px>) {
    if let [only] = pixels {
        ink.push(*only);
    }
    for pair in pixels.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        let n = ((b.0 - a.0).abs().max((b.1 - a.1).abs()) / 4).max(1);
        for i in 0..=n {
            ink.push((a.0 + (b.0 - a.0) * i / n, a.1 + (b.1 - a.1) * i / n));
        }
    }
}

/// A pixel rectangle, `x0..x1` × `y0..y1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct PxBox {
    x0: i32,
    y0: i32,
    x1: i32,
    y1: i32,
}

impl PxBox {
    fn at(x: i32, y: i32, (w, h): (i32, i32)) -> Self {
        PxBox {
            x0: x,
            y0: y,
            x1: x + w,
            y1: y + h,
        }
    }

    fn around((x, y): Px, r: i32) -> Self {
        PxBox {
            x0: x - r,
            y0: y - r,
            x1: x + r + 1,
            y1: y + r + 1,
        }
    }

    fn overlaps(&self, o: &PxBox) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }

    fn holds(&self, o: &PxBox) -> bool {
        o.x0 >= self.x0 && o.x1 <= self.x1 && o.y0 >= self.y0 && o.y1 <= self.y1
    }

    fn contains(&self, (x, y): Px) -> bool {
        x >= self.x0 && x < self.x1 && y >= self.y0 && y < self.y1
    }

    fn inflate(&self, d: i32) -> Self {
        PxBox {
            x0: self.x0 - d,
            y0: self.y0 - d,
            x1: self.x1 + d,
            y1: self.y1 + d,
        }
    }
}

/// Data pixels over the plotting area as a summed-area table, for constant-time counts.
struct InkMap {
    area: PxBox,
    stride: usize,
    sums: Vec<u32>,
}

impl InkMap {
    fn new(area: PxBox, ink: &[Px]) -> Self {
        let (w, h) = (
            (area.x1 - area.x0).max(0) as usize,
            (area.y1 - area.y0).max(0) as usize,
        );
        let stride = w + 1;
        let mut sums = vec![0u32; stride * (h + 1)];
        for &p in ink.iter().filter(|&&p| area.contains(p)) {
            sums[(p.1 - area.y0) as usize * stride + (p.0 - area.x0) as usize + stride + 1] += 1;
        }
        for y in 1..=h {
            for x in 1..=w {
                let i = y * stride + x;
                sums[i] += sums[i - 1] + sums[i - stride] - sums[i - stride - 1];
            }
        }
        InkMap { area, stride, sums }
    }

    /// How many data pixels lie inside `b`.
    fn count(&self, b: &PxBox) -> u32 {
        let a = self.area;
        let cx = |x: i32| (x.clamp(a.x0, a.x1) - a.x0) as usize;
        let cy = |y: i32| (y.clamp(a.y0, a.y1) - a.y0) as usize;
        let (x0, x1, y0, y1) = (cx(b.x0), cx(b.x1), cy(b.y0), cy(b.y1));
        if x0 >= x1 || y0 >= y1 {
            return 0;
        }
        let s = |x: usize, y: usize| self.sums[y * self.stride + x];
        s(x1, y1) + s(x0, y0) - s(x0, y1) - s(x1, y0)
    }
}

/// Cost of hiding one landmark marker or leaving out one landmark name, in data pixels.
const HIDE_COST: u32 = 50;

/// Lays out the legend (`legend_size` px, if any) and the landmark names (marker pixel, text
/// size) in the plotting area `area`. The legend goes where it hides the fewest data pixels,
/// markers and names (it must leave room for the names), preferring the corners, then the
/// middles of the edges, upper left first; each name then goes next to its marker, see
/// [`place_labels`].
fn layout(
    area: PxBox,
    legend_size: Option<(i32, i32)>,
    labels: &[(Px, (i32, i32))],
    ink: &InkMap,
) -> (Option<PxBox>, Vec<Option<PxBox>>) {
    let markers: Vec<PxBox> = labels
        .iter()
        .map(|&(m, _)| PxBox::around(m, LANDMARK_RADIUS + 1))
        .collect();
    let Some((w, h)) = legend_size else {
        return (None, place_labels(area, labels, &markers, ink));
    };
    let (left, right) = (
        area.x0 + LEGEND_GAP,
        (area.x1 - w - LEGEND_GAP).max(area.x0 + LEGEND_GAP),
    );
    let (top, bottom) = (
        area.y0 + LEGEND_GAP,
        (area.y1 - h - LEGEND_GAP).max(area.y0 + LEGEND_GAP),
    );
    let (mid_x, mid_y) = ((left + right) / 2, (top + bottom) / 2);
    let preferred = [
        (left, top),
        (right, top),
        (left, bottom),
        (right, bottom),
        (mid_x, top),
        (mid_x, bottom),
        (left, mid_y),
        (right, mid_y),
    ];
    let step = 5;
    let grid = (0..=(right - left) / step)
        .flat_map(|i| (0..=(bottom - top) / step).map(move |j| (left + i * step, top + j * step)));
    // (cost, distance to the nearest preferred spot, its rank), legend box, name boxes
    type Choice = ((u32, i32, usize), PxBox, Vec<Option<PxBox>>);
    let mut best: Option<Choice> = None;
    for (x, y) in preferred.iter().copied().chain(grid) {
        let b = PxBox::at(x, y, (w, h));
        let hidden = markers.iter().filter(|m| m.overlaps(&b.inflate(2))).count() as u32;
        let mut cost = ink.count(&b) + HIDE_COST * hidden;
        if best.as_ref().is_some_and(|(k, _, _)| cost > k.0) {
            continue;
        }
        let mut obstacles = markers.clone();
        obstacles.push(b);
        let placed = place_labels(area, labels, &obstacles, ink);
        cost += HIDE_COST * placed.iter().filter(|p| p.is_none()).count() as u32;
        let (dist, rank) = preferred
            .iter()
            .enumerate()
            .map(|(i, &(px, py))| ((px - x).abs() + (py - y).abs(), i))
            .min()
            .unwrap_or((0, 0));
        let key = (cost, dist, rank);
        if best.as_ref().is_none_or(|(k, _, _)| key < *k) {
            best = Some((key, b, placed));
        }
    }
    match best {
        Some((_, b, placed)) => (Some(b), placed),
        None => (None, place_labels(area, labels, &markers, ink)),
    }
}

/// Places each label (marker pixel, text size) next to its marker, inside `area`, clear of
/// `obstacles` and of the labels placed before it, over as little `ink` as possible; `None`
/// for a label that fits nowhere (it is left out rather than drawn over something).
fn place_labels(
    area: PxBox,
    labels: &[(Px, (i32, i32))],
    obstacles: &[PxBox],
    ink: &InkMap,
) -> Vec<Option<PxBox>> {
    let gap = LANDMARK_RADIUS + 2;
    let mut taken: Vec<PxBox> = obstacles.to_vec();
    labels
        .iter()
        .map(|&((mx, my), (w, h))| {
            let spots = [
                (mx + gap, my - h - 2),
                (mx + gap, my + 2),
                (mx - gap - w, my - h - 2),
                (mx - gap - w, my + 2),
                (mx - w / 2, my - h - gap),
                (mx - w / 2, my + gap),
                (mx + gap, my - h / 2),
                (mx - gap - w, my - h / 2),
            ];
            let best = spots
                .iter()
                .map(|&(x, y)| PxBox::at(x, y, (w, h)))
                .filter(|b| area.holds(b) && !taken.iter().any(|t| t.overlaps(b)))
                .min_by_key(|b| ink.count(b));
            if let Some(b) = best {
                taken.push(b);
            }
            best
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const WIN: Window = Window {
        x: (0.0, 10.0),
        y: (0.0, 10.0),
    };

    #[test]
    fn segments_are_clipped_to_the_window() {
        assert_eq!(
            WIN.clip_segment_points((1.0, 1.0), (2.0, 3.0)),
            Some(((1.0, 1.0), (2.0, 3.0)))
        );
        assert_eq!(
            WIN.clip_segment_points((-5.0, 5.0), (15.0, 5.0)),
            Some(((0.0, 5.0), (10.0, 5.0)))
        );
        assert_eq!(WIN.clip_segment_points((-5.0, -5.0), (-1.0, 20.0)), None);
        assert_eq!(WIN.clip_segment_points((1.0, f64::NAN), (2.0, 2.0)), None);
    }

    #[test]
    fn polylines_break_where_they_leave_the_window() {
        let runs = WIN.clip_polyline(&[
            (1.0, 1.0),
            (5.0, 1.0),
            (5.0, 20.0),
            (6.0, 20.0),
            (6.0, 2.0),
            (8.0, 2.0),
        ]);
        assert_eq!(
            runs,
            vec![
                vec![(1.0, 1.0), (5.0, 1.0), (5.0, 10.0)],
                vec![(6.0, 10.0), (6.0, 2.0), (8.0, 2.0)]
            ]
        );
        let runs = WIN.clip_polyline(&[
            (1.0, 1.0),
            (2.0, 2.0),
            (f64::NAN, 0.0),
            (3.0, 3.0),
            (4.0, 4.0),
        ]);
        assert_eq!(
            runs,
            vec![vec![(1.0, 1.0), (2.0, 2.0)], vec![(3.0, 3.0), (4.0, 4.0)]]
        );
        assert!(WIN.clip_polyline(&[(20.0, 20.0), (30.0, 30.0)]).is_empty());
    }

    #[test]
    fn polygons_and_rectangles_are_cut_to_the_window() {
        let poly = WIN.clip_polygon(&[(-5.0, -5.0), (5.0, -5.0), (5.0, 5.0), (-5.0, 5.0)]);
        assert!(poly.iter().all(|&p| WIN.contains(p)));
        let area: f64 = (0..poly.len())
            .map(|i| {
                let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
                a.0 * b.1 - b.0 * a.1
            })
            .sum::<f64>()
            / 2.0;
        assert!((area.abs() - 25.0).abs() < 1e-9, "area {area}");
        assert!(
            WIN.clip_polygon(&[(20.0, 20.0), (30.0, 20.0), (30.0, 30.0)])
                .len()
                < 3
        );
        assert_eq!(
            WIN.clip_rect((8.0, -1.0), (12.0, 4.0)),
            Some(((8.0, 0.0), (10.0, 4.0)))
        );
        assert_eq!(WIN.clip_rect((11.0, 1.0), (12.0, 4.0)), None);
    }

    #[test]
    fn paths_are_cut_at_reversals_only() {
        let run = [
            (0.0, 0.0),
            (10.0, 0.0),
            (20.0, 1.0),
            (0.0, 2.0),
            (0.0, 2.0),
            (20.0, 3.0),
        ];
        let px: Vec<Px> = run.iter().map(|p| (p.0 as i32, p.1 as i32)).collect();
        let pieces = split_sharp_turns(&run, &px);
        assert_eq!(
            pieces,
            vec![
                vec![(0.0, 0.0), (10.0, 0.0), (20.0, 1.0)],
                vec![(20.0, 1.0), (0.0, 2.0)],
                vec![(0.0, 2.0), (20.0, 3.0)]
            ]
        );
        let square = [
            (0.0, 0.0),
            (10.0, 0.0),
            (10.0, 10.0),
            (0.0, 10.0),
            (0.0, 0.0),
        ];
        let px: Vec<Px> = square.iter().map(|p| (p.0 as i32, p.1 as i32)).collect();
        assert_eq!(split_sharp_turns(&square, &px), vec![square.to_vec()]);
    }

    #[test]
    fn ink_map_counts_boxes() {
        let area = PxBox {
            x0: 10,
            y0: 20,
            x1: 110,
            y1: 70,
        };
        let ink: Vec<Px> = vec![(10, 20), (50, 40), (50, 40), (109, 69), (200, 40), (5, 5)];
        let map = InkMap::new(area, &ink);
        assert_eq!(map.count(&area), 4);
        assert_eq!(map.count(&PxBox::at(50, 40, (1, 1))), 2);
        assert_eq!(map.count(&PxBox::at(0, 0, (11, 21))), 1);
        assert_eq!(map.count(&PxBox::at(51, 41, (100, 100))), 1);
        assert_eq!(map.count(&PxBox::at(300, 300, (10, 10))), 0);
    }

    #[test]
    fn labels_stay_inside_and_apart() {
        let area = PxBox {
            x0: 60,
            y0: 36,
            x1: 790,
            y1: 1328,
        };
        // three markers in a cluster, one at the top edge, one in the upper left corner
        let labels = [
            ((300, 400), (60, 12)),
            ((305, 404), (60, 12)),
            ((298, 396), (60, 12)),
            ((500, 36), (90, 12)),
            ((60, 36), (90, 12)),
        ];
        let ink = InkMap::new(area, &[]);
        let (legend, placed) = layout(area, Some((170, 90)), &labels, &ink);
        let legend = legend.unwrap();
        assert!(area.holds(&legend));
        let boxes: Vec<PxBox> = placed.iter().flatten().copied().collect();
        assert_eq!(boxes.len(), labels.len(), "{placed:?}");
        for (i, b) in boxes.iter().enumerate() {
            assert!(area.holds(b) && !b.overlaps(&legend), "{b:?}");
            assert!(boxes[i + 1..].iter().all(|o| !o.overlaps(b)), "{boxes:?}");
            assert!(
                labels
                    .iter()
                    .all(|&(m, _)| !PxBox::around(m, LANDMARK_RADIUS).overlaps(b)),
                "{b:?} over a marker"
            );
        }
        assert!(
            labels
                .iter()
                .all(|&(m, _)| !PxBox::around(m, LANDMARK_RADIUS).overlaps(&legend)),
            "legend over a marker"
        );
    }

    #[test]
    fn legend_avoids_the_data() {
        let area = PxBox {
            x0: 0,
            y0: 0,
            x1: 400,
            y1: 400,
        };
        let empty = InkMap::new(area, &[]);
        assert_eq!(
            layout(area, Some((100, 50)), &[], &empty).0,
            Some(PxBox::at(5, 5, (100, 50)))
        );
        let ink: Vec<Px> = (0..100).map(|i| (i, i)).collect(); // upper left
        let (legend, _) = layout(area, Some((100, 50)), &[], &InkMap::new(area, &ink));
        assert_eq!(legend, Some(PxBox::at(295, 5, (100, 50))));
        // data along the top, the middle and the bottom: the legend takes the free place
        // nearest a preferred one (25 px above the lower left corner)
        let ink: Vec<Px> = (0..400)
            .flat_map(|x| [(x, 10), (x, 30), (x, 200), (x, 370), (x, 390)])
            .collect();
        let (legend, _) = layout(area, Some((100, 50)), &[], &InkMap::new(area, &ink));
        assert_eq!(legend, Some(PxBox::at(5, 320, (100, 50))));
    }

    /// A robot walking back and forth in front of the goal (near reversals every step, headings
    /// across ±180°) is drawn without anything of its colour far from its poses.
    #[test]
    fn zigzag_path_stays_near_its_poses() {
        let world = World::default();
        let mut poses = vec![Pose::from_degrees(1950.0, -1000.0, 0.0)];
        let mut seed = 12345_u64;
        let mut jitter = |amp: f64| {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            amp * ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5)
        };
        for i in 0..360 {
            let back = if i % 2 == 0 { 0.0 } else { 100.0 };
            let theta = [175.0, -178.0, 179.0, -170.0][i % 4];
            poses.push(Pose::from_degrees(
                1740.0 + jitter(60.0),
                -300.0 + back + jitter(40.0),
                theta,
            ));
        }
        let mut plot = FieldPlot::new(&world, "zigzag");
        plot.zoom((1300.0, 2500.0), (-1400.0, 700.0))
            .width(800)
            .arrow_length(70.0);
        plot.add_trajectory_with_arrows(&poses, "wanderer", 4);
        let (w, h) = plot.size();
        let mut buf = vec![0u8; (w * h * 3) as usize];
        register_font();
        plot.draw(BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area())
            .unwrap();
        // mm per pixel at equal scale, about 1.6
        let scale = 1200.0 / f64::from(w - 70);
        let (x0, x1) = poses
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.x), b.max(p.x)));
        let (y0, y1) = poses
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.y), b.max(p.y)));
        let slack = 70.0 + 10.0 * scale;
        let (px0, px1) = (
            (x0 - slack - 1300.0) / scale + 60.0,
            (x1 + slack - 1300.0) / scale + 60.0,
        );
        let (py0, py1) = (
            (700.0 - y1 - slack) / scale + 36.0,
            (700.0 - y0 + slack) / scale + 36.0,
        );
        let c = PALETTE[0];
        let mut far = 0;
        for (i, p) in buf.chunks(3).enumerate() {
            let (x, y) = ((i as u32 % w) as f64, (i as u32 / w) as f64);
            let outside = !(px0..=px1).contains(&x) || !(py0..=py1).contains(&y);
            if p == [c.0, c.1, c.2] && outside {
                // the legend's sample line is the only ink allowed elsewhere
                if !(60.0..300.0).contains(&x) || !(36.0..120.0).contains(&y) {
                    far += 1;
                }
            }
        }
        assert_eq!(
            far, 0,
            "{far} pixels of the path's colour far from its poses"
        );
    }
}

/// A drawing that can be written as PNG or SVG: the one place that opens the backends.
pub(crate) trait Figure {
    /// Size in pixels.
    fn pixel_size(&self) -> (u32, u32);
    /// Draws onto `root`.
    fn render<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<(), String>
    where
        DB::ErrorType: 'static;
}

impl Figure for FieldPlot {
    fn pixel_size(&self) -> (u32, u32) {
        self.size()
    }
    fn render<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        self.draw(root)
    }
}

/// Writes `figure` as a PNG file at `path`, atomically: the bitmap backend encodes into a
/// scratch file beside `path` (it needs a `.png` name to pick the encoder), whose bytes then go
/// through [`rtqmdp_policy::write_atomically`] (temporary file, `fsync`, rename, `fsync` of the
/// folder). A failure — a full disk included — leaves an existing `path` untouched.
pub(crate) fn write_png<F: Figure>(figure: &F, path: &Path) -> Result<(), PlotError> {
    register_font();
    let backend = |message: String| PlotError::Backend {
        path: path.display().to_string(),
        message,
    };
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let scratch = path.with_file_name(format!(".{stem}.render{}.png", std::process::id()));
    let rendered = (|| {
        let root = BitMapBackend::new(&scratch, figure.pixel_size()).into_drawing_area();
        figure.render(root)?;
        std::fs::read(&scratch).map_err(|e| format!("reading back the rendered image: {e}"))
    })();
    let _ = std::fs::remove_file(&scratch);
    let bytes = rendered.map_err(backend)?;
    rtqmdp_policy::write_bytes_atomically(path, &bytes).map_err(|e| backend(e.to_string()))
}

/// Writes `figure` as an SVG file at `path`, atomically: rendered in memory, then written
/// with [`rtqmdp_policy::write_atomically`].
pub(crate) fn write_svg<F: Figure>(figure: &F, path: &Path) -> Result<(), PlotError> {
    register_font();
    let backend = |message: String| PlotError::Backend {
        path: path.display().to_string(),
        message,
    };
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, figure.pixel_size()).into_drawing_area();
        figure.render(root).map_err(backend)?;
    }
    rtqmdp_policy::write_bytes_atomically(path, s.as_bytes()).map_err(|e| backend(e.to_string()))
}

mod charts;
pub use charts::{Interval, IntervalChart, LineChart};
