"""sphfem: SPH-FEM fluid-structure interaction for sloshing tanks.

Quick use from Python::

    import sphfem
    case = sphfem.load_case("examples/headline_tank.toml")
    result = sphfem.run(case, out="runs/headline")
    t, eta = result.series["t"], result.series["eta_middle"]
"""

import os

# Numba's OpenMP workers would otherwise fall asleep during the serial parts of a step
# (the solid, the contact) and pay a wake-up at every parallel loop: measured on the
# coupled headline tank, 5.50 -> 4.43 ms per step. A user's own setting is kept.
os.environ.setdefault("OMP_WAIT_POLICY", "ACTIVE")

from sphfem.case import Case, CaseError, load_case  # noqa: E402
from sphfem.simulation import Result, Simulation, SimulationUnstable, run  # noqa: E402

__all__ = [
    "Case",
    "CaseError",
    "Result",
    "Simulation",
    "SimulationUnstable",
    "load_case",
    "run",
]
__version__ = "0.1.0"
