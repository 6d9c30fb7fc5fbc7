"""Numba's cache: a run's compiled loops are compiled once, not again in every process.

A compiled function that misses the cache compiles anew at the start of every run (the
quadrilateral's element loop took 8.5 s of each run with a solid, until its closures
stopped holding compiled helpers, whose pickled identity is new in each process)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "src" / "sphfem" / "example_cases"

# a short run in a process of its own; prints the sphfem functions that compiled
RUN_AND_LIST_MISSES = """
import gc, json, sys, tempfile
from numba.core.registry import CPUDispatcher
from sphfem.case import load_case
from sphfem.simulation import run
case = load_case(sys.argv[1], settings=sys.argv[2:])
with tempfile.TemporaryDirectory() as folder:
    run(case, out=folder + "/run")
misses = {}
for obj in gc.get_objects():
    try:
        if not isinstance(obj, CPUDispatcher):
            continue
    except ReferenceError:  # a weak proxy whose object is gone
        continue
    name = obj.py_func.__module__ + "." + obj.py_func.__qualname__
    if name.startswith("sphfem.") and sum(obj.stats.cache_misses.values()):
        misses[name] = sum(obj.stats.cache_misses.values())
print(json.dumps(misses))
"""


def compiled_anew(case, *settings):
    """The sphfem functions that a short run of `case` in a new process compiled."""
    done = subprocess.run(
        [sys.executable, "-c", RUN_AND_LIST_MISSES, str(EXAMPLES / case), *settings],
        capture_output=True, text=True, check=True, timeout=900,
    )  # fmt: skip
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize(
    "case, settings",
    [
        # the contact, the element with incompatible modes, dual time stepping
        ("headline_baffle.toml", ("resolution.spacing=0.005", 'scheme.time_stepping="dual"')),
        # wall particles, the plain element
        ("hydrostatic_plate.toml", ('coupling.method="wall_particles"', 'solids.0.element="q4"')),
    ],
)
def test_a_second_run_loads_every_compiled_loop_from_the_cache(case, settings):
    settings = ("end_time=0.002", *settings)
    compiled_anew(case, *settings)  # compiles what the cache lacks, and keeps it
    assert compiled_anew(case, *settings) == {}


# the rates of a disordered field (the paper's scheme: shifting, no delta-SPH) in a process
# of its own; prints their SHA-256
RATES_HASH = """
import hashlib, sys
import numpy as np
sys.path.insert(0, sys.argv[1])
from tests.conftest import tank_case
from tests.test_pair_rates import disordered_field
from sphfem.simulation import Simulation
sim = Simulation(tank_case(scheme={"shifting": "delta_plus"}))
pos, vel, rho, mass = disordered_field(sim, np.random.default_rng(3), clump=192)
fld = sim.scheme.field(pos, vel, rho, mass, body=(0.0, -9.81))
rates = sim.scheme.rates(fld, blocking=sim.scheme.blocking(fld, None))
print(hashlib.sha256(b"".join(np.ascontiguousarray(r).tobytes() for r in rates)).hexdigest())
"""


def test_rates_loaded_from_the_cache_are_the_bits_of_rates_compiled_afresh(tmp_path):
    """The pair loop's rates of a disordered field, twice in new processes over an empty
    cache of their own: the first compiles the loops afresh, the second loads them; the
    rates agree bit for bit. With fastmath=True they did not (180 of 6,960 values differed
    by up to 5e-16 of their size; sphfem.compiled), and a run's results depended on the
    state of Numba's cache."""
    import os

    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba-cache")}
    args = [sys.executable, "-c", RATES_HASH, str(Path(__file__).resolve().parents[1])]
    fresh, cached = (
        subprocess.run(args, capture_output=True, text=True, check=True, timeout=900, env=env)
        .stdout.strip().splitlines()[-1]
        for _ in range(2)
    )  # fmt: skip
    assert len(fresh) == 64 and fresh == cached
