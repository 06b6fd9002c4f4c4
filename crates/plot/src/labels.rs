//! Placing the field plot's legend and landmark names in pixels: boxes ([`PxBox`]), a
//! summed-area count of data pixels ([`InkMap`]), and the layout that hides the fewest of them.

use crate::geometry::Px;
use crate::style::{LANDMARK_RADIUS, LEGEND_GAP};

/// A pixel rectangle, `x0..x1` × `y0..y1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct PxBox {
    pub(crate) x0: i32,
    pub(crate) y0: i32,
    pub(crate) x1: i32,
    pub(crate) y1: i32,
}

impl PxBox {
    pub(crate) fn at(x: i32, y: i32, (w, h): (i32, i32)) -> Self {
        PxBox {
            x0: x,
            y0: y,
            x1: x + w,
            y1: y + h,
        }
    }

    pub(crate) fn around((x, y): Px, r: i32) -> Self {
        PxBox {
            x0: x - r,
            y0: y - r,
            x1: x + r + 1,
            y1: y + r + 1,
        }
    }

    pub(crate) fn overlaps(&self, o: &PxBox) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }

    pub(crate) fn holds(&self, o: &PxBox) -> bool {
        o.x0 >= self.x0 && o.x1 <= self.x1 && o.y0 >= self.y0 && o.y1 <= self.y1
    }

    pub(crate) fn contains(&self, (x, y): Px) -> bool {
        x >= self.x0 && x < self.x1 && y >= self.y0 && y < self.y1
    }

    pub(crate) fn inflate(&self, d: i32) -> Self {
        PxBox {
            x0: self.x0 - d,
            y0: self.y0 - d,
            x1: self.x1 + d,
            y1: self.y1 + d,
        }
    }
}

/// Data pixels over the plotting area as a summed-area table, for constant-time counts.
pub(crate) struct InkMap {
    pub(crate) area: PxBox,
    pub(crate) stride: usize,
    pub(crate) sums: Vec<u32>,
}

impl InkMap {
    pub(crate) fn new(area: PxBox, ink: &[Px]) -> Self {
        let (w, h) = (
            (area.x1 - area.x0).max(0) as usize,
            (area.y1 - area.y0).max(0) as usize,
        );
        let stride = w + 1;
        let mut sums = vec![0u32; stride * (h + 1)];
        for &p in ink.iter().filter(|&&p| area.contains(p)) {
            sums[(p.1 - area.y0) as usize * stride + (p.0 - area.x0) as usize + stride + 1] += 1;
        }
        for y in 1..=h {
            for x in 1..=w {
                let i = y * stride + x;
                sums[i] += sums[i - 1] + sums[i - stride] - sums[i - stride - 1];
            }
        }
        InkMap { area, stride, sums }
    }

    /// How many data pixels lie inside `b`.
    pub(crate) fn count(&self, b: &PxBox) -> u32 {
        let a = self.area;
        let cx = |x: i32| (x.clamp(a.x0, a.x1) - a.x0) as usize;
        let cy = |y: i32| (y.clamp(a.y0, a.y1) - a.y0) as usize;
        let (x0, x1, y0, y1) = (cx(b.x0), cx(b.x1), cy(b.y0), cy(b.y1));
        if x0 >= x1 || y0 >= y1 {
            return 0;
        }
        let s = |x: usize, y: usize| self.sums[y * self.stride + x];
        s(x1, y1) + s(x0, y0) - s(x0, y1) - s(x1, y0)
    }
}

/// Cost of hiding one landmark marker or leaving out one landmark name, in data pixels.
pub(crate) const HIDE_COST: u32 = 50;

/// Lays out the legend (`legend_size` px, if any) and the landmark names (marker pixel, text
/// size) in the plotting area `area`. The legend goes where it hides the fewest data pixels,
/// markers and names (it must leave room for the names), preferring the corners, then the
/// middles of the edges, upper left first; each name then goes next to its marker, see
/// [`place_labels`].
pub(crate) fn layout(
    area: PxBox,
    legend_size: Option<(i32, i32)>,
    labels: &[(Px, (i32, i32))],
    ink: &InkMap,
) -> (Option<PxBox>, Vec<Option<PxBox>>) {
    let markers: Vec<PxBox> = labels
        .iter()
        .map(|&(m, _)| PxBox::around(m, LANDMARK_RADIUS + 1))
        .collect();
    let Some((w, h)) = legend_size else {
        return (None, place_labels(area, labels, &markers, ink));
    };
    let (left, right) = (
        area.x0 + LEGEND_GAP,
        (area.x1 - w - LEGEND_GAP).max(area.x0 + LEGEND_GAP),
    );
    let (top, bottom) = (
        area.y0 + LEGEND_GAP,
        (area.y1 - h - LEGEND_GAP).max(area.y0 + LEGEND_GAP),
    );
    let (mid_x, mid_y) = ((left + right) / 2, (top + bottom) / 2);
    let preferred = [
        (left, top),
        (right, top),
        (left, bottom),
        (right, bottom),
        (mid_x, top),
        (mid_x, bottom),
        (left, mid_y),
        (right, mid_y),
    ];
    let step = 5;
    let grid = (0..=(right - left) / step)
        .flat_map(|i| (0..=(bottom - top) / step).map(move |j| (left + i * step, top + j * step)));
    // (cost, distance to the nearest preferred spot, its rank), legend box, name boxes
    pub(crate) type Choice = ((u32, i32, usize), PxBox, Vec<Option<PxBox>>);
    let mut best: Option<Choice> = None;
    for (x, y) in preferred.iter().copied().chain(grid) {
        let b = PxBox::at(x, y, (w, h));
        let hidden = markers.iter().filter(|m| m.overlaps(&b.inflate(2))).count() as u32;
        let mut cost = ink.count(&b) + HIDE_COST * hidden;
        if best.as_ref().is_some_and(|(k, _, _)| cost > k.0) {
            continue;
        }
        let mut obstacles = markers.clone();
        obstacles.push(b);
        let placed = place_labels(area, labels, &obstacles, ink);
        cost += HIDE_COST * placed.iter().filter(|p| p.is_none()).count() as u32;
        let (dist, rank) = preferred
            .iter()
            .enumerate()
            .map(|(i, &(px, py))| ((px - x).abs() + (py - y).abs(), i))
            .min()
            .unwrap_or((0, 0));
        let key = (cost, dist, rank);
        if best.as_ref().is_none_or(|(k, _, _)| key < *k) {
            best = Some((key, b, placed));
        }
    }
    match best {
        Some((_, b, placed)) => (Some(b), placed),
        None => (None, place_labels(area, labels, &markers, ink)),
    }
}

/// Places each label (marker pixel, text size) next to its marker, inside `area`, clear of
/// `obstacles` and of the labels placed before it, over as little `ink` as possible; `None`
/// for a label that fits nowhere (it is left out rather than drawn over something).
pub(crate) fn place_labels(
    area: PxBox,
    labels: &[(Px, (i32, i32))],
    obstacles: &[PxBox],
    ink: &InkMap,
) -> Vec<Option<PxBox>> {
    let gap = LANDMARK_RADIUS + 2;
    let mut taken: Vec<PxBox> = obstacles.to_vec();
    labels
        .iter()
        .map(|&((mx, my), (w, h))| {
            let spots = [
                (mx + gap, my - h - 2),
                (mx + gap, my + 2),
                (mx - gap - w, my - h - 2),
                (mx - gap - w, my + 2),
                (mx - w / 2, my - h - gap),
                (mx - w / 2, my + gap),
                (mx + gap, my - h / 2),
                (mx - gap - w, my - h / 2),
            ];
            let best = spots
                .iter()
                .map(|&(x, y)| PxBox::at(x, y, (w, h)))
                .filter(|b| area.holds(b) && !taken.iter().any(|t| t.overlaps(b)))
                .min_by_key(|b| ink.count(b));
            if let Some(b) = best {
                taken.push(b);
            }
            best
        })
        .collect()
}
