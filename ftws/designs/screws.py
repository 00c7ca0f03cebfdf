"""A spatial arm read off a full-pose Jacobian: its columns are the joints' screw axes.

Column i of a 6 x n geometric Jacobian (linear rows first, angular rows
last, the linear velocity taken at the end effector) is (v_i; omega_i).
For a revolute joint with unit axis omega_i through the point r_i,
v_i = omega_i x (p - r_i); with the end effector p at the origin this is
v_i = r_i x omega_i, so |omega_i| = 1 and v_i . omega_i = 0, and the axis
is the line through r_i = omega_i x v_i (its point nearest the end
effector) along omega_i.  The n lines in order fix the arm in its design
configuration; the Denavit-Hartenberg table follows from the common
normals of successive axes (Ben-Gharbia, Maciejewski & Roberts 2014,
Section VI, build their 8-DOF design this way).

Conventions of :func:`arm_from_jacobian` (standard DH, frame i-1 on joint
i's axis):

* base frame: z_0 along axis 1, its origin the point of axis 1 nearest the
  end effector, x_0 from there towards the end effector (when the end
  effector is on axis 1: the design frame's x, or y, made normal to z_0);
* frame i (1 <= i < n): z_i along axis i + 1, x_i along the common normal
  from axis i to axis i + 1 (for intersecting axes the direction
  z_{i-1} x z_i, so that alpha_i lies in (0, pi); for parallel axes the
  normal through frame i-1's origin, so d_i = 0; for coincident axes x_i =
  x_{i-1}), the origin where that normal meets axis i + 1;
* tool frame n: its origin is the end effector (no extra tool offset),
  x_n along the normal from axis n to the end effector, alpha_n = 0.

Every offset is 0, so the design configuration q0 is the list of DH
angles theta_i there.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ftws.kinematics.robots import DH
from ftws.validation import finite_number, real_array

# Ben-Gharbia, Maciejewski & Roberts (IEEE T-RO 2014), Section VI: an optimally fault-tolerant 6 x 8
# full-pose Jacobian (rows v_x, v_y, v_z, omega_x, omega_y, omega_z; 4 printed decimals).  All six
# singular values are sqrt(8/3), every column has norm sqrt(2), K_1 = sqrt(2/3) for every failure.
# Dimensionless: the angular rows carry length scale 1.
BG2014_JACOBIAN_8DOF = np.array(
    [
        [0, 0.6865, -0.1131, 0.2439, 0.9231, -0.3824, -0.8152, -0.6783],
        [1, -0.7116, 0.3662, 0.4505, -0.3829, -0.4760, -0.1903, -0.6432],
        [0, 0.1497, -0.9236, 0.8588, -0.0354, -0.7919, 0.5469, 0.3553],
        [0, 0.6475, 0.4213, 0.9106, -0.1928, 0.8022, 0.5691, -0.4861],
        [0, 0.6919, 0.8595, 0.1982, -0.5402, -0.5963, -0.4379, 0.7554],
        [1, 0.3197, 0.2893, -0.3626, 0.8190, -0.0289, 0.6960, 0.4396],
    ]
)

# Below this a common normal has no length and two directions are parallel (the table is unit-sized).
_EPS = 1e-9


@dataclasses.dataclass(frozen=True)
class ScrewDesign:
    """An arm whose Jacobian at ``design_q`` is a given full-pose Jacobian.

    ``robot`` the standard DH arm (task "full", ``length_scale`` as given);
    ``design_q`` (n,) radians; ``design_point`` (3,) the end effector at
    ``design_q`` in the base frame; ``base`` (4, 4) the base frame in the
    Jacobian's frame (its rotation R and origin o: a point x of the base
    frame is R x + o there, with the end effector at the origin), so the
    arm's Jacobian at ``design_q`` is blockdiag(R^T, R^T) times the given
    one; ``points`` (n, 3) and ``directions`` (n, 3) the joint axes in the
    Jacobian's frame (r_i = omega_i x v_i and omega_i / |omega_i|).
    """

    robot: DH
    design_q: np.ndarray
    design_point: np.ndarray
    base: np.ndarray
    points: np.ndarray
    directions: np.ndarray


def screw_axes(jacobian, tol: float = 1e-3, length_scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """The revolute axes of a full-pose Jacobian (6, n) with the end effector at the origin.

    The angular rows are ``length_scale`` times omega (length per radian).

    Returns ``(points, directions)``, each (n, 3): r_i = omega_i x v_i (the
    axis point nearest the end effector) and the unit omega_i.  A column
    with | |omega_i| - 1 | > ``tol`` or |v_i . omega_i| > ``tol`` is not a
    unit revolute screw through a point at this scale: a ValueError names it.
    """
    jac = real_array("jacobian", jacobian)
    if jac.ndim != 2 or jac.shape[0] != 6 or jac.shape[1] < 1:
        raise ValueError(f"a full-pose Jacobian must have shape (6, n), got {jac.shape}")
    if not np.all(np.isfinite(jac)):
        raise ValueError("the Jacobian must be finite")
    length_scale = finite_number("length_scale", length_scale, above=0)
    v, omega = jac[:3].T, jac[3:].T / length_scale
    norm = np.linalg.norm(omega, axis=1)
    pitch = np.einsum("ij,ij->i", v, omega)
    for i in range(jac.shape[1]):
        if abs(norm[i] - 1) > tol:
            raise ValueError(f"column {i + 1} has |omega| = {norm[i]:.6g}, not 1 (within tol={tol:g})")
        if abs(pitch[i]) > tol:
            raise ValueError(f"column {i + 1} has v . omega = {pitch[i]:.6g}, not 0 (within tol={tol:g}): not revolute")
    directions = omega / norm[:, None]
    return np.cross(directions, v), directions


def _unit(x):
    return x / np.linalg.norm(x)


def _angle(u, w, about):
    """The angle turning unit vector u into w about the unit axis ``about`` (both normal to it)."""
    return math.atan2(float(np.dot(np.cross(u, w), about)), float(np.dot(u, w)))


def _base_frame(point, direction, p):
    """(R, o): z_0 = axis 1, o its point nearest p, x_0 towards p."""
    z = direction
    o = point + np.dot(p - point, z) * z
    off = p - o
    if np.linalg.norm(off) > _EPS:
        x = _unit(off)
    else:
        guess = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        x = _unit(guess - np.dot(guess, z) * z)
    return np.stack([x, np.cross(z, x), z], axis=1), o


def _common_normal(o_prev, z_prev, c, w):
    """(s, foot on the next axis, unit normal or None): the normal from the line o_prev + s z_prev to c + t w."""
    cross = np.cross(z_prev, w)
    r = o_prev - c
    if np.linalg.norm(cross) > _EPS:
        b, d, e = np.dot(z_prev, w), np.dot(z_prev, r), np.dot(w, r)
        s = (b * e - d) / (1 - b * b)
        t = e + b * s
        return s, c + t * w, _unit(cross)
    # Parallel: every normal is common; take the one through o_prev (s = 0).
    return 0.0, c + np.dot(o_prev - c, w) * w, None


def dh_from_axes(points, directions, end_effector=(0.0, 0.0, 0.0), *, length_scale: float = 1.0, name=None):
    """A standard DH arm whose joint axes at its design configuration are the given lines, in order.

    ``points`` (n, 3) a point on each axis, ``directions`` (n, 3) the axis
    directions (normalized here), ``end_effector`` (3,) the end effector, all
    in one frame (the design frame).  Returns a :class:`ScrewDesign`
    (``robot`` with task "full" and ``length_scale``); the frame conventions
    are in this module's docstring.  The arm's own Jacobian at ``design_q``
    in the base frame is blockdiag(R^T, R^T) J_design, R = ``base[:3, :3]``.
    """
    pts = np.asarray(points, dtype=np.float64)
    dirs = np.asarray(directions, dtype=np.float64)
    p = np.asarray(end_effector, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or dirs.shape != pts.shape or p.shape != (3,):
        raise ValueError(
            f"points and directions must be (n, 3) and end_effector (3,), got {pts.shape}, {dirs.shape}, {p.shape}"
        )
    norms = np.linalg.norm(dirs, axis=1)
    if not (np.all(np.isfinite(pts)) and np.all(np.isfinite(dirs)) and np.all(norms > _EPS)):
        raise ValueError("points and directions must be finite and every direction nonzero")
    dirs = dirs / norms[:, None]
    rot, origin = _base_frame(pts[0], dirs[0], p)
    # Everything in base-frame coordinates from here on: frame 0 is the identity.
    pts_b, dirs_b, p_b = (pts - origin) @ rot, dirs @ rot, (p - origin) @ rot
    n = pts.shape[0]
    d, a, alpha, theta = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    o, x, z = np.zeros(3), np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    for i in range(n):
        if i + 1 < n:
            w = dirs_b[i + 1]
            s, foot, normal = _common_normal(o, z, pts_b[i + 1], w)
        else:
            # The tool frame: origin at the end effector, reached along the normal from axis n.
            w = z
            s = float(np.dot(p_b - o, z))
            foot, normal = p_b, None
        start = o + s * z
        gap = foot - start
        a[i] = np.linalg.norm(gap)
        if a[i] > _EPS:
            x_new = gap / a[i]
        elif normal is not None:
            x_new = normal  # intersecting axes: z_{i-1} x z_i
        else:
            x_new = x  # coincident axes, or the end effector on axis n
        d[i], theta[i] = s, _angle(x, x_new, z)
        alpha[i] = _angle(z, w, x_new) if i + 1 < n else 0.0
        o, x, z = foot, x_new, w
    robot = DH(d=d, a=a, alpha=alpha, task="full", length_scale=length_scale, name=name)
    base = np.eye(4)
    base[:3, :3], base[:3, 3] = rot, origin
    return ScrewDesign(robot, theta, p_b, base, pts, dirs)


def arm_from_jacobian(jacobian, *, tol: float = 1e-3, length_scale: float = 1.0, name=None) -> ScrewDesign:
    """The revolute arm whose full-pose Jacobian at its design configuration is ``jacobian`` (6, n).

    Each column's screw axis (:func:`screw_axes`, end effector at the
    origin) becomes a joint; :func:`dh_from_axes` gives the DH table and
    the design configuration (conventions in this module's docstring).
    ``length_scale``: the length per radian of the angular rows (1 for a
    dimensionless Jacobian).  The arm's Jacobian at ``design_q`` equals
    ``jacobian`` up to how far its columns are from exact unit revolute
    screws (|omega_i| = 1, v_i . omega_i = 0), rotated into the base frame.

    Example::

        design = ftws.arm_from_jacobian(ftws.designs.screws.BG2014_JACOBIAN_8DOF)
        ftws.jacobian(design.robot, design.design_q)  # the published one, to about 1e-4
    """
    points, directions = screw_axes(jacobian, tol, length_scale)
    return dh_from_axes(points, directions, length_scale=length_scale, name=name)


def bg2014_8dof() -> ScrewDesign:
    """The 8-DOF single-fault-tolerant design of Ben-Gharbia et al. 2014 from their published Jacobian."""
    return arm_from_jacobian(BG2014_JACOBIAN_8DOF, name="bg2014-8dof")


def rebased_at(robot: DH, point) -> DH:
    """The same standard DH arm written as a modified (Craig) table whose base origin is ``point`` (3,).

    The new base frame sits at ``point`` with its z axis parallel to the
    old one, turned about it by psi = atan2(point_y, point_x) (so that its
    x axis points away from joint 1's axis); joint 1's axis lies at
    distance a_0 = -|point_xy| from it (a_0, alpha_0 = 0 of the modified
    table).  So |p| of the new arm is |p - point| of the old one, and its
    Jacobian is the old one turned by Rz(-psi) (same singular values, same
    K): the distance-based maps (max-K curves, their refinement and
    branches) then measure from ``point``.  Built by regrouping the product
    of the standard rows, Rz(theta_1) Tz(d_1) [Tx(a_1) Rx(alpha_1)
    Rz(theta_2) Tz(d_2)] ... [Tx(a_n) Rx(alpha_n)], whose last factor
    becomes the tool (any ``tool`` is carried along).  Joint values are
    unchanged: q of the old arm is q of the new one.
    """
    if not isinstance(robot, DH) or robot.convention != "standard":
        raise ValueError(f"rebased_at needs a standard-convention ftws.DH, got {robot!r}")
    c = np.asarray(point, dtype=np.float64)
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise ValueError(f"point must be 3 finite numbers, got {point!r}")
    rho, psi = math.hypot(c[0], c[1]), math.atan2(c[1], c[0])
    a, alpha, d = (np.asarray(v, dtype=np.float64) for v in (robot.a, robot.alpha, robot.d))
    offset = np.array(robot.offset, dtype=np.float64)
    # Old base in the new frame: Rz(-psi) Trans(-c) = Tx(-rho) Rz(-psi) Tz(-c_z); the turn and the
    # z shift fold into joint 1's offset and d_1 (a prismatic joint 1 has no theta to fold into).
    if robot.prismatic[0] and psi != 0.0:
        raise ValueError(f"a prismatic joint 1 takes only points with y = 0 or x < 0 here, got {point!r}")
    if not robot.prismatic[0]:
        offset[0] -= psi
    t = np.zeros(3) if robot.tool is None else np.asarray(robot.tool, dtype=np.float64)
    ca, sa = math.cos(alpha[-1]), math.sin(alpha[-1])
    tool = np.array([a[-1] + t[0], ca * t[1] - sa * t[2], sa * t[1] + ca * t[2]])
    return DH(
        d=np.concatenate([[d[0] - c[2]], d[1:]]),
        a=np.concatenate([[-rho], a[:-1]]),
        alpha=np.concatenate([[0.0], alpha[:-1]]),
        offset=offset,
        prismatic=robot.prismatic,
        task=robot.task,
        length_scale=robot.length_scale,
        prismatic_range=robot.prismatic_range,
        convention="modified",
        tool=tool,
        limits=robot.limits,
        name=robot.name,
    )
