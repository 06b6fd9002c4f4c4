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
    Particles { poses: Vec<Pose>, label: String, color: RGBColor, headings: bool },
    Trajectory { poses: Vec<Pose>, label: String, color: RGBColor, arrow_every: usize },
    Pose { pose: Pose, label: String, color: RGBColor },
    Point { x: f64, y: f64, label: String, color: RGBColor },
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
            landmarks: world.landmarks.iter().map(|l| (l.name.clone(), l.x, l.y)).collect(),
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
        self.layers.push(Layer::Particles { poses: particles.to_vec(), label: label.into(), color, headings: true });
        self
    }

    /// Adds a trajectory: the path through the poses, a heading arrow every few poses (about 20
    /// arrows in all), a circle at the start and a cross at the end.
    pub fn add_trajectory(&mut self, poses: &[Pose], label: &str) -> &mut Self {
        let color = self.color();
        let arrow_every = (poses.len() / 20).max(1);
        self.layers.push(Layer::Trajectory { poses: poses.to_vec(), label: label.into(), color, arrow_every });
        self
    }

    /// Adds a trajectory with a heading arrow at every `arrow_every`-th pose (0 = no arrows).
    pub fn add_trajectory_with_arrows(&mut self, poses: &[Pose], label: &str, arrow_every: usize) -> &mut Self {
        let color = self.color();
        self.layers.push(Layer::Trajectory { poses: poses.to_vec(), label: label.into(), color, arrow_every });
        self
    }

    /// Adds one pose drawn as a filled circle with a heading arrow (e.g. the true pose, the
    /// estimate).
    pub fn add_pose(&mut self, pose: Pose, label: &str) -> &mut Self {
        let color = self.color();
        self.layers.push(Layer::Pose { pose, label: label.into(), color });
        self
    }

    /// Adds a marker at field point (`x`, `y`) \[mm\] (a ball, say) in the colour of the layer
    /// added just before it (so a ball matches its trajectory); an empty label adds no legend
    /// entry.
    pub fn add_point(&mut self, x: f64, y: f64, label: &str) -> &mut Self {
        let color = match self.layers.last() {
            Some(Layer::Particles { color, .. } | Layer::Trajectory { color, .. } | Layer::Pose { color, .. } | Layer::Point { color, .. }) => *color,
            None => self.color(),
        };
        self.layers.push(Layer::Point { x, y, label: label.into(), color });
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
        register_font();
        let path = path.as_ref();
        let root = BitMapBackend::new(path, self.size()).into_drawing_area();
        self.draw(root).map_err(|message| PlotError::Backend { path: path.display().to_string(), message })
    }

    /// Writes the plot as an SVG file.
    pub fn save_svg<P: AsRef<Path>>(&self, path: P) -> Result<(), PlotError> {
        register_font();
        let path = path.as_ref();
        let root = SVGBackend::new(path, self.size()).into_drawing_area();
        self.draw(root).map_err(|message| PlotError::Backend { path: path.display().to_string(), message })
    }

    /// The plot as an SVG document in memory.
    pub fn to_svg_string(&self) -> Result<String, PlotError> {
        register_font();
        let mut s = String::new();
        {
            let root = SVGBackend::with_string(&mut s, self.size()).into_drawing_area();
            self.draw(root).map_err(|message| PlotError::Backend { path: "<string>".into(), message })?;
        }
        Ok(s)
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
            .build_cartesian_2d(self.x_range.0..self.x_range.1, self.y_range.0..self.y_range.1)
            .map_err(e)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x [mm]")
            .y_desc("y [mm]")
            .label_style((FAMILY, 12))
            .draw()
            .map_err(e)?;

        // field carpet, goals, walls
        let outline: Vec<(f64, f64)> = self.field.outline().to_vec();
        chart.draw_series(std::iter::once(Polygon::new(outline.clone(), RGBColor(232, 244, 232).filled()))).map_err(e)?;
        let (l, g, d) = (self.field.half_length(), self.field.goal_half_width(), self.field.goal_depth());
        chart
            .draw_series([
                Rectangle::new([(l, -g), (l + d, g)], RGBColor(135, 206, 250).mix(0.6).filled()),
                Rectangle::new([(-l - d, -g), (-l, g)], RGBColor(255, 215, 0).mix(0.6).filled()),
            ])
            .map_err(e)?;
        let mut closed = outline;
        closed.push(closed[0]);
        chart.draw_series(std::iter::once(PathElement::new(closed, BLACK.stroke_width(2)))).map_err(e)?;
        // goal mouths and centre line (thin)
        let hw = self.field.half_width();
        chart
            .draw_series([
                PathElement::new(vec![(l, -g), (l, g)], BLACK.mix(0.3).stroke_width(1)),
                PathElement::new(vec![(-l, -g), (-l, g)], BLACK.mix(0.3).stroke_width(1)),
                PathElement::new(vec![(0.0, -hw), (0.0, hw)], BLACK.mix(0.2).stroke_width(1)),
            ])
            .map_err(e)?;
        // landmarks
        for (name, x, y) in &self.landmarks {
            chart
                .draw_series(std::iter::once(
                    EmptyElement::at((*x, *y))
                        + Circle::new((0, 0), 5, RGBColor(90, 90, 90).filled())
                        + Text::new(name.clone(), (6, -12), (FAMILY, 10).into_font().color(&BLACK.mix(0.7))),
                ))
                .map_err(e)?;
        }

        let al = self.arrow_length;
        let arrow = move |p: &Pose, len: f64| -> Vec<(f64, f64)> {
            let (s, c) = p.theta.sin_cos();
            let tip = (p.x + len * c, p.y + len * s);
            let h = 0.3 * len;
            let (s1, c1) = (p.theta + 2.6).sin_cos();
            let (s2, c2) = (p.theta - 2.6).sin_cos();
            vec![(p.x, p.y), tip, (tip.0 + h * c1, tip.1 + h * s1), tip, (tip.0 + h * c2, tip.1 + h * s2)]
        };

        for layer in &self.layers {
            match layer {
                Layer::Particles { poses, label, color, headings } => {
                    let c = *color;
                    if *headings {
                        chart
                            .draw_series(poses.iter().map(|p| {
                                let (s, co) = p.theta.sin_cos();
                                PathElement::new(vec![(p.x, p.y), (p.x + 0.4 * al * co, p.y + 0.4 * al * s)], c.mix(0.4))
                            }))
                            .map_err(e)?;
                    }
                    chart
                        .draw_series(poses.iter().map(|p| Circle::new((p.x, p.y), 2, c.mix(0.7).filled())))
                        .map_err(e)?
                        .label(format!("{label} ({} particles)", poses.len()))
                        .legend(move |(x, y)| Circle::new((x + 10, y), 3, c.filled()));
                }
                Layer::Trajectory { poses, label, color, arrow_every } => {
                    let c = *color;
                    chart
                        .draw_series(LineSeries::new(poses.iter().map(|p| (p.x, p.y)), c.stroke_width(2)))
                        .map_err(e)?
                        .label(label.clone())
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
                    if *arrow_every > 0 {
                        chart
                            .draw_series(
                                poses.iter().step_by(*arrow_every).map(|p| PathElement::new(arrow(p, al), c.stroke_width(1))),
                            )
                            .map_err(e)?;
                    }
                    if let (Some(first), Some(last)) = (poses.first(), poses.last()) {
                        chart
                            .draw_series([
                                EmptyElement::at((first.x, first.y)) + Circle::new((0, 0), 5, c.stroke_width(2)),
                            ])
                            .map_err(e)?;
                        chart.draw_series([Cross::new((last.x, last.y), 5, c.stroke_width(2))]).map_err(e)?;
                    }
                }
                Layer::Pose { pose, label, color } => {
                    let c = *color;
                    chart.draw_series([PathElement::new(arrow(pose, 1.5 * al), c.stroke_width(3))]).map_err(e)?;
                    chart
                        .draw_series([Circle::new((pose.x, pose.y), 6, c.filled())])
                        .map_err(e)?
                        .label(label.clone())
                        .legend(move |(x, y)| Circle::new((x + 10, y), 5, c.filled()));
                }
                Layer::Point { x, y, label, color } => {
                    let c = *color;
                    let series = chart
                        .draw_series([Circle::new((*x, *y), 7, c.filled()), Circle::new((*x, *y), 7, BLACK.stroke_width(1))])
                        .map_err(e)?;
                    if !label.is_empty() {
                        series.label(label.clone()).legend(move |(x, y)| Circle::new((x + 10, y), 5, c.filled()));
                    }
                }
            }
        }
        if !self.layers.is_empty() {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK.mix(0.5))
                .label_font((FAMILY, 12))
                .draw()
                .map_err(e)?;
        }
        root.present().map_err(e)?;
        Ok(())
    }
}
