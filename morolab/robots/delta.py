"""The parallel robots: the 2D delta (a five-bar in the x-z plane) and the 3D delta."""

from __future__ import annotations

import numpy as np

from .base import Robot, acos_or_nan

__all__ = ["Delta2D", "Delta3D"]

SQRT3 = np.sqrt(3.0)


_acos = acos_or_nan


class Delta2D(Robot):
    """The 2D delta robot (library class ``morobot_2d``): a five-bar linkage in the x-z plane.

    Two servos ``L4`` = 78.08 mm apart drive upper links ``L1`` = 100 mm; lower links ``L2`` =
    180 mm meet at the TCP. Pose ``(x, y, z)`` in mm with y fixed at 74.24 mm (the robot cannot
    move in y). Servo angles map to link angles measured from the z axis as
    φ1 = 90° - m1 and φ2 = m2 + 90°; all servos at 0 put both upper links level, pointing apart.

    IK is the library's only solution, both elbows pointing outward (branch ``'outward'``).

    >>> robot = Delta2D()
    >>> robot.fk([0, 0]).round(2)
    array([ 80.  ,  74.24, 153.21])
    >>> robot.ik([80, 74.24, 200]).round(2)
    array([ 22.43, -22.43])
    """

    name = "delta-2d"
    title = "2D delta (five-bar)"
    L1 = 100.0
    L2 = 180.0
    L4 = 78.08
    x_offset = 40.96
    y_plane = 74.24
    z_offset = 22.0 + 16.9
    joint_names = ("joint 1", "joint 2")
    limits = np.array([[-110.0, 135.0], [-72.0, 24.0]])
    branches = ("outward",)
    view = "side"

    def _elbows(self, q):
        phi1, phi2 = np.radians(90.0 - q[..., 0]), np.radians(q[..., 1] + 90.0)
        a = np.stack([-self.L1 * np.sin(phi1), self.L1 * np.cos(phi1)], axis=-1)
        b = np.stack([self.L4 + self.L1 * np.sin(phi2), self.L1 * np.cos(phi2)], axis=-1)
        return a, b

    def _fk(self, q):
        a, b = self._elbows(q)
        d = b - a
        dist = np.hypot(d[..., 0], d[..., 1])
        g = np.arctan2(d[..., 1], d[..., 0]) + _acos(dist / (2 * self.L2))
        x = a[..., 0] + self.L2 * np.cos(g) + self.x_offset
        z = a[..., 1] + self.L2 * np.sin(g) + self.z_offset
        return np.stack([x, np.full_like(x, self.y_plane), z], axis=-1)

    def _fk_problem(self, q):
        a, b = self._elbows(q)
        return (
            f"the elbows are {np.hypot(*(b - a)):.2f} mm apart, more than the two lower links "
            f"can span (2 L2 = {2 * self.L2:g} mm)"
        )

    def _arms(self, p):
        x, z = p[..., 0] - self.x_offset, p[..., 2] - self.z_offset
        r1 = np.hypot(x, z)
        r2 = np.hypot(self.L4 - x, z)
        return x, z, r1, r2

    def _ik(self, p, branch):
        x, z, r1, r2 = self._arms(p)
        with np.errstate(invalid="ignore", divide="ignore"):
            phi1 = _acos((r1**2 + self.L1**2 - self.L2**2) / (2 * r1 * self.L1)) - (np.pi / 2 - np.arctan2(z, x))
            phi2 = _acos((r2**2 + self.L1**2 - self.L2**2) / (2 * r2 * self.L1)) - (np.pi / 2 - np.arctan2(z, self.L4 - x))
        q = np.stack([90.0 - np.degrees(phi1), np.degrees(phi2) - 90.0], axis=-1)
        off_plane = np.abs(p[..., 1] - self.y_plane) > 1e-6
        # the linkage could also close with the TCP on the other side of the elbows' line; the
        # robot (and its FK) assembles one way only, so such solutions do not count
        with np.errstate(invalid="ignore"):
            other_mode = np.abs(self._fk(np.nan_to_num(q)) - p).max(axis=-1) > 1e-6
        q[off_plane | other_mode] = np.nan
        return q

    def _reach_problem(self, p):
        if abs(p[1] - self.y_plane) > 1e-6:
            return f"it moves only in the x-z plane at y = {self.y_plane:g} mm, and y = {p[1]:.6g} mm was asked for"
        _, _, r1, r2 = self._arms(p[None, :])
        lo, hi = self.L2 - self.L1, self.L2 + self.L1
        for k, r in ((1, float(r1[0])), (2, float(r2[0]))):
            if not lo <= r <= hi:
                return f"the point is {r:.2f} mm from servo {k}, outside the arm's reach [{lo:g}, {hi:g}] mm"
        if not np.isfinite(self._ik(p[None, :], "outward")).all():
            return "the lower links would have to close below the elbows, which the linkage cannot do"
        return ""

    def branch_of(self, q):
        """``'outward'`` where both elbows point away from the TCP's side, else ``'inward'``."""
        q = self.as_joints(q)
        a, b = self._elbows(q)
        p = self._fk(q)
        tx, tz = p[..., 0] - self.x_offset, p[..., 2] - self.z_offset
        left = tx * a[..., 1] - tz * a[..., 0] > 0
        right = (tx - self.L4) * b[..., 1] - tz * (b[..., 0] - self.L4) < 0
        return np.where(left & right, "outward", "inward").astype(object)

    def links(self, q):
        q = self.as_joints(q).reshape(2)
        a, b = self._elbows(q)
        tcp = self._fk(q)
        off = np.array([self.x_offset, self.z_offset])
        m1, m2 = off, off + np.array([self.L4, 0.0])
        chain = np.array([m1, a + off, tcp[[0, 2]], b + off, m2])
        base = np.array([m1, m2])
        to3d = lambda pts: np.column_stack([pts[:, 0], np.full(len(pts), self.y_plane), pts[:, 1]])  # noqa: E731
        return [to3d(chain), to3d(base)]


class Delta3D(Robot):
    """The 3D delta robot (library class ``morobot_3d``).

    Base triangle side ``f`` = 178.78 mm, effector triangle ``e`` = 69.28 mm, upper arms ``rf`` =
    96 mm, parallelogram links ``re`` = 149.95 mm; servo angles are the upper arms' angles below
    the horizontal (0 = level). The library's frame is the classic delta frame turned over:
    x = x', y = -y', z = 34 mm - z' (z grows downward from the top), so poses match a real morobot.

    IK takes each arm's outer knee (branch ``'outer-knee'``), the library's only solution.

    >>> robot = Delta3D()
    >>> robot.fk([0, 0, 0]).round(2)
    array([  0.  ,   0.  , 112.74])
    >>> robot.ik([0, 0, 180]).round(2)
    array([30.6, 30.6, 30.6])
    """

    name = "delta-3d"
    title = "3D delta"
    e = 69.28
    f = 178.78
    re = 149.95
    rf = 96.0
    z_offset = 24.0 + 10.0
    joint_names = ("joint 1", "joint 2", "joint 3")
    limits = np.array([[0.0, 85.0], [0.0, 85.0], [0.0, 85.0]])
    branches = ("outer-knee",)
    view = "3d"
    _arm_angles = np.radians([-90.0, 30.0, 150.0])  # direction of each arm seen from above

    # classic frame <-> library frame
    def _to_classic(self, p):
        return p[..., 0], -p[..., 1], -(p[..., 2] - self.z_offset)

    def _from_classic(self, x, y, z):
        return np.stack([x + 0.0, 0.0 - y, self.z_offset - z], axis=-1)

    def _elbow_points(self, q):
        """The knees J_i in the classic frame: shape (..., 3 arms, 3)."""
        t = (self.f - self.e) / (2 * SQRT3)
        th = np.radians(q)
        reach = t + self.rf * np.cos(th)
        ang = self._arm_angles
        return np.stack([reach * np.cos(ang), reach * np.sin(ang), -self.rf * np.sin(th)], axis=-1)

    def _fk(self, q):
        j = self._elbow_points(q)
        x1, y1, z1 = j[..., 0, 0], j[..., 0, 1], j[..., 0, 2]
        x2, y2, z2 = j[..., 1, 0], j[..., 1, 1], j[..., 1, 2]
        x3, y3, z3 = j[..., 2, 0], j[..., 2, 1], j[..., 2, 2]
        del x1  # arm 1 lies in the y-z plane
        dnm = (y2 - y1) * x3 - (y3 - y1) * x2
        w1 = y1**2 + z1**2
        w2 = x2**2 + y2**2 + z2**2
        w3 = x3**2 + y3**2 + z3**2
        a1 = (z2 - z1) * (y3 - y1) - (z3 - z1) * (y2 - y1)
        b1 = -((w2 - w1) * (y3 - y1) - (w3 - w1) * (y2 - y1)) / 2
        a2 = -(z2 - z1) * x3 + (z3 - z1) * x2
        b2 = ((w2 - w1) * x3 - (w3 - w1) * x2) / 2
        a = a1**2 + a2**2 + dnm**2
        b = 2 * (a1 * b1 + a2 * (b2 - y1 * dnm) - z1 * dnm**2)
        c = (b2 - y1 * dnm) ** 2 + b1**2 + dnm**2 * (z1**2 - self.re**2)
        disc = b**2 - 4 * a * c
        with np.errstate(invalid="ignore"):
            z0 = -0.5 * (b + np.sqrt(np.where(disc >= 0, disc, np.nan))) / a
        x0 = (a1 * z0 + b1) / dnm
        y0 = (a2 * z0 + b2) / dnm
        return self._from_classic(x0, y0, z0)

    def _fk_problem(self, q):
        return "the three parallelogram links cannot meet at one effector position"

    def _arm(self, x, y, z):
        """Upper-arm angle (degrees) reaching the classic-frame point for the arm in the y-z plane."""
        y1 = -self.f / (2 * SQRT3)
        y = y - self.e / (2 * SQRT3)
        with np.errstate(invalid="ignore", divide="ignore"):
            a = (x**2 + y**2 + z**2 + self.rf**2 - self.re**2 - y1**2) / (2 * z)
            b = (y1 - y) / z
            disc = -((a + b * y1) ** 2) + self.rf**2 * (b**2 + 1)
            yj = (y1 - a * b - np.sqrt(np.where(disc >= 0, disc, np.nan))) / (b**2 + 1)
        zj = a + b * yj
        return np.degrees(np.arctan2(-zj, y1 - yj))

    def _ik(self, p, branch):
        x, y, z = self._to_classic(p)
        c, s = np.cos(np.radians(120.0)), np.sin(np.radians(120.0))
        th1 = self._arm(x, y, z)
        th2 = self._arm(x * c + y * s, y * c - x * s, z)
        th3 = self._arm(x * c - y * s, y * c + x * s, z)
        return np.stack([th1, th2, th3], axis=-1)

    def _reach_problem(self, p):
        q = self._ik(p[None, :], "outer-knee")[0]
        for k in range(3):
            if not np.isfinite(q[k]):
                return f"arm {k + 1} cannot reach the point: it is too far from that arm's base joint"
        return ""

    def branch_of(self, q):
        """``'outer-knee'`` where every knee is the outer one (the library's), else ``'inner-knee'``."""
        q = self.as_joints(q)
        back = self._ik(self._fk(q), "outer-knee")
        return np.where(np.isclose(back, q, atol=1e-6).all(axis=-1), "outer-knee", "inner-knee").astype(object)

    def links(self, q):
        q = self.as_joints(q).reshape(3)
        ang = self._arm_angles
        rb, re_ = self.f / (2 * SQRT3), self.e / (2 * SQRT3)
        base = np.stack([rb * np.cos(ang), rb * np.sin(ang), np.zeros(3)], axis=-1)
        th = np.radians(q)
        reach = rb + self.rf * np.cos(th)  # the real knees (the FK works with shifted ones)
        knees = np.stack([reach * np.cos(ang), reach * np.sin(ang), -self.rf * np.sin(th)], axis=-1)
        tcp_lib = self._fk(q)
        x, y, z = self._to_classic(tcp_lib)
        effector = np.stack([x + re_ * np.cos(ang), y + re_ * np.sin(ang), np.full(3, z)], axis=-1)
        to_lib = lambda pts: self._from_classic(pts[:, 0], pts[:, 1], pts[:, 2])  # noqa: E731
        lines = [to_lib(np.vstack([base, base[:1]])), to_lib(np.vstack([effector, effector[:1]]))]
        for k in range(3):
            lines.append(to_lib(np.array([base[k], knees[k], effector[k]])))
        return lines
