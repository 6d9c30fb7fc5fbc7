"""What the compiled loops share: Numba's fast-math flags.

With fastmath=True, LLVM may reassociate sums, and a loop's last bits then depend on how
it was compiled: the pair loop loaded from Numba's cache gave other values than the same
loop compiled afresh in a new process (180 of 6,960 rates of a disordered field, by up to
5e-16 of their size), so that a run's results depended on the cache's state, and a
near-resonant flow grows such a bit into percents. Without reassociation the two agree
bit for bit (tests/test_compiled_cache.py); the flags kept are those that gave the same
bits both ways: no NaN or infinity, no signed zero, reciprocals, approximate functions and
fused multiply-add.
"""

FASTMATH = {"nnan", "ninf", "nsz", "arcp", "afn", "contract"}
