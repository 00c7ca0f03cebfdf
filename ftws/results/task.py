"""Task fault tolerance along a path as a result: :class:`TaskFaultTolerance` and its field table."""

from __future__ import annotations

import dataclasses

import numpy as np

from ftws.io.hdf5 import CorruptResultError
from ftws.kinematics.robots import DH, Planar, robot_label
from ftws.results.fields import DTYPE, FAILURES, NAME, Array, Input, Layout


@dataclasses.dataclass
class TaskFaultTolerance:
    """The acceptable-posture map of an arm along a path, a fault-tolerant joint trajectory and its intervals.

    For A path points, B beta cells, S sheets and n joints: ``path`` (A, m) the task points,
    ``alpha`` (A,) their parameters in [0, 1], ``beta`` (B,) radians on [-pi, pi) (the planar 3R's last
    link orientation, else theta_1; ``parametrisation`` says which); ``theta`` (S, A, B, n) the posture
    of each cell (radians, NaN where the sheet does not reach); ``margin`` (S, A, B, n) per joint the
    margin of the locked arm along the rest of the path (> 0: it finishes the path; NaN unreachable;
    ``margin_unit`` says what it measures); ``local_margin`` (S, A, B, n) the same at the cell's own path
    point only (0 on the locally singular postures).  ``trajectory`` (A, n) one posture per path point,
    its tip on that point, or None when no fault-tolerant trajectory exists; then ``trajectory_beta``
    (A,), ``sheet`` (its sheet), ``intervals`` (A, n, 2) the fault-tolerant joint intervals [lo, hi]
    (radians, unwrapped about the trajectory), ``bottleneck`` its smallest margin.  Without one,
    ``failure_alpha`` the first alpha that no acceptable posture connected to alpha = 0 reaches and
    ``blocked_alpha`` the first alpha without any acceptable grid posture (None if every alpha has one).
    ``metadata`` the provenance and, after a ``cache=`` call, ``metadata["cache"]``.
    """

    robot: Planar | DH
    failures: int
    path: np.ndarray  # (A, m)
    alpha: np.ndarray  # (A,)
    beta: np.ndarray  # (B,)
    theta: np.ndarray  # (S, A, B, n)
    margin: np.ndarray  # (S, A, B, n)
    local_margin: np.ndarray  # (S, A, B, n)
    method: str
    max_step: int
    sigma_threshold: float | None
    beta_joint: int | None = None  # continuation: the joint (0-based) whose angle is beta
    trajectory: np.ndarray | None = None  # (A, n)
    trajectory_beta: np.ndarray | None = None  # (A,)
    sheet: int | None = None
    intervals: np.ndarray | None = None  # (A, n, 2)
    bottleneck: float | None = None
    failure_alpha: float | None = None
    blocked_alpha: float | None = None
    dtype: str = "float64"
    metadata: dict = dataclasses.field(default_factory=dict)
    name: str | None = None

    @property
    def acceptable(self) -> np.ndarray:
        """(S, A, B): every joint's locked arm finishes the path from this posture."""
        with np.errstate(invalid="ignore"):
            return np.all(self.margin > 0, axis=-1)

    @property
    def reachable(self) -> np.ndarray:
        """(S, A, B): the sheet has a posture at this cell."""
        return np.all(np.isfinite(self.theta), axis=-1)

    @property
    def locally_tolerant(self) -> np.ndarray:
        """(S, A, B): every reduced Jacobian has full rank at the posture (local margins > 0)."""
        with np.errstate(invalid="ignore"):
            return np.all(self.local_margin > 0, axis=-1)

    @property
    def parametrisation(self) -> str:
        if self.method == "closed_form":
            return "beta = theta_1 + theta_2 + theta_3 (the last link's orientation)"
        return f"beta = theta_{(self.beta_joint or 0) + 1}"

    @property
    def margin_unit(self) -> str:
        if self.method == "closed_form":
            return "length: distance of the rest of the path to the locked 2R arm's boundary circles"
        return (
            "length / rad: smallest sigma_min of the reduced Jacobian along the rest of the path, minus the threshold"
        )


def describe_robot(result: TaskFaultTolerance) -> str:
    return result.name or robot_label(result.robot)


def _check_acceptable(result: TaskFaultTolerance, arrays: dict) -> None:
    if not np.array_equal(result.acceptable, arrays["acceptable"]):
        raise CorruptResultError("acceptable is not 'every margin > 0': the values were changed")


def _trajectory(name: str, description: str, shape: tuple[str, ...]) -> Array:
    """An array of the trajectory, stored only when one exists (then all of them are)."""
    return Array(name, description, shape, optional=True)


LAYOUT = Layout(
    "task_fault_tolerance",
    TaskFaultTolerance,
    inputs=(
        Input("task_dim", lambda result: result.robot.task_dim, field=None),
        FAILURES,
        Input("method", read=str),
        Input("max_step", read=int),
        Input("sigma_threshold"),
        Input("beta_joint", optional=True),
        DTYPE,
        NAME,
        Input("sheet"),
        Input("bottleneck"),
        Input("failure_alpha"),
        Input("blocked_alpha"),
        Input("parametrisation", field=None),
        Input("margin_unit", field=None),
    ),
    arrays=(
        Array("path", "the task points p(alpha) in order, (A, m)", ("A", "m")),
        Array("alpha", "path parameter of each point, equally spaced on [0, 1], (A,)", ("A",)),
        Array("beta", "self-motion parameter (rad) on [-pi, pi) (see inputs.parametrisation), (B,)", ("B",)),
        Array(
            "theta",
            "posture of each cell (rad), NaN where the sheet does not reach, (S, A, B, n)",
            ("S", "A", "B", "n"),
        ),
        Array(
            "margin",
            "per locked joint, margin of the reduced arm along the rest of the path (> 0: it finishes the path; "
            "see inputs.margin_unit), NaN unreachable, (S, A, B, n)",
            ("S", "A", "B", "n"),
        ),
        Array("local_margin", "the margin at the cell's own path point only, (S, A, B, n)", ("S", "A", "B", "n")),
        Array("acceptable", "every joint's margin > 0, (S, A, B)", ("S", "A", "B"), field=None),
        _trajectory("trajectory", "the fault-tolerant joint trajectory (rad), (A, n)", ("A", "n")),
        _trajectory("trajectory_beta", "beta along the trajectory (rad), (A,)", ("A",)),
        _trajectory("intervals", "fault-tolerant joint intervals [lo, hi] (rad), (A, n, 2)", ("A", "n", "2")),
    ),
    matches=("method", "max_step", "sigma_threshold", "beta_joint"),
    check=_check_acceptable,
)
