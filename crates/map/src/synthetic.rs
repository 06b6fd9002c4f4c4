//! Synthetic maps for benchmarks and tests: a floor of rooms with doorways and pillars.

use crate::{Occupancy, OccupancyMap};

impl OccupancyMap {
    /// A synthetic floor of `cells × cells` cells of `resolution` \[m\]: outer walls, walls
    /// every 2.5 m with 1 m doorways, and a pillar in every room; returned with a goal pose at
    /// the room centre nearest the map's centre (\[m, m, rad\], heading 0). The floor of
    /// `rtqmdp bench navigate`.
    pub fn synthetic_floor(cells: usize, resolution: f64) -> (OccupancyMap, [f64; 3]) {
        let res = resolution;
        let room = ((2.5 / res).round() as usize).max(8);
        let door = (room * 2 / 5).max(2);
        let map = OccupancyMap::from_fn(cells, cells, res, [0.0, 0.0], |ix, iy| {
            let wall = |i: usize, j: usize| {
                i.is_multiple_of(room) && {
                    let k = j % room;
                    !(k >= (room - door) / 2 && k < (room + door) / 2)
                }
            };
            let (px, py) = (ix % room, iy % room);
            let pillar =
                (room / 5..room / 5 + 3).contains(&px) && (room / 5..room / 5 + 3).contains(&py);
            if ix == 0
                || iy == 0
                || ix == cells - 1
                || iy == cells - 1
                || wall(ix, iy)
                || wall(iy, ix)
                || pillar
            {
                Occupancy::Occupied
            } else {
                Occupancy::Free
            }
        });
        let centre =
            |c: usize| ((c / 2) / room * room + room / 2).min(cells - 2) as f64 * res + res / 2.0;
        (map, [centre(cells), centre(cells), 0.0])
    }
}
