//! Field-plot geometry in field coordinates \[mm\] and pixels: clipping to the zoom window
//! ([`Window`]), heading arrows, and the splitting and ink sampling of drawn paths.

use rtqmdp_world::Pose;

/// A point in field coordinates \[mm\].
pub(crate) type Pt = (f64, f64);
/// A point in backend (pixel) coordinates.
pub(crate) type Px = (i32, i32);

/// Paths are split at vertices where they turn by more than 120° (cosine of the turn below
/// this): plotters joins thick lines with unlimited inner miters, which at a near reversal
/// reach far across the plot.
pub(crate) const SHARP_TURN_COS: f64 = -0.5;

/// The visible window in field coordinates (ranges normalised to min ≤ max).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Window {
    pub(crate) x: (f64, f64),
    pub(crate) y: (f64, f64),
}

impl Window {
    pub(crate) fn new(x: (f64, f64), y: (f64, f64)) -> Self {
        Window {
            x: (x.0.min(x.1), x.0.max(x.1)),
            y: (y.0.min(y.1), y.0.max(y.1)),
        }
    }

    /// True when `p` is finite and inside the window (borders included).
    pub(crate) fn contains(&self, p: Pt) -> bool {
        p.0 >= self.x.0 && p.0 <= self.x.1 && p.1 >= self.y.0 && p.1 <= self.y.1
    }

    /// The parameters `t0 ≤ t1` in \[0, 1\] of the part of segment `a`–`b` inside the window
    /// (Liang–Barsky); `None` when none of it is, or a coordinate is not finite.
    pub(crate) fn clip_segment(&self, a: Pt, b: Pt) -> Option<(f64, f64)> {
        if ![a.0, a.1, b.0, b.1].iter().all(|v| v.is_finite()) {
            return None;
        }
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
        for (p, q) in [
            (-dx, a.0 - self.x.0),
            (dx, self.x.1 - a.0),
            (-dy, a.1 - self.y.0),
            (dy, self.y.1 - a.1),
        ] {
            if p == 0.0 {
                if q < 0.0 {
                    return None;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
                if t0 > t1 {
                    return None;
                }
            }
        }
        Some((t0, t1))
    }

    /// The end points of the visible part of segment `a`–`b`.
    pub(crate) fn clip_segment_points(&self, a: Pt, b: Pt) -> Option<(Pt, Pt)> {
        let (t0, t1) = self.clip_segment(a, b)?;
        let at = |t: f64| (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
        Some((
            if t0 == 0.0 { a } else { at(t0) },
            if t1 == 1.0 { b } else { at(t1) },
        ))
    }

    /// The visible runs of a polyline: one run per stretch inside the window, broken where the
    /// line leaves it or at a non-finite point. Each run has at least two points.
    pub(crate) fn clip_polyline(&self, pts: &[Pt]) -> Vec<Vec<Pt>> {
        let mut runs: Vec<Vec<Pt>> = Vec::new();
        let mut current: Vec<Pt> = Vec::new();
        for pair in pts.windows(2) {
            match self.clip_segment(pair[0], pair[1]) {
                Some((t0, t1)) => {
                    let (a, b) = self
                        .clip_segment_points(pair[0], pair[1])
                        .unwrap_or((pair[0], pair[1]));
                    if t0 > 0.0 || current.is_empty() {
                        if current.len() >= 2 {
                            runs.push(std::mem::take(&mut current));
                        }
                        current = vec![a];
                    }
                    current.push(b);
                    if t1 < 1.0 {
                        runs.push(std::mem::take(&mut current));
                    }
                }
                None => {
                    if current.len() >= 2 {
                        runs.push(std::mem::take(&mut current));
                    }
                    current.clear();
                }
            }
        }
        if current.len() >= 2 {
            runs.push(current);
        }
        runs
    }

    /// The part of polygon `pts` inside the window (Sutherland–Hodgman); fewer than three
    /// points when nothing of it is visible.
    pub(crate) fn clip_polygon(&self, pts: &[Pt]) -> Vec<Pt> {
        let mut poly: Vec<Pt> = pts
            .iter()
            .copied()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        // each window edge: axis (0 = x), bound, whether the inside is above the bound
        let edges = [
            (0, self.x.0, true),
            (0, self.x.1, false),
            (1, self.y.0, true),
            (1, self.y.1, false),
        ];
        for (axis, bound, above) in edges {
            let inside = |p: Pt| {
                let v = if axis == 0 { p.0 } else { p.1 };
                if above { v >= bound } else { v <= bound }
            };
            let cut = |a: Pt, b: Pt| {
                if axis == 0 {
                    (bound, a.1 + (b.1 - a.1) * (bound - a.0) / (b.0 - a.0))
                } else {
                    (a.0 + (b.0 - a.0) * (bound - a.1) / (b.1 - a.1), bound)
                }
            };
            let input = std::mem::take(&mut poly);
            for (i, &cur) in input.iter().enumerate() {
                let prev = input[(i + input.len() - 1) % input.len()];
                match (inside(prev), inside(cur)) {
                    (true, true) => poly.push(cur),
                    (true, false) => poly.push(cut(prev, cur)),
                    (false, true) => {
                        poly.push(cut(prev, cur));
                        poly.push(cur);
                    }
                    (false, false) => {}
                }
            }
        }
        poly
    }

    /// The visible part of the axis-parallel rectangle with corners `a` and `b`.
    pub(crate) fn clip_rect(&self, a: Pt, b: Pt) -> Option<(Pt, Pt)> {
        let (xa, xb) = (a.0.min(b.0).max(self.x.0), a.0.max(b.0).min(self.x.1));
        let (ya, yb) = (a.1.min(b.1).max(self.y.0), a.1.max(b.1).min(self.y.1));
        (xa < xb && ya < yb).then_some(((xa, ya), (xb, yb)))
    }
}

/// The three strokes of a heading arrow of length `len` \[mm\] at `p`: shaft and two barbs.
pub(crate) fn arrow_segments(p: &Pose, len: f64) -> [[Pt; 2]; 3] {
    let (s, c) = p.theta.sin_cos();
    let tip = (p.x + len * c, p.y + len * s);
    let h = 0.3 * len;
    let (s1, c1) = (p.theta + 2.6).sin_cos();
    let (s2, c2) = (p.theta - 2.6).sin_cos();
    [
        [(p.x, p.y), tip],
        [tip, (tip.0 + h * c1, tip.1 + h * s1)],
        [tip, (tip.0 + h * c2, tip.1 + h * s2)],
    ]
}

/// Splits a visible run (field points `run`, their pixels `pixels`) into pieces that plotters
/// can stroke thickly: consecutive points on the same pixel are merged, and the run is cut at
/// every vertex where it turns by more than 120° (see [`SHARP_TURN_COS`]); the pieces share
/// the cut vertex. Pieces shorter than two points are dropped.
pub(crate) fn split_sharp_turns(run: &[Pt], pixels: &[Px]) -> Vec<Vec<Pt>> {
    let mut pieces: Vec<Vec<Pt>> = Vec::new();
    let mut cur: Vec<Pt> = Vec::new();
    let mut cur_px: Vec<Px> = Vec::new();
    for (&p, &q) in run.iter().zip(pixels) {
        if cur_px.last() == Some(&q) {
            continue;
        }
        if let [.., a, b] = cur_px[..] {
            let v1 = (f64::from(b.0 - a.0), f64::from(b.1 - a.1));
            let v2 = (f64::from(q.0 - b.0), f64::from(q.1 - b.1));
            let cos = (v1.0 * v2.0 + v1.1 * v2.1) / (v1.0.hypot(v1.1) * v2.0.hypot(v2.1));
            if cos < SHARP_TURN_COS {
                let joint = *cur.last().unwrap_or(&p);
                pieces.push(std::mem::replace(&mut cur, vec![joint]));
                cur_px = vec![b];
            }
        }
        cur.push(p);
        cur_px.push(q);
    }
    pieces.push(cur);
    pieces.retain(|piece| piece.len() >= 2);
    pieces
}

/// Adds pixels along the polyline `pixels` (every few pixels) to `ink`.
pub(crate) fn sample_ink(pixels: &[Px], ink: &mut Vec<Px>) {
    if let [only] = pixels {
        ink.push(*only);
    }
    for pair in pixels.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        let n = ((b.0 - a.0).abs().max((b.1 - a.1).abs()) / 4).max(1);
        for i in 0..=n {
            ink.push((a.0 + (b.0 - a.0) * i / n, a.1 + (b.1 - a.1) * i / n));
        }
    }
}
