"""The two SCARAs: RRR (the paper's robot) and RRP (a linear z axis instead of the wrist).

Both are a planar two-link arm mounted ``a`` = 47 mm from the origin along +x, links ``b`` and
``c``; motor 1 turns the opposite way to the kinematic angle (θ1 = -m1), as on the real robot.
All servos at 0 stretch the arm straight along +x.
"""

from __future__ import annotations

import numpy as np

from .._checks import as_scalar
from ..errors import InvalidInputError
from .base import Robot, acos_or_nan, wrap180

__all__ = ["RRRScara", "RRPScara"]


def _two_link(xw, yw, b, c, elbow_sign):
    """Kinematic angles (θ1, θ2) in radians of a planar 2R arm reaching (xw, yw); NaN if out of
    reach. ``elbow_sign`` +1 bends the elbow counter-clockwise (θ2 >= 0), -1 clockwise."""
    r2 = xw**2 + yw**2
    r = np.sqrt(r2)
    cos2 = (r2 - b**2 - c**2) / (2 * b * c)
    cos_g = np.divide(r2 + b**2 - c**2, 2 * b * r, out=np.full_like(r, np.nan), where=r > 0)
    phi2 = acos_or_nan(cos2)
    gamma = acos_or_nan(cos_g)
    alpha = np.arctan2(yw, xw)
    theta1 = alpha - elbow_sign * gamma
    theta2 = elbow_sign * phi2
    return theta1, theta2


def _reach_text(r: float, b: float, c: float, what: str) -> str:
    if r > b + c:
        return f"{what} is {r:.2f} mm from axis 1, beyond the arm's reach b + c = {b + c:.2f} mm"
    if r < abs(b - c):
        return f"{what} is {r:.2f} mm from axis 1, closer than the arm can fold (|b - c| = {abs(b - c):.2f} mm)"
    return ""


class _Scara(Robot):
    a = 47.0
    b = 92.9
    c = 70.52
    view = "top"
    branches = ("positive", "negative")

    def branch_of(self, q):
        """``'positive'`` where the elbow servo (joint 2) is at 0° or more, else ``'negative'``."""
        q = self.as_joints(q)
        return np.where(q[..., 1] >= 0, "positive", "negative").astype(object)

    def _arm_points(self, q: np.ndarray):
        t1 = np.radians(-q[0])
        t12 = t1 + np.radians(q[1])
        axis1 = np.array([self.a, 0.0])
        elbow = axis1 + self.b * np.array([np.cos(t1), np.sin(t1)])
        return axis1, elbow, t12


class RRRScara(_Scara):
    """The RRR SCARA (library class ``morobot_s_rrr``), the robot of the paper.

    Pose ``(x, y, rotZ)``: x and y in mm, ``rotZ`` the tool's rotation about z in degrees (not a
    height). ``tool_mm`` is the tool offset ``d`` along the last link (0 by default).

    FK: with θ1 = -m1, θ2 = m2, θ3 = m3,
    x = a + b cos θ1 + c cos(θ1 + θ2) + d cos(θ1 + θ2 - θ3),
    y = b sin θ1 + c sin(θ1 + θ2) + d sin(θ1 + θ2 - θ3), rotZ = θ1 + θ2 - θ3.

    IK is the elbow solution; the library's choice is the ``'positive'`` branch (m2 >= 0), and
    the ``'negative'`` one is used when that breaks a limit.

    >>> robot = RRRScara()
    >>> robot.fk([0, 0, 0]).round(2)
    array([210.42,   0.  ,   0.  ])
    >>> robot.ik([161.37, -113.63, 0]).round(2)
    array([ 53.,  19., -34.])
    """

    name = "rrr-scara"
    title = "RRR SCARA"
    joint_names = ("joint 1", "joint 2", "joint 3")
    limits = np.array([[-100.0, 100.0], [-100.0, 100.0], [-180.0, 180.0]])
    pose_names = ("x", "y", "rotZ")
    pose_units = ("mm", "mm", "°")

    def __init__(self, tool_mm: float = 0.0):
        self.d = as_scalar(tool_mm, "tool_mm", unit="mm")
        if self.d < 0:
            raise InvalidInputError(f"tool_mm is a length along the last link and cannot be negative, got {self.d}.")

    def _fk(self, q):
        t1, t2, t3 = np.radians(-q[..., 0]), np.radians(q[..., 1]), np.radians(q[..., 2])
        rot = t1 + t2 - t3
        x = self.a + self.b * np.cos(t1) + self.c * np.cos(t1 + t2) + self.d * np.cos(rot)
        y = self.b * np.sin(t1) + self.c * np.sin(t1 + t2) + self.d * np.sin(rot)
        return np.stack([x, y, wrap180(np.degrees(rot))], axis=-1)

    def _wrist(self, p):
        rho = np.radians(p[..., 2])
        return p[..., 0] - self.a - self.d * np.cos(rho), p[..., 1] - self.d * np.sin(rho), rho

    def _ik(self, p, branch):
        xw, yw, rho = self._wrist(p)
        sign = 1.0 if branch == "positive" else -1.0
        t1, t2 = _two_link(xw, yw, self.b, self.c, sign)
        t3 = t1 + t2 - rho
        return np.stack([wrap180(-np.degrees(t1)), np.degrees(t2), wrap180(np.degrees(t3))], axis=-1)

    def _reach_problem(self, p):
        xw, yw, _ = self._wrist(p)
        what = "the wrist (axis 3)" if self.d else "the point"
        return _reach_text(float(np.hypot(xw, yw)), self.b, self.c, what)

    def links(self, q):
        q = self.as_joints(q).reshape(3)
        axis1, elbow, t12 = self._arm_points(q)
        axis3 = elbow + self.c * np.array([np.cos(t12), np.sin(t12)])
        rot = t12 - np.radians(q[2])
        tcp = axis3 + self.d * np.array([np.cos(rot), np.sin(rot)])
        pts = np.array([[0.0, 0.0], axis1, elbow, axis3, tcp])
        return [np.column_stack([pts, np.zeros(len(pts))])]

    def __repr__(self) -> str:
        base = super().__repr__()
        return base[:-1] + f"; tool {self.d:g} mm)" if self.d else base


class RRPScara(_Scara):
    """The RRP SCARA (library class ``morobot_s_rrp``): a planar 2R arm and a linear z axis.

    Pose ``(x, y, z)`` in mm. Joint 3 is the linear axis's servo in degrees: 16.25° per mm,
    m3 = -16.25 z, so its limits [0, 780]° are z from 0 down to -48 mm.

    The library's IK choice is the ``'negative'`` branch (m2 <= 0), then ``'positive'``.

    >>> robot = RRPScara()
    >>> robot.fk([0, 0, 162.5]).round(2)
    array([212.69,   0.  , -10.  ])
    """

    name = "rrp-scara"
    title = "RRP SCARA"
    c = 72.79
    gear = 16.25  # servo degrees per mm of the linear axis
    joint_names = ("joint 1", "joint 2", "joint 3 (linear axis)")
    limits = np.array([[-100.0, 100.0], [-100.0, 100.0], [0.0, 780.0]])
    wraps = (True, True, False)  # the linear axis has no 360° equivalent
    branches = ("negative", "positive")

    def _fk(self, q):
        t1, t2 = np.radians(-q[..., 0]), np.radians(q[..., 1])
        x = self.a + self.b * np.cos(t1) + self.c * np.cos(t1 + t2)
        y = self.b * np.sin(t1) + self.c * np.sin(t1 + t2)
        return np.stack([x, y, -q[..., 2] / self.gear + 0.0], axis=-1)

    def _ik(self, p, branch):
        sign = 1.0 if branch == "positive" else -1.0
        t1, t2 = _two_link(p[..., 0] - self.a, p[..., 1], self.b, self.c, sign)
        return np.stack([wrap180(-np.degrees(t1)), np.degrees(t2), -self.gear * p[..., 2]], axis=-1)

    def _reach_problem(self, p):
        return _reach_text(float(np.hypot(p[0] - self.a, p[1])), self.b, self.c, "the point")

    def limit_problem(self, q) -> str:
        q = self.as_joints(q).reshape(3)
        lo, hi = self.limits[2]
        if not lo - 1e-9 <= q[2] <= hi + 1e-9:
            return (
                f"z = {-q[2] / self.gear:.4g} mm is outside the linear axis's stroke "
                f"[{-hi / self.gear:g}, {-lo / self.gear + 0.0:g}] mm (joint 3 would be {q[2]:.4g}°, limits [{lo:g}, {hi:g}]°)"
            )
        return super().limit_problem(q)

    def links(self, q):
        q = self.as_joints(q).reshape(3)
        axis1, elbow, t12 = self._arm_points(q)
        flange = elbow + self.c * np.array([np.cos(t12), np.sin(t12)])
        z = -q[2] / self.gear
        arm = np.column_stack([np.array([[0.0, 0.0], axis1, elbow, flange]), np.zeros(4)])
        axis = np.array([[flange[0], flange[1], 0.0], [flange[0], flange[1], z]])
        return [arm, axis]
