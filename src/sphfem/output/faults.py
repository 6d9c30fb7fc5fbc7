"""Faults caused on purpose, for the tests that prove a run survives them.

The environment variable SPHFEM_FAULT names faults as ACTION@POINT:N, several separated
by commas: at the N-th time (counted from 1 in this process) the run reaches POINT, the
fault ACTION happens there.

POINT: "step" (the end of a step), "series" (half-way through writing a series row),
"snapshot" (between a snapshot's file and its index), "checkpoint" (half-way through
writing the checkpoint's temporary file).
ACTION: "kill" (SIGKILL: no cleanup, as a power cut, the out-of-memory killer or a
cluster's preemption), "enospc" (the write fails: no space left on the device),
"memory" (MemoryError).

Unset (every normal run), `hit` costs a dictionary lookup.
"""

import errno
import os
import signal

ENV = "SPHFEM_FAULT"
POINTS = ("step", "series", "snapshot", "checkpoint")
ACTIONS = ("kill", "enospc", "memory")

_plan: dict[str, tuple[str, int]] | None = None
_count: dict[str, int] = {}


def _parse(text: str) -> dict[str, tuple[str, int]]:
    plan = {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        action, _, rest = item.partition("@")
        point, _, n = rest.partition(":")
        if action not in ACTIONS or point not in POINTS or not n.isdigit() or int(n) < 1:
            raise ValueError(
                f"{ENV}={text!r}: each fault is ACTION@POINT:N with ACTION one of {ACTIONS}, "
                f"POINT one of {POINTS}, N >= 1; not {item!r}"
            )
        plan[point] = (action, int(n))
    return plan


def hit(point: str, path=None) -> None:
    """Cause the fault planned for the current arrival at `point` (writing `path`)."""
    global _plan
    if _plan is None:
        _plan = _parse(os.environ.get(ENV, ""))
    if point not in _plan:
        return
    _count[point] = _count.get(point, 0) + 1
    action, n = _plan[point]
    if _count[point] != n:
        return
    if action == "kill":
        os.kill(os.getpid(), signal.SIGKILL)
    if action == "memory":
        raise MemoryError(f"{ENV}: out of memory at {point} {n}")
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path) if path else None)


def reset() -> None:
    """Read SPHFEM_FAULT again and restart the counts (tests in one process)."""
    global _plan
    _plan = None
    _count.clear()
