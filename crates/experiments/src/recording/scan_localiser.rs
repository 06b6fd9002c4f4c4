//! [`ScanLocaliser`]: the replay's localiser driven step by step (the Python package's
//! `rtqmdp.Localiser`).

use super::*;

/// A lidar localiser driven step by step, as a robot's loop drives it (the Python package's
/// `rtqmdp.Localiser`): the localiser of [`replay`] without a recording.
///
/// * [`predict`](Self::predict) composes odometry motion `[dx m, dy m, dyaw rad]` (in the
///   robot frame at the previous odometry pose) onto an internal odometry pose; it moves no
///   particle.
/// * [`update`](Self::update) takes a scan. Its layout is read from the first scan
///   ([`LaserLayout`]); a later scan with another beam count or other angles is an error.
///   AMCL's update gate is applied to the odometry pose: when it passes, the particles move by
///   the odometry motion model from the last update's odometry pose (motion accumulates over
///   gated scans) and the scan weighs and resamples them, exactly as in [`replay`]; when it
///   does not, nothing changes and `false` is returned.
/// * [`reset`](Self::reset): `None` spreads the particles uniformly over the free poses
///   (global localisation), `Some([x, y, θ])` draws them about that pose with
///   [`ReplayOptions::start_sigma`]'s default deviations (0.5 m, 0.5 m, π/12). The next scan
///   then updates the filter (the gate is reset); motion before it is dropped.
///
/// Everything random flows from the seed: the same calls give the same particles.
#[derive(Debug, Clone)]
pub struct ScanLocaliser {
    world: World,
    map: MapWorld,
    params: FilterParams,
    kind: FilterKind,
    particles: Option<usize>,
    adaptive: Option<rtqmdp_filter::AdaptiveCount>,
    mount: LaserMount,
    start_sigma: [f64; 3],
    rng: Rng64,
    filter: LidarFilter,
    kld: Option<KldResampler>,
    layout: Option<LaserLayout>,
    on_map: Arc<MapWorld>,
    motion: rtqmdp_filter::OdometryMotion,
    gate: rtqmdp_filter::UpdateGate,
    odom: [f64; 3],
    scan: rtqmdp_world::Scan,
}

/// A [`ScanLocaliser`]'s pose estimate (m, rad).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ScanEstimate {
    /// Weighted mean x \[m\].
    pub x: f64,
    /// Weighted mean y \[m\].
    pub y: f64,
    /// Circular mean heading \[rad\].
    pub theta: f64,
    /// Standard deviation of x \[m\].
    pub std_x: f64,
    /// Standard deviation of y \[m\].
    pub std_y: f64,
    /// Standard deviation of the heading \[rad\].
    pub std_theta: f64,
}

impl ScanLocaliser {
    /// A localiser of `kind` (`lidar` or `lidar-uniform`) on the map world `world` (e.g.
    /// `NavigateConfig::map_world`) with the filter settings `params`, a laser mounted at
    /// `mount`, `particles` a fixed count or `None` for KLD-sampling's adaptive count (as
    /// [`ReplayOptions::particles`]), and `seed` for every random draw. The particles start
    /// uniform over the free poses.
    pub fn new(
        world: &World,
        params: &FilterParams,
        kind: FilterKind,
        mount: LaserMount,
        particles: Option<usize>,
        seed: u64,
    ) -> Result<Self, ExperimentError> {
        let map = on_map(world)?;
        if !matches!(kind.name(), "lidar" | "lidar-uniform") {
            return Err(ExperimentError::Invalid {
                field: "kind",
                expected: "a lidar localiser: \"lidar\" or \"lidar-uniform\"",
                got: kind.name().to_string(),
            });
        }
        if ![mount.x, mount.y, mount.yaw].iter().all(|v| v.is_finite()) {
            return Err(ExperimentError::Invalid {
                field: "laser_pose",
                expected: "finite numbers",
                got: format!("{:?}", [mount.x, mount.y, mount.yaw]),
            });
        }
        let (adaptive, n) = particle_plan(params, particles)?;
        let odo = recording_odometry(params)?;
        let mut rng: Rng64 = rng_from_seed(seed, 40);
        let on_map = Arc::new(map.clone());
        let filter = Self::build(kind, world, &on_map, params, n, &mut rng);
        Ok(Self {
            world: world.clone(),
            map: map.clone(),
            params: params.clone(),
            kind,
            particles,
            kld: adaptive.map(KldResampler::new),
            adaptive,
            mount,
            start_sigma: ReplayOptions::default().start_sigma,
            rng,
            filter,
            layout: None,
            on_map,
            motion: odo.motion,
            gate: odo.gate,
            odom: [0.0; 3],
            scan: rtqmdp_world::Scan { ranges: Vec::new() },
        })
    }

    fn build(
        kind: FilterKind,
        world: &World,
        on_map: &Arc<MapWorld>,
        params: &FilterParams,
        n: usize,
        rng: &mut Rng64,
    ) -> LidarFilter {
        let world = world.clone().on_map((**on_map).clone());
        if kind.name() == "lidar-uniform" {
            LidarFilter::uniform_gate(&world, on_map, params, n, rng)
        } else {
            LidarFilter::likelihood_field(&world, on_map, params, n, rng)
        }
    }

    fn count(&self) -> usize {
        self.particles
            .or(self.adaptive.as_ref().map(|a| a.max_particles))
            .unwrap_or(1000)
    }

    /// Restarts the localiser: `None` uniform over the free poses, `Some([x m, y m, θ rad])`
    /// about that pose (see the type's documentation). An error for a non-finite pose or one
    /// whose spread lands nowhere in free space; the particles are then unchanged (the random
    /// stream has moved on).
    pub fn reset(&mut self, start: Option<[f64; 3]>) -> Result<(), ExperimentError> {
        if let Some(p) = start
            && !p.iter().all(|v| v.is_finite())
        {
            return Err(ExperimentError::Invalid {
                field: "pose",
                expected: "finite x, y, theta",
                got: format!("{p:?}"),
            });
        }
        let n = self.count();
        let mut filter = Self::build(
            self.kind,
            &self.world,
            &self.on_map,
            &self.params,
            n,
            &mut self.rng,
        );
        if let Some(p) = start {
            start_about(&mut filter, p, self.start_sigma, n, &mut self.rng, "pose")?;
        }
        self.filter = filter;
        self.kld = self.adaptive.map(KldResampler::new);
        self.gate.reset();
        Ok(())
    }

    /// Composes odometry motion `[dx m, dy m, dyaw rad]`, in the robot frame at the current
    /// odometry pose, onto the odometry pose; the particles move at the next
    /// [`update`](Self::update) that passes the gate. An error (and no change) for non-finite
    /// numbers.
    pub fn predict(&mut self, delta: [f64; 3]) -> Result<(), ExperimentError> {
        if !delta.iter().all(|v| v.is_finite()) {
            return Err(ExperimentError::Invalid {
                field: "odom_delta",
                expected: "finite dx, dy, dyaw",
                got: format!("{delta:?}"),
            });
        }
        let [x, y, th] = self.odom;
        let (s, c) = th.sin_cos();
        self.odom = [
            x + c * delta[0] - s * delta[1],
            y + s * delta[0] + c * delta[1],
            wrap_angle(th + delta[2]),
        ];
        Ok(())
    }

    /// The odometry pose the deltas of [`predict`](Self::predict) composed (from the origin).
    pub fn odometry(&self) -> [f64; 3] {
        self.odom
    }

    /// One scan (its stamp and frame are not used): `Ok(true)` when the filter updated,
    /// `Ok(false)` when the gate held it back. An error (and no change) for an empty scan, a
    /// layout the lidar models refuse or, after the first scan, another layout.
    pub fn update(&mut self, scan: &Scan) -> Result<bool, ExperimentError> {
        if scan.ranges.is_empty() {
            return Err(ExperimentError::Invalid {
                field: "ranges",
                expected: "at least one range",
                got: "none".into(),
            });
        }
        match &self.layout {
            Some(layout) => {
                if let Some(changed) = layout.change(scan) {
                    return Err(ExperimentError::Invalid {
                        field: "scan",
                        expected: "the layout of the first scan",
                        got: changed,
                    });
                }
            }
            None => self.adopt_layout(scan)?,
        }
        let now = mm(self.odom);
        let Some(prev) = self.gate.pass(&now) else {
            return Ok(false);
        };
        let Some(layout) = &self.layout else {
            return Ok(false);
        };
        layout.convert(scan, &mut self.scan);
        self.filter
            .predict_odometry(&self.motion, &prev, &now, &mut self.rng);
        self.filter
            .update_scan(&self.scan, self.kld.as_mut(), &mut self.rng);
        Ok(true)
    }

    /// The first scan: the lidar models rebuilt for its layout, the particles kept.
    fn adopt_layout(&mut self, scan: &Scan) -> Result<(), ExperimentError> {
        if !(scan.angle_min.is_finite()
            && scan.angle_increment.is_finite()
            && scan.range_max.is_finite()
            && scan.range_min.is_finite())
        {
            return Err(ExperimentError::Invalid {
                field: "scan",
                expected: "finite angle_min, angle_increment, range_min and range_max",
                got: format!(
                    "{}, {}, {}, {}",
                    scan.angle_min, scan.angle_increment, scan.range_min, scan.range_max
                ),
            });
        }
        let layout = LaserLayout::of(scan, &self.mount, self.map.lidar.config());
        let lidar = layout.checked_lidar("scan")?;
        let on_map = Arc::new(MapWorld::new(
            self.map.map.clone(),
            self.map.space.clone(),
            lidar,
        ));
        let poses = self.filter.particles().to_vec();
        let mut filter = Self::build(
            self.kind,
            &self.world,
            &on_map,
            &self.params,
            poses.len(),
            &mut self.rng,
        );
        filter.set_particles(&poses, &mut self.rng);
        self.filter = filter;
        self.on_map = on_map;
        self.layout = Some(layout);
        Ok(())
    }

    /// The laser's layout (after the first scan).
    pub fn layout(&self) -> Option<&LaserLayout> {
        self.layout.as_ref()
    }

    /// The particles `[x m, y m, θ rad]`.
    pub fn particles(&self) -> Vec<[f64; 3]> {
        self.filter
            .particles()
            .iter()
            .map(|p| [p.x / MM, p.y / MM, p.theta])
            .collect()
    }

    /// The particles' weights (summing to 1).
    pub fn weights(&self) -> &[f64] {
        self.filter.weights()
    }

    /// The weighted mean pose and its standard deviations.
    pub fn estimate(&self) -> ScanEstimate {
        let e = self.filter.estimate();
        ScanEstimate {
            x: e.mean.x / MM,
            y: e.mean.y / MM,
            theta: e.mean.theta,
            std_x: e.std_x / MM,
            std_y: e.std_y / MM,
            std_theta: e.std_theta,
        }
    }
}

impl LaserLayout {
    /// What differs between this layout and `scan`'s (`None`: it fits).
    pub fn change(&self, scan: &Scan) -> Option<String> {
        let mut what = Vec::new();
        if scan.ranges.len() != self.beams {
            what.push(format!(
                "{} ranges instead of {}",
                scan.ranges.len(),
                self.beams
            ));
        }
        if scan.angle_min != self.angle_min {
            what.push(format!(
                "angle_min {} instead of {}",
                scan.angle_min, self.angle_min
            ));
        }
        if scan.angle_increment != self.angle_increment {
            what.push(format!(
                "angle_increment {} instead of {}",
                scan.angle_increment, self.angle_increment
            ));
        }
        (!what.is_empty()).then(|| what.join(", "))
    }
}
