"""A run's small linear algebra takes one BLAS thread (sphfem.threads), and the user's
thread counts come back after it."""

from threadpoolctl import threadpool_info, threadpool_limits

from sphfem import Simulation
from sphfem.case import case_from_dict


def blas_threads():
    return {lib["filepath"]: lib["num_threads"] for lib in threadpool_info()
            if lib["user_api"] == "blas"}  # fmt: skip


def test_run_steps_with_one_blas_thread_and_restores_the_users():
    case = case_from_dict(
        {
            "end_time": 0.002,
            "tank": {"length": 0.1, "height": 0.1},
            "fluid": {"blocks": [{"x": [0, 0.05], "y": [0, 0.05]}]},
            "resolution": {"spacing": 0.005},
        }
    )
    sim = Simulation(case)  # loads SciPy's BLAS, the one Numba's np.linalg calls
    seen = []
    with threadpool_limits(limits=2, user_api="blas"):  # the user's own setting
        before = blas_threads()
        sim.run(progress=lambda st: seen.append(blas_threads()))
        after = blas_threads()
    # NumPy's and SciPy's copies of OpenBLAS at least (a wheel install holds both)
    assert len(before) >= 1 and set(before.values()) == {2}
    assert seen and all(set(s.values()) == {1} and s.keys() == before.keys() for s in seen)
    assert after == before
