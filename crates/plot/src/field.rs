//! [`FieldPlot`]: a plot of the keeper world's field with layers (particle clouds,
//! trajectories, poses, points, scatters) drawn in the order added; the drawing itself is in
//! `field/draw.rs` (axes, field, landmarks, legend) and `field/layers.rs` (the data layers).

use crate::output::{Figure, PlotError, write_png, write_svg};
use crate::style::{PALETTE, register_font};
use plotters::coord::Shift;
use plotters::prelude::*;
use rtqmdp_world::{Field, Pose, World};
use std::path::Path;

mod draw;
mod layers;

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

    pub(crate) fn size(&self) -> (u32, u32) {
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
