//! The data layers of a [`FieldPlot`](super::FieldPlot), one function per kind: particle
//! clouds, trajectories, poses, scatter points and single points. Each draws only what lies in
//! the zoom window and adds the pixels it covers to the ink the legend and names avoid.

use super::draw::{Chart, View, err};
use crate::geometry::{Pt, Px, arrow_segments, sample_ink};
use plotters::prelude::*;
use rtqmdp_world::Pose;

/// A particle cloud: a dot per particle in the window (and a heading tick when `headings`),
/// labelled with the particle count.
pub(super) fn draw_particles<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    view: &View,
    poses: &[Pose],
    label: &str,
    color: RGBColor,
    headings: bool,
    ink: &mut Vec<Px>,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let win = &view.win;
    let px = |p: &Pt| view.px(p);
    let al = view.al;
    let c = color;
    let visible: Vec<&Pose> = poses.iter().filter(|p| win.contains((p.x, p.y))).collect();
    if headings {
        let ticks: Vec<Vec<Pt>> = visible
            .iter()
            .filter_map(|p| {
                let (s, co) = p.theta.sin_cos();
                win.clip_segment_points((p.x, p.y), (p.x + 0.4 * al * co, p.y + 0.4 * al * s))
            })
            .map(|(a, b)| vec![a, b])
            .collect();
        chart
            .draw_series(ticks.into_iter().map(|t| PathElement::new(t, c.mix(0.4))))
            .map_err(err)?;
    }
    ink.extend(visible.iter().map(|p| px(&(p.x, p.y))));
    chart
        .draw_series(
            visible
                .iter()
                .map(|p| Circle::new((p.x, p.y), 2, c.mix(0.7).filled())),
        )
        .map_err(err)?
        .label(format!("{label} ({} particles)", poses.len()))
        .legend(move |(x, y)| Circle::new((x + 10, y), 3, c.filled()));
    Ok(())
}

/// A trajectory: the path, a heading arrow every `arrow_every` poses (none when 0), a circle
/// at the start and a cross at the end.
pub(super) fn draw_trajectory<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    view: &View,
    poses: &[Pose],
    label: &str,
    color: RGBColor,
    arrow_every: usize,
    ink: &mut Vec<Px>,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let win = &view.win;
    let px = |p: &Pt| view.px(p);
    let al = view.al;
    let c = color;
    let path: Vec<Pt> = poses.iter().map(|p| (p.x, p.y)).collect();
    let path = view.strokes(&path);
    for s in &path {
        sample_ink(&s.iter().map(px).collect::<Vec<_>>(), ink);
    }
    chart
        .draw_series(
            path.into_iter()
                .map(|s| PathElement::new(s, c.stroke_width(2))),
        )
        .map_err(err)?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    if arrow_every > 0 {
        let arrows: Vec<Vec<Pt>> = poses
            .iter()
            .step_by(arrow_every)
            .filter(|p| win.contains((p.x, p.y)))
            .flat_map(|p| arrow_segments(p, al))
            .filter_map(|[a, b]| win.clip_segment_points(a, b))
            .map(|(a, b)| vec![a, b])
            .collect();
        for a in &arrows {
            sample_ink(&a.iter().map(px).collect::<Vec<_>>(), ink);
        }
        chart
            .draw_series(
                arrows
                    .into_iter()
                    .map(|a| PathElement::new(a, c.stroke_width(1))),
            )
            .map_err(err)?;
    }
    if let Some(first) = poses.first().filter(|p| win.contains((p.x, p.y))) {
        chart
            .draw_series([
                EmptyElement::at((first.x, first.y)) + Circle::new((0, 0), 5, c.stroke_width(2))
            ])
            .map_err(err)?;
    }
    if let Some(last) = poses.last().filter(|p| win.contains((p.x, p.y))) {
        chart
            .draw_series([Cross::new((last.x, last.y), 5, c.stroke_width(2))])
            .map_err(err)?;
    }
    Ok(())
}

/// A pose: a heading arrow 1.5 arrow lengths long over a filled disc.
pub(super) fn draw_pose<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    view: &View,
    pose: &Pose,
    label: &str,
    color: RGBColor,
    ink: &mut Vec<Px>,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let win = &view.win;
    let px = |p: &Pt| view.px(p);
    let al = view.al;
    let c = color;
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
        sample_ink(&a.iter().map(px).collect::<Vec<_>>(), ink);
    }
    chart
        .draw_series(
            arrow
                .into_iter()
                .map(|a| PathElement::new(a, c.stroke_width(3))),
        )
        .map_err(err)?;
    chart
        .draw_series(inside.then(|| Circle::new((pose.x, pose.y), 6, c.filled())))
        .map_err(err)?
        .label(label)
        .legend(move |(x, y)| Circle::new((x + 10, y), 5, c.filled()));
    Ok(())
}

/// Scatter points: outlined discs, labelled with their count.
pub(super) fn draw_scatter<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    view: &View,
    points: &[Pt],
    label: &str,
    color: RGBColor,
    ink: &mut Vec<Px>,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let win = &view.win;
    let px = |p: &Pt| view.px(p);
    let c = color;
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
        .map_err(err)?
        .label(format!("{label} ({})", points.len()))
        .legend(move |(x, y)| Circle::new((x + 10, y), 5, c.filled()));
    Ok(())
}

/// A point: an outlined disc (no legend line when `label` is empty).
pub(super) fn draw_point<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    view: &View,
    p: Pt,
    label: &str,
    color: RGBColor,
    ink: &mut Vec<Px>,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let win = &view.win;
    let px = |p: &Pt| view.px(p);
    let c = color;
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
    let series = chart.draw_series(marks).map_err(err)?;
    if !label.is_empty() {
        series
            .label(label)
            .legend(move |(x, y)| Circle::new((x + 10, y), 5, c.filled()));
    }
    Ok(())
}
