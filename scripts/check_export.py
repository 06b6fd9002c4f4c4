#!/usr/bin/env python3
"""Solve an `rtqmdp export-mdp` file with textbook value iteration (NumPy + SciPy only) and
compare with the `value_<subspace>.npy` files of an `rtqmdp solve` output folder.

    python3 scripts/check_export.py MDP.npz SOLVE_DIR [--tolerance 1e-4]

Needs none of rtqmdp's code. Prints the largest absolute difference on regular cells.
"""
import argparse, json
import numpy as np
import scipy.sparse as sp

ap = argparse.ArgumentParser()
ap.add_argument("npz")
ap.add_argument("solve_dir")
ap.add_argument("--tolerance", type=float, default=1e-4)
args = ap.parse_args()

z = np.load(args.npz)
n, m = int(z["n_states"]), int(z["n_actions"])
gamma = float(z["discount"])
P = [sp.csr_matrix((z[f"P{a}_data"], z[f"P{a}_indices"], z[f"P{a}_indptr"]), shape=(n, n)) for a in range(m)]
R = z["R"]
rowsums = np.array([abs(p.sum(axis=1) - 1).max() for p in P])
print(f"{n} rows, {m} actions, gamma {gamma}; max |row sum - 1| = {rowsums.max():.2e}")
V = np.zeros(n)
for sweep in range(100000):
    Q = np.stack([R[:, a] + gamma * (P[a] @ V) for a in range(m)], axis=1)
    V2 = Q.max(axis=1)
    change = np.abs(V2 - V).max()
    V = V2
    if change < args.tolerance:
        break
print(f"textbook VI: {sweep + 1} sweeps, last change {change:.2e}")
info = json.loads(bytes(z["info_json"]).decode())
worst = 0.0
for sub in info["grid"]["subspaces"]:
    ours = np.load(f"{args.solve_dir}/value_{sub['name']}.npy")
    pol = np.load(f"{args.solve_dir}/policy_{sub['name']}.npy")
    theirs = V[sub["offset"]: sub["offset"] + ours.size].reshape(ours.shape)
    regular = pol < 254
    d = np.abs(theirs[regular] - ours[regular]).max()
    worst = max(worst, d)
    print(f"{sub['name']}: {regular.sum()} regular cells, max |V_textbook - V_rtqmdp| = {d:.4f}")
print(f"worst difference {worst:.4f}")
