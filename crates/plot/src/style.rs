//! The shared style of every figure: the shipped font, the colour palette, and the sizes of
//! the field plot's markers, names and legend (pixels).

use plotters::prelude::*;
use std::sync::Once;

/// The shipped font (DejaVu Sans, see `assets/fonts/DejaVu-LICENSE.txt`).
pub(crate) const FONT: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");
/// Family name the font is registered under.
pub(crate) const FAMILY: &str = "sans-serif";

pub(crate) static REGISTER: Once = Once::new();

pub(crate) fn register_font() {
    REGISTER.call_once(|| {
        // The shipped file is a valid TrueType font; a failure would only lose the text.
        let _ = plotters::style::register_font(FAMILY, FontStyle::Normal, FONT);
    });
}

/// Colours of successive trajectories and particle sets.
pub(crate) const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// Radius of a landmark marker \[px\].
pub(crate) const LANDMARK_RADIUS: i32 = 5;
/// Font size of the landmark names \[px\].
pub(crate) const LABEL_FONT: u32 = 10;
/// Font size of the legend \[px\].
pub(crate) const LEGEND_FONT: u32 = 12;
/// Width of the legend's symbol column \[px\] (plotters' default).
pub(crate) const LEGEND_AREA: i32 = 30;
/// Legend padding \[px\] (plotters' default).
pub(crate) const LEGEND_MARGIN: i32 = 10;
/// Gap between the legend and the border of the plotting area \[px\].
pub(crate) const LEGEND_GAP: i32 = 5;
