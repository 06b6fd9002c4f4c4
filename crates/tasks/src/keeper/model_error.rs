//! The reference the factorised transition model is measured against (`rtqmdp bench
//! model-error`): [`KeeperTask::brute_force_q`], Q(s, a) estimated from the continuous model
//! with joint pose and ball noise.

use super::{BallView, KeeperTask};
use rand::RngExt;
use rtqmdp_world::{Pose, ball_after_motion, rng_from_seed};

impl KeeperTask {
    /// Brute-force estimate of Q(s, a) for regular visible cell `s` from the continuous model
    /// with *joint* noise (pose and ball moved by the same realised motion), `samples` draws
    /// spread uniformly over the 5-D cell, successor cells valued with `v`. Returns (mean,
    /// standard error). This is the reference the factorised P is measured against.
    pub fn brute_force_q(
        &self,
        s: usize,
        a: usize,
        v: &[f32],
        samples: usize,
        seed: u64,
    ) -> (f64, f64) {
        let vis = self.space.subspace(0);
        let mut rng = rng_from_seed(seed, s as u64 * 64 + a as u64);
        let nominal = self.world.actions.get(a).motion;
        let axes = vis.axes();
        let mut idx = [0usize; 5];
        vis.unflat(s, &mut idx);
        let (mut sum, mut sum2) = (0.0f64, 0.0f64);
        for _ in 0..samples {
            let mut x = [0.0; 5];
            for k in 0..5 {
                let lo = axes[k].lower(idx[k]);
                x[k] = rng.random_range(lo..lo + axes[k].width);
            }
            let m = self.world.noise.sample(&nominal, &mut rng);
            let pose2 = Pose::from_degrees(x[0], x[1], x[2]).compose(&m);
            let (r2, phi2) = ball_after_motion(x[3], x[4].to_radians(), &m);
            let ret =
                self.step as f64 + self.value_of_entering(&pose2, self.ball_view(r2, phi2), v);
            sum += ret;
            sum2 += ret * ret;
        }
        let n = samples as f64;
        let mean = sum / n;
        (mean, ((sum2 / n - mean * mean).max(0.0) / n).sqrt())
    }

    /// Reward after the step cost plus discounted value of entering the continuous state
    /// (`pose`, `ball`) from a ball-visible state, with the successor valued at its cell as
    /// the discrete model does (a pose cell that is not free is out of the domain).
    fn value_of_entering(&self, pose: &Pose, ball: BallView, v: &[f32]) -> f64 {
        let g = self.discount as f64;
        let Some(p) = self
            .pose
            .locate(&[pose.x, pose.y, pose.theta.to_degrees()])
            .cell()
        else {
            return self.out_reward as f64;
        };
        if !self.pose_free[p] {
            return self.out_reward as f64;
        }
        match ball {
            BallView::Touched => self.out_reward as f64,
            BallView::Invisible => (self.ball_lost + self.r3[p]) as f64 + g * v[self.inv(p)] as f64,
            BallView::Visible { .. } => match self.cell_of(pose, ball) {
                Some(c) => g * v[c] as f64,
                None => self.out_reward as f64,
            },
        }
    }
}
