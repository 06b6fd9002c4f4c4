#!/usr/bin/env python3
"""Draws "building": a building-scale test map of corridors and rooms (issue #31).

    scripts/draw-building-map.py OUT_DIR [--resolution 0.1]
        # writes OUT_DIR/building.pgm and OUT_DIR/building.yaml

150 m x 100 m (at 0.1 m: 1500 x 1000 cells), origin (0, 0). Outside the building is unknown;
the building is a spine corridor (2 m wide, 140 m long) with three cross corridors, a north
and a south corridor, rooms with 1 m doors along some of them, 0.2 m walls, pillars along the
spine. About a tenth of the box is free, as on a real building's map, and the paths are long:
from START to GOAL the corridors run about 170 m. Deterministic: the same file every time.

The test and benchmark that use it: `cargo test --release -p rtqmdp-serve --test building
-- --ignored` (see that file) and README's "Building-scale maps".
"""
import argparse
from pathlib import Path

# Start and goal (x m, y m, theta rad) used by the test and the README.
START = (6.0, 11.0, 0.0)
GOAL = (128.0, 89.0, 3.14159)

ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
ap.add_argument("out", type=Path)
ap.add_argument("--resolution", type=float, default=0.1)
args = ap.parse_args()
res = args.resolution
W, H = round(150 / res), round(100 / res)
UNKNOWN, OCCUPIED, FREE = 205, 0, 254
rows = [bytearray([UNKNOWN]) * W for _ in range(H)]


def fill(x0, y0, x1, y1, v):
    """Fills the metres box [x0, x1) x [y0, y1) (y up) with v."""
    c0, c1 = max(0, round(x0 / res)), min(W, round(x1 / res))
    r0, r1 = max(0, round(y0 / res)), min(H, round(y1 / res))
    if c1 <= c0:
        return
    for r in range(r0, r1):
        rows[H - 1 - r][c0:c1] = bytes([v]) * (c1 - c0)


WALL = 0.2
# Corridors as (x0, y0, x1, y1) in metres.
corridors = [
    (5.0, 48.0, 145.0, 50.0),  # spine
    (19.0, 10.0, 21.0, 90.0),  # west cross corridor
    (74.0, 10.0, 76.0, 90.0),  # middle cross corridor
    (129.0, 30.0, 131.0, 90.0),  # east cross corridor
    (19.0, 88.0, 131.0, 90.0),  # north corridor
    (5.0, 10.0, 76.0, 12.0),  # south corridor
]
rooms = []
doors = []


def overlaps(a, b, margin):
    return not (a[2] + margin <= b[0] or b[2] + margin <= a[0] or a[3] + margin <= b[1] or b[3] + margin <= a[1])


def rooms_along(c, side, x_from, x_to, depth=5.0, width=6.0):
    """Rooms of `width` x `depth` on `side` (+1 north, -1 south) of horizontal corridor c."""
    x = x_from
    while x + width <= x_to:
        if side > 0:
            room = (x + WALL, c[3] + WALL, x + width, c[3] + WALL + depth)
            door = (x + width / 2 - 0.5, c[3] - 0.01, x + width / 2 + 0.5, c[3] + WALL + 0.01)
        else:
            room = (x + WALL, c[1] - WALL - depth, x + width, c[1] - WALL)
            door = (x + width / 2 - 0.5, c[1] - WALL - 0.01, x + width / 2 + 0.5, c[1] + 0.01)
        if not any(overlaps(room, k, WALL) for k in corridors if k != c):
            rooms.append(room)
            doors.append(door)
        x += width


rooms_along(corridors[0], +1, 22.0, 73.0)
rooms_along(corridors[0], -1, 77.0, 128.0)
rooms_along(corridors[4], -1, 22.0, 73.0)
rooms_along(corridors[5], +1, 22.0, 73.0)

# The building's footprint (corridors and rooms with their walls) is occupied, then carved.
for k in corridors + rooms:
    fill(k[0] - WALL, k[1] - WALL, k[2] + WALL, k[3] + WALL, OCCUPIED)
for k in corridors + rooms + doors:
    fill(k[0], k[1], k[2], k[3], FREE)
# Pillars along the spine's north side every 10 m (0.4 m square; 1.6 m stays open).
for i in range(3, 14):
    x = 10.0 * i + 2.0
    fill(x, 49.6, x + 0.4, 50.0, OCCUPIED)

args.out.mkdir(parents=True, exist_ok=True)
with open(args.out / "building.pgm", "wb") as f:
    f.write(b"P5\n%d %d\n255\n" % (W, H))
    for r in rows:
        f.write(r)
(args.out / "building.yaml").write_text(
    f"image: building.pgm\nresolution: {res}\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
    "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
)
free = sum(r.count(FREE) for r in rows)
print(
    f"wrote {args.out / 'building.yaml'}: {W} x {H} cells at {res} m, "
    f"{100 * free / (W * H):.1f} % free; start {START}, goal {GOAL}"
)
