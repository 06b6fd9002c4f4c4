//! Where a robot may stand on a map, and a simulated 2-D lidar on it (metres and radians).
//!
//! - [`ObstacleGrid`]: the map's cells as blocked or not, with exact ray casting
//!   ([`ObstacleGrid::ray_cast`], Amanatides and Woo's cell traversal).
//! - [`FreeSpaceMap`]: a footprint (covering discs) checked against the distance transform.
//! - [`Lidar`]: a checked [`LidarConfig`]: beams over a field of view, a maximum range, a scan
//!   rate, the laser's offset on the robot, and the **beam model**'s noise (Thrun, Burgard and
//!   Fox, *Probabilistic Robotics*, §6.3): a Gaussian hit about the true range, short
//!   readings (exponential, truncated at the true range), max-range readings and uniform
//!   random readings, mixed with the four weights of the configuration.

use crate::{MapError, Occupancy, OccupancyMap, distance_transform};
use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// The map's cells as blocked (an obstacle for the robot and the laser) or not, in the map's
/// geometry (metres; cell `(ix, iy)` at `ix * height + iy`).
#[derive(Debug, Clone, PartialEq)]
pub struct ObstacleGrid {
    width: usize,
    height: usize,
    resolution: f64,
    origin: [f64; 2],
    blocked: Vec<bool>,
}

impl ObstacleGrid {
    /// The cells of `map` for which `obstacle` holds are blocked.
    pub fn new(map: &OccupancyMap, obstacle: impl Fn(Occupancy) -> bool) -> Self {
        Self {
            width: map.width(),
            height: map.height(),
            resolution: map.resolution(),
            origin: map.origin(),
            blocked: map.cells().iter().map(|&c| obstacle(c)).collect(),
        }
    }
    /// Cells along x.
    pub fn width(&self) -> usize {
        self.width
    }
    /// Cells along y.
    pub fn height(&self) -> usize {
        self.height
    }
    /// Cell size \[m\].
    pub fn resolution(&self) -> f64 {
        self.resolution
    }
    /// Lower-left corner of cell (0, 0) \[m\].
    pub fn origin(&self) -> [f64; 2] {
        self.origin
    }
    /// Whether cell `(ix, iy)` is blocked.
    pub fn is_blocked(&self, ix: usize, iy: usize) -> bool {
        self.blocked[ix * self.height + iy]
    }
    /// The blocked flags, `ix * height + iy`.
    pub fn blocked(&self) -> &[bool] {
        &self.blocked
    }
    /// The cell holding point `(x, y)` \[m\], if on the map.
    pub fn cell_of(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let fx = (x - self.origin[0]) / self.resolution;
        let fy = (y - self.origin[1]) / self.resolution;
        (fx >= 0.0 && fy >= 0.0 && fx < self.width as f64 && fy < self.height as f64)
            .then_some((fx as usize, fy as usize))
    }

    /// The distance \[m\] from `(x, y)` along direction `angle` \[rad\] to the first blocked
    /// cell, if one begins within `max_range`: 0 when `(x, y)` itself is in a blocked cell,
    /// `None` when the ray leaves the map (nothing outside the map stops a beam) or reaches
    /// `max_range` first, or when `(x, y)` is off the map or not finite.
    ///
    /// Exact: the cells are visited in the order the ray enters them (Amanatides and Woo, "A
    /// fast voxel traversal algorithm for ray tracing", 1987).
    pub fn ray_cast(&self, x: f64, y: f64, angle: f64, max_range: f64) -> Option<f64> {
        let (mut ix, mut iy) = self.cell_of(x, y)?;
        if self.is_blocked(ix, iy) {
            return Some(0.0);
        }
        let (s, c) = angle.sin_cos();
        let r = self.resolution;
        let fx = (x - self.origin[0]) / r;
        let fy = (y - self.origin[1]) / r;
        // distance along the ray to the next vertical / horizontal cell boundary, and between them
        let (step_x, mut t_x, dt_x) = axis_start(fx, ix, c, r);
        let (step_y, mut t_y, dt_y) = axis_start(fy, iy, s, r);
        loop {
            let t = t_x.min(t_y);
            if t > max_range {
                return None;
            }
            if t_x <= t_y {
                if step_x > 0 {
                    ix += 1;
                    if ix >= self.width {
                        return None;
                    }
                } else {
                    if ix == 0 {
                        return None;
                    }
                    ix -= 1;
                }
                t_x += dt_x;
            } else {
                if step_y > 0 {
                    iy += 1;
                    if iy >= self.height {
                        return None;
                    }
                } else {
                    if iy == 0 {
                        return None;
                    }
                    iy -= 1;
                }
                t_y += dt_y;
            }
            if self.is_blocked(ix, iy) {
                return Some(t);
            }
        }
    }
}

/// For one axis of the traversal: the step direction, the ray length to the first boundary
/// and the ray length between boundaries (infinite when the ray runs parallel to the axis).
fn axis_start(f: f64, i: usize, dir: f64, r: f64) -> (i32, f64, f64) {
    if dir > 0.0 {
        (1, ((i + 1) as f64 - f) * r / dir, r / dir)
    } else if dir < 0.0 {
        (-1, (f - i as f64) * r / -dir, r / -dir)
    } else {
        (0, f64::INFINITY, f64::INFINITY)
    }
}

/// A footprint on a map: free poses are those whose covering discs keep their clearance.
///
/// A disc `(offset, radius)` sits `offset` metres ahead of the pose along its heading. A pose
/// is free when, for every disc, the disc centre is on the map and the distance from the
/// centre of its cell to the nearest blocked cell centre is at least `radius + resolution / 2`
/// (the blocked cell's half-width) — the same test the navigation task applies to the centre
/// of a state's cell, so a pose in a free state's cell is free.
#[derive(Debug, Clone, PartialEq)]
pub struct FreeSpaceMap {
    grid: ObstacleGrid,
    clearance: Vec<f64>,
    discs: Vec<(f64, f64)>,
    free_cells: Vec<u32>,
    /// For a single disc on the pose: whether each cell is free for it (one lookup per test).
    centre_free: Option<Vec<bool>>,
    inv_res: f64,
}

impl FreeSpaceMap {
    /// The free space of `map` for a footprint covered by `discs` (offset along the heading
    /// \[m\], radius \[m\]), the cells for which `obstacle` holds being blocked.
    pub fn new(
        map: &OccupancyMap,
        obstacle: impl Fn(Occupancy) -> bool + Copy,
        discs: Vec<(f64, f64)>,
    ) -> Self {
        let grid = ObstacleGrid::new(map, obstacle);
        let clearance = distance_transform(map, obstacle);
        let need = discs.iter().map(|d| d.1).fold(0.0, f64::max) + map.resolution() / 2.0;
        let free_cells = (0..clearance.len())
            .filter(|&i| clearance[i] >= need)
            .map(|i| i as u32)
            .collect();
        let centre_free = match discs.as_slice() {
            &[(0.0, rho)] => {
                let need = rho + map.resolution() / 2.0;
                Some(clearance.iter().map(|&c| c >= need).collect())
            }
            _ => None,
        };
        Self {
            inv_res: 1.0 / map.resolution(),
            grid,
            clearance,
            discs,
            free_cells,
            centre_free,
        }
    }
    /// The blocked cells.
    pub fn grid(&self) -> &ObstacleGrid {
        &self.grid
    }
    /// Distance \[m\] from every cell centre to the nearest blocked cell centre
    /// ([`distance_transform`]).
    pub fn clearance(&self) -> &[f64] {
        &self.clearance
    }
    /// The covering discs (offset \[m\], radius \[m\]).
    pub fn discs(&self) -> &[(f64, f64)] {
        &self.discs
    }
    /// Whether the footprint at `(x, y, theta)` (m, m, rad) is free.
    #[inline]
    pub fn is_free(&self, x: f64, y: f64, theta: f64) -> bool {
        if !(x.is_finite() && y.is_finite() && theta.is_finite()) {
            return false;
        }
        if let Some(free) = &self.centre_free {
            let g = &self.grid;
            let fx = (x - g.origin[0]) * self.inv_res;
            let fy = (y - g.origin[1]) * self.inv_res;
            return fx >= 0.0
                && fy >= 0.0
                && fx < g.width as f64
                && fy < g.height as f64
                && free[fx as usize * g.height + fy as usize];
        }
        let half = self.grid.resolution / 2.0;
        self.discs.iter().all(|&(off, rho)| {
            let (px, py) = if off == 0.0 {
                (x, y)
            } else {
                (x + off * theta.cos(), y + off * theta.sin())
            };
            match self.grid.cell_of(px, py) {
                Some((ix, iy)) => self.clearance[ix * self.grid.height + iy] >= rho + half,
                None => false,
            }
        })
    }
    /// How far \[m\] every covering disc of the footprint at `(x, y, theta)` may move before the
    /// [`is_free`](Self::is_free) test could fail: the least, over the discs, of its cell's
    /// clearance less the disc's radius and half a cell, less √2 cells (a point and its cell's
    /// centre differ by up to half a cell diagonal at each end of the move; the distance
    /// transform changes by at most the distance between cell centres), and no farther than a
    /// cell short of the map's edge. Negative when the pose is not free or so close to an
    /// obstacle that nothing is promised; −∞ off the map. A path
    /// on which no disc centre moves farther than this is free at every point.
    #[inline]
    pub fn free_margin(&self, x: f64, y: f64, theta: f64) -> f64 {
        if !(x.is_finite() && y.is_finite() && theta.is_finite()) {
            return f64::NEG_INFINITY;
        }
        let r = self.grid.resolution;
        let slack = r / 2.0 + std::f64::consts::SQRT_2 * r;
        self.discs.iter().fold(f64::INFINITY, |m, &(off, rho)| {
            let (px, py) = if off == 0.0 {
                (x, y)
            } else {
                (x + off * theta.cos(), y + off * theta.sin())
            };
            let c = match self.grid.cell_of(px, py) {
                Some((ix, iy)) => self.clearance[ix * self.grid.height + iy] - rho - slack,
                None => f64::NEG_INFINITY,
            };
            // the disc centre must also stay on the map (off it nothing is free)
            let [ox, oy] = self.grid.origin;
            let (w, h) = (self.grid.width as f64 * r, self.grid.height as f64 * r);
            let edge = (px - ox).min(ox + w - px).min(py - oy).min(oy + h - py) - r;
            m.min(c).min(edge)
        })
    }
    /// The largest offset \[m\] of a covering disc from the pose (how far a turn of 1 rad moves
    /// a disc centre).
    pub fn largest_offset(&self) -> f64 {
        self.discs.iter().map(|d| d.0.abs()).fold(0.0, f64::max)
    }
    /// A pose drawn uniformly over the free poses (a uniform cell among those whose clearance
    /// admits the largest disc, a uniform point in it and a uniform heading, rejected until
    /// free), or `None` when no cell is free.
    pub fn sample_free<R: rand::Rng + ?Sized>(&self, rng: &mut R) -> Option<[f64; 3]> {
        if self.free_cells.is_empty() {
            return None;
        }
        let r = self.grid.resolution;
        let [ox, oy] = self.grid.origin;
        for _ in 0..10_000 {
            let c = self.free_cells[rng.random_range(0..self.free_cells.len())] as usize;
            let (ix, iy) = (c / self.grid.height, c % self.grid.height);
            let x = ox + (ix as f64 + rng.random::<f64>()) * r;
            let y = oy + (iy as f64 + rng.random::<f64>()) * r;
            let t = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
            if self.is_free(x, y, t) {
                return Some([x, y, t]);
            }
        }
        None
    }
}

/// A simulated 2-D lidar (section `[lidar]` of a navigation configuration; metres, radians).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LidarConfig {
    /// Beams per scan, evenly spaced over the field of view (first beam at −fov/2).
    pub beams: usize,
    /// Field of view \[rad\].
    pub field_of_view: f64,
    /// Maximum range \[m\]; a beam that hits nothing reads exactly this.
    pub max_range: f64,
    /// Scans per second.
    pub rate_hz: f64,
    /// The laser's pose on the robot `[forward m, left m, yaw rad]`.
    pub offset: [f64; 3],
    /// σ of a hit reading about the true range \[m\].
    pub sigma_hit: f64,
    /// Rate of the short readings' exponential \[1/m\].
    pub lambda_short: f64,
    /// Weight of hit readings.
    pub z_hit: f64,
    /// Weight of short readings (an unmapped obstacle in front).
    pub z_short: f64,
    /// Weight of max-range readings (a missed return).
    pub z_max: f64,
    /// Weight of uniform random readings.
    pub z_rand: f64,
}

impl Default for LidarConfig {
    fn default() -> Self {
        Self {
            beams: 241,
            field_of_view: 240f64.to_radians(),
            max_range: 5.6,
            rate_hz: 10.0,
            offset: [0.0, 0.0, 0.0],
            sigma_hit: 0.03,
            lambda_short: 1.0,
            z_hit: 0.90,
            z_short: 0.04,
            z_max: 0.03,
            z_rand: 0.03,
        }
    }
}

/// One scan: a range per beam \[m\], in beam order.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Scan {
    /// Ranges \[m\]; `max_range` for no return.
    pub ranges: Vec<f64>,
}

/// A checked [`LidarConfig`]: the beam angles and the normalised mixture weights.
#[derive(Debug, Clone, PartialEq)]
pub struct Lidar {
    config: LidarConfig,
    angles: Vec<f64>,
    /// Cumulative mixture weights (hit, short, max; rand is the rest).
    cumulative: [f64; 3],
}

impl LidarConfig {
    /// Checks every field (`section` names the section in errors, e.g. `"lidar"`).
    pub fn check(&self, section: &str) -> Result<Lidar, MapError> {
        let bad = |field: &str, expected, got: String| MapError::Invalid {
            field: format!("{section}.{field}"),
            expected,
            got,
        };
        if !(1..=4096).contains(&self.beams) {
            return Err(bad("beams", "a count in 1..=4096", self.beams.to_string()));
        }
        let pos = |field: &str, v: f64, max: f64| {
            if v.is_finite() && v > 0.0 && v <= max {
                Ok(v)
            } else {
                Err(bad(
                    field,
                    "a positive finite number in range",
                    v.to_string(),
                ))
            }
        };
        let fov = pos("field_of_view", self.field_of_view, std::f64::consts::TAU)?;
        pos("max_range", self.max_range, 1000.0)?;
        pos("rate_hz", self.rate_hz, 1000.0)?;
        pos("sigma_hit", self.sigma_hit, 100.0)?;
        pos("lambda_short", self.lambda_short, 1000.0)?;
        for (i, v) in self.offset.iter().enumerate() {
            if !(v.is_finite() && v.abs() <= 100.0) {
                return Err(bad(
                    &format!("offset[{i}]"),
                    "a finite number of magnitude <= 100",
                    v.to_string(),
                ));
            }
        }
        let w = [self.z_hit, self.z_short, self.z_max, self.z_rand];
        for (name, v) in ["z_hit", "z_short", "z_max", "z_rand"].iter().zip(w) {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(name, "a weight >= 0", v.to_string()));
            }
        }
        let sum: f64 = w.iter().sum();
        if sum <= 0.0 {
            return Err(bad(
                "z_hit",
                "weights z_hit + z_short + z_max + z_rand > 0",
                sum.to_string(),
            ));
        }
        let n = self.beams;
        // a full circle does not repeat its first beam
        let span = if (fov - std::f64::consts::TAU).abs() < 1e-12 {
            fov * (n as f64 - 1.0) / n as f64
        } else {
            fov
        };
        let angles = (0..n)
            .map(|k| {
                if n == 1 {
                    0.0
                } else {
                    -span / 2.0 + span * k as f64 / (n - 1) as f64
                }
            })
            .collect();
        Ok(Lidar {
            config: self.clone(),
            angles,
            cumulative: [w[0] / sum, (w[0] + w[1]) / sum, (w[0] + w[1] + w[2]) / sum],
        })
    }
}

impl Lidar {
    /// The configuration.
    pub fn config(&self) -> &LidarConfig {
        &self.config
    }
    /// Beams per scan.
    pub fn beams(&self) -> usize {
        self.angles.len()
    }
    /// Beam angles in the laser frame \[rad\], in beam order.
    pub fn angles(&self) -> &[f64] {
        &self.angles
    }
    /// Maximum range \[m\].
    pub fn max_range(&self) -> f64 {
        self.config.max_range
    }
    /// The normalised mixture weights `[hit, short, max, rand]`.
    pub fn weights(&self) -> [f64; 4] {
        let c = self.cumulative;
        [c[0], c[1] - c[0], c[2] - c[1], 1.0 - c[2]]
    }
    /// The laser's pose in the map `[x m, y m, yaw rad]` for the robot at `pose` (m, m, rad).
    pub fn laser_pose(&self, pose: [f64; 3]) -> [f64; 3] {
        let [fx, fy, ft] = self.config.offset;
        let (s, c) = pose[2].sin_cos();
        [
            pose[0] + c * fx - s * fy,
            pose[1] + s * fx + c * fy,
            pose[2] + ft,
        ]
    }
    /// The true ranges \[m\] from the robot at `pose` (m, m, rad): the ray cast of each beam,
    /// `max_range` when it hits nothing within range.
    pub fn true_ranges(&self, grid: &ObstacleGrid, pose: [f64; 3], out: &mut Vec<f64>) {
        let [lx, ly, lt] = self.laser_pose(pose);
        let max = self.config.max_range;
        out.clear();
        out.extend(
            self.angles
                .iter()
                .map(|a| grid.ray_cast(lx, ly, lt + a, max).unwrap_or(max).min(max)),
        );
    }
    /// A noisy scan from the robot at `pose` into `out` (cleared first): each beam's reading
    /// is drawn from the beam model's mixture about its true range `z*`: with weight z_hit
    /// `N(z*, σ_hit²)` clipped to `[0, max_range]`; z_short an exponential of rate λ
    /// truncated to `[0, z*]`; z_max exactly `max_range`; z_rand uniform on `[0, max_range]`.
    pub fn scan<R: rand::Rng + ?Sized>(
        &self,
        grid: &ObstacleGrid,
        pose: [f64; 3],
        rng: &mut R,
        out: &mut Vec<f64>,
    ) {
        self.true_ranges(grid, pose, out);
        let c = &self.config;
        let max = c.max_range;
        for z in out.iter_mut() {
            let u: f64 = rng.random();
            let truth = *z;
            *z = if u < self.cumulative[0] {
                let n: f64 = StandardNormal.sample(&mut *rng);
                if truth >= max {
                    // no surface within range: no return, not a blurred phantom below max
                    max
                } else {
                    (truth + c.sigma_hit * n).clamp(0.0, max)
                }
            } else if u < self.cumulative[1] {
                let v: f64 = rng.random();
                let tail = 1.0 - (-c.lambda_short * truth).exp();
                (-(1.0 - v * tail).ln() / c.lambda_short).min(truth)
            } else if u < self.cumulative[2] {
                max
            } else {
                rng.random::<f64>() * max
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// A 40 × 30 map at 0.1 m: a border wall, a block and a diagonal of single cells.
    fn handmade() -> OccupancyMap {
        OccupancyMap::from_fn(40, 30, 0.1, [-1.0, 0.5], |ix, iy| {
            let wall = ix == 0 || iy == 0 || ix == 39 || iy == 29;
            let block = (10..14).contains(&ix) && (8..20).contains(&iy);
            let diag = ix > 20 && ix < 30 && ix - 20 == iy;
            if wall || block || diag {
                Occupancy::Occupied
            } else {
                Occupancy::Free
            }
        })
    }

    /// The first blocked cell met marching in steps of `h` from `(x, y)`.
    fn brute(g: &ObstacleGrid, x: f64, y: f64, a: f64, max: f64, h: f64) -> Option<f64> {
        let (s, c) = a.sin_cos();
        let mut t = 0.0;
        while t <= max {
            match g.cell_of(x + t * c, y + t * s) {
                None => return None,
                Some((ix, iy)) if g.is_blocked(ix, iy) => return Some(t),
                _ => {}
            }
            t += h;
        }
        None
    }

    #[test]
    fn ray_cast_agrees_with_brute_force_marching() {
        let map = handmade();
        let g = ObstacleGrid::new(&map, |o| o == Occupancy::Occupied);
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
        let h = 1e-4;
        let mut hits = 0;
        for _ in 0..2000 {
            let x = -0.9 + rng.random::<f64>() * 3.8;
            let y = 0.6 + rng.random::<f64>() * 2.8;
            let a = rng.random_range(-4.0..4.0);
            let fast = g.ray_cast(x, y, a, 3.0);
            let slow = brute(&g, x, y, a, 3.0, h);
            match (fast, slow) {
                (Some(f), Some(b)) => {
                    hits += 1;
                    assert!(
                        f <= b + 1e-9 && b - f <= h + 1e-9,
                        "{x} {y} {a}: {f} vs {b}"
                    );
                }
                (None, None) => {}
                // within one marching step of the range limit
                (f, b) => assert!(
                    f.or(b).is_some_and(|t| t > 3.0 - h),
                    "{x} {y} {a}: {f:?} vs {b:?}"
                ),
            }
        }
        assert!(hits > 1500, "{hits}");
        // axis-parallel rays, exactly
        let t = g.ray_cast(0.05, 1.05, 0.0, 10.0).unwrap();
        assert!((t - 1.45).abs() < 1e-9, "{t}"); // the diagonal's cell (25, 5) starts at x = 1.5
        let t = g.ray_cast(0.05, 1.05, std::f64::consts::PI, 10.0).unwrap();
        assert!((t - 0.95).abs() < 1e-9, "{t}"); // the wall cell ends at x = −0.9
        assert_eq!(g.ray_cast(0.05, 1.05, 0.0, 0.5), None);
        assert_eq!(g.ray_cast(-0.95, 1.05, 0.0, 1.0), Some(0.0));
        assert_eq!(g.ray_cast(50.0, 1.05, 0.0, 1.0), None);
    }

    #[test]
    fn a_noiseless_lidar_reads_the_ray_casts_from_its_offset() {
        let map = handmade();
        let g = ObstacleGrid::new(&map, |o| o == Occupancy::Occupied);
        let cfg = LidarConfig {
            beams: 5,
            field_of_view: std::f64::consts::PI,
            offset: [0.1, 0.0, 0.0],
            z_short: 0.0,
            z_max: 0.0,
            z_rand: 0.0,
            sigma_hit: 1e-12,
            ..LidarConfig::default()
        };
        let lidar = cfg.check("lidar").unwrap();
        assert_eq!(lidar.angles().len(), 5);
        assert!((lidar.angles()[0] + std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(1);
        let mut out = Vec::new();
        // the robot at x = −0.05 facing +x puts the laser at x = 0.05
        lidar.scan(&g, [-0.05, 1.05, 0.0], &mut rng, &mut out);
        let ahead = g.ray_cast(0.05, 1.05, 0.0, 5.6).unwrap_or(5.6);
        assert!((out[2] - ahead).abs() < 1e-9, "{} vs {ahead}", out[2]);
        // the right-hand beam (−90°) hits the bottom wall, which ends at y = 0.6
        assert!((out[0] - 0.45).abs() < 1e-9, "{}", out[0]);
    }

    #[test]
    fn the_mixture_produces_each_kind_of_reading() {
        let map = handmade();
        let g = ObstacleGrid::new(&map, |o| o == Occupancy::Occupied);
        let lidar = LidarConfig {
            beams: 1000,
            field_of_view: 0.001,
            ..LidarConfig::default()
        }
        .check("lidar")
        .unwrap();
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(2);
        let mut truth = Vec::new();
        lidar.true_ranges(&g, [0.5, 1.05, 0.0], &mut truth);
        let z = truth[0];
        let mut out = Vec::new();
        let (mut near, mut max, mut n) = (0, 0, 0);
        for _ in 0..20 {
            lidar.scan(&g, [0.5, 1.05, 0.0], &mut rng, &mut out);
            for &r in &out {
                n += 1;
                if (r - z).abs() < 4.0 * 0.03 {
                    near += 1;
                }
                if r == 5.6 {
                    max += 1;
                }
                assert!((0.0..=5.6).contains(&r));
            }
        }
        let near = near as f64 / n as f64;
        let max = max as f64 / n as f64;
        assert!((near - 0.90).abs() < 0.02, "{near}");
        assert!((max - 0.03).abs() < 0.01, "{max}");
    }

    #[test]
    fn bad_lidar_fields_are_named() {
        let e = LidarConfig {
            beams: 0,
            ..LidarConfig::default()
        }
        .check("lidar")
        .unwrap_err();
        assert!(e.to_string().contains("lidar.beams"), "{e}");
        let e = LidarConfig {
            z_rand: -1.0,
            ..LidarConfig::default()
        }
        .check("lidar")
        .unwrap_err();
        assert!(e.to_string().contains("lidar.z_rand"), "{e}");
        let e = LidarConfig {
            max_range: f64::NAN,
            ..LidarConfig::default()
        }
        .check("lidar")
        .unwrap_err();
        assert!(e.to_string().contains("lidar.max_range"), "{e}");
    }

    #[test]
    fn free_space_keeps_the_disc_off_the_walls() {
        let map = handmade();
        let f = FreeSpaceMap::new(&map, |o| o == Occupancy::Occupied, vec![(0.0, 0.2)]);
        assert!(f.is_free(0.75, 1.05, 0.0));
        assert!(!f.is_free(-0.85, 1.05, 0.0)); // next to the left wall
        assert!(!f.is_free(0.05, 1.55, 0.0)); // inside the block
        assert!(!f.is_free(f64::NAN, 1.0, 0.0));
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(3);
        for _ in 0..200 {
            let [x, y, t] = f.sample_free(&mut rng).unwrap();
            assert!(f.is_free(x, y, t));
        }
    }
}
