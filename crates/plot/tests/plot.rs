//! Tests of the field plots.

use rtqmdp_plot::FieldPlot;
use rtqmdp_world::{Pose, World};

#[test]
fn writes_png_and_svg_with_all_layers() {
    let world = World::default();
    let dir = tempfile::tempdir().unwrap();
    let traj: Vec<Pose> = (0..50)
        .map(|i| Pose::from_degrees(2000.0 - 10.0 * i as f64, -1000.0 + 20.0 * i as f64, 90.0))
        .collect();
    let parts: Vec<Pose> = (0..200)
        .map(|i| Pose::from_degrees(-500.0 + 5.0 * i as f64, 300.0, i as f64 * 7.0))
        .collect();
    let mut plot = FieldPlot::new(&world, "test plot");
    plot.add_particles(&parts, "particles")
        .add_trajectory(&traj, "path")
        .add_pose(traj[10], "true pose");
    let png = dir.path().join("a.png");
    let svg = dir.path().join("a.svg");
    plot.save_png(&png).unwrap();
    plot.save_svg(&svg).unwrap();
    assert!(std::fs::metadata(&png).unwrap().len() > 1000);
    let s = std::fs::read_to_string(&svg).unwrap();
    assert!(s.contains("<svg") && s.contains("test plot") && s.contains("beacon_own_left"));
    // zoomed view for Fig. 6 style plots
    FieldPlot::new(&world, "zoom")
        .zoom((1000.0, 2400.0), (-1350.0, 1350.0))
        .add_trajectory(&traj, "Δ = 50")
        .save_png(dir.path().join("z.png"))
        .unwrap();
    assert!(plot.to_svg_string().unwrap().contains("path"));
}

/// Zoomed in, only the landmarks inside the window are drawn and named: none snapped onto the
/// border, none next to the title.
#[test]
fn zoom_names_only_visible_landmarks() {
    let world = World::default();
    let path: Vec<Pose> = (0..30)
        .map(|i| Pose::from_degrees(1950.0 + 5.0 * i as f64, -1000.0 + 33.0 * i as f64, 80.0))
        .collect();
    let svg = FieldPlot::new(&world, "Fig. 6(a)")
        .zoom((1300.0, 2500.0), (-1400.0, 700.0))
        .width(800)
        .arrow_length(70.0)
        .add_trajectory_with_arrows(&path, "Δ = 0 mm", 4)
        .to_svg_string()
        .unwrap();
    assert!(svg.contains("goal_own"));
    for hidden in [
        "beacon_own_left",
        "beacon_own_right",
        "beacon_centre_left",
        "beacon_opp_left",
        "goal_opp",
    ] {
        assert!(
            !svg.contains(hidden),
            "{hidden} is outside the zoom window but named"
        );
    }
}

/// A figure whose write fails (a full disk, simulated by the atomic writer's fault hook)
/// leaves the old figure intact and no temporary or scratch file behind.
#[test]
fn a_failed_figure_write_leaves_the_old_figure_intact() {
    use rtqmdp_policy::faults::{Fault, inject};
    let dir = tempfile::tempdir().unwrap();
    let world = rtqmdp_world::World::default();
    let old = rtqmdp_plot::FieldPlot::new(&world, "old");
    let mut new = rtqmdp_plot::FieldPlot::new(&world, "new");
    new.add_pose(rtqmdp_world::Pose::new(0.0, 0.0, 0.0), "robot");
    for ext in ["png", "svg"] {
        let path = dir.path().join(format!("fig.{ext}"));
        let save = |p: &rtqmdp_plot::FieldPlot| {
            if ext == "png" {
                p.save_png(&path)
            } else {
                p.save_svg(&path)
            }
        };
        save(&old).unwrap();
        let before = std::fs::read(&path).unwrap();
        let armed = inject(1, Fault::Error);
        let e = save(&new).unwrap_err().to_string();
        drop(armed);
        assert!(e.contains("fig."), "{e}");
        assert!(
            std::fs::read(&path).unwrap() == before,
            "{ext}: the old figure was replaced"
        );
        save(&new).unwrap();
        assert!(
            std::fs::read(&path).unwrap() != before,
            "{ext}: the new figure differs"
        );
    }
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 2, "only the two figures remain: {names:?}");
}
