#!/usr/bin/env bash
# Checks that a code change changes no result (issue #13's "done when").
#
#   scripts/same-outputs.sh BASE [WORKDIR]
#
# Builds the git revision BASE (in a temporary worktree) and the current working tree, and runs
# the same jobs with each binary:
#   1. `rtqmdp reproduce --quick --out W/quick`
#   2. `rtqmdp solve keeper --out W/keeper` (the default keeper), then
#      `rtqmdp bench soak --steps 3000 --window 1000 --policy W/keeper --out W/soak`
#   3. `rtqmdp localize --out W/localize` with uniform and with standard MCL (the default
#      localisation scenario)
# Then compares every `.csv` and `.npy` file the two runs wrote (the files that carry results;
# timings live in `.json` files and the report): `.npy` byte for byte, `.csv` field by field
# (parsed as CSV, so a field that is now quoted where it need not be, or no longer quoted,
# still counts as the same), except `soak.csv`, whose
# timing, memory and load columns vary from run to run: of it only the step ranges and episode
# counts are compared, with the soak's action digest.
# Exits 0 when all are identical, 1 naming every file that differs or exists on one side only.
# Takes two release builds and about two minutes of runs on 2 cores. To compare several
# changes against one base, build it once and set SAME_OUTPUTS_BASE_BIN to its binary; to
# skip the base's runs too, set SAME_OUTPUTS_BASE_RUN to the `base` folder of an earlier run
# of this script against the same BASE (it is only read).
set -euo pipefail

if [[ $# -lt 1 ]]; then
    echo "usage: $0 BASE [WORKDIR]" >&2
    exit 2
fi
base=$1
work=${2:-/tmp/rtqmdp-same-outputs}
root=$(git rev-parse --show-toplevel)
head_target=${CARGO_TARGET_DIR:-$root/target}

rm -rf "$work"
mkdir -p "$work"
if [[ -n "${SAME_OUTPUTS_BASE_RUN:-}" ]]; then
    [[ -d "$SAME_OUTPUTS_BASE_RUN/quick" ]] || {
        echo "SAME_OUTPUTS_BASE_RUN=$SAME_OUTPUTS_BASE_RUN holds no earlier base run" >&2
        exit 2
    }
    base_bin=
elif [[ -n "${SAME_OUTPUTS_BASE_BIN:-}" ]]; then
    base_bin=$SAME_OUTPUTS_BASE_BIN
else
    git -C "$root" worktree add --detach "$work/base-src" "$base" >/dev/null
    trap 'git -C "$root" worktree remove --force "$work/base-src" >/dev/null 2>&1 || true' EXIT
    echo "building $base ..." >&2
    CARGO_TARGET_DIR="$work/base-target" cargo build --release -q \
        --manifest-path "$work/base-src/Cargo.toml" -p rtqmdp
    base_bin=$work/base-target/release/rtqmdp
fi
echo "building the working tree ..." >&2
cargo build --release -q --manifest-path "$root/Cargo.toml" -p rtqmdp

run() {
    local bin=$1 out=$2
    mkdir -p "$out"
    "$bin" reproduce --quick --out "$out/quick" >"$out/reproduce.log" 2>&1
    "$bin" solve keeper --out "$out/keeper" >"$out/solve.log" 2>&1
    "$bin" bench soak --steps 3000 --window 1000 --policy "$out/keeper" --out "$out/soak" \
        >"$out/soak.log" 2>&1
    "$bin" localize --filter uniform --out "$out/localize-uniform" >"$out/localize.log" 2>&1
    "$bin" localize --filter standard --out "$out/localize-standard" >>"$out/localize.log" 2>&1
}
if [[ -n "$base_bin" ]]; then
    echo "running $base ..." >&2
    run "$base_bin" "$work/base"
else
    echo "using the earlier run of $base in $SAME_OUTPUTS_BASE_RUN" >&2
    ln -s "$(cd "$SAME_OUTPUTS_BASE_RUN" && pwd)" "$work/base"
fi
echo "running the working tree ..." >&2
run "$head_target/release/rtqmdp" "$work/head"

status=0
list() { (cd "$1" && find . -type f \( -name '*.csv' -o -name '*.npy' \) ! -name soak.csv | sort); }
compared=0
same_csv() {
    python3 - "$1" "$2" <<'PY'
import csv, sys
rows = [list(csv.reader(open(p, newline=""))) for p in sys.argv[1:3]]
sys.exit(0 if rows[0] == rows[1] else 1)
PY
}
while read -r f; do
    if [[ ! -f "$work/head/$f" ]]; then
        echo "only in $base: $f"
        status=1
    elif ! cmp -s "$work/base/$f" "$work/head/$f"; then
        if [[ $f == *.csv ]] && same_csv "$work/base/$f" "$work/head/$f"; then
            echo "same fields, other quoting: $f"
        else
            echo "differs: $f"
            status=1
        fi
    fi
    compared=$((compared + 1))
done < <(list "$work/base")
while read -r f; do
    [[ -f "$work/base/$f" ]] || { echo "only in the working tree: $f"; status=1; }
done < <(list "$work/head")

# soak.csv columns: first_step, end_step, finals, out_of_domain, capped, stand_still, filter_resets
soak_counts() { cut -d, -f1,2,14-18 "$1/soak/soak.csv"; }
if ! diff <(soak_counts "$work/base") <(soak_counts "$work/head") >/dev/null; then
    echo "differs: ./soak/soak.csv (step ranges or episode counts)"
    status=1
fi
digest() { sed -n 's/.*"action_digest": *"\([0-9a-f]*\)".*/\1/p' "$1/soak/soak.json"; }
d_base=$(digest "$work/base")
d_head=$(digest "$work/head")
echo "soak action digest: $base $d_base, working tree $d_head"
if [[ -z "$d_base" || "$d_base" != "$d_head" ]]; then
    echo "differs: soak action digest"
    status=1
fi
if [[ $status -eq 0 ]]; then
    echo "same outputs: $compared .csv/.npy files identical, soak digest identical"
fi
exit $status
