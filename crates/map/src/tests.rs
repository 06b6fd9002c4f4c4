use super::*;
use proptest::prelude::*;

fn brute(map: &OccupancyMap) -> Vec<f64> {
    let (w, h) = (map.width(), map.height());
    let mut d = vec![f64::INFINITY; w * h];
    for ix in 0..w {
        for iy in 0..h {
            for jx in 0..w {
                for jy in 0..h {
                    if map.get(jx, jy) == Occupancy::Occupied {
                        let dx = ix as f64 - jx as f64;
                        let dy = iy as f64 - jy as f64;
                        let e = (dx * dx + dy * dy).sqrt() * map.resolution();
                        d[ix * h + iy] = d[ix * h + iy].min(e);
                    }
                }
            }
        }
    }
    d
}

proptest! {
    #[test]
    fn the_distance_transform_agrees_with_brute_force(
        w in 1usize..14, h in 1usize..14, seed in any::<u64>(), density in 0.0f64..0.4,
    ) {
        let map = OccupancyMap::from_fn(w, h, 0.05, [0.0, 0.0], |ix, iy| {
            let r = (seed ^ ((ix * 131 + iy * 7919) as u64).wrapping_mul(0x9e3779b97f4a7c15))
                .wrapping_mul(0x2545f4914f6cdd1d) >> 11;
            if (r as f64 / (1u64 << 53) as f64) < density { Occupancy::Occupied } else { Occupancy::Free }
        });
        let fast = distance_transform(&map, |o| o == Occupancy::Occupied);
        let slow = brute(&map);
        for (a, b) in fast.iter().zip(&slow) {
            prop_assert!(a == b || (a - b).abs() < 1e-9, "{a} vs {b}");
        }
    }
}

fn write_map(dir: &Path, image: &[u8], yaml_extra: &str) -> PathBuf {
    std::fs::write(dir.join("m.pgm"), image).unwrap();
    let y = dir.join("m.yaml");
    std::fs::write(
        &y,
        format!("image: m.pgm\nresolution: 0.05\norigin: [-1.0, 2.0, 0.0]\noccupied_thresh: 0.65\nfree_thresh: 0.196\n{yaml_extra}"),
    )
    .unwrap();
    y
}

#[test]
fn p5_and_p2_maps_load_with_thresholds_and_negate() {
    let dir = tempfile::tempdir().unwrap();
    // 3 x 2: top row black, free, grey(205); bottom row free, black, free.
    let mut p5 = b"P5\n# a comment\n3 2\n255\n".to_vec();
    p5.extend([0u8, 254, 205, 254, 0, 254]);
    let m = OccupancyMap::load(&write_map(dir.path(), &p5, "negate: 0\n")).unwrap();
    assert_eq!((m.width(), m.height()), (3, 2));
    assert_eq!(m.get(0, 1), Occupancy::Occupied);
    assert_eq!(m.get(1, 1), Occupancy::Free);
    assert_eq!(m.get(2, 1), Occupancy::Unknown);
    assert_eq!(m.get(1, 0), Occupancy::Occupied);
    assert_eq!(m.centre(0, 0), [-0.975, 2.025]);
    let p2 = b"P2\n3 2\n255\n0 254 205\n254 0 254\n";
    let m2 = OccupancyMap::load(&write_map(dir.path(), p2, "")).unwrap();
    assert_eq!(m, m2);
    // negate: white is occupied.
    let n = OccupancyMap::load(&write_map(dir.path(), p2, "negate: 1\n")).unwrap();
    assert_eq!(n.get(0, 1), Occupancy::Free);
    assert_eq!(n.get(1, 1), Occupancy::Occupied);
    // 16-bit P2 scales.
    let m16 = OccupancyMap::load(&write_map(dir.path(), b"P2 1 1 65535 65535", "")).unwrap();
    assert_eq!(m16.get(0, 0), Occupancy::Free);
    // save then load round-trips.
    let y = dir.path().join("saved.yaml");
    m.save(&y).unwrap();
    assert_eq!(OccupancyMap::load(&y).unwrap(), m);
}

#[test]
fn broken_maps_are_refused_with_the_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let short = b"P5\n4 4\n255\n\x00\x00\x00";
    let e = OccupancyMap::load(&write_map(dir.path(), short, ""))
        .unwrap_err()
        .to_string();
    assert!(e.contains("m.pgm") && e.contains("truncated"), "{e}");
    let e = OccupancyMap::load(&write_map(dir.path(), b"P2\n2 2\n255\n0 0 0", ""))
        .unwrap_err()
        .to_string();
    assert!(e.contains("truncated"), "{e}");
    let e = OccupancyMap::load(&write_map(dir.path(), b"P6\n1 1\n255\n\x00", ""))
        .unwrap_err()
        .to_string();
    assert!(e.contains("P5 or P2"), "{e}");

    let y = dir.path().join("missing.yaml");
    std::fs::write(&y, "image: nowhere.pgm\nresolution: 0.05\norigin: [0, 0, 0]\noccupied_thresh: 0.65\nfree_thresh: 0.2\n").unwrap();
    let e = OccupancyMap::load(&y).unwrap_err().to_string();
    assert!(
        e.contains("missing.yaml") && e.contains("`image`") && e.contains("nowhere.pgm"),
        "{e}"
    );

    for (text, field) in [
        ("resolution: 0\n", "resolution"),
        ("resolution: -0.1\n", "resolution"),
        ("resolution: .nan\n", "resolution"),
    ] {
        std::fs::write(dir.path().join("m.pgm"), b"P2 1 1 255 0").unwrap();
        let y = dir.path().join("r.yaml");
        std::fs::write(
            &y,
            format!(
                "image: m.pgm\n{text}origin: [0, 0, 0]\noccupied_thresh: 0.65\nfree_thresh: 0.2\n"
            ),
        )
        .unwrap();
        let e = OccupancyMap::load(&y).unwrap_err().to_string();
        assert!(
            e.contains("r.yaml") && e.contains(&format!("`{field}`")),
            "{e}"
        );
    }
    for (extra, field) in [("negate: 2\n", "negate"), ("mode: scale\n", "mode")] {
        let e = OccupancyMap::load(&write_map(dir.path(), b"P2 1 1 255 0", extra))
            .unwrap_err()
            .to_string();
        assert!(e.contains(&format!("`{field}`")), "{e}");
    }
    let y = dir.path().join("bad.yaml");
    std::fs::write(&y, "image: [unclosed\n").unwrap();
    let e = OccupancyMap::load(&y).unwrap_err().to_string();
    assert!(
        e.contains("bad.yaml") && e.contains("not a map YAML"),
        "{e}"
    );
    let e = OccupancyMap::load(&dir.path().join("none.yaml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("none.yaml") && e.contains("cannot read"), "{e}");
}

/// Hostile-user cases (issue #30): a PGM with more data than its header says was accepted as
/// a garbled map; an image that is a folder or a device was reported "(not found)".
#[test]
fn extra_pixel_data_and_non_regular_images_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let mut image = b"P5\n2 2\n255\n".to_vec();
    image.extend_from_slice(&[0, 254, 254, 0, 7, 7]);
    let yaml = write_map(dir.path(), &image, "");
    let e = OccupancyMap::load(&yaml).unwrap_err().to_string();
    assert!(e.contains("2 bytes after the 2 x 2 pixels"), "{e}");

    // a map YAML naming `image`, loaded: its error
    let load_naming = |name: &str, image: &str| {
        let y = dir.path().join(name);
        std::fs::write(
            &y,
            format!("image: {image}\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"),
        )
        .unwrap();
        OccupancyMap::load(&y).unwrap_err().to_string()
    };
    std::fs::create_dir(dir.path().join("img")).unwrap();
    let e = load_naming("f.yaml", "img");
    assert!(e.contains("a folder") && !e.contains("not found"), "{e}");
    #[cfg(unix)]
    {
        let e = load_naming("d.yaml", "/dev/zero");
        assert!(e.contains("not a regular file"), "{e}");
    }
    // the map's own save loads back to the same cells
    let map = OccupancyMap::from_fn(3, 2, 0.05, [1.0, -2.5], |ix, iy| match (ix + iy) % 3 {
        0 => Occupancy::Free,
        1 => Occupancy::Occupied,
        _ => Occupancy::Unknown,
    });
    let path = dir.path().join("saved.yaml");
    map.save(&path).unwrap();
    let back = OccupancyMap::load(&path).unwrap();
    assert_eq!(back.cells(), map.cells());
    assert_eq!(
        (back.resolution(), back.origin()),
        (map.resolution(), map.origin())
    );
}
