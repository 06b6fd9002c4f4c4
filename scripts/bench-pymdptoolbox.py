#!/usr/bin/env python3
"""Times pymdptoolbox's value iteration on an `rtqmdp export-mdp` file and compares its V*
with an `rtqmdp solve` output folder of the same task. Prints JSON.

    python3 scripts/bench-pymdptoolbox.py MDP.npz SOLVE_DIR [SOLVE_DIR ...] --epsilon E [--repeats N]

pymdptoolbox's `ValueIteration(P, R, discount, epsilon)` stops when the span of a sweep's
change, max(V' - V) - min(V' - V), falls below epsilon (1 - discount) / discount (its
iterations are reported; max_iter = 100000 is a backstop). Its time is that of `run()`
alone (the median over the repeats), the MDP already loaded; the V* difference is taken over
the regular cells (policy codes below 254), for every SOLVE_DIR (`max_abs_v_difference` is
the first's). pymdptoolbox's own input check is replaced by an
equivalent one and its iteration bound is skipped (see below; both are quadratic in the states
with SciPy's sparse matrices). Run by scripts/bench-pymdptoolbox.sh.
"""
import argparse, json, statistics, time
import numpy as np
import scipy.sparse as sp
import mdptoolbox.mdp

ap = argparse.ArgumentParser()
ap.add_argument("npz")
ap.add_argument("solve_dirs", nargs="+")
ap.add_argument("--epsilon", type=float, required=True)
ap.add_argument("--repeats", type=int, default=3)
args = ap.parse_args()

z = np.load(args.npz)
n, m = int(z["n_states"]), int(z["n_actions"])
gamma = float(z["discount"])
P = [sp.csr_matrix((z[f"P{a}_data"].astype(np.float64), z[f"P{a}_indices"], z[f"P{a}_indptr"]), shape=(n, n)) for a in range(m)]
# Our own input check instead of pymdptoolbox's: with SciPy >= 1.x its `matrix >= 0` on a
# sparse n x n matrix materialises every one of the n^2 entries (11 GB for the return task).
# Rows must be non-negative and sum to 1; the export's f32 probabilities do within ~1e-7.
row_error = 0.0
for a in range(m):
    assert P[a].data.min() >= 0, f"negative probability in P{a}"
    row_error = max(row_error, float(np.abs(np.asarray(P[a].sum(axis=1)).ravel() - 1).max()))
assert row_error < 1e-5, f"rows do not sum to 1 (error {row_error})"
mdptoolbox.mdp._util.check = lambda P, R: None
# Its iteration bound (Puterman, Theorem 6.6.6), computed in the constructor by slicing every
# column of every CSR matrix (hours for the return task), is skipped: the span rule alone
# stops the run, with max_iter as a backstop.
mdptoolbox.mdp.ValueIteration._boundIter = lambda self, epsilon: None
R = np.asarray(z["R"], dtype=np.float64)
times, vi = [], None
for _ in range(max(1, args.repeats)):
    vi = mdptoolbox.mdp.ValueIteration(P, R, gamma, epsilon=args.epsilon, max_iter=100000)
    t = time.perf_counter()
    vi.run()
    times.append(time.perf_counter() - t)
V = np.asarray(vi.V)
info = json.loads(bytes(z["info_json"]).decode())
def difference(solve_dir):
    worst, regular_cells = 0.0, 0
    for sub in info["grid"]["subspaces"]:
        ours = np.load(f"{solve_dir}/value_{sub['name']}.npy").astype(np.float64)
        pol = np.load(f"{solve_dir}/policy_{sub['name']}.npy")
        theirs = V[sub["offset"]: sub["offset"] + ours.size].reshape(ours.shape)
        regular = pol < 254
        regular_cells += int(regular.sum())
        worst = max(worst, float(np.abs(theirs[regular] - ours[regular]).max()))
    return worst, regular_cells
by_dir = {d: difference(d) for d in args.solve_dirs}
worst, regular_cells = by_dir[args.solve_dirs[0]]
print(json.dumps({
    "states": n, "actions": m, "discount": gamma,
    "pymdptoolbox_seconds": statistics.median(times),
    "pymdptoolbox_seconds_all": times,
    "pymdptoolbox_iterations": int(vi.iter),
    "pymdptoolbox_max_iter": int(vi.max_iter),
    "pymdptoolbox_epsilon": args.epsilon,
    "pymdptoolbox_span_threshold": args.epsilon * (1 - gamma) / gamma,
    "max_row_sum_error": row_error,
    "pymdptoolbox_input_check": "replaced by the script's (non-negative rows summing to 1 within 1e-5)",
    "regular_cells": regular_cells,
    "max_abs_v_difference": worst,
    "max_abs_v_difference_by_solve": {d: w for d, (w, _) in by_dir.items()},
}))
