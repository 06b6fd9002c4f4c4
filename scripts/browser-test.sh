#!/usr/bin/env bash
# The replay page in a real browser (issue #17): headless Chromium (Debian's package, installed
# here if missing) loads a generated page, steps through it, and must report no script error;
# a screenshot at a known step must show the robot's marker at the pixel where the log puts it.
#
#   scripts/browser-test.sh [WORKDIR]
#
# Builds the release binary, solves the return task into WORKDIR (5 s), replays one §3.4
# trial (impl 1 from start 9, seed 2), then checks with Chromium:
#   1. at steps 0, K and the last (page.html#step=N): no script error, the page is at step N,
#      and the true pose's marker pixel it reports equals the one computed here from the log;
#   2. a screenshot at step K has the marker's red at that pixel;
#   3. a hostile log (title and action names opening a comment and a script) still plays;
#   4. a navigation replay on the office map: the marker where the log puts it, a wall dark;
#   5. a recording's replay (`localize --replay`) plays without a script error.
# Exits 0 when every check passes.
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:-/tmp/rtqmdp-browser-test}
rm -rf "$work"
mkdir -p "$work"

browser=$(command -v chromium || command -v chromium-browser || true)
if [[ -z "$browser" ]]; then
    echo "installing chromium from Debian's packages ..." >&2
    sudo_cmd=""
    [[ $(id -u) -eq 0 ]] || sudo_cmd="sudo"
    $sudo_cmd apt-get update -q >/dev/null
    DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -q chromium >/dev/null
    browser=$(command -v chromium)
fi
echo "browser: $browser" >&2

cargo build --release -q -p rtqmdp
bin=${CARGO_TARGET_DIR:-target}/release/rtqmdp
"$bin" solve return --out "$work/return" >"$work/solve.log" 2>&1
"$bin" replay --trial 9 --seed 2 --method impl1 --policy "$work/return" \
    --out "$work/page.html" --log-out "$work/log.json" 2>"$work/replay.log"
cat "$work/replay.log" >&2

chrome() {
    timeout 120 "$browser" --headless --no-sandbox --disable-gpu --hide-scrollbars \
        --force-device-scale-factor=1 --window-size=1300,900 --virtual-time-budget=3000 "$@" \
        2>>"$work/chromium.log"
}

steps=$(python3 -c "import json,sys; print(len(json.load(open(sys.argv[1]))['steps']))" "$work/log.json")
k=$((steps / 2))
for s in 0 "$k" $((steps - 1)); do
    chrome --dump-dom "file://$work/page.html#step=$s" >"$work/dom-$s.html"
done
chrome --screenshot="$work/step-$k.png" "file://$work/page.html#step=$k" >/dev/null

# 3. a hostile log: a title and an action name that open an HTML comment and a script in the
#    embedded JSON (once this made the player never start, with no error shown)
python3 - "$work/log.json" "$work/hostile.json" <<'PY'
import json, sys
log = json.load(open(sys.argv[1]))
evil = "<!--<script>alert(1)</script><script>"
log["title"] = evil + " title"
log["actions"][0] = evil
for st in log["steps"]:
    st["action"] = evil
json.dump(log, open(sys.argv[2], "w"))
PY
"$bin" replay "$work/hostile.json" --out "$work/hostile.html" 2>>"$work/replay.log"
chrome --dump-dom "file://$work/hostile.html#step=1" >"$work/dom-hostile.html"

# 4. a navigation replay on the shipped office map (the map drawn from its cells, the lidar's
#    returns): no script error, the marker where the log puts it, a wall cell drawn dark
"$bin" navigate --map assets/maps/office.yaml --goal 8.0,3.75,0 --trials 1 --methods rtqmdp \
    --filters lidar-uniform --start known --replays --out "$work/nav" >"$work/nav.log" 2>&1
nav_page=$(ls "$work"/nav/replays/navigate-rtqmdp-*.html)
chrome --dump-dom "file://$nav_page#step=5" >"$work/dom-nav.html"
chrome --screenshot="$work/nav-5.png" "file://$nav_page#step=5" >/dev/null
cp "$nav_page" "$work/nav.html"
# 5. a recording's replay (no decisions, the scans drawn from the estimate): no script error
"$bin" simulate-recording --map assets/maps/office.yaml --seconds 20 --seed 3 --out "$work/sim" >"$work/sim.log" 2>&1
"$bin" localize --map assets/maps/office.yaml --carmen "$work/sim/run.log" --truth "$work/sim/truth.csv" \
    --replay --out "$work/loc" >"$work/loc.log" 2>&1
chrome --dump-dom "file://$work/loc/replay.html#step=3" >"$work/dom-loc.html"

python3 - "$work" "$k" "$steps" <<'PY'
import json, re, struct, sys, zlib

work, k, steps = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
log = json.load(open(f"{work}/log.json"))
x0, x1, y0, y1 = log["field"]["bounds"]
pad = 20.0
s = (800 - 2 * pad) / (x1 - x0)

def expected(step):
    x, y, _ = log["steps"][step]["truth"]
    return pad + (x - x0) * s, pad + (y1 - y) * s

failures = []
for step in (0, k, steps - 1):
    dom = open(f"{work}/dom-{step}.html").read()
    body = re.search(r"<body([^>]*)>", dom)
    attrs = dict(re.findall(r'data-([a-z-]+)="([^"]*)"', body.group(1))) if body else {}
    errors = re.search(r'<div id="errors">([^<]*)', dom)
    if attrs.get("errors") != "0" or (errors and errors.group(1).strip()):
        failures.append(f"step {step}: script errors: {attrs.get('errors')} {errors.group(1) if errors else ''}")
    if attrs.get("step") != str(step):
        failures.append(f"step {step}: the page is at step {attrs.get('step')}")
    ex, ey = expected(step)
    mx, my = float(attrs.get("marker-x", "nan")), float(attrs.get("marker-y", "nan"))
    if not (abs(mx - ex) < 0.6 and abs(my - ey) < 0.6):
        failures.append(f"step {step}: marker at ({mx}, {my}), the log puts it at ({ex:.1f}, {ey:.1f})")
    print(f"step {step}: no script error, marker ({mx}, {my}) = log ({ex:.1f}, {ey:.1f})")

def png_pixels(path):
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    pos, idat, w = 8, b"", 0
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        chunk = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h, depth, ctype = struct.unpack(">IIBB", chunk[:10])
            assert depth == 8 and ctype in (2, 6), f"unsupported PNG ({depth}, {ctype})"
            bpp = 3 if ctype == 2 else 4
        elif kind == b"IDAT":
            idat += chunk
        pos += 12 + n
    raw = zlib.decompress(idat)
    stride = w * bpp
    rows, prev, i = [], bytearray(stride), 0
    for _ in range(h):
        f, line = raw[i], bytearray(raw[i + 1:i + 1 + stride])
        i += 1 + stride
        for x in range(stride):
            a = line[x - bpp] if x >= bpp else 0
            b = prev[x]
            c = prev[x - bpp] if x >= bpp else 0
            if f == 1: line[x] = (line[x] + a) & 255
            elif f == 2: line[x] = (line[x] + b) & 255
            elif f == 3: line[x] = (line[x] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[x] = (line[x] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(line))
        prev = line
    return lambda x, y: tuple(rows[y][x * bpp:x * bpp + 3])

dom = open(f"{work}/dom-hostile.html").read()
body = re.search(r"<body([^>]*)>", dom)
attrs = dict(re.findall(r'data-([a-z-]+)="([^"]*)"', body.group(1))) if body else {}
if attrs.get("errors") != "0" or attrs.get("step") != "1":
    failures.append(f"hostile log: the player did not run (errors {attrs.get('errors')}, step {attrs.get('step')})")
elif dom.count("<script") != 2 or "<!--" in dom:
    # the page has exactly its two script elements; the log's markup is text, not elements
    failures.append(f"hostile log: its text became markup ({dom.count('<script')} script elements)")
else:
    print("hostile log: the player runs (step 1, no script error)")

pixel = png_pixels(f"{work}/step-{k}.png")
ex, ey = expected(k)
rgb = pixel(int(round(ex)), int(round(ey)))
print(f"screenshot step {k}: pixel ({round(ex)}, {round(ey)}) = rgb{rgb}")
if not (rgb[0] > 200 and rgb[1] < 70 and rgb[2] < 70):
    failures.append(f"screenshot step {k}: pixel at the marker is {rgb}, not the marker's red")
dom = open(f"{work}/dom-loc.html").read()
body = re.search(r"<body([^>]*)>", dom)
attrs = dict(re.findall(r'data-([a-z-]+)="([^"]*)"', body.group(1))) if body else {}
if attrs.get("errors") != "0" or attrs.get("step") != "3" or "no decisions (a recording)" not in dom:
    failures.append(f"recording replay: errors {attrs.get('errors')}, step {attrs.get('step')}")
else:
    print("recording replay: the player runs (step 3, no script error)")

# 4. the navigation replay: its log is the page's embedded JSON
page = open(f"{work}/nav.html").read()
start = page.index('id="log">') + 9
nav = json.loads(page[start:page.index("</script>", start)])
nx0, nx1, ny0, ny1 = nav["field"]["bounds"]
ns = (800 - 2 * pad) / (nx1 - nx0)
npx = lambda x, y: (pad + (x - nx0) * ns, pad + (ny1 - y) * ns)
dom = open(f"{work}/dom-nav.html").read()
body = re.search(r"<body([^>]*)>", dom)
attrs = dict(re.findall(r'data-([a-z-]+)="([^"]*)"', body.group(1))) if body else {}
ex, ey = npx(*nav["steps"][5]["truth"][:2])
mx, my = float(attrs.get("marker-x", "nan")), float(attrs.get("marker-y", "nan"))
if attrs.get("errors") != "0" or attrs.get("step") != "5":
    failures.append(f"navigation replay: errors {attrs.get('errors')}, step {attrs.get('step')}")
elif not (abs(mx - ex) < 0.6 and abs(my - ey) < 0.6):
    failures.append(f"navigation replay: marker at ({mx}, {my}), the log puts it at ({ex:.1f}, {ey:.1f})")
elif not nav["steps"][5].get("scan"):
    failures.append("navigation replay: step 5 has no lidar returns")
else:
    # the first occupied cell of the top row (the outer wall), drawn at its centre
    m, runs, k0 = nav["map"], nav["map"]["runs"], 0
    for i in range(0, len(runs), 2):
        if runs[i] == 1:
            break
        k0 += runs[i + 1]
    cx = m["origin"][0] + ((k0 % m["width"]) + 0.5) * m["resolution"]
    cy = m["origin"][1] + (m["height"] - 1 - k0 // m["width"] + 0.5) * m["resolution"]
    wx, wy = npx(cx, cy)
    shot = png_pixels(f"{work}/nav-5.png")
    wall, red = shot(int(wx), int(wy)), shot(int(round(ex)), int(round(ey)))
    print(f"navigation replay: marker ({mx}, {my}) = log ({ex:.1f}, {ey:.1f}); wall pixel rgb{wall}, marker rgb{red}")
    if max(wall) > 90:
        failures.append(f"navigation replay: the wall cell at ({wx:.0f}, {wy:.0f}) is drawn rgb{wall}, not dark")
    if not (red[0] > 200 and red[1] < 70 and red[2] < 70):
        failures.append(f"navigation replay: the marker pixel is rgb{red}, not red")
if failures:
    print("FAILED:\n  " + "\n  ".join(failures))
    sys.exit(1)
print("browser test passed")
PY
