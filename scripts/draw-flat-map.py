#!/usr/bin/env python3
"""Draws the "flat" map used once to check the map filters' recovery rules (issue #26) on a map
they were not built on.

    scripts/draw-flat-map.py OUT_DIR      # writes OUT_DIR/flat.pgm and OUT_DIR/flat.yaml

12 m x 8 m at 0.05 m, origin (0, 0): a corridor, three rooms north and two south, the south
rooms and the outer north rooms nearly mirror images of each other about x = 6 m (only the
furniture differs), which is what makes global localisation hard. The figures quoted in
docs/world.md for the flat map come from `rtqmdp navigate --map OUT_DIR/flat.yaml
--goal 9.0,6.0,0 --trials 100`. Draw a new map of your own for the next check: this one has
now been seen.
"""
import sys
from pathlib import Path

out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
out.mkdir(parents=True, exist_ok=True)
res = 0.05
W, H = int(12 / res), int(8 / res)
img = [[254] * W for _ in range(H)]  # free


def box(x0, y0, x1, y1, v=0):
    for y in range(int(round(y0 / res)), int(round(y1 / res))):
        for x in range(int(round(x0 / res)), int(round(x1 / res))):
            if 0 <= x < W and 0 <= y < H:
                img[H - 1 - y][x] = v


# outer walls
box(0, 0, 12, 0.15); box(0, 7.85, 12, 8); box(0, 0, 0.15, 8); box(11.85, 0, 12, 8)
# the corridor's walls (y 3.4-4.6) with doors
for a, b in [(0.15, 2.0), (2.9, 9.1), (10.0, 11.85)]:  # south wall, doors 2.0-2.9 and 9.1-10.0
    box(a, 3.3, b, 3.4)
for a, b in [(0.15, 1.5), (2.4, 5.5), (6.4, 9.6), (10.5, 11.85)]:  # north wall, three doors
    box(a, 4.6, b, 4.7)
# room walls
box(5.95, 0.15, 6.05, 3.3)  # between the south rooms
box(3.95, 4.7, 4.05, 7.85); box(7.95, 4.7, 8.05, 7.85)  # between the north rooms
# furniture: near mirror images in the outer rooms, different in the middle
box(1.0, 6.0, 2.0, 6.8); box(10.0, 6.0, 11.0, 6.8)  # tables
box(0.2, 0.5, 1.5, 2.0); box(10.5, 0.2, 11.8, 2.2)  # sofa, bed
box(4.2, 7.2, 4.6, 7.8)  # a cabinet in the middle room
box(3.0, 1.0, 3.4, 1.4); box(8.6, 1.0, 9.0, 1.4)  # two plant pots
with open(out / "flat.pgm", "wb") as f:
    f.write(b"P5\n%d %d\n255\n" % (W, H))
    f.write(bytes(v for row in img for v in row))
(out / "flat.yaml").write_text(
    "image: flat.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
    "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
)
print(out / "flat.yaml")
