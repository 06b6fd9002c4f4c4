"""The Python binding against the exported arrays, the server and itself."""

import json
import os
import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest

import rtqmdp

QUICK_KEEPER = """
[grid.r]
lo = 120.0
hi = 2020.0
width = 380.0

[grid.phi]
lo = -92.0
hi = 92.0
width = 46.0

[transitions]
pose_samples = 4000
ball_samples = 1000
seed = 2003
"""


def rtqmdp_bin():
    exe = os.environ.get("RTQMDP_BIN")
    if exe:
        return exe
    target = os.environ.get("CARGO_TARGET_DIR", str(Path(__file__).parents[2] / "target"))
    return str(Path(target) / "release" / "rtqmdp")


@pytest.fixture(scope="session")
def return_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("policies") / "return"
    assert rtqmdp.solve("return", out=str(out)) == out
    return out


@pytest.fixture(scope="session")
def keeper_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("policies") / "keeper"
    rtqmdp.solve("keeper", QUICK_KEEPER, out=str(out))
    return out


def cloud(n, x, y, theta, rng):
    return np.column_stack(
        [rng.normal(x, 0.1, n), rng.normal(y, 0.1, n), rng.normal(theta, 0.1, n)]
    )


def test_values_and_actions_are_the_exported_arrays(return_dir, keeper_dir):
    for d in (return_dir, keeper_dir):
        p = rtqmdp.Policy.open(d)
        axes = p.axes()
        for name, a in p.actions().items():
            exported = np.load(d / f"policy_{name}.npy")
            assert a.dtype == np.uint8 and a.shape == exported.shape
            assert np.array_equal(a, exported)
            assert [ax["count"] for ax in axes[name]] == list(a.shape)
        for name, v in p.values().items():
            exported = np.load(d / f"value_{name}.npy")
            assert np.array_equal(v, exported, equal_nan=True)


def test_every_particle_in_one_cell_gives_pi_star_of_that_cell(return_dir):
    p = rtqmdp.Policy.open(return_dir)
    pi = np.load(return_dir / "policy_pose.npy")
    ax = p.axes()["pose"]
    m = len(p.action_names)
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(300):
        i, j, k = (int(rng.integers(a["count"])) for a in ax)
        code = int(pi[i, j, k])
        if code >= m:
            continue
        centre = [ax[0]["centres"][i], ax[1]["centres"][j], ax[2]["centres"][k]]
        d = p.decide(np.tile(centre, (100, 1)), units="mm-deg")
        assert d.index == code, (i, j, k, d)
        assert d.action == p.action_names[code]
        checked += 1
    assert checked > 100


def server_replies(folder, lines, seed, method="rtqmdp"):
    run = subprocess.run(
        [
            rtqmdp_bin(),
            "decide",
            "--policy",
            str(folder),
            "--seed",
            str(seed),
            "--method",
            method,
        ],
        input="\n".join(lines) + "\n",
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    return [json.loads(line) for line in run.stdout.splitlines()]


def strip(d):
    d = dict(d)
    d.pop("elapsed_us")
    return d


def test_python_and_the_server_give_identical_answers(return_dir, keeper_dir):
    rng = np.random.default_rng(11)
    cases = [
        (return_dir, None, cloud(1000, -2.0, 1.0, 0.5, rng), None),
        (return_dir, None, cloud(10, 0.5, -1.5, 3.0, rng), rng.random(10)),
        (keeper_dir, (0.9, 0.2), cloud(500, 3.6, 0.3, 3.1, rng), None),
        (keeper_dir, None, cloud(500, 3.7, -0.3, -3.0, rng), None),
    ]
    for folder in (return_dir, keeper_dir):
        mine = [c for c in cases if c[0] == folder]
        lines = []
        for _, ball, parts, w in mine:
            req = {"particles": parts.tolist(), "units": "m-rad"}
            if w is not None:
                req["weights"] = w.tolist()
            if ball is not None:
                req["ball"] = {"r": ball[0], "phi": ball[1]}
            lines.append(json.dumps(req))
        server = server_replies(folder, lines, seed=5)
        p = rtqmdp.Policy.open(folder, seed=5)
        ours = [p.decide(parts, w, ball, units="m-rad").to_dict() for _, ball, parts, w in mine]
        assert [strip(s) for s in server] == [strip(o) for o in ours]


def test_every_method_of_the_registry_decides_as_the_server(return_dir):
    parts = cloud(200, -1.0, 0.5, 0.1, np.random.default_rng(3))
    line = json.dumps({"particles": parts.tolist(), "units": "m-rad"})
    for method in ("rtqmdp", "exact", "impl1", "impl2"):
        p = rtqmdp.Policy.open(return_dir, seed=2, method=method)
        assert p.method == method
        ours = p.decide(parts, units="m-rad").to_dict()
        (server,) = server_replies(return_dir, [line], seed=2, method=method)
        assert (ours["action"], ours["index"]) == (server["action"], server["index"])
    with pytest.raises(ValueError, match="oracle"):
        rtqmdp.Policy.open(return_dir, method="oracle")


def test_the_same_seed_gives_the_same_decisions(return_dir):
    parts = cloud(300, -1.0, 0.0, 0.0, np.random.default_rng(1))
    a = rtqmdp.Policy.open(return_dir, seed=9)
    first = [strip(a.decide(parts, units="m-rad").to_dict()) for _ in range(3)]
    a.reseed(9)
    again = [strip(a.decide(parts, units="m-rad").to_dict()) for _ in range(3)]
    assert first == again


def test_units_are_explicit_and_equivalent(keeper_dir):
    p = rtqmdp.Policy.open(keeper_dir)
    m = cloud(200, 3.6, 0.2, 3.0, np.random.default_rng(2))
    mm = np.column_stack([m[:, 0] * 1000, m[:, 1] * 1000, np.degrees(m[:, 2])])
    p.reseed(0)
    a = p.decide(m, ball=(0.8, np.radians(15.0)), units="m-rad")
    p.reseed(0)
    b = p.decide(mm, ball={"r": 800.0, "phi": 15.0}, units="mm-deg")
    assert a.action == b.action
    assert a.value == pytest.approx(b.value, rel=1e-9, abs=1e-9)
    with pytest.raises(TypeError):
        p.decide(m)  # units are required
    with pytest.raises(ValueError, match='units: "mm": expected'):
        p.decide(m, units="mm")


def test_bad_input_raises_with_the_servers_message(return_dir):
    p = rtqmdp.Policy.open(return_dir)
    good = np.zeros((4, 3))
    bad = good.copy()
    bad[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"^particles\[2\]: not finite"):
        p.decide(bad, units="m-rad")
    with pytest.raises(ValueError, match="^particles: empty"):
        p.decide(np.zeros((0, 3)), units="m-rad")
    with pytest.raises(ValueError, match=r"^particles: an array of shape \(4, 2\)"):
        p.decide(np.zeros((4, 2)), units="m-rad")
    with pytest.raises(ValueError, match="^weights: 3 weights for 4 particles"):
        p.decide(good, np.ones(3), units="m-rad")
    with pytest.raises(ValueError, match=r"^weights\[1\]: -1"):
        p.decide(good, [1, -1, 1, 1], units="m-rad")
    with pytest.raises(ValueError, match="^ball: the return task has no ball"):
        p.decide(good, ball=(1.0, 0.0), units="m-rad")
    # the server says the same
    server = server_replies(
        return_dir, [json.dumps({"particles": bad.tolist(), "units": "m-rad"})], seed=0
    )
    # (JSON has no NaN: the server refuses the token in the particles)
    assert server[0]["error"].startswith("particles: expected value"), server
    with pytest.raises(OSError, match="manifest.json"):
        rtqmdp.Policy.open("/nonexistent/rtqmdp")
    assert p.decide(good, units="m-rad").action  # still usable


def test_particles_are_read_in_place_and_other_layouts_converted(return_dir):
    p = rtqmdp.Policy.open(return_dir)
    parts = cloud(100, -1.0, 0.0, 0.0, np.random.default_rng(4))
    p.reseed(1)
    a = p.decide(parts, units="m-rad")
    p.reseed(1)
    b = p.decide(np.asfortranarray(parts), units="m-rad")  # converted once
    p.reseed(1)
    c = p.decide(parts.tolist(), units="m-rad")
    assert strip(a.to_dict()) == strip(b.to_dict()) == strip(c.to_dict())


def test_decisions_from_threads(return_dir):
    p = rtqmdp.Policy.open(return_dir)
    parts = cloud(1000, -1.0, 0.0, 0.0, np.random.default_rng(5))
    out = []

    def work():
        for _ in range(20):
            out.append(p.decide(parts, units="m-rad").action)

    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(out) == 80


def test_solve_refuses_another_tasks_folder(return_dir):
    with pytest.raises(OSError, match="return"):
        rtqmdp.solve("keeper", QUICK_KEEPER, out=str(return_dir))
    with pytest.raises(ValueError, match="task"):
        rtqmdp.solve("juggler", out=str(return_dir) + "-x")


def test_solve_applies_the_clis_limits_before_allocating(tmp_path):
    # threads: 8 per core at most, as the CLI says (100000 spawned threads for ever before)
    with pytest.raises(ValueError, match="^threads: expected at most"):
        rtqmdp.solve("return", out=str(tmp_path / "a"), threads=100000)
    limit = 8 * os.cpu_count()
    with pytest.raises(ValueError, match="^threads: expected at most"):
        rtqmdp.solve("return", out=str(tmp_path / "b"), threads=limit + 1)
    # 2.2e9 states: grew to 24 GB before; refused at once with the CLI's message
    with pytest.raises(ValueError, match="2187000000 states"):
        rtqmdp.solve(
            "return",
            "[grid.x]\nlo = -2100.0\nhi = 2400.0\nwidth = 0.001\n",
            out=str(tmp_path / "c"),
        )
    assert not (tmp_path / "c" / "manifest.json").exists()


def test_a_huge_configuration_is_refused_by_hash_before_building(return_dir):
    # it tried to allocate 17.5 GB and killed the interpreter with SIGABRT
    with pytest.raises(OSError, match="solved for configuration"):
        rtqmdp.Policy.open(
            return_dir, config_toml="[grid.x]\nlo = -2100.0\nhi = 2400.0\nwidth = 0.001\n"
        )


def test_paths_balls_and_arrays_are_checked(return_dir, keeper_dir):
    with pytest.raises(TypeError):
        rtqmdp.Policy.open(None)  # looked in "None/" before
    assert rtqmdp.Policy.open(os.fsencode(str(return_dir))).task == "return"
    assert rtqmdp.Policy.open(Path(return_dir)).task == "return"
    k = rtqmdp.Policy.open(keeper_dir)
    good = np.zeros((4, 3))
    with pytest.raises(ValueError, match="^ball: 3 values"):
        k.decide(good, ball=(1.0, 0.0, 5.0), units="m-rad")  # the 5.0 was dropped
    with pytest.raises(ValueError, match="^ball: keys"):
        k.decide(good, ball={"r": 1.0}, units="m-rad")  # KeyError before
    with pytest.raises(ValueError, match="^particles: complex"):
        k.decide(good + 1j, units="m-rad")  # only warned before
    # an unaligned but C-contiguous float64 array is copied once, not refused
    buf = np.zeros(4 * 3 * 8 + 1, dtype=np.uint8)
    unaligned = np.frombuffer(buf.data, dtype=np.float64, count=12, offset=1).reshape(4, 3)
    assert not unaligned.flags.aligned and unaligned.flags.c_contiguous
    k.reseed(0)
    a = k.decide(unaligned, units="m-rad")
    k.reseed(0)
    b = k.decide(good, units="m-rad")
    assert strip(a.to_dict()) == strip(b.to_dict())


def test_solve_errors_speak_pythons_arguments(return_dir):
    with pytest.raises(OSError) as e:
        rtqmdp.solve("keeper", QUICK_KEEPER, out=str(return_dir))
    assert "force=True" in str(e.value) and "--force" not in str(e.value), str(e.value)


def test_a_navigate_folder_opens_from_anywhere_and_warns_of_an_unreachable_goal(tmp_path):
    # a 3 m x 1 m room split by a wall at x = 1.5 m: the goal is in the east half
    w, h = 60, 20
    rows = []
    for iy in reversed(range(h)):
        row = bytearray()
        for ix in range(w):
            wall = ix in (0, w - 1) or iy in (0, h - 1) or ix == 30
            row.append(0 if wall else 254)
        rows.append(bytes(row))
    maps = tmp_path / "maps"
    maps.mkdir()
    (maps / "split.pgm").write_bytes(b"P5\n%d %d\n255\n" % (w, h) + b"".join(rows))
    (maps / "split.yaml").write_text(
        "image: split.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    out = tmp_path / "nav"
    cwd = os.getcwd()
    os.chdir(maps)
    try:
        config = 'map = "split.yaml"\ngoal = [2.5, 0.5, 0.0]\nheading_cells = 8\n[transitions]\npose_samples = 500\n'
        with pytest.warns(UserWarning, match="cannot be reached"):
            rtqmdp.solve("navigate", config, out=str(out))
    finally:
        os.chdir(cwd)
    # the map typed relative to another folder, and then gone: the folder keeps its copy
    (maps / "split.yaml").unlink()
    (maps / "split.pgm").unlink()
    # opening the folder repeats the solve's warning (the server's `decide` prints it too)
    with pytest.warns(UserWarning, match="cannot be reached"):
        p = rtqmdp.Policy.open(out)
    assert p.task == "navigate"
    assert (out / "map.yaml").exists() and (out / "map.pgm").exists()
    facts = json.loads((out / "solve.json").read_text())["task_facts"]["reachability"]
    assert 0 < facts["unreachable_states"] < facts["regular_states"], facts
    assert facts["collision_preferring_states"] == 0, facts
    d = p.decide(np.array([[2.4, 0.5, 0.0]]), units="m-rad")
    assert d.action


def test_solve_writes_the_clis_files_byte_for_byte(tmp_path, return_dir):
    """One task catalog, one solve path: `rtqmdp.solve` and `rtqmdp solve` give the same V*,
    pi*, grid and recorded configuration for the same task and configuration."""
    cfg = tmp_path / "keeper.toml"
    cfg.write_text(QUICK_KEEPER)
    cases = [("return", None, return_dir), ("keeper", QUICK_KEEPER, None)]
    for task, text, py_dir in cases:
        if py_dir is None:
            py_dir = tmp_path / f"py-{task}"
            rtqmdp.solve(task, text, out=str(py_dir))
        cli_dir = tmp_path / f"cli-{task}"
        args = [rtqmdp_bin(), "solve", task, "--out", str(cli_dir)]
        if text is not None:
            args += ["--config", str(cfg)]
        subprocess.run(args, check=True, capture_output=True)
        arrays = sorted(p.name for p in cli_dir.glob("*.npy"))
        assert arrays and arrays == sorted(p.name for p in py_dir.glob("*.npy")), task
        for name in arrays + ["grid.json"]:
            assert (cli_dir / name).read_bytes() == (py_dir / name).read_bytes(), (task, name)
        facts = [json.loads((d / "solve.json").read_text()) for d in (cli_dir, py_dir)]
        for key in ("config_hash", "sweeps", "mode", "max_change", "config_toml"):
            assert facts[0].get(key) == facts[1].get(key), (task, key)
