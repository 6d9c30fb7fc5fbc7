"""Rigid tank walls by mirror (ghost) particles (docs/method.md section 2).

Every fluid particle within `reach` (= 2h) of a wall is reflected across it,
with the velocity component normal to the wall reversed: a free-slip wall.
A particle near a corner is reflected across both walls and also through the
corner ("corners reflect twice"). Ghosts carry the density, pressure and mass
of their source particle. The tank is [0, L] x [0, H] in its own frame; the
lid (y = H) is a wall only when the tank is closed.
"""

import numpy as np
from numba import njit

# Bit flags for the walls a ghost was reflected across.
LEFT, RIGHT, BOTTOM, TOP = 1, 2, 4, 8


@njit(cache=True, inline="always")
def ghost_pressure(p_s, rho_s, gx, gy, sx, sy, bx, by):
    """A ghost's pressure at (gx, gy): its source's (at (sx, sy)) continued with the
    hydrostatic gradient grad P = rho b across the wall, P_s + rho_s b.(r_g - r_s), the
    free-slip wall's dynamic condition dP/dn = rho b.n."""
    return p_s + rho_s * (bx * (gx - sx) + by * (gy - sy))


@njit(cache=True, inline="always")
def _mirror_axes(x, y, length, height, lid, reach):
    """Which reflections a particle at (x, y) needs: (mx, my) in {0: none, 1: low, 2: high}."""
    mx = 0
    if x < reach:
        mx = 1
    elif x > length - reach:
        mx = 2
    my = 0
    if y < reach:
        my = 1
    elif lid and y > height - reach:
        my = 2
    return mx, my


@njit(cache=True, inline="always")
def mirrored_velocity(u, w, flags):
    """A ghost's velocity from its source's (u, w): the part normal to each wall it
    mirrors (flags: LEFT ... TOP) reversed, the free-slip wall."""
    return (-u if flags & (LEFT | RIGHT) else u), (-w if flags & (BOTTOM | TOP) else w)


@njit(cache=True)
def mirror_ghosts(pos, length, height, lid, reach):
    """Ghost particles of the walls.

    Returns (gpos, source, flags): source[k] is the fluid particle ghost k
    mirrors, flags[k] the walls it was reflected across (LEFT|BOTTOM for a corner
    ghost); its velocity is `mirrored_velocity` of its source's.
    """
    n = pos.shape[0]
    count = 0
    for i in range(n):
        mx, my = _mirror_axes(pos[i, 0], pos[i, 1], length, height, lid, reach)
        count += (mx > 0) + (my > 0) + (mx > 0 and my > 0)
    gpos = np.empty((count, 2))
    source = np.empty(count, dtype=np.int64)
    flags = np.empty(count, dtype=np.int64)
    k = 0
    for i in range(n):
        x, y = pos[i, 0], pos[i, 1]
        mx, my = _mirror_axes(x, y, length, height, lid, reach)
        if mx == 0 and my == 0:
            continue
        xr = -x if mx == 1 else 2.0 * length - x
        yr = -y if my == 1 else 2.0 * height - y
        fx = LEFT if mx == 1 else RIGHT
        fy = BOTTOM if my == 1 else TOP
        if mx > 0:
            gpos[k, 0] = xr
            gpos[k, 1] = y
            source[k] = i
            flags[k] = fx
            k += 1
        if my > 0:
            gpos[k, 0] = x
            gpos[k, 1] = yr
            source[k] = i
            flags[k] = fy
            k += 1
        if mx > 0 and my > 0:
            gpos[k, 0] = xr
            gpos[k, 1] = yr
            source[k] = i
            flags[k] = fx | fy
            k += 1
    return gpos, source, flags


@njit(cache=True)
def reflect_into_tank(pos, vel, length, height, lid, max_depth):
    """Bounce particles that crossed a wall back in (specular: position mirrored,
    normal velocity reversed), in place: the kinematic side of a free-slip wall.

    Mirror ghosts repel a particle only while it has pressure; a particle of
    near-zero pressure (a thin surge front) can sink through the wall plane.
    A stable step moves a particle by a small part of h, so a crossing deeper
    than `max_depth` is not reflected: `first_outside` reports it.
    Returns the number of reflections.
    """
    count = 0
    for i in range(pos.shape[0]):
        x, y = pos[i, 0], pos[i, 1]
        if -max_depth < x < 0.0:
            pos[i, 0] = -x
            vel[i, 0] = -vel[i, 0]
            count += 1
        elif length < x < length + max_depth:
            pos[i, 0] = 2.0 * length - x
            vel[i, 0] = -vel[i, 0]
            count += 1
        if -max_depth < y < 0.0:
            pos[i, 1] = -y
            vel[i, 1] = -vel[i, 1]
            count += 1
        elif lid and height < y < height + max_depth:
            pos[i, 1] = 2.0 * height - y
            vel[i, 1] = -vel[i, 1]
            count += 1
    return count


@njit(cache=True)
def first_outside(pos, vel, rho, length, height):
    """Index of the first particle that is NaN or outside the tank, else -1.

    With an open lid the top is still the end of the tank: water above it
    has spilled.
    """
    n = pos.shape[0]
    for i in range(n):
        x, y = pos[i, 0], pos[i, 1]
        if not (
            np.isfinite(x)
            and np.isfinite(y)
            and np.isfinite(vel[i, 0])
            and np.isfinite(vel[i, 1])
            and np.isfinite(rho[i])
        ):
            return i
        if x < 0.0 or x > length or y < 0.0 or y > height:
            return i
    return -1
