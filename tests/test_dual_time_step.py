"""Dual time stepping ([scheme] time_stepping = "dual", sphfem.fluid.frozen): the
acoustic rates over frozen pairs against the pair terms' formulas, the field's values
refreshed as a fresh field makes them, bit for bit with any thread count; and runs with
it: a resting tank stays hydrostatic, the dam break's front against Martin & Moyce, a
resumed run equals the uninterrupted one, a coarse soft baffle's water does not pair."""

import numpy as np
import pytest

from sphfem import Simulation
from sphfem.fluid.equations import BATCH, GF, GR2, GW, GX, GY
from sphfem.fluid.frozen import acoustic_rates, frozen_pairs
from sphfem.fluid.kernel import KERNELS, SUPPORT, kernel_gradients, kernel_values
from tests.conftest import WATER_H, resumed_after_crash, tank_case
from tests.test_fluid_physics import test_dam_break_front_against_martin_moyce as dam_break
from tests.test_pair_rates import brute_force_rates, disordered_field, run_with_two_threads
from tests.test_shifting import check_coarse_soft_baffle

RHO, G = 1000.0, 9.81
BAFFLE = np.array([[0.15, 0.0, 0.15, 0.06]])  # a segment no pair may see across


def acoustic_of(sim, fld, ghosts, vel, rho, blockers=None, body=(0.0, -G)):
    sch = sim.scheme
    _, pairs = frozen_pairs(sch, fld, sch.blocking(fld, blockers))
    now = sch.refreshed(fld, ghosts, vel, rho, body)
    return now, acoustic_rates(now, pairs, sch.grid.search, sch.pair_parameters, 1)


# the kernels, with delta-SPH on one (each is a pair loop compiled to record its pairs,
# a minute on a slow machine: the runs below and the thread-count script share these)
ACOUSTIC_SCHEMES = [{"kernel": "cubic_spline"}, {"kernel": "wendland_c2", "delta_sph": 0.1}]


@pytest.mark.parametrize("scheme", ACOUSTIC_SCHEMES)
@pytest.mark.parametrize("blockers", [None, BAFFLE])
def test_acoustic_rates_are_the_pair_terms_over_the_frozen_pairs(scheme, blockers):
    """At the advection step's instant the acoustic rates are the pair terms' formulas
    (continuity, with delta-SPH for the Wendland kernel, momentum with Monaghan's
    viscosity, XSPH; brute force over every pair, none across a solid); later, with other
    velocities and densities, the same formulas at the frozen positions. Walls, corners
    and a clump denser than one batch of pairs take part."""
    sim = Simulation(tank_case(scheme=scheme))
    prm = sim.scheme.pair_parameters
    assert prm.kernel == KERNELS[scheme["kernel"]] and prm.shift_coef == 0.0
    assert (prm.delta_coef > 0.0) == ("delta_sph" in scheme)
    rng = np.random.default_rng(11)
    pos, vel, rho, mass = disordered_field(sim, rng, clump=2 * BATCH)
    fld, ghosts = sim.scheme.field_and_ghosts(pos, vel, rho, mass, body=(0.0, -G))
    sg = None if blockers is None else sim.scheme._with_mirror_images(blockers)
    blocked = None if sg is None else blocked_mask(fld.pos, sg)
    later = (rng.normal(0.0, 0.3, vel.shape), rho * (1.0 + 0.01 * rng.uniform(-1, 1, len(rho))))
    for v, r in ((vel, rho), later):
        now, (acc, drho, xsph) = acoustic_of(sim, fld, ghosts, v, r, blockers)
        assert np.array_equal(now.pos, fld.pos) and now.n_ghost > 0
        ref_acc, ref_drho, ref_xsph, _, _ = brute_force_rates(now, prm, blocked)
        for got, want in ((acc, ref_acc), (drho, ref_drho), (xsph, ref_xsph)):
            assert np.abs(got - want).max() <= 1e-11 * np.abs(want).max()


@pytest.mark.parametrize("blockers", [None, BAFFLE])
def test_the_pair_loop_records_every_pair_it_sums_and_no_other(blockers):
    """An advection step's pair loop, recording its pairs (the paper's scheme: shifting, no
    delta-SPH), gives the same rates bit for bit as without; its pairs are each pair of
    the field within 2h once, none of two ghosts, none across a solid (brute force), with
    the pair's r_ij, |r_ij|^2, (dW/dr)/|r_ij| and W_ij; a clump denser than one batch of
    pairs takes part."""
    sim = Simulation(tank_case(scheme={"shifting": "delta_plus"}))
    sch = sim.scheme
    pos, vel, rho, mass = disordered_field(sim, np.random.default_rng(3), clump=2 * BATCH)
    fld = sch.field(pos, vel, rho, mass, body=(0.0, -G))
    blocking = sch.blocking(fld, blockers)
    rates, pairs = frozen_pairs(sch, fld, blocking)
    for got, want in zip(rates, sch.rates(fld, blocking=blocking), strict=True):
        assert np.array_equal(got, want)
    i = np.repeat(np.arange(len(fld.pos)), pairs.end - pairs.start)
    q = np.concatenate([np.arange(a, b) for a, b in zip(pairs.start, pairs.end, strict=True)])
    j = pairs.other[q]
    recorded = {(min(a, b), max(a, b)) for a, b in zip(i, j, strict=True)}
    assert len(recorded) == len(i) == pairs.count  # each pair once
    d = fld.pos[:, None, :] - fld.pos[None, :, :]
    r2 = np.einsum("ijk,ijk->ij", d, d)
    ghost = fld.order >= fld.n_fluid
    near = (r2 < (SUPPORT * sch.p.h) ** 2) & (r2 > 0) & ~(ghost[:, None] & ghost[None, :])
    if blockers is not None:
        sg = sch._with_mirror_images(blockers)
        near &= ~np.array([blocked_mask(fld.pos, sg)(k) for k in range(len(fld.pos))])
    a, b = np.nonzero(np.triu(near))
    assert recorded == set(zip(a.tolist(), b.tolist(), strict=True))
    assert np.any(ghost[i] | ghost[j]) and len(i) > 10 * len(fld.pos)
    dij = fld.pos[i] - fld.pos[j]
    r = np.hypot(dij[:, 0], dij[:, 1])
    grad = np.stack(kernel_gradients(dij[:, 0].copy(), dij[:, 1].copy(), sch.p.h, sch.p.kernel))
    want = (dij[:, 0], dij[:, 1], r * r, np.einsum("ji,ij->i", grad, dij) / (r * r),
            kernel_values(r, sch.p.h, sch.p.kernel))  # fmt: skip
    for col, w in zip((GX, GY, GR2, GF, GW), want, strict=True):
        assert np.abs(pairs.geometry[q, col] - w).max() <= 1e-12 * np.abs(w).max()


def blocked_mask(pos, seg):
    """blocked(k): which pairs of sorted particle k a segment crosses (brute force)."""

    def crosses(p, q, a, b):
        def side(u, v, w):
            return (v[..., 0] - u[..., 0]) * (w[..., 1] - u[..., 1]) - (v[..., 1] - u[..., 1]) * (
                w[..., 0] - u[..., 0]
            )

        return (side(a, b, p) * side(a, b, q) <= 0) & (side(p, q, a) * side(p, q, b) <= 0)

    def blocked(k):
        out = np.zeros(len(pos), dtype=bool)
        for s in seg:
            out |= crosses(pos[k][None, :], pos, s[None, :2], s[None, 2:])
        return out

    return blocked


def test_the_refreshed_field_is_the_field_made_afresh():
    """The ghosts' velocities (reflected across their walls) and pressures (continued
    hydrostatically), densities, sound speeds and delta-SPH's dyn, from new fluid values
    at the same positions: what `field` makes from them, bit for bit."""
    sim = Simulation(tank_case(scheme={"delta_sph": 0.1}))
    rng = np.random.default_rng(5)
    pos, vel, rho, mass = disordered_field(sim, rng)
    fld, ghosts = sim.scheme.field_and_ghosts(pos, vel, rho, mass, body=(0.3, -G))
    vel2 = rng.normal(0.0, 0.3, vel.shape)
    rho2 = rho * (1.0 + 0.01 * rng.uniform(-1, 1, len(rho)))
    now = sim.scheme.refreshed(fld, ghosts, vel2, rho2, body=(0.3, -G))
    fresh = sim.scheme.field(pos, vel2, rho2, mass, body=(0.3, -G))
    for name in ("pos", "vel", "rho", "pres", "sound", "mass", "dyn", "order", "cell_start"):
        assert np.array_equal(getattr(now, name), getattr(fresh, name)), name


THREADS_SCRIPT = """
import numba, numpy as np
from sphfem import Simulation
from sphfem.fluid.frozen import acoustic_rates, frozen_pairs
from tests.conftest import tank_case
from tests.test_pair_rates import BATCH, disordered_field
sim = Simulation(tank_case(scheme={"kernel": "wendland_c2", "delta_sph": 0.1}))
pos, vel, rho, mass = disordered_field(sim, np.random.default_rng(9), clump=BATCH)
fld = sim.scheme.field(pos, vel, rho, mass, body=(0.0, -9.81))
g, prm = sim.scheme.grid.search, sim.scheme.pair_parameters
out = []
for threads in (1, 2):
    numba.set_num_threads(threads)
    _, pairs = frozen_pairs(sim.scheme, fld, sim.scheme.blocking(fld))
    kept = np.concatenate([np.arange(a, b) for a, b in zip(pairs.start, pairs.end)])
    out.append((pairs.end - pairs.start, pairs.other[kept], pairs.geometry[kept],
                *acoustic_rates(fld, pairs, g, prm, threads)))
print(numba.get_num_threads(), all(np.array_equal(a, b) for a, b in zip(*out)))
"""


def test_acoustic_rates_do_not_depend_on_the_thread_count():
    """The frozen pairs and the acoustic rates with 1 and 2 threads, bit for bit (in a
    process of its own, as the suite's workers run one thread each)."""
    assert run_with_two_threads(THREADS_SCRIPT) == ["2", "True"]


def test_a_resting_tank_stays_hydrostatic_with_dual_time_stepping():
    """The same bounds as the single-rate scheme's test (0.987 rho g H there), with a
    tenth of the full rate evaluations: at rest an advection step spans what a particle
    at c0/10 takes for h/4, (c0 + |v|max)/(c0/10), about 10 steps of C h/(c0 + |v|max)."""
    case = tank_case(
        end_time=1.0,
        scheme={"time_stepping": "dual"},
        probes={"pressure": {"bottom": [0.15, 0.0], "corner": [0.0, 0.0], "mid": [0.15, 0.05]}},
    )
    sim = Simulation(case)
    res = sim.run()
    s = res.series
    late = s["t"] > 0.7
    for probe, depth in (("bottom", WATER_H), ("corner", WATER_H), ("mid", WATER_H / 2)):
        assert abs(s[f"p_{probe}"][late].mean() / (RHO * G * depth) - 1) < 0.03, probe
    early = s["t"] < 0.3
    assert s["kinetic"].max() < 1e-6 * s["potential"][0]
    assert s["kinetic"][late].mean() < 0.7 * s["kinetic"][early].mean()
    assert s["dissipated"].min() > -1e-6 * abs(s["potential"][0])
    assert 9.0 <= res.steps / sim.fluid.advection_steps <= 11.5


@pytest.mark.parametrize("dataset", ["a2.25in"])
def test_dam_break_front_with_dual_time_stepping(dataset, monkeypatch):
    """Martin & Moyce's surge front, the single-rate scheme's test and bounds (without
    shifting), with dual time stepping."""
    import sphfem.case as case_module

    real = case_module.case_from_dict

    def dual(data, *a, **k):
        data = case_module.merge(data, {"scheme": {"time_stepping": "dual"}})
        return real(data, *a, **k)

    monkeypatch.setattr("tests.test_fluid_physics.case_from_dict", dual)
    dam_break(dataset, "none")


def test_a_dual_time_stepping_run_resumes_bit_for_bit(tmp_path):
    """A checkpoint is followed by an advection step, so that a run resumed from it
    steps as the uninterrupted one: the same series, bit for bit."""
    case = tank_case(
        end_time=0.08,
        scheme={"time_stepping": "dual"},
        motion={"x": {"type": "harmonic", "amplitude": 0.01, "frequency": 2.4}},
        probes={"pressure": {"bottom": [0.15, 0.0]}, "surface": {"left": 0.0}},
        output={"series_interval": 0.005, "checkpoint_interval": 0.03},
    )
    full = Simulation(case).run(out=tmp_path / "full").series
    resumed = resumed_after_crash(case, tmp_path / "cut", 0.05)
    assert resumed.keys() == full.keys()
    for k in full:
        assert np.array_equal(resumed[k], full[k]), k


def test_a_coarse_soft_baffle_runs_without_pairing_with_dual_time_stepping():
    """test_shifting's coarse soft baffle (the paper's tank at dx = 5 mm, E = 2e6 Pa, 2 x
    25 elements, 1 s), its bounds, with dual time stepping: the advection step's shift
    goes on at each step, so the pairs stay apart as with single steps."""
    check_coarse_soft_baffle('scheme.time_stepping="dual"')
