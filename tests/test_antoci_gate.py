"""Dam break through an elastic gate (Antoci et al. 2007), examples/antoci_gate.toml at
its dx = 2.5 mm, against the experiment (tests/data/antoci2007_*.dat, copied from
../shared/reference). `validation/antoci_gate.py` draws the comparison."""

from pathlib import Path

import numpy as np
import pytest

from sphfem import Simulation, load_case
from sphfem.metrics import history_error, read_reference

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"


@pytest.fixture(scope="module")
def gate_run():
    # the upstream column's surface recorded at x = 4 cm (a probe measures, it acts on nothing)
    extra = {"output": {"snapshot_interval": 0.0}, "probes": {"surface": {"upstream": 0.04}}}
    case = load_case(ROOT / "examples" / "antoci_gate.toml", extra)
    return Simulation(case).run()  # stops if a particle ends a step inside a solid


def test_the_gate_opens_as_in_the_experiment(gate_run):
    """While inertia dominates (t <= 0.09 s) the free end's horizontal displacement is
    within 2.5 mm of the measured one (digitised to about +-1 mm; measured: +0.3, +1.6,
    -0.1 mm at the three measured times)."""
    s = gate_run.series
    te, ue = read_reference(DATA / "antoci2007_exp_tip_x.dat")
    early = te <= 0.09
    diff = np.interp(te[early], s["t"], s["gate_ux_tip"]) - ue[early]
    print("early difference [mm]:", np.round(1e3 * diff, 2))
    assert np.all(np.abs(diff) < 2.5e-3)


def test_the_draining_column_loads_the_gate_hydrostatically(gate_run):
    """Late (0.25-0.4 s) the column drains slowly: the mean contact force on the gate
    equals the mean hydrostatic force of the upstream level (the surface at x = 4 cm, row
    by row) on the gate's wetted height span within 10 % (measured -2.0 %: 42.9 against
    43.8 N/m over 30 rows, the force's standard deviation 12 N/m about its mean). The
    draining flow is not quite at rest: over 0.35-0.4 s alone the force runs 6 % over,
    and against the final state's highest particle round-off alone moved that short
    window from +5 % to +15.5 %."""
    s = gate_run.series
    late = s["t"] > 0.25
    clamp, tip = 0.0815, 0.0025 + s["gate_uy_tip"][late]
    level = s["eta_upstream"][late]
    hydrostatic = 1000.0 * 9.81 * (level * (clamp - tip) - 0.5 * (clamp**2 - tip**2))
    force = s["gate_contact_fx"][late]
    print(f"level {level.mean():.4f} m: contact {force.mean():.1f} N/m vs hydrostatic "
          f"{hydrostatic.mean():.1f} N/m")  # fmt: skip
    assert abs(force.mean() / hydrostatic.mean() - 1) < 0.10


@pytest.mark.xfail(
    strict=True,
    raises=AssertionError,  # the 5 % bound missed; a crash is a failure
    reason="the reference's rubber (E = 12 MPa, plane strain) peaks at 37.5 mm (-18.5 %); "
    "even the full initial head statically gives only 33.0 mm on this FE gate, below the "
    "measured 46 mm; the measurement implies E = 4-6 MPa (docs/validation.md)",
)
def test_the_horizontal_peak_is_within_5_percent_of_the_experiment(gate_run):
    s = gate_run.series
    err = history_error(
        s["t"], s["gate_ux_tip"], *read_reference(DATA / "antoci2007_exp_tip_x.dat")
    )
    print(err.line())
    assert abs(err.peak_error) < 0.05


# Today's measured response (docs/validation.md), pinned so that a regression of a
# couple of millimetres in the gate's motion fails: (value, bound) in m and s
TODAY = {
    "contact": {"peak": (37.5e-3, 1.0e-3), "t_peak": (0.1175, 0.0075), "rms": (12.8e-3, 1.0e-3),
                "peak_y": (11.4e-3, 1.0e-3)},
    "wall_particles": {"peak": (33.4e-3, 1.0e-3)},
}  # fmt: skip


def gate_response(series):
    s = series
    x = history_error(s["t"], s["gate_ux_tip"], *read_reference(DATA / "antoci2007_exp_tip_x.dat"))
    y = history_error(s["t"], s["gate_uy_tip"], *read_reference(DATA / "antoci2007_exp_tip_y.dat"))
    span = s["t"] <= 0.4
    # the peak is flat and rippled by the gate's own vibration, so its top's time is the
    # middle of the span above 95 % of it: the largest row itself moved from 0.130 to
    # 0.115 and 0.110 s with changes of round-off size, its top stayed 0.095-0.140 s
    t, u = s["t"][span], s["gate_ux_tip"][span]
    top = np.nonzero(u >= 0.95 * u.max())[0]
    t_peak = 0.5 * float(t[top[0]] + t[top[-1]])
    return {"peak": x.peak, "t_peak": t_peak, "rms": x.rms, "peak_y": y.peak}


def test_the_gate_response_stays_where_it_was_measured(gate_run):
    """The contact coupling's horizontal peak (37.5 mm against the measured 46.0), its time
    (the middle of its top, above 95 % of it, 0.1175 s, within three of its 2.5 ms steps;
    the experiment peaks at 0.16 s), the RMS error against the
    experiment (12.8 mm) and the vertical peak (11.4 mm against 17.1) each within 1 mm of
    what docs/validation.md reports: the misses are known and stated, and a drift is seen."""
    got = gate_response(gate_run.series)
    print({k: round(v * 1e3, 2) for k, v in got.items()})
    for k, (value, bound) in TODAY["contact"].items():
        assert abs(got[k] - value) < bound, (k, got[k])


def test_the_wall_particle_gate_response_stays_where_it_was_measured():
    """With wall particles instead of the contact, the peak is 33.4 mm (-27.4 %)."""
    case = load_case(ROOT / "examples" / "antoci_gate.toml",
                     {"output": {"snapshot_interval": 0.0},
                      "coupling": {"method": "wall_particles"}})  # fmt: skip
    got = gate_response(Simulation(case).run().series)
    print({k: round(v * 1e3, 2) for k, v in got.items()})
    value, bound = TODAY["wall_particles"]["peak"]
    assert abs(got["peak"] - value) < bound


def test_the_measured_late_deflection_exceeds_the_gates_full_head_static_limit():
    """Why the peak misses (the xfail above): the FE gate of the example under the largest
    load the draining column can hold quasi-statically, the full initial head (0.14 m of
    water, hydrostatic, dead load on its upstream face), deflects statically less than
    the experiment shows from 0.24 to 0.36 s, when the column has drained: 33.0 mm
    against 36.9-42.8 mm. The same gate under 1 % of that load matches linear beam
    theory (uniform + triangular load on a cantilever, plane strain EI) within 1 %, so
    the solid is right and the reference's E = 12 MPa is stiffer than the experiment's."""
    from sphfem.solid.body import SolidBody
    from sphfem.solid.dynamics import static_solve

    case = load_case(ROOT / "examples" / "antoci_gate.toml")
    gate = SolidBody(case.solids[0], case.solver, case.tank)
    s, x, ring = gate.structure, gate.mesh.nodes, gate.mesh.boundary
    upstream = np.array(
        [
            k
            for k, (i, j) in enumerate(ring)
            if abs(x[i, 0] - 0.1) < 1e-9 and abs(x[j, 0] - 0.1) < 1e-9
        ]
    )
    y_mid = 0.5 * (x[ring[upstream, 0], 1] + x[ring[upstream, 1], 1])
    head = s.pressure_load(1000.0 * 9.81 * (0.14 - y_mid), upstream)
    tip = gate.point_nodes["tip"]

    def tip_x(load):
        u, _ = static_solve(s, load, steps=10)
        return s.asm.expand(u).reshape(-1, 2)[tip, 0]

    m = case.solids[0].material
    ei = m.young / (1 - m.poisson**2) * 0.005**3 / 12
    q_clamp, q_tip, length = 1000.0 * 9.81 * (0.14 - 0.0815), 1000.0 * 9.81 * 0.079, 0.079
    beam = q_clamp * length**4 / (8 * ei) + 11 * q_tip * length**4 / (120 * ei)
    small = tip_x(0.01 * head)
    full = tip_x(head)
    print(f"1 % load: {small / (0.01 * beam) - 1:+.2%} vs beam; full head: {1e3 * full:.1f} mm")
    assert abs(small / (0.01 * beam) - 1) < 0.01
    te, ue = read_reference(DATA / "antoci2007_exp_tip_x.dat")
    late = (te > 0.23) & (te < 0.37)
    assert full < ue[late].min()
