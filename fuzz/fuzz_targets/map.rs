//! Fuzz target `map`: arbitrary bytes as a `map_server` map — the input split at its first
//! NUL byte into the YAML text and the image bytes — read by `OccupancyMap::from_parts`, every
//! check `OccupancyMap::load` makes but the files' own. Reading may refuse, naming the file and
//! field, but must not panic, nor allocate beyond the cell limit; a map that reads has the
//! cells its size says, and saving and reading it again gives the same cells.
#![no_main]

use libfuzzer_sys::fuzz_target;
use rtqmdp_map::{OccupancyMap, Pgm};
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let (yaml, image) = match data.iter().position(|&b| b == 0) {
        Some(i) => (&data[..i], &data[i + 1..]),
        None => (data, &[][..]),
    };
    // the image on its own
    if let Ok(p) = Pgm::parse(image) {
        assert_eq!(p.pixels.len(), p.width * p.height);
    }
    let Ok(text) = std::str::from_utf8(yaml) else {
        return;
    };
    let Ok(map) = OccupancyMap::from_parts(text, Path::new("fuzz.yaml"), image) else {
        return;
    };
    assert_eq!(map.cells().len(), map.width() * map.height());
    assert!(map.resolution().is_finite() && map.resolution() > 0.0);
    let (yaml_back, image_back) = map.encode("fuzz.pgm");
    let back = OccupancyMap::from_parts(&yaml_back, Path::new("fuzz.yaml"), &image_back)
        .expect("a map's own encoding reads back");
    assert_eq!(back.cells(), map.cells());
});
