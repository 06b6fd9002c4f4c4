//! Writing figures: [`PlotError`], the [`Figure`] trait every drawing implements, and the
//! two writers (PNG, SVG), both atomic through [`rtqmdp_policy::write_atomically`].

use crate::style::register_font;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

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

/// A drawing that can be written as PNG or SVG: the one place that opens the backends.
pub(crate) trait Figure {
    /// Size in pixels.
    fn pixel_size(&self) -> (u32, u32);
    /// Draws onto `root`.
    fn render<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<(), String>
    where
        DB::ErrorType: 'static;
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
