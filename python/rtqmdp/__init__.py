"""Real-time Q_MDP decisions from your own particle cloud.

    import numpy as np, rtqmdp
    rtqmdp.solve("return", out="policies/return")          # seconds; the keeper: a minute
    policy = rtqmdp.Policy.open("policies/return")         # milliseconds
    d = policy.decide(np.array([[-1.0, 0.5, 0.1]]), units="m-rad")
    print(d.action, d.index, d.value)

Particles are [x, y, theta] in the field frame (origin at the field centre, +x towards the
goal the keeper defends, theta counter-clockwise from +x), in metres and radians
(``units="m-rad"``, ROS) or millimetres and degrees (``units="mm-deg"``); the units are always
given explicitly. Errors are ``ValueError`` (bad input) or ``OSError`` (folders), with the
messages of the ``rtqmdp decide`` server.
"""

import os as _os

import numpy as _np

from ._rtqmdp import TASKS, Decision, OptionValue, solve
from ._rtqmdp import Policy as _NativePolicy

__all__ = ["Policy", "Decision", "OptionValue", "solve", "TASKS"]


def _forward(name, doc):
    """A read-only property reading the native policy's attribute ``name``."""
    return property(lambda self: getattr(self._p, name), doc=doc)


class Policy:
    """A solve folder opened for decisions.

    Decision k of a policy (its k-th ``decide`` call, from 0, refused calls included, or since
    ``reseed``) draws its random successors from stream (seed, k), exactly as decision k of
    the Rust library's ``RealTimeQmdp`` and request k of ``rtqmdp decide --seed``.
    """

    __slots__ = ("_p",)

    def __init__(self, native):
        self._p = native

    @classmethod
    def open(cls, dir, config_toml=None, seed=0, method="rtqmdp"):
        """Opens the solve folder ``dir`` (verified; V* and pi* read once into memory, so a file changed afterwards changes nothing; milliseconds).

        ``config_toml`` overrides the configuration the folder records; ``seed`` seeds the
        random successor draws; ``method`` names the decision method ("rtqmdp", the default:
        real-time Q_MDP; "exact", "impl1", "impl2")."""
        return cls(
            _NativePolicy.open(_os.fsdecode(_os.fspath(dir)), config_toml, seed, method)
        )

    def decide(self, particles, weights=None, ball=None, *, units):
        """The action for a particle cloud.

        ``particles``: (N, 3) array of [x, y, theta]; ``weights``: None (all equal) or N
        non-negative numbers; ``ball``: None (not seen) or (r, phi) in the robot frame
        (keeper only); ``units``: "m-rad" or "mm-deg" (required). A C-contiguous float64
        array is read in place (anything else is converted once); the GIL is released while
        deciding. Do not write to the arrays from another thread during the call."""
        if _np.iscomplexobj(particles):
            raise ValueError("particles: complex numbers, expected real [x, y, theta]")
        # C-contiguous and aligned float64 (read in place); anything else is copied once
        p = _np.require(particles, dtype=_np.float64, requirements=["C", "A"])
        if p.size == 0:
            p = p.reshape(0, 3)  # refused by the library: "particles: empty: ..."
        if p.ndim != 2:
            raise ValueError(
                f"particles: an array of {p.ndim} dimensions, expected (N, 3) of [x, y, theta]"
            )
        if weights is not None and _np.iscomplexobj(weights):
            raise ValueError("weights: complex numbers, expected real non-negative weights")
        w = (
            None
            if weights is None
            else _np.require(weights, dtype=_np.float64, requirements=["C", "A"])
        )
        if w is not None and w.ndim != 1:
            raise ValueError(f"weights: an array of shape {w.shape}, expected (N,)")
        if ball is not None:
            if isinstance(ball, dict):
                if set(ball) != {"r", "phi"}:
                    raise ValueError(
                        f"ball: keys {sorted(map(str, ball))}, expected exactly 'r' and 'phi'"
                    )
                ball = (ball["r"], ball["phi"])
            if len(ball) != 2:
                raise ValueError(
                    f"ball: {len(ball)} values, expected (r, phi) in the robot frame"
                )
            ball = (float(ball[0]), float(ball[1]))
        return self._p.decide(p, w, ball, units=units)

    def values(self):
        """V* per sub-space, float32 arrays shaped by the axes, NaN out of the domain."""
        return self._p.values()

    def actions(self):
        """pi* per sub-space, uint8 arrays (0..m-1 an action, 254 final, 255 out of domain)."""
        return self._p.actions()

    def axes(self):
        """The grid's axes per sub-space (name, lo, hi, width, count, periodic, centres)."""
        return self._p.axes()

    def reseed(self, seed):
        """The next decide() is decision 0 of ``seed``."""
        self._p.reseed(seed)

    seed = _forward("seed", "The seed of the random streams.")
    method = _forward("method", 'The decision method\'s name ("rtqmdp", "exact", "impl1", "impl2").')
    task = _forward("task", 'The task\'s name ("keeper", "return").')
    action_names = _forward("action_names", "The walking actions' names, by index.")
    config_hash = _forward("config_hash", "Hash of the configuration solved for.")
    converged = _forward("converged", "Whether value iteration converged.")

    def __repr__(self):
        return repr(self._p)
