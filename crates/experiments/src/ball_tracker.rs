//! [`BallTracker`]: the keeper's ball estimate in its matches (paper §3.3), a
//! constant-velocity Kalman filter of the ball in the robot frame fed by the simulated
//! camera's ball detections and the commanded odometry. Re-exported from
//! [`keeper_match`](crate::keeper_match), which runs it in every match.

use rtqmdp_sim::closed_loop::ObservationTracker;
use rtqmdp_sim::{Frame, HeadAim};
use rtqmdp_tasks::BallEstimate;
use rtqmdp_world::{Target, World};

/// The keeper's ball estimate: a constant-velocity Kalman filter of the ball's position
/// \[mm\] and velocity \[mm/s\] in the robot frame. Each camera frame it predicts (ball motion,
/// white-noise acceleration `accel_sigma`), moves the estimate by the commanded odometry
/// (with the motion noise's scale σ as extra position noise), and updates on a ball detection
/// (distance and bearing noise of the camera, turned into a Cartesian covariance). A
/// detection more than 5σ (Mahalanobis) from the estimate restarts the filter there (the ball
/// was moved: a restart). After `timeout_s` without a detection the estimate is *not seen*.
#[derive(Debug, Clone)]
pub struct BallTracker {
    x: [f64; 4],
    p: [[f64; 4]; 4],
    initialised: bool,
    unseen_s: f64,
    dt: f64,
    timeout_s: f64,
    accel_var: f64,
    track_with_head: bool,
    bearing_sigma: f64,
    distance_ratio: f64,
    scale_sigma: f64,
}

/// Initial velocity standard deviation of a newly seen ball \[mm/s\].
const NEW_BALL_SPEED_SIGMA: f64 = 1500.0;

impl BallTracker {
    /// The tracker of `world` (`play.ball_tracker`, the camera's noise and frame period).
    pub fn new(world: &World) -> Self {
        let t = &world.play.ball_tracker;
        BallTracker {
            x: [0.0; 4],
            p: [[0.0; 4]; 4],
            initialised: false,
            unseen_s: f64::INFINITY,
            dt: world.camera.frame_period(world.action_duration),
            timeout_s: t.timeout_s,
            accel_var: t.accel_sigma * t.accel_sigma,
            track_with_head: t.track_with_head,
            bearing_sigma: world.camera.bearing_sigma,
            distance_ratio: world.camera.distance_sigma_ratio,
            scale_sigma: world.noise.scale_sigma,
        }
    }

    /// Whether the ball counts as seen (detected within `timeout_s`).
    pub fn seen(&self) -> bool {
        self.initialised && self.unseen_s <= self.timeout_s
    }

    /// Position \[mm\] and velocity \[mm/s\] in the robot frame.
    pub fn state(&self) -> [f64; 4] {
        self.x
    }

    #[allow(clippy::needless_range_loop)] // 4×4 matrix arithmetic reads best with indices
    fn predict(&mut self, odo: &rtqmdp_world::Motion) {
        let dt = self.dt;
        // ball motion: x += v dt
        self.x[0] += self.x[2] * dt;
        self.x[1] += self.x[3] * dt;
        let f = |p: &mut [[f64; 4]; 4]| {
            // P ← F P Fᵀ with F = [[I, dt I], [0, I]]
            for r in 0..4 {
                p[r][0] += dt * p[r][2];
                p[r][1] += dt * p[r][3];
            }
            for c in 0..4 {
                p[0][c] += dt * p[2][c];
                p[1][c] += dt * p[3][c];
            }
        };
        f(&mut self.p);
        let q = self.accel_var;
        let (q11, q12, q22) = (q * dt.powi(4) / 4.0, q * dt.powi(3) / 2.0, q * dt * dt);
        for k in 0..2 {
            self.p[k][k] += q11;
            self.p[k][k + 2] += q12;
            self.p[k + 2][k] += q12;
            self.p[k + 2][k + 2] += q22;
        }
        // robot motion: p ← R(−dθ)(p − d), v ← R(−dθ) v
        let (s, c) = odo.dtheta.sin_cos();
        let rot = |a: f64, b: f64| (c * a + s * b, -s * a + c * b);
        let (px, py) = rot(self.x[0] - odo.dx, self.x[1] - odo.dy);
        let (vx, vy) = rot(self.x[2], self.x[3]);
        self.x = [px, py, vx, vy];
        let g = [
            [c, s, 0.0, 0.0],
            [-s, c, 0.0, 0.0],
            [0.0, 0.0, c, s],
            [0.0, 0.0, -s, c],
        ];
        self.p = mul(&mul(&g, &self.p), &transpose(&g));
        let ds = self.scale_sigma;
        let r = px.hypot(py);
        let extra = (ds * odo.dx.hypot(odo.dy)).powi(2) + (ds * odo.dtheta * r).powi(2);
        self.p[0][0] += extra;
        self.p[1][1] += extra;
    }

    #[allow(clippy::needless_range_loop)] // as in predict
    fn update(&mut self, bearing: f64, distance: f64) {
        let (sb, cb) = bearing.sin_cos();
        let z = [distance * cb, distance * sb];
        let (vr, vt) = (
            (self.distance_ratio * distance).powi(2),
            (distance * self.bearing_sigma).powi(2),
        );
        // R = Rot(b) diag(vr, vt) Rot(b)ᵀ
        let rm = [
            [cb * cb * vr + sb * sb * vt, cb * sb * (vr - vt)],
            [cb * sb * (vr - vt), sb * sb * vr + cb * cb * vt],
        ];
        if !self.initialised || !self.seen() {
            self.restart_at(z, rm);
            return;
        }
        let s = [
            [self.p[0][0] + rm[0][0], self.p[0][1] + rm[0][1]],
            [self.p[1][0] + rm[1][0], self.p[1][1] + rm[1][1]],
        ];
        let det = s[0][0] * s[1][1] - s[0][1] * s[1][0];
        if det.is_nan() || det <= 0.0 {
            self.restart_at(z, rm);
            return;
        }
        let si = [
            [s[1][1] / det, -s[0][1] / det],
            [-s[1][0] / det, s[0][0] / det],
        ];
        let y = [z[0] - self.x[0], z[1] - self.x[1]];
        let d2 =
            y[0] * (si[0][0] * y[0] + si[0][1] * y[1]) + y[1] * (si[1][0] * y[0] + si[1][1] * y[1]);
        if d2 > 25.0 {
            self.restart_at(z, rm);
            return;
        }
        // K = P Hᵀ S⁻¹ (4×2)
        let mut k = [[0.0; 2]; 4];
        for (r, kr) in k.iter_mut().enumerate() {
            for (cidx, kc) in kr.iter_mut().enumerate() {
                *kc = self.p[r][0] * si[0][cidx] + self.p[r][1] * si[1][cidx];
            }
        }
        for r in 0..4 {
            self.x[r] += k[r][0] * y[0] + k[r][1] * y[1];
        }
        // P ← (I − K H) P
        let old = self.p;
        for r in 0..4 {
            for c in 0..4 {
                self.p[r][c] = old[r][c] - k[r][0] * old[0][c] - k[r][1] * old[1][c];
            }
        }
    }

    fn restart_at(&mut self, z: [f64; 2], rm: [[f64; 2]; 2]) {
        self.x = [z[0], z[1], 0.0, 0.0];
        self.p = [[0.0; 4]; 4];
        self.p[0][0] = rm[0][0];
        self.p[0][1] = rm[0][1];
        self.p[1][0] = rm[1][0];
        self.p[1][1] = rm[1][1];
        self.p[2][2] = NEW_BALL_SPEED_SIGMA * NEW_BALL_SPEED_SIGMA;
        self.p[3][3] = NEW_BALL_SPEED_SIGMA * NEW_BALL_SPEED_SIGMA;
        self.initialised = true;
    }
}

fn mul(a: &[[f64; 4]; 4], b: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let mut c = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            c[i][j] = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

fn transpose(a: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let mut t = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            t[i][j] = a[j][i];
        }
    }
    t
}

impl ObservationTracker<BallEstimate> for BallTracker {
    fn observation(&self) -> BallEstimate {
        if self.seen() {
            BallEstimate::RobotFrame {
                r: self.x[0].hypot(self.x[1]),
                phi: self.x[1].atan2(self.x[0]),
            }
        } else {
            BallEstimate::NotSeen
        }
    }
    fn frame(&mut self, frame: &Frame<'_>) {
        self.unseen_s += self.dt;
        if self.initialised {
            self.predict(&frame.odometry.delta);
        }
        if let Some(d) = frame.detections.iter().find(|d| d.target == Target::Ball) {
            self.update(d.bearing, d.distance);
            self.unseen_s = 0.0;
        }
    }
    fn reset(&mut self) {
        self.initialised = false;
        self.unseen_s = f64::INFINITY;
    }
    fn head_aim(&self) -> Option<HeadAim> {
        (self.track_with_head && self.seen()).then_some(HeadAim {
            x: self.x[0],
            y: self.x[1],
            vx: self.x[2],
            vy: self.x[3],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ball_tracker_follows_a_rolling_ball_and_times_out() {
        let w = World::default();
        let mut t = BallTracker::new(&w);
        assert_eq!(t.observation(), BallEstimate::NotSeen);
        // a ball 1 m ahead rolling towards the robot at 500 mm/s, seen without noise
        let dt = t.dt;
        let still = rtqmdp_world::Motion::ZERO;
        for k in 0..25 {
            let x = 1000.0 - 500.0 * dt * k as f64;
            t.unseen_s += dt;
            if t.initialised {
                t.predict(&still);
            }
            t.update(0.0, x);
            t.unseen_s = 0.0;
        }
        let s = t.state();
        assert!(
            (s[0] - (1000.0 - 500.0 * dt * 24.0)).abs() < 20.0,
            "x {}",
            s[0]
        );
        assert!((s[2] + 500.0).abs() < 150.0, "vx {}", s[2]);
        assert!(t.head_aim().is_some());
        // unseen for longer than the timeout: not seen
        let frames = (w.play.ball_tracker.timeout_s / dt).ceil() as usize + 1;
        for _ in 0..frames {
            t.unseen_s += dt;
            t.predict(&still);
        }
        assert_eq!(t.observation(), BallEstimate::NotSeen);
        assert!(t.head_aim().is_none());
    }

    #[test]
    fn the_tracker_moves_the_ball_with_the_robot() {
        let w = World::default();
        let mut t = BallTracker::new(&w);
        t.update(0.0, 1000.0);
        t.unseen_s = 0.0;
        // the robot turns left by 90°: a ball straight ahead is now on the right
        t.predict(&rtqmdp_world::Motion::new(
            0.0,
            0.0,
            std::f64::consts::FRAC_PI_2,
        ));
        let s = t.state();
        assert!(s[0].abs() < 1e-6 && (s[1] + 1000.0).abs() < 1e-6, "{s:?}");
        // and forward by 300 mm: the ball is 300 mm closer along x
        let mut t = BallTracker::new(&w);
        t.update(0.0, 1000.0);
        t.predict(&rtqmdp_world::Motion::new(300.0, 0.0, 0.0));
        assert!((t.state()[0] - 700.0).abs() < 1e-6);
    }
}
