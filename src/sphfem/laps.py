"""Where a run's wall time goes: the time loop's parts, timed at every step.

A lap is the wall time since the previous lap, added to the part named: the loop calls
`lap` at the end of each part, so the parts add up to the loop's time. Two reads of the
clock cost about 0.1 us, against the 3-7 ms of a step of the paper's tank (a profiler
costs far more and moves the shares: docs/performance.md).
"""

from time import perf_counter


class Laps:
    """Seconds spent in each named part of the loop since `start`."""

    def __init__(self):
        self.seconds: dict[str, float] = {}
        self.last = perf_counter()

    def start(self):
        self.last = perf_counter()

    def lap(self, part: str):
        now = perf_counter()
        self.seconds[part] = self.seconds.get(part, 0.0) + (now - self.last)
        self.last = now

    def fold(self, part: str):
        """All the seconds so far into one part of that name."""
        self.seconds = {part: sum(self.seconds.values())}

    def shares(self) -> dict[str, float]:
        """Each part's seconds, largest first."""
        return dict(sorted(self.seconds.items(), key=lambda kv: -kv[1]))
