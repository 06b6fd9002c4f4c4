//! Unit tests of the recording replay's parts.

use super::*;

fn scan(n: usize, angle_min: f32, inc: f32) -> Scan {
    Scan {
        stamp_s: 1.0,
        angle_min,
        angle_increment: inc,
        range_min: 0.1,
        range_max: 10.0,
        ranges: (0..n).map(|i| 1.0 + i as f32 * 0.01).collect(),
        frame_id: "laser".into(),
        stamp: None,
    }
}

/// The robot-frame endpoints the lidar models compute from the layout's beam angles and
/// the converted ranges, against the mount's own geometry for the recorded beams.
fn check_endpoints(s: &Scan, mount: &LaserMount) {
    let layout = LaserLayout::of(s, mount, &LidarConfig::default());
    let lidar = layout.lidar.check("laser").unwrap();
    let mut out = rtqmdp_world::Scan::default();
    layout.convert(s, &mut out);
    let [ox, oy, ot] = layout.lidar.offset;
    let n = s.ranges.len();
    let mut expected: Vec<(f64, f64)> = (0..n)
        .map(|i| mount.beam_end_in_base(s.angle(i), f64::from(s.ranges[i])))
        .collect();
    let mut got: Vec<(f64, f64)> = (0..n)
        .map(|k| {
            let a = lidar.angles()[k] + ot;
            (ox + out.ranges[k] * a.cos(), oy + out.ranges[k] * a.sin())
        })
        .collect();
    let key =
        |p: &(f64, f64)| (p.0 * 1e6).round() as i64 * 1_000_000_007 + (p.1 * 1e6).round() as i64;
    expected.sort_by_key(key);
    got.sort_by_key(key);
    for (e, g) in expected.iter().zip(&got) {
        assert!(
            (e.0 - g.0).abs() < 1e-5 && (e.1 - g.1).abs() < 1e-5,
            "{e:?} vs {g:?}"
        );
    }
    // and in the same beam order (counter-clockwise): compare unsorted too
    let unsorted: Vec<(f64, f64)> = if layout.reversed {
        (0..n)
            .rev()
            .map(|i| mount.beam_end_in_base(s.angle(i), f64::from(s.ranges[i])))
            .collect()
    } else {
        (0..n)
            .map(|i| mount.beam_end_in_base(s.angle(i), f64::from(s.ranges[i])))
            .collect()
    };
    for (k, e) in unsorted.iter().enumerate() {
        let a = lidar.angles()[k] + ot;
        let g = (ox + out.ranges[k] * a.cos(), oy + out.ranges[k] * a.sin());
        assert!(
            (e.0 - g.0).abs() < 1e-5 && (e.1 - g.1).abs() < 1e-5,
            "beam {k}: {e:?} vs {g:?}"
        );
    }
}

#[test]
fn layouts_put_every_beam_where_the_mount_says() {
    let front = LaserMount {
        x: 0.2,
        y: -0.05,
        yaw: 0.1,
        ..LaserMount::IDENTITY
    };
    let upside = LaserMount {
        upside_down: true,
        yaw: std::f64::consts::PI,
        ..front
    };
    for mount in [LaserMount::IDENTITY, front, upside] {
        for (n, a0, inc) in [
            (181, -std::f32::consts::FRAC_PI_2, 0.017453f32),
            (360, 3.1, -0.017453),
            (5, 0.0, 0.3),
            (1, 0.4, 0.0),
        ] {
            check_endpoints(&scan(n, a0, inc), &mount);
        }
    }
}

#[test]
fn rep_117_readings_become_no_return() {
    let mut s = scan(6, -0.5, 0.2);
    s.ranges = vec![f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 0.05, 11.0, 2.5];
    let layout = LaserLayout::of(&s, &LaserMount::IDENTITY, &LidarConfig::default());
    let mut out = rtqmdp_world::Scan::default();
    layout.convert(&s, &mut out);
    assert_eq!(out.ranges, vec![10.0, 10.0, 10.0, 10.0, 10.0, 2.5]);
    assert!(layout.fits(&s));
    assert!(!layout.fits(&scan(7, -0.5, 0.2)));
    assert!(!layout.fits(&scan(6, -0.4, 0.2)));
}

#[test]
fn interpolation_and_gaps() {
    let rows = vec![
        (0.0, [0.0, 0.0, 3.0]),
        (1.0, [1.0, 2.0, -3.0]),
        (5.0, [2.0, 2.0, 0.0]),
    ];
    let p = interpolate(&rows, 0.5, 1.5).unwrap();
    assert!((p[0] - 0.5).abs() < 1e-12 && (p[1] - 1.0).abs() < 1e-12);
    // 3 -> -3 rad the short way round passes through π
    assert!((p[2].abs() - std::f64::consts::PI).abs() < 1e-9, "{p:?}");
    assert_eq!(interpolate(&rows, 1.0, 1.5), Some([1.0, 2.0, -3.0]));
    assert_eq!(interpolate(&rows, 3.0, 1.5), None, "a 4 s gap");
    assert_eq!(interpolate(&rows, -0.1, 1.5), None);
    assert_eq!(interpolate(&rows, 5.1, 1.5), None);
}

#[test]
fn truth_files_are_checked() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let ok = Truth::from_csv(&write("ok.csv", "theta,t,x,y\n0.5,0,1,2\n0.5,1,2,2\n")).unwrap();
    assert_eq!(ok.at(0.5), Some([1.5, 2.0, 0.5]));
    for (name, text, says) in [
        ("missing.csv", "t,x,y\n0,1,2\n", "no column \"theta\""),
        ("nan.csv", "t,x,y,theta\n0,1,nan,0\n", "row 2"),
        (
            "back.csv",
            "t,x,y,theta\n1,1,1,0\n0,1,1,0\n",
            "does not increase",
        ),
        ("empty.csv", "t,x,y,theta\n", "no rows"),
    ] {
        let e = Truth::from_csv(&write(name, text)).unwrap_err().to_string();
        assert!(e.contains(says) && e.contains(name), "{name}: {e}");
    }
}

#[test]
fn starts_parse() {
    assert_eq!(parse_start("unknown"), Ok(RecordingStart::Unknown));
    assert_eq!(
        parse_start("1,-2,0.5"),
        Ok(RecordingStart::Known([1.0, -2.0, 0.5]))
    );
    assert!(parse_start("1,2").is_err());
    assert!(parse_start("1,2,nan").is_err());
}
