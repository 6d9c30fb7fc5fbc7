"""sphfem: SPH-FEM fluid-structure interaction for sloshing tanks.

Quick use from Python::

    import sphfem
    case = sphfem.load_case("examples/headline_tank.toml")
    result = sphfem.run(case, out="runs/headline")
    t, eta = result.series["t"], result.series["eta_middle"]
"""

from sphfem.case import Case, CaseError, load_case
from sphfem.simulation import Result, Simulation, SimulationUnstable, run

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
