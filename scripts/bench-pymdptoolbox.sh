#!/usr/bin/env bash
# Our value iteration against pymdptoolbox's on the same MDP (issue #15), in one command:
#
#   scripts/bench-pymdptoolbox.sh [TASK] [REPEATS]      (TASK: return, the default)
#
# Makes a venv under $CARGO_TARGET_DIR (or target/) with pymdptoolbox, numpy and scipy from
# PyPI, builds rtqmdp (release), exports the task's MDP with γ = 0.99 (`export-mdp`), solves
# it REPEATS times in each sweep mode with `rtqmdp solve` (tolerance 1e-6 on the max change of
# a sweep; Gauss–Seidel with the default block, and Jacobi; all cores) and times pymdptoolbox's ValueIteration on the export
# (span threshold 1e-6: epsilon = 1e-6 · γ / (1 − γ)). Prints one JSON object: both median
# times (value iteration alone, the MDP built or loaded), the ratio, the sweeps and the
# largest |V*_ours − V*_pymdptoolbox| over the regular cells, per mode.
set -euo pipefail
cd "$(dirname "$0")/.."
TASK=${1:-return}
REPEATS=${2:-5}
GAMMA=0.99
TOL=1e-6
TARGET=${CARGO_TARGET_DIR:-target}
VENV="$TARGET/pymdptoolbox-venv"
WORK="$TARGET/pymdptoolbox-bench"
if [[ ! -x "$VENV/bin/python" ]]; then
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install --quiet numpy scipy pymdptoolbox >&2
fi
cargo build --release -p rtqmdp --quiet
BIN="$TARGET/release/rtqmdp"
mkdir -p "$WORK"
"$BIN" export-mdp "$TASK" --discount "$GAMMA" --out "$WORK/$TASK.npz" >&2
declare -A med
for MODE in gauss-seidel jacobi; do
  times=()
  for i in $(seq "$REPEATS"); do
    "$BIN" solve "$TASK" --discount "$GAMMA" --tolerance "$TOL" --mode "$MODE" --out "$WORK/solve-$MODE" --force 2>"$WORK/solve.log" || { cat "$WORK/solve.log" >&2; exit 1; }
    times+=("$("$VENV/bin/python" -c 'import json,sys; print(json.load(open(sys.argv[1]))["seconds"])' "$WORK/solve-$MODE/solve.json")")
  done
  med[$MODE]="${times[*]}"
done
EPS=$("$VENV/bin/python" -c "print($TOL * $GAMMA / (1 - $GAMMA))")
theirs=$("$VENV/bin/python" scripts/bench-pymdptoolbox.py "$WORK/$TASK.npz" "$WORK/solve-gauss-seidel" "$WORK/solve-jacobi" --epsilon "$EPS" --repeats 3)
"$VENV/bin/python" - "$theirs" "$WORK" "${med[gauss-seidel]}" "${med[jacobi]}" <<'PY'
import json, statistics, sys
theirs = json.loads(sys.argv[1])
out = {"theirs": theirs, "ours": {}}
for mode, times in (("gauss-seidel", sys.argv[3]), ("jacobi", sys.argv[4])):
    solve = json.load(open(f"{sys.argv[2]}/solve-{mode}/solve.json"))
    t = [float(x) for x in times.split()]
    out["ours"][mode] = {
        "seconds_median": statistics.median(t), "seconds_all": t,
        "sweeps": solve["sweeps"], "threads": solve["threads"], "mode": solve["mode"],
        "tolerance_max_change": solve["tolerance"],
        "ratio_pymdptoolbox_over_ours": theirs["pymdptoolbox_seconds"] / statistics.median(t),
        "max_abs_v_difference": theirs["max_abs_v_difference_by_solve"][f"{sys.argv[2]}/solve-{mode}"],
    }
out["task"] = solve["task"]
out["load"] = open("/proc/loadavg").read().split()[:3]
print(json.dumps(out, indent=2))
PY
