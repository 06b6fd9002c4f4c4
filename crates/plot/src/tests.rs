//! Tests of the field plot's clipping, path splitting and label layout.

use crate::geometry::*;
use crate::labels::*;
use crate::style::*;
use crate::*;
use plotters::prelude::*;
use rtqmdp_world::{Pose, World};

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
