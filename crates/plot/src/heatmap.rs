//! Heat maps of a value function over an x-y grid, one panel per layer (a heading, say),
//! written as PNG with the shipped font.

use crate::{FAMILY, PlotError, register_font};
use plotters::prelude::*;
use std::path::Path;

/// Panels of `nx × ny` cells with one colour scale over all of them; a cell without a value
/// (`None`: out of the domain) is drawn dark grey.
#[derive(Debug, Clone)]
pub struct HeatMapGrid {
    title: String,
    nx: usize,
    ny: usize,
    panels: Vec<(String, Panel)>,
    columns: usize,
    max_panel_px: usize,
    /// The colour scale's range when set ([`range`](HeatMapGrid::range)).
    range: Option<(f32, f32)>,
}

/// The values of one panel: of every cell, or of the cells its pixels show.
#[derive(Debug, Clone)]
enum Panel {
    /// `values[ix * ny + iy]`.
    Cells(Vec<Option<f32>>),
    /// `values[px * rows + py]`, pixel column `px` and row `py` (top first) of
    /// [`HeatMapGrid::drawn_cells`].
    Drawn(Vec<Option<f32>>),
}

impl HeatMapGrid {
    /// An empty grid of panels of `nx × ny` cells (x to the right, y upwards).
    pub fn new(title: &str, nx: usize, ny: usize) -> Self {
        Self {
            title: title.to_string(),
            nx: nx.max(1),
            ny: ny.max(1),
            panels: Vec::new(),
            columns: 6,
            max_panel_px: 240,
            range: None,
        }
    }

    /// The panel's size in pixels and the scale (pixels per cell).
    fn panel_px(&self) -> (u32, u32, f64) {
        // At most max_panel_px along the longer side, whole pixels per cell or whole cells
        // per pixel.
        let scale = self.max_panel_px as f64 / self.nx.max(self.ny) as f64;
        (
            ((self.nx as f64 * scale).round() as u32).max(1),
            ((self.ny as f64 * scale).round() as u32).max(1),
            scale,
        )
    }

    /// The cells a panel's pixels show: the `ix` of each pixel column and the `iy` of each
    /// pixel row (top row first). A large grid draws only these, so a caller may hand only
    /// their values ([`drawn_panel`](Self::drawn_panel)).
    pub fn drawn_cells(&self) -> (Vec<usize>, Vec<usize>) {
        let (pw, ph, scale) = self.panel_px();
        let xs = (0..pw)
            .map(|px| (((px as f64 + 0.5) / scale) as usize).min(self.nx - 1))
            .collect();
        let ys = (0..ph)
            .map(|py| self.ny - 1 - (((py as f64 + 0.5) / scale) as usize).min(self.ny - 1))
            .collect();
        (xs, ys)
    }

    /// Adds a panel of the drawn cells only: `values[px * rows + py]` the value of cell
    /// `(xs[px], ys[py])` of [`drawn_cells`](Self::drawn_cells). Panics if the length is not
    /// `xs.len() · ys.len()`.
    pub fn drawn_panel(&mut self, caption: &str, values: Vec<Option<f32>>) -> &mut Self {
        let (pw, ph, _) = self.panel_px();
        assert_eq!(values.len(), (pw * ph) as usize, "one value per pixel");
        self.panels
            .push((caption.to_string(), Panel::Drawn(values)));
        self
    }

    /// Sets the colour scale's range (by default the least and largest value of the panels;
    /// a caller of [`drawn_panel`](Self::drawn_panel) gives that of all cells).
    pub fn range(&mut self, lo: f32, hi: f32) -> &mut Self {
        self.range = Some((lo, hi));
        self
    }

    /// Adds a panel: `values[ix * ny + iy]`. Panics if the length is not `nx · ny`.
    pub fn panel(&mut self, caption: &str, values: Vec<Option<f32>>) -> &mut Self {
        assert_eq!(values.len(), self.nx * self.ny, "one value per cell");
        self.panels
            .push((caption.to_string(), Panel::Cells(values)));
        self
    }

    /// Panels per row (default 6).
    pub fn columns(&mut self, c: usize) -> &mut Self {
        self.columns = c.max(1);
        self
    }

    /// Writes the PNG.
    pub fn save_png<P: AsRef<Path>>(&self, path: P) -> Result<(), PlotError> {
        register_font();
        let path = path.as_ref();
        let err = |message: String| PlotError::Backend {
            path: path.display().to_string(),
            message,
        };
        let (pw, ph, scale) = self.panel_px();
        let n = self.panels.len().max(1);
        let cols = self.columns.min(n);
        let rows = n.div_ceil(cols);
        let (cap, gap, head, bar) = (18u32, 8u32, 40u32, 50u32);
        let width = cols as u32 * (pw + gap) + gap;
        let height = head + rows as u32 * (ph + cap + gap) + bar;
        let (lo, hi) = self.range.unwrap_or_else(|| {
            self.panels
                .iter()
                .flat_map(|(_, p)| match p {
                    Panel::Cells(v) | Panel::Drawn(v) => v.iter().flatten(),
                })
                .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| {
                    (a.min(v), b.max(v))
                })
        });
        let (lo, hi) = if lo.is_finite() {
            (lo, hi.max(lo + 1e-6))
        } else {
            (0.0, 1.0)
        };
        let root = BitMapBackend::new(path, (width, height)).into_drawing_area();
        let e = |x: DrawingAreaErrorKind<_>| err(x.to_string());
        root.fill(&WHITE).map_err(e)?;
        root.draw(&Text::new(
            self.title.clone(),
            (gap as i32, 10),
            (FAMILY, 20).into_font(),
        ))
        .map_err(e)?;
        for (k, (caption, values)) in self.panels.iter().enumerate() {
            let (r, c) = ((k / cols) as u32, (k % cols) as u32);
            let x0 = gap + c * (pw + gap);
            let y0 = head + r * (ph + cap + gap);
            root.draw(&Text::new(
                caption.clone(),
                (x0 as i32, y0 as i32),
                (FAMILY, 14).into_font(),
            ))
            .map_err(e)?;
            for px in 0..pw {
                for py in 0..ph {
                    let ix = ((px as f64 + 0.5) / scale) as usize;
                    let iy = self.ny - 1 - (((py as f64 + 0.5) / scale) as usize).min(self.ny - 1);
                    let value = match values {
                        Panel::Cells(v) => v[ix.min(self.nx - 1) * self.ny + iy],
                        Panel::Drawn(v) => v[(px * ph + py) as usize],
                    };
                    let col = match value {
                        Some(v) => colour((v - lo) / (hi - lo)),
                        None => RGBColor(60, 60, 60),
                    };
                    root.draw_pixel(((x0 + px) as i32, (y0 + cap + py) as i32), &col)
                        .map_err(e)?;
                }
            }
        }
        // Colour bar.
        let y = (height - bar + 12) as i32;
        let bw = (width - 2 * gap - 160).max(10);
        for i in 0..bw {
            let col = colour(i as f32 / (bw - 1).max(1) as f32);
            root.draw(&Rectangle::new(
                [
                    (gap as i32 + 80 + i as i32, y),
                    (gap as i32 + 81 + i as i32, y + 14),
                ],
                col.filled(),
            ))
            .map_err(e)?;
        }
        let font = (FAMILY, 13).into_font();
        root.draw(&Text::new(
            format!("{lo:.1}"),
            (gap as i32, y),
            font.clone(),
        ))
        .map_err(e)?;
        root.draw(&Text::new(
            format!("{hi:.1}"),
            ((gap + 90 + bw) as i32, y),
            font,
        ))
        .map_err(e)?;
        root.present().map_err(e)?;
        Ok(())
    }
}

/// A perceptually ordered colour for `t` in \[0, 1\] (dark blue → yellow, viridis-like).
fn colour(t: f32) -> RGBColor {
    const STOPS: [(f32, f32, f32); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    } * (STOPS.len() - 1) as f32;
    let i = (t as usize).min(STOPS.len() - 2);
    let f = t - i as f32;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let mix = |x: f32, y: f32| (x + (y - x) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_heat_map_is_written() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("h.png");
        let mut h = HeatMapGrid::new("V*", 20, 10);
        for k in 0..3 {
            h.panel(
                &format!("layer {k}"),
                (0..200)
                    .map(|i| (i % 7 != 0).then_some(i as f32 * k as f32))
                    .collect(),
            );
        }
        h.save_png(&p).unwrap();
        assert!(std::fs::metadata(&p).unwrap().len() > 1000);
    }

    #[test]
    fn drawn_panels_with_the_range_of_all_cells_draw_the_same_picture() {
        let dir = tempfile::tempdir().unwrap();
        // more cells than pixels (cells skipped), and fewer (cells repeated)
        for (nx, ny) in [(700, 300), (20, 9)] {
            let value = |k: usize, ix: usize, iy: usize| {
                (!(ix + 2 * iy).is_multiple_of(11)).then_some((ix * 3 + iy * k) as f32 * 0.01)
            };
            let (mut full, mut drawn) = (
                HeatMapGrid::new("V*", nx, ny),
                HeatMapGrid::new("V*", nx, ny),
            );
            let (xs, ys) = drawn.drawn_cells();
            let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
            for k in 0..3 {
                let cells: Vec<_> = (0..nx * ny).map(|c| value(k, c / ny, c % ny)).collect();
                cells
                    .iter()
                    .flatten()
                    .for_each(|&v| (lo, hi) = (lo.min(v), hi.max(v)));
                full.panel(&format!("layer {k}"), cells);
                let px: Vec<_> = xs
                    .iter()
                    .flat_map(|&ix| ys.iter().map(move |&iy| value(k, ix, iy)))
                    .collect();
                drawn.drawn_panel(&format!("layer {k}"), px);
            }
            drawn.range(lo, hi);
            let (a, b) = (dir.path().join("a.png"), dir.path().join("b.png"));
            full.save_png(&a).unwrap();
            drawn.save_png(&b).unwrap();
            assert_eq!(
                std::fs::read(&a).unwrap(),
                std::fs::read(&b).unwrap(),
                "{nx} x {ny}"
            );
        }
    }
}
