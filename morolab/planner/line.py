"""Linear moves: points on a straight line (paper eq 20-22), their poses, and the move through
them (section 4.3.3 with the continuous PTP of 4.3.2, as in the paper's Fig. 10)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .._checks import as_count, as_positive, as_vector
from ..errors import InvalidInputError, NoMotionError
from ..robots import robot as get_robot
from ..trajectory import Trajectory
from .moves import plan_waypoints
from .options import PlanOptions, options_from
from .poses import as_pose

__all__ = ["LinePath", "line_points", "line_poses", "linear", "DEFAULT_RESOLUTION"]

#: The paper's point spacing for a linear move (mm).
DEFAULT_RESOLUTION = 5.0


@dataclass(frozen=True, repr=False)
class LinePath:
    """Points on a straight line from ``start`` to ``goal`` (mm), paper eq 20-22.

    ``points`` has ``n + 1`` rows: the start, then the n points at ``s_i = i / n`` (eq 21), the
    last of which is the goal. The paper counts those n as its "intermediate points".

    >>> import morolab as ml
    >>> path = ml.line_points([4, 5, 2], [10, 20, 5], n=8)
    >>> path
    LinePath(n = 8 points after the start, 16.43 mm long, 2.054 mm apart)
    >>> path.points[1]
    array([4.75 , 6.875, 2.375])
    """

    start: np.ndarray
    goal: np.ndarray
    points: np.ndarray
    n: int
    resolution: float | None

    @property
    def length(self) -> float:
        """Length of the line (mm)."""
        return float(np.linalg.norm(self.goal - self.start))

    @property
    def spacing(self) -> float:
        """Distance between neighbouring points (mm): length / n, at least the resolution."""
        return self.length / self.n

    @property
    def s(self) -> np.ndarray:
        """The line parameter of each point, 0 to 1 (eq 21)."""
        return np.arange(self.n + 1) / self.n

    def __repr__(self) -> str:
        return (
            f"LinePath(n = {self.n} point{'s' if self.n != 1 else ''} after the start, "
            f"{self.length:.4g} mm long, {self.spacing:.4g} mm apart)"
        )

    def plot(self, ax=None):
        """The line and its points in 3-D (paper Fig. 9); returns a :class:`~morolab.viz.Plot`."""
        from ..viz import plot_line

        return plot_line(self, ax=ax)


def _count(length: float, resolution, n) -> tuple[int, float | None]:
    if (resolution is None) == (n is None):
        raise InvalidInputError("give exactly one of resolution (mm between points) and n (number of points).")
    if n is not None:
        return as_count(n, "n"), None
    res = as_positive(resolution, "resolution", unit="mm", why="the distance between points must be above 0 mm.")
    if res > length * (1 + 1e-12):
        raise InvalidInputError(
            f"resolution = {res:g} mm is longer than the line itself ({length:.4g} mm): "
            f"choose a resolution of at most {length:.4g} mm."
        )
    return max(1, int(np.floor(length / res + 1e-9))), res


def line_points(start, goal, *, resolution: float | None = None, n: int | None = None) -> LinePath:
    """Points every ``resolution`` mm on the line from ``start`` to ``goal`` (or ``n`` of them).

    Give exactly one of ``resolution`` (mm) and ``n``. With a resolution,
    ``n = floor(length / resolution)`` (eq 22, rounded down so the points are at least
    ``resolution`` apart): the paper's Fig. 10 line of 123.76 mm at 5 mm gives 24 points,
    5.157 mm apart. ``start`` and ``goal`` are 2-D or 3-D positions (mm).

    >>> import morolab as ml
    >>> ml.line_points([0, 0, 0], [123.76, 0, 0], resolution=5).n
    24
    """
    a = as_vector(start, "start", unit="mm")
    b = as_vector(goal, "goal", length=a.size, unit="mm")
    if a.size not in (2, 3):
        raise InvalidInputError(f"start and goal must be 2-D or 3-D positions in mm, got {a.size} coordinates.")
    length = float(np.linalg.norm(b - a))
    if length == 0:
        raise NoMotionError(f"start and goal are the same point {a.tolist()}: a line needs two distinct ends.")
    count, res = _count(length, resolution, n)
    s = np.arange(count + 1) / count
    points = a + s[:, None] * (b - a)  # eq 20 with s_i = i / n (eq 21)
    return LinePath(a, b, points, count, res)


def line_poses(robot, start, goal, *, resolution: float | None = None, n: int | None = None):
    """The poses of a linear move: the LinePath through the poses' positions in mm (eq 20-22)
    and, per point, the whole pose (a SCARA's rotation spread evenly along the line).
    Give at most one of ``resolution`` (mm) and ``n``; with neither, the points are
    ``DEFAULT_RESOLUTION`` (5 mm) apart.

    >>> import morolab as ml
    >>> path, poses = ml.line_poses("rrr-scara", [150, 0, 0], [150, 20, 90], resolution=10)
    >>> poses
    array([[150.,   0.,   0.],
           [150.,  10.,  45.],
           [150.,  20.,  90.]])
    """
    r = get_robot(robot)
    if resolution is None and n is None:
        resolution = DEFAULT_RESOLUTION
    p0 = r.as_poses(as_pose(start, "start"), "start")
    p1 = r.as_poses(as_pose(goal, "goal"), "goal")
    metric = np.array([u == "mm" for u in r.pose_units])
    path = line_points(p0[metric], p1[metric], resolution=resolution, n=n)
    poses = p0 + path.s[:, None] * (p1 - p0)  # eq 20 on every coordinate; positions as in path
    poses[:, metric] = path.points
    return path, poses


def linear(start, goal, *, robot, resolution: float | None = None, n: int | None = None,
           branch: str | None = None, options: PlanOptions | None = None, **planning) -> Trajectory:
    """A linear move of the TCP from pose ``start`` to pose ``goal``, synchronised point by point
    (paper section 4.3.3 with the continuous PTP of 4.3.2, as in its Fig. 10).

    The points are every ``resolution`` mm on the line (default 5 mm), or ``n`` of them (give at
    most one; eq 20-22), through the pose's positions in mm; a SCARA's rotation is spread evenly
    along it. Every point is solved by IK on one branch before anything is planned, so a line
    that leaves the workspace halfway is refused with the first point it cannot reach. A point
    at which no joint would move at least ``min_step`` is passed over (and said so in the notes).
    The planning keywords (``profile``, ``servo``, ``t1``, ``boundary_margin``, ``min_step``)
    are those of :class:`PlanOptions`, given one by one or as ``options``.

    >>> import morolab as ml
    >>> move = ml.linear([188.92, -3.77, 0], [137.38, 67.23, 0], robot="rrr-scara", resolution=10)
    >>> move.path
    LinePath(n = 8 points after the start, 87.73 mm long, 10.97 mm apart)
    >>> move.waypoints.shape
    (9, 3)
    """
    chosen = options_from(options, planning, "linear")
    r = get_robot(robot)
    path, poses = line_poses(r, start, goal, resolution=resolution, n=n)
    q = r.ik_path(poses, branch=branch)
    trajectory = plan_waypoints(q, chosen, skip_still=True, stacklevel=2)
    return replace(trajectory.on(r), poses=poses, path=path)
