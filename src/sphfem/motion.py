"""Rigid tank motion and the body forces it causes in the tank's frame.

The tank frame is attached to the tank: a point r of the tank (tank-frame
coordinates) sits in the inertial frame at

    X(t) = p + d(t) + R(theta(t)) (r - p),

with p the roll pivot, d = (x_g, y_g) the translation and theta the roll
angle (counter-clockwise). Newton's law X'' = f/m + g seen in the tank frame
gives (J rotates by +90 degrees)

    r'' = f/m + R^T (g - d'') - 2 omega J r' - omega' J (r - p) + omega^2 (r - p)

i.e. gravity, the translational frame force, Coriolis, Euler and centrifugal
terms. docs/method.md section 2 ("the ground motion enters as a body force -a_g").
"""

from dataclasses import dataclass

import numpy as np
from numba import njit, prange
from scipy.interpolate import make_interp_spline


class Signal:
    """A scalar motion history: value, rate and second rate at time t."""

    def __call__(self, t: float) -> tuple[float, float, float]:
        raise NotImplementedError


class ZeroSignal(Signal):
    def __call__(self, t):
        return 0.0, 0.0, 0.0


@dataclass(frozen=True)
class HarmonicSignal(Signal):
    """s(t) = r(t) A sin(2 pi f t + phase), with an optional smooth ramp r(t).

    The ramp r = 10 tau^3 - 15 tau^4 + 6 tau^5 (tau = t / T_ramp) for t < T_ramp,
    then 1, has r' = r'' = 0 at both ends: the motion starts from rest and
    without a jump in acceleration.

    """

    amplitude: float
    frequency: float
    phase: float = 0.0
    ramp: float = 0.0

    def __call__(self, t):
        w = 2.0 * np.pi * self.frequency
        arg = w * t + self.phase
        s, ds, dds = (
            self.amplitude * np.sin(arg),
            self.amplitude * w * np.cos(arg),
            -self.amplitude * w * w * np.sin(arg),
        )
        if self.ramp > 0.0 and t < self.ramp:
            T, tau = self.ramp, t / self.ramp
            r = tau**3 * (10 - 15 * tau + 6 * tau**2)
            dr = 30 * tau**2 * (1 - tau) ** 2 / T
            ddr = 60 * tau * (1 - tau) * (1 - 2 * tau) / T**2
            return (float(r * s), float(dr * s + r * ds), float(ddr * s + 2 * dr * ds + r * dds))

        return float(s), float(ds), float(dds)


class RecordSignal(Signal):
    """A motion given by samples (t_k, value_k) read from a file.

    A displacement record is interpolated by a cubic spline and differentiated;
    an acceleration record is interpolated linearly and integrated exactly
    (zero initial velocity and displacement). Before the first sample the
    motion rests at its first state.
    """

    def __init__(self, times, values, quantity: str):
        times = np.asarray(times, dtype=float)
        values = np.asarray(values, dtype=float)
        self.t0, self.t1 = float(times[0]), float(times[-1])
        if quantity == "displacement":
            spline = make_interp_spline(times, values, k=3)
            self._d, self._v, self._a = spline, spline.derivative(1), spline.derivative(2)
        elif quantity == "acceleration":
            spline = make_interp_spline(times, values, k=1)
            self._a = spline
            self._v = spline.antiderivative(1)
            self._d = spline.antiderivative(2)
        else:
            raise ValueError(f"quantity must be 'displacement' or 'acceleration', not {quantity!r}")
        self.quantity = quantity

    def __call__(self, t):
        if t < self.t0:
            if self.quantity == "displacement":
                return float(self._d(self.t0)), 0.0, 0.0
            return 0.0, 0.0, 0.0
        t = min(t, self.t1)
        return float(self._d(t)), float(self._v(t)), float(self._a(t))


def read_record(path, time_column=0, value_column=1):
    """Two columns of a text record (whitespace or comma separated, '#' comments)."""
    rows = []
    with open(path, encoding="utf-8") as fh:
        for line in fh:
            line = line.split("#", 1)[0].replace(",", " ").split()
            if line:
                rows.append([float(v) for v in line])
    data = np.array(rows, dtype=float)
    if data.ndim != 2 or data.shape[0] < 4:
        raise ValueError(f"{path}: needs at least 4 rows of numbers")
    t, v = data[:, time_column], data[:, value_column]
    if np.any(np.diff(t) <= 0):
        raise ValueError(f"{path}: times must increase strictly")
    return t, v


@dataclass(frozen=True)
class Kinematics:
    """Tank motion at one instant (inertial frame; angles in radians)."""

    t: float
    x: float
    y: float
    vx: float
    vy: float
    ax: float
    ay: float
    theta: float
    omega: float
    alpha: float


@dataclass(frozen=True)
class TankMotion:
    """Translation (x, y) of the tank and roll theta about a pivot (tank-frame point)."""

    x: Signal
    y: Signal
    roll: Signal
    pivot: tuple[float, float] = (0.0, 0.0)

    @classmethod
    def at_rest(cls):
        return cls(ZeroSignal(), ZeroSignal(), ZeroSignal())

    def kinematics(self, t: float) -> Kinematics:
        x, vx, ax = self.x(t)
        y, vy, ay = self.y(t)
        th, om, al = self.roll(t)
        return Kinematics(t, x, y, vx, vy, ax, ay, th, om, al)

    def uniform_body_force(self, k: Kinematics, gravity: float):
        """R^T (g - d''): gravity and the translational frame force, in the tank frame."""
        c, s = np.cos(k.theta), np.sin(k.theta)
        fx, fy = -k.ax, -gravity - k.ay
        return c * fx + s * fy, -s * fx + c * fy

    def gravity_in_frame(self, k: Kinematics, gravity: float):
        """R^T g and its time derivative."""
        c, s = np.cos(k.theta), np.sin(k.theta)
        g = (-gravity * s, -gravity * c)
        dg = (-gravity * c * k.omega, gravity * s * k.omega)
        return g, dg


def _add_body_forces(acc, pos, vel, bx, by, omega, alpha, px, py):
    """acc += uniform (bx, by) + Euler + centrifugal + Coriolis terms."""
    w2 = omega * omega
    for i in prange(pos.shape[0]):
        rx = pos[i, 0] - px
        ry = pos[i, 1] - py
        acc[i, 0] += bx + alpha * ry + w2 * rx + 2.0 * omega * vel[i, 1]
        acc[i, 1] += by - alpha * rx + w2 * ry - 2.0 * omega * vel[i, 0]


# the fluid's many particles in parallel; a solid's few nodes serially (a parallel
# launch costs more than the loop)
add_body_forces = njit(cache=True, parallel=True)(_add_body_forces)
add_body_forces_serial = njit(cache=True)(_add_body_forces)


@njit(cache=True)
def frame_power(pos, vel, mass, fx, fy, omega, alpha, px, py, dgx, dgy):
    """Power fed in by the moving frame: sum m (a_frame . v) - sum m (dg/dt . r).

    a_frame is the translational term (fx, fy) = -R^T d'' plus Euler and
    centrifugal terms (Coriolis does no work); the second sum is the change of
    the potential energy -m g_f . r because g_f rotates in the tank frame.
    Serial sum: the same for any thread count.
    """
    w2 = omega * omega
    p = 0.0
    for i in range(pos.shape[0]):
        rx = pos[i, 0] - px
        ry = pos[i, 1] - py
        ax = fx + alpha * ry + w2 * rx
        ay = fy - alpha * rx + w2 * ry
        p += mass[i] * (ax * vel[i, 0] + ay * vel[i, 1] - dgx * pos[i, 0] - dgy * pos[i, 1])
    return p
