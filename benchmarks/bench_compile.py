"""What a run compiles before its first step: from an empty cache, then from the cache.

Runs `--case` (an example case; by default the paper's tank with its baffle at dx =
5 mm for 2 ms, which compiles what the full case does) twice, each in a new process
sharing one new, empty Numba cache folder: the first compiles every compiled function
the run calls, the second loads them from the cache. Prints each run's wall time, the
compile time of the `--top` functions that took longest in the first (each one's own
time: what it compiled inside it is counted where it belongs), and how many functions
the second compiled (none, when every one loads from the cache; tests/
test_compiled_cache.py asserts that).

    python benchmarks/bench_compile.py [--case headline_baffle] [--top 10]
        [--set KEY=VALUE ...] [--threads 2]

The last line reads `compile_s=<the first run's compile time, all functions>`.
"""

import argparse
import collections
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SMALL = ["end_time=0.002", "resolution.spacing=0.005"]


def child(case_file, settings, threads):
    """Run the case in this process, timing Numba's compilations; print them as JSON."""
    from numba.core import event

    class CompileTimes(event.Listener):
        def __init__(self):
            self.stack = []
            self.own = collections.Counter()

        def on_start(self, ev):
            self.stack.append(
                [ev.data["dispatcher"].py_func.__qualname__, time.perf_counter(), 0.0]
            )

        def on_end(self, ev):
            name, t0, inner = self.stack.pop()
            spent = time.perf_counter() - t0
            self.own[name] += spent - inner
            if self.stack:
                self.stack[-1][2] += spent

    times = CompileTimes()
    event.register("numba:compile", times)
    import numba

    from sphfem.case import load_case
    from sphfem.simulation import run

    numba.set_num_threads(threads)
    case = load_case(case_file, settings=settings)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:
        run(case, out=Path(d) / "run")
    wall = time.perf_counter() - t0
    print(json.dumps({"wall": wall, "own": dict(times.own)}))


def measured(case_file, settings, threads, cache):
    """The child's figures, run in a new process with the Numba cache folder `cache`."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    cmd = [sys.executable, __file__, "--child", str(case_file), "--threads", str(threads)]
    cmd += [a for s in settings for a in ("--set", s)]
    t0 = time.perf_counter()
    done = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"the run failed (exit {done.returncode}):\n{done.stderr[-4000:]}")
    figures = json.loads(done.stdout.strip().splitlines()[-1])
    figures["process"] = time.perf_counter() - t0
    return figures


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--case", default="headline_baffle", help="a case of examples/")
    ap.add_argument("--set", action="append", default=None, help="KEY=VALUE (default: small)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--top", type=int, default=10)
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    settings = SMALL if args.set is None else args.set
    if args.child is not None:
        child(args.child, settings, args.threads)
        return
    case_file = EXAMPLES / f"{args.case}.toml"
    with tempfile.TemporaryDirectory() as cache:
        cold = measured(case_file, settings, args.threads, cache)
        warm = measured(case_file, settings, args.threads, cache)
    total = sum(cold["own"].values())
    print(f"{args.case} {' '.join(settings)}, {args.threads} threads")
    print(f"empty cache: run {cold['wall']:.1f} s ({cold['process']:.1f} s with start-up), "
          f"compiling {total:.1f} s, {len(cold['own'])} functions")  # fmt: skip
    print(f"warm cache:  run {warm['wall']:.1f} s ({warm['process']:.1f} s with start-up), "
          f"{len(warm['own'])} functions compiled")  # fmt: skip
    for name, s in collections.Counter(cold["own"]).most_common(args.top):
        print(f"  {s:7.2f} s  {name}")
    print(f"compile_s={total:.1f}")


if __name__ == "__main__":
    main()
