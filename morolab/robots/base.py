"""What every morobot has in common: joints with limits, forward and inverse kinematics, a
zero and a home pose, a reach check, and the geometry to draw it.

Joint angles are the **servo angles** in degrees, exactly what a real morobot commands and reads
back (for the RRP SCARA's linear axis too: motor degrees, 16.25 per mm). That is what the planner
synchronises, so a plan here means the same as on the robot. Poses are in mm (and degrees for a
SCARA's tool rotation), in the morobot library's coordinate frames.

Every method takes one pose or joint vector, or an array of them (shape ``(..., 3)``), and works
on all of them at once.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .._checks import as_choice, as_float_array
from ..errors import InvalidInputError, UnreachableError

__all__ = ["Robot", "wrap180"]


def wrap180(angle_deg):
    """Angles folded into (-180, 180] degrees."""
    a = np.mod(np.asarray(angle_deg, dtype=float) + 180.0, 360.0) - 180.0
    return np.where(a == -180.0, 180.0, a)


def acos_or_nan(x):
    """arccos that gives NaN (no warning) outside [-1, 1], forgiving rounding at the ends: an
    out-of-reach pose is a NaN joint angle, which IK then reports."""
    with np.errstate(invalid="ignore"):
        return np.arccos(np.where(np.abs(x) <= 1 + 1e-12, np.clip(x, -1.0, 1.0), np.nan))


def _fmt(values) -> str:
    return "(" + ", ".join(f"{v:.6g}" for v in np.ravel(values)) + ")"


class Robot:
    """Base of the five morobots. Subclasses set the class attributes and implement
    :meth:`_fk`, :meth:`_ik`, :meth:`_reach_problem` and :meth:`links`."""

    #: The robot's name on the command line, e.g. ``"rrr-scara"``.
    name: str = ""
    #: A readable title.
    title: str = ""
    #: One name per joint (the servos, in bus order).
    joint_names: tuple[str, ...] = ()
    #: Joint limits in servo degrees, one (low, high) row per joint.
    limits: np.ndarray = np.zeros((0, 2))
    #: Names and units of the pose coordinates.
    pose_names: tuple[str, ...] = ("x", "y", "z")
    pose_units: tuple[str, ...] = ("mm", "mm", "mm")
    #: The IK branches, the library's first choice first.
    branches: tuple[str, ...] = ("library",)
    #: How the robot is drawn: "top" (x-y plane), "side" (x-z plane) or "3d"; a robot whose arm
    #: turns out of its side plane (the palletiser) overrides :meth:`project`.
    view: str = "top"
    #: Axis labels of the drawing plane, one per drawn coordinate (None: from ``view``).
    view_labels: tuple[str, ...] | None = None
    #: Which joints turn freely, so that q and q ± 360° are the same pose (None: all of them).
    wraps: tuple[bool, ...] | None = None

    # ---- shape ----------------------------------------------------------------------------
    @property
    def joints(self) -> int:
        """Number of joints (servos)."""
        return len(self.joint_names)

    @property
    def zero(self) -> np.ndarray:
        """The mechanical calibration pose's joint angles: all zero."""
        return np.zeros(self.joints)

    @property
    def home(self) -> np.ndarray:
        """Joint angles of the home pose (where ``moveHome`` sends the robot)."""
        return self.zero

    def __repr__(self) -> str:
        limits = ", ".join(f"{n} [{lo:g}, {hi:g}]°" for n, (lo, hi) in zip(self.joint_names, self.limits))
        pose = ", ".join(f"{n} [{u}]" for n, u in zip(self.pose_names, self.pose_units))
        return f"{type(self).__name__}('{self.name}': pose ({pose}); joints {limits})"

    # ---- input ----------------------------------------------------------------------------
    def as_poses(self, pose, name: str = "pose") -> np.ndarray:
        """``pose`` (one pose or an array of them, last axis the coordinates) as floats, or an
        error naming ``name`` and the coordinates this robot's poses have.

        >>> import morolab as ml
        >>> ml.robot("rrr-scara").as_poses([150, 0])
        Traceback (most recent call last):
          ...
        morolab.errors.InvalidInputError: a rrr-scara pose has 3 coordinates (x, y, rotZ), got 2 coordinates.
        """
        p = as_float_array(pose, name, unit="mm")
        n = len(self.pose_names)
        if p.ndim == 0 or p.shape[-1] != n:
            got = "a single number" if p.ndim == 0 else f"{p.shape[-1]} coordinates"
            raise InvalidInputError(
                f"a {self.name} {name} has {n} coordinates ({', '.join(self.pose_names)}), got {got}."
            )
        return p

    def as_joints(self, q, name: str = "q") -> np.ndarray:
        """``q`` (one joint vector or an array of them, last axis the joints) as floats, or an
        error naming ``name`` and the joints this robot has."""
        a = as_float_array(q, name, unit="°")
        if a.ndim == 0 or a.shape[-1] != self.joints:
            got = "a single number" if a.ndim == 0 else f"{a.shape[-1]} values"
            raise InvalidInputError(
                f"{name} for the {self.name} needs {self.joints} joint angles ({', '.join(self.joint_names)}), got {got}."
            )
        return a

    # ---- limits ---------------------------------------------------------------------------
    def _extra_ok(self, q: np.ndarray) -> np.ndarray:
        """Robot-specific joint rules beyond the limits (True where they hold)."""
        return np.ones(q.shape[:-1], dtype=bool)

    def _extra_problem(self, q: np.ndarray) -> str:  # pragma: no cover - robots with rules override
        return ""

    def within_limits(self, q) -> np.ndarray:
        """True where every joint is inside its limits (and any extra rule of the robot holds)."""
        q = self.as_joints(q)
        tol = 1e-9
        inside = ((q >= self.limits[:, 0] - tol) & (q <= self.limits[:, 1] + tol)).all(axis=-1)
        return inside & self._extra_ok(q)

    def limit_problem(self, q) -> str:
        """Why a joint vector breaks the limits (empty text when it does not)."""
        q = self.as_joints(q).reshape(self.joints)
        for name, value, (lo, hi) in zip(self.joint_names, q, self.limits):
            if not lo - 1e-9 <= value <= hi + 1e-9:
                return f"{name} would be {value:.4g}°, outside its limits [{lo:g}, {hi:g}]°"
        if not self._extra_ok(q):
            return self._extra_problem(q)
        return ""

    def check_joints(self, q, name: str = "q") -> np.ndarray:
        """The joint angles, or an :class:`~morolab.errors.UnreachableError` naming the joint and
        limit broken (for arrays: the first offending row)."""
        q = self.as_joints(q, name)
        ok = self.within_limits(q)
        if not ok.all():
            flat = q.reshape(-1, self.joints)
            i = int(np.argmin(ok.reshape(-1)))
            where = f" (row {i})" if flat.shape[0] > 1 else ""
            raise UnreachableError(f"{name}{where} {_fmt(flat[i])}° is not allowed on the {self.name}: {self.limit_problem(flat[i])}.")
        return q

    # ---- kinematics -----------------------------------------------------------------------
    def fk(self, q, *, check: bool = True) -> np.ndarray:
        """The pose (mm, and ° for a SCARA's rotation) of joint angles ``q`` (servo degrees).

        Joints outside their limits are still computed (a drawing may want them); use
        :meth:`check_joints` to refuse them. A parallel robot's joints that do not assemble raise
        an error, or with ``check=False`` give NaN poses (for recordings of a real shaft).
        """
        q = self.as_joints(q)
        if not check:
            with np.errstate(invalid="ignore"):
                return self._fk(q)
        pose = self._fk(q)
        bad = ~np.isfinite(pose).all(axis=-1)
        if bad.any():
            flat = q.reshape(-1, self.joints)
            i = int(np.argmax(bad.reshape(-1)))
            raise UnreachableError(
                f"joint angles {_fmt(flat[i])}° do not assemble on the {self.name}: {self._fk_problem(flat[i])}."
            )
        return pose

    def _fk_problem(self, q: np.ndarray) -> str:  # pragma: no cover - serial robots always assemble
        return "the links cannot meet"

    def ik(self, pose, *, branch: str | None = None, near=None) -> np.ndarray:
        """Joint angles (servo degrees) that put the TCP at ``pose``.

        ``branch`` None tries the morobot library's choice first and the other branch where the
        first one breaks a limit; a name from :attr:`branches` asks for that branch only.
        ``near`` (joint angles) picks, among equal solutions 360° apart, the one closest to it.
        An unreachable pose raises :class:`~morolab.errors.UnreachableError` saying which reach or
        limit is broken, with the numbers.
        """
        p = self.as_poses(pose)
        if branch is not None:
            as_choice(branch, "branch", self.branches)
        tried = self.branches if branch is None else (branch,)
        shape = p.shape[:-1]
        flat = p.reshape(-1, p.shape[-1])
        result = np.full((flat.shape[0], self.joints), np.nan)
        open_ = np.ones(flat.shape[0], dtype=bool)
        near_arr = None if near is None else np.broadcast_to(self.as_joints(near, "near"), (*shape, self.joints)).reshape(-1, self.joints)
        for b in tried:
            q = self._ik(flat[open_], b)
            if near_arr is not None:
                q = self._nearest(q, near_arr[open_])
            else:
                q = self._nearest(q, None)
            ok = np.isfinite(q).all(axis=-1) & self.within_limits(np.nan_to_num(q))
            idx = np.flatnonzero(open_)
            result[idx[ok]] = q[ok]
            open_[idx[ok]] = False
            if not open_.any():
                break
        if open_.any():
            i = int(np.argmax(open_))
            where = f" (pose {i} of {flat.shape[0]})" if flat.shape[0] > 1 else ""
            raise UnreachableError(
                f"the {self.name} cannot reach {self._pose_text(flat[i])}{where}: {self._explain(flat[i], tried)}."
            )
        return result.reshape(*shape, self.joints)

    def _pose_text(self, p: np.ndarray) -> str:
        parts = [f"{n} = {v:.6g}" for n, v in zip(self.pose_names, p)]
        return "(" + ", ".join(parts) + ")"

    def _explain(self, p: np.ndarray, tried: Sequence[str]) -> str:
        reach = self._reach_problem(p)
        if reach:
            return reach
        reasons = []
        for b in tried:
            q = self._nearest(self._ik(p[None, :], b), None)[0]
            problem = self.limit_problem(q) if np.isfinite(q).all() else "no solution"
            reasons.append((b, problem))
        if len({problem for _, problem in reasons}) == 1:
            return reasons[0][1]
        return "; ".join(f"{b} branch: {problem}" for b, problem in reasons)

    def reachable(self, pose, *, branch: str | None = None) -> np.ndarray:
        """True where :meth:`ik` would find joint angles within the limits."""
        p = self.as_poses(pose)
        tried = self.branches if branch is None else (as_choice(branch, "branch", self.branches),)
        flat = p.reshape(-1, p.shape[-1])
        ok = np.zeros(flat.shape[0], dtype=bool)
        for b in tried:
            q = self._nearest(self._ik(flat, b), None)
            ok |= np.isfinite(q).all(axis=-1) & self.within_limits(np.nan_to_num(q))
        return ok.reshape(p.shape[:-1])

    def branch_of(self, q) -> np.ndarray:
        """Which IK branch joint angles ``q`` belong to (an array of branch names)."""
        q = self.as_joints(q)
        return np.full(q.shape[:-1], self.branches[0], dtype=object)

    def _nearest(self, q: np.ndarray, near: np.ndarray | None) -> np.ndarray:
        """Among q ± 360° k inside the limits (turning joints only), the one closest to ``near``
        (or, without ``near``, q itself when it is inside the limits)."""
        target = q if near is None else near
        wraps = np.ones(self.joints, dtype=bool) if self.wraps is None else np.array(self.wraps)
        best = q.copy()
        best_cost = np.where(self._inside_each(q), np.abs(q - target), np.inf)
        for k in (-2, -1, 1, 2):
            cand = q + 360.0 * k * wraps
            cost = np.where(self._inside_each(cand) & wraps, np.abs(cand - target), np.inf)
            better = cost < best_cost
            best = np.where(better, cand, best)
            best_cost = np.where(better, cost, best_cost)
        return best

    def _inside_each(self, q: np.ndarray) -> np.ndarray:
        tol = 1e-9
        return (q >= self.limits[:, 0] - tol) & (q <= self.limits[:, 1] + tol)

    # ---- paths ----------------------------------------------------------------------------
    def ik_path(self, poses, *, branch: str | None = None, start=None) -> np.ndarray:
        """IK for a sequence of poses, shape (points, coordinates) -> (points, joints), keeping one
        branch for the whole path and each joint within 180° of its value at the previous point
        (so no joint ever jumps by 360° between neighbours). ``start`` seeds the first point.

        With ``branch`` None, the library's branch is tried for the whole path, then the other.
        """
        p = self.as_poses(poses, "poses")
        if p.ndim != 2:
            raise InvalidInputError(f"poses must have shape (points, {len(self.pose_names)}), got {p.shape}.")
        tried = self.branches if branch is None else (as_choice(branch, "branch", self.branches),)
        first_error = None
        for b in tried:
            try:
                return self._ik_path_branch(p, b, start)
            except UnreachableError as err:
                first_error = first_error or err
        raise first_error

    def _ik_path_branch(self, p: np.ndarray, branch: str, start) -> np.ndarray:
        raw = self._ik(p, branch)  # every point at once; the turns are then chosen point by point
        out = np.empty((p.shape[0], self.joints))
        prev = None if start is None else self.as_joints(start, "start").reshape(self.joints)
        for i in range(p.shape[0]):
            q = self._nearest(raw[i : i + 1], None if prev is None else prev[None, :])[0]
            if not (np.isfinite(q).all() and self.within_limits(q)):
                try:  # the single pose's own words for why it is out
                    self.ik(p[i], branch=branch, near=prev)
                except UnreachableError as err:
                    raise UnreachableError(f"path point {i} of {p.shape[0] - 1} (0 = the start) is out: {err}") from None
            if prev is not None:
                jump = np.abs(q - prev)
                if (jump > 180).any():
                    j = int(np.argmax(jump))
                    raise UnreachableError(
                        f"the {self.name} would turn {self.joint_names[j]} by {jump[j]:.1f}° between path points "
                        f"{i - 1} and {i} ({prev[j]:.4g}° -> {q[j]:.4g}°), the long way round its limits "
                        f"[{self.limits[j, 0]:g}, {self.limits[j, 1]:g}]°: split the path or change its end."
                    )
            out[i] = q
            prev = q
        return out

    # ---- random configurations ------------------------------------------------------------
    def sample_joints(self, n: int, *, seed: int | None = 0) -> np.ndarray:
        """``n`` random joint vectors inside the limits that assemble (for tests and demos)."""
        rng = np.random.default_rng(seed)
        out = np.empty((0, self.joints))
        while out.shape[0] < n:
            q = rng.uniform(self.limits[:, 0], self.limits[:, 1], (max(2 * n, 16), self.joints))
            q = q[self.within_limits(q)]
            with np.errstate(invalid="ignore"):
                pose = self._fk(q)
            q = q[np.isfinite(pose).all(axis=-1)]
            out = np.vstack([out, q])
        return out[:n]

    # ---- drawing --------------------------------------------------------------------------
    def links(self, q) -> list[np.ndarray]:
        """Polylines (each an array of 3-D points, mm) that draw the robot at joint angles ``q``."""
        raise NotImplementedError  # pragma: no cover - every robot implements it

    def axis_labels(self) -> tuple[str, ...]:
        """Axis labels of the drawing plane (or the three axes for a 3-D view)."""
        if self.view_labels is not None:
            return self.view_labels
        return {"top": ("x [mm]", "y [mm]"), "side": ("x [mm]", "z [mm]")}.get(self.view, ("x [mm]", "y [mm]", "z [mm]"))

    def project(self, points, q=None) -> tuple[np.ndarray, ...]:
        """Coordinates of 3-D ``points`` (mm, shape (n, 3)) in the robot's drawing plane: x and y
        from above, x and z from the side, all three in 3-D. ``q``, the joint angles the points
        belong to, lets a robot whose drawing plane turns with it (the palletiser) project exactly.
        """
        pts = np.asarray(points, dtype=float)
        if self.view == "top":
            return pts[:, 0], pts[:, 1]
        if self.view == "side":
            return pts[:, 0], pts[:, 2]
        return pts[:, 0], pts[:, 1], pts[:, 2]

    def draw(self, q=None, ax=None):
        """Draw the robot at ``q`` (default: home) in its natural view; returns a :class:`~morolab.viz.Plot`."""
        from ..viz import plot_robot

        return plot_robot(self, self.home if q is None else q, ax=ax)

    # ---- subclass hooks -------------------------------------------------------------------
    def _fk(self, q: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _ik(self, p: np.ndarray, branch: str) -> np.ndarray:  # pragma: no cover - abstract
        """Joint angles for poses ``p`` (N, coords) on ``branch``; NaN rows where unreachable."""
        raise NotImplementedError

    def _reach_problem(self, p: np.ndarray) -> str:  # pragma: no cover - abstract
        """Why one pose is out of reach whatever the limits (empty text if it is in reach)."""
        raise NotImplementedError
