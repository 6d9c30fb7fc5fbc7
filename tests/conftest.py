"""Shared helpers: small cases built as data, the way a case file would be."""

import json
import os

# pytest-xdist runs one worker a core: each takes one Numba thread (set before Numba is
# imported), so that the workers do not fight over the cores
if os.environ.get("PYTEST_XDIST_WORKER"):
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np
import pytest
from hypothesis import settings

from sphfem.case import case_from_dict, merge

# every run of the suite draws the same examples (a failure found once is found again,
# and CI does not pass or fail by the draw); the database of past failures is off, so a
# developer's machine draws what CI does. A test's own @settings override the rest.
settings.register_profile("sphfem", derandomize=True, database=None)
settings.load_profile("sphfem")

# The headline tank (docs/method.md section 1): L = 0.30 m, water depth 0.10 m.
TANK_L, WATER_H = 0.30, 0.10


def tank_case(**extra):
    """The headline tank at the coarse test spacing dx = 5 mm (1,200 particles)."""
    base = {
        "end_time": 0.1,
        "tank": {"length": TANK_L, "height": 0.2},
        "fluid": {"blocks": [{"x": [0.0, TANK_L], "y": [0.0, WATER_H]}]},
        "resolution": {"spacing": 0.005},
        "output": {"series_interval": 0.005},
    }
    return case_from_dict(merge(base, extra))


def zero_crossings(t, e):
    """Times where e changes sign, linearly interpolated."""
    s = np.signbit(e)
    k = np.nonzero(s[:-1] != s[1:])[0]
    return t[k] - e[k] * (t[k + 1] - t[k]) / (e[k + 1] - e[k])


def resumed_after_crash(case, folder, t_cut):
    """Run `case` into `folder`, kill it (KeyboardInterrupt) once t > t_cut, resume it;
    return the resumed run's series."""
    from sphfem import Simulation

    def crash(state):
        if state.t > t_cut:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        Simulation(case).run(out=folder, progress=crash)
    assert json.loads((folder / "status.json").read_text())["state"] == "failed"
    return Simulation(case).run(out=folder, resume=True).series


def killed_when(cmd, ready, timeout=300.0, poll=0.02):
    """Start command `cmd` (a list) and kill it with SIGKILL, no chance to clean up, as
    soon as `ready()` is true; fails if it ended before."""
    import signal
    import subprocess
    import time

    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and proc.poll() is None and not ready():
            time.sleep(poll)
        assert proc.poll() is None, "the run ended before it could be killed"
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    finally:
        proc.kill()


def sloshing_frequencies(length, depth, n, g=9.81):
    """Linear sloshing frequencies [rad/s] of a 2D rectangular tank, modes n."""
    k = np.asarray(n) * np.pi / length
    return np.sqrt(g * k * np.tanh(k * depth))


def distances_to_segments(pts, seg):
    """Brute force: the distance of each point (n, 2) to each segment, rows (ax, ay, bx,
    by) of seg (m, 4), as an (n, m) array: the references the compiled searches are
    checked against."""
    a, d = seg[:, :2], seg[:, 2:] - seg[:, :2]
    rel = pts[:, None, :] - a
    t = np.clip(np.einsum("psk,sk->ps", rel, d) / np.einsum("sk,sk->s", d, d), 0.0, 1.0)
    return np.linalg.norm(rel - t[..., None] * d, axis=2)
