"""Optimally fault-tolerant Jacobians for any m and n: equal-norm tight frames, and revolute ones found numerically.

For an m x n Jacobian J of rank m with columns c_i, one failure removes a
column.  Two bounds hold whatever J is (:mod:`ftws.designs.bounds`):

* the relative manipulability rho_i = sqrt(det(^i J ^i J^T) / det(J J^T))
  satisfies rho_i^2 = 1 - c_i^T (J J^T)^-1 c_i, so 0 <= rho_i <= 1 and
  sum_i rho_i^2 = n - m: the worst one is at most sqrt((n - m) / n);
* if J is isotropic (J J^T = sigma^2 I), removing c_i leaves
  ^i sigma_m^2 = sigma^2 - |c_i|^2, and the column norms sum to
  m sigma^2: K_1 <= sigma sqrt((n - m) / n).

An **equal-norm tight frame** (isotropic, every |c_i| = sigma sqrt(m / n))
meets both at once.  With ``joints="any"`` :func:`optimal_jacobian` builds
one in closed form: the n = m + 1 vertices of a regular simplex (pairwise
cosine -1/m), else a harmonic frame (m rows of the real discrete Fourier
basis of R^n).

A real joint constrains its column.  For the full pose (m = 6) a revolute
joint whose unit axis w passes through r has the column [v; L w] with
v = w x (p - r), so v . w = 0; L is the length scale (length per radian)
that mixes the linear and angular rows, as in :class:`ftws.DH`.  The three
angular rows of n unit vectors force sigma^2 = n L^2 / 3, so an
equal-norm tight frame needs every |v_i| = L and K_1 is at most
L sqrt((n - 6) / 3).  Whether revolute columns can reach it is a
question of n: ``joints="revolute"`` answers it numerically, by many local
minimizations (JAX autodiff, BFGS) of the squared distance from an
equal-norm tight frame over the revolute columns (each |w| = 1 and
v . w = 0 by construction), and, where none reaches it, of the largest
K_1 an isotropic revolute J can have (K_1^2 = n L^2 / 3 - max_i |c_i|^2
there).

For two or more failures no closed form is known; the result maximizes the
worst relative manipulability min_F ^F rho over the failure sets F (a
smooth soft minimum of log ^F rho, annealed), and reports how far it stays
from equal fault tolerance (every ^F rho at the bound
sqrt(C(n - k, m) / C(n, m))).  Roberts, Yu & Maciejewski (as quoted by
Ukidve, McInroy & Jafari 2008) showed that no fully spatial Jacobian is
equally fault tolerant to three or more failures.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import pathlib

import jax
import jax.numpy as jnp
import numpy as np
import scipy.optimize
from jax.scipy.optimize import minimize

from ftws._version import __version__
from ftws.designs.bounds import optimal_fault_tolerance, optimal_relative_manipulability
from ftws.designs.screws import ScrewDesign, arm_from_jacobian
from ftws.kernel.measures import failure_sets, precision
from ftws.validation import as_count

JOINTS = ("any", "revolute")
DEFAULT_STARTS = 32
MAX_TASK_DIM = 6
# Relative: a result within this of a bound meets it (the revolute optimum is polished to ~1e-14).
MEET_RTOL = 1e-8
# Penalty weights and soft-max sharpness of the isotropic revolute K_1 problem, in turn (continuation).
_ISOTROPIC_STAGES = ((10.0, 20.0), (100.0, 50.0), (1e3, 200.0), (1e4, 1000.0), (1e5, 5000.0))
# Sharpness of the soft minimum of log rho over the failure sets, in turn.
_RHO_STAGES = (5.0, 50.0, 500.0, 5000.0)
_BFGS_ITERATIONS = 3000
_POLISH_STEPS = 30
# A start this close to a tight frame (root of the squared residuals) has reached one: its K_1 meets the
# bound to far better than MEET_RTOL.
_TIGHT_FRAME_TOL = 1e-11
FILE_KIND = "ftws-optimal-jacobian"

# The best revolute 6 x 7 found: optimal_jacobian(6, 7, joints="revolute", starts=32, seed=0), length scale 1.
# No start reached an equal-norm tight frame; this one is isotropic (J J^T = (7/3) I to 4e-7) with
# K_1 = 0.48034, below the bound sqrt(1/3) = 0.57735 (the largest column has |c|^2 = 2.10 where 2 is needed).
# Columns [v; w]: |w| = 1 and v . w = 0 to rounding.  Stored, not searched at import (a minute of compiling).
REVOLUTE_6X7 = np.array(
    [
        [
            -0.31966113253087003,
            0.3961892407163342,
            -0.8437425431636675,
            -0.42631182106788745,
            0.11240936671476653,
            -0.7890923888819882,
            -0.7384018911717837,
        ],
        [
            0.578287228480723,
            -0.793028406267253,
            0.5348817620482522,
            -0.7454764626720313,
            -0.3456305719038109,
            -0.5567138469317761,
            -0.31432194202428815,
        ],
        [
            0.5540907039076205,
            0.5627904853946115,
            -0.32342508448451185,
            0.07817723866234244,
            -0.9851078357624203,
            -0.4122516161648895,
            0.6771103015834048,
        ],
        [
            0.6600925171343437,
            0.03185178964338359,
            -0.43085653442424354,
            -0.5710092723530628,
            0.954563789882692,
            0.00976641403927741,
            0.6882006100200698,
        ],
        [
            0.6769195643345363,
            -0.567819034438537,
            -0.8547151856071858,
            0.4016254596686937,
            -0.22991891746841497,
            0.5861016005775506,
            -0.5142726407378466,
        ],
        [
            -0.32566512285534643,
            -0.822536933897683,
            -0.2895247800040684,
            0.7159925984482914,
            0.1895923585879563,
            -0.8101787031002771,
            0.5117651525421845,
        ],
    ]
)


@dataclasses.dataclass(frozen=True)
class OptimalJacobian:
    """An m x n Jacobian made as fault tolerant as ``failures`` locked joints allow, with the evidence.

    ``jacobian`` (m, n): for ``joints="any"`` unit-free and isotropic with
    J J^T = I (sigma = 1); for ``joints="revolute"`` (m = 6) columns
    [v_i; L w_i] (linear rows first, |w_i| = 1, v_i . w_i = 0, the end
    effector at the origin), L = ``length_scale``, the convention of
    :func:`ftws.jacobian` and :func:`ftws.arm_from_jacobian`.

    ``k`` the worst-case smallest singular value K_k of ``jacobian`` over
    the C(n, k) failure sets (length per radian); ``k_bound`` the bound it
    is held to for one failure (sigma sqrt((n - m) / n) of the isotropic
    optimum, L sqrt((n - 6) / 3) for revolute columns), None for
    ``failures`` >= 2; ``rho`` (C(n, k),) the relative manipulabilities per
    failure set (:func:`ftws.failure_sets` order); ``rho_bound``
    sqrt(C(n - k, m) / C(n, m)); ``meets_bound`` whether the result attains
    both bounds (to :data:`MEET_RTOL`, relative): for one failure K_1 and
    min rho, for more min rho (equal fault tolerance).  ``method`` how it
    was made; ``certificate`` the residuals that back the claims (of the
    revolute constraints, of isotropy, of equal column norms), as maxima of
    absolute values; ``evidence`` what the numerical search saw (its
    starts, seed, best values), empty for closed forms.
    """

    jacobian: np.ndarray
    m: int
    n: int
    failures: int
    joints: str
    length_scale: float
    method: str
    k: float
    k_bound: float | None
    rho: np.ndarray
    rho_bound: float
    meets_bound: bool
    certificate: dict
    evidence: dict

    @property
    def rho_min(self) -> float:
        """The worst relative manipulability over the failure sets."""
        return float(np.min(self.rho))

    @property
    def rho_gap(self) -> float:
        """How far the worst relative manipulability stays below the bound (0 at equal fault tolerance)."""
        return max(0.0, self.rho_bound - self.rho_min)

    def arm(self, name: str | None = None) -> ScrewDesign:
        """The revolute arm whose full-pose Jacobian at its design configuration is ``jacobian`` (m = 6, revolute)."""
        if self.joints != "revolute":
            raise ValueError(
                f"joints={self.joints!r}: only a joints='revolute' Jacobian has columns that are revolute joints"
            )
        return arm_from_jacobian(self.jacobian, length_scale=self.length_scale, name=name)

    def to_dict(self) -> dict:
        """The JSON document of :func:`write_jacobian` (lists and numbers only)."""
        return {
            "kind": FILE_KIND,
            "m": self.m,
            "n": self.n,
            "failures": self.failures,
            "joints": self.joints,
            "length_scale": self.length_scale,
            "method": self.method,
            "jacobian": np.asarray(self.jacobian).tolist(),
            "K": self.k,
            "K_bound": self.k_bound,
            "rho": np.asarray(self.rho).tolist(),
            "rho_min": self.rho_min,
            "rho_bound": self.rho_bound,
            "rho_gap": self.rho_gap,
            "meets_bound": self.meets_bound,
            "certificate": self.certificate,
            "evidence": self.evidence,
            "ftws_version": __version__,
        }

    def summary(self) -> list[tuple[str, str]]:
        """(label, value) lines: what the CLI prints."""
        lines = [
            ("Jacobian", f"{self.m} x {self.n}, joints={self.joints}, failures={self.failures}"),
            ("method", self.method),
            (f"K_{self.failures}", f"{self.k:.6g}" + ("" if self.k_bound is None else f" (bound {self.k_bound:.6g})")),
            ("worst rho", f"{self.rho_min:.6g} (bound {self.rho_bound:.6g}, gap {self.rho_gap:.3g})"),
            ("spread of rho", f"{float(np.max(self.rho) - np.min(self.rho)):.3g} (0: equal fault tolerance)"),
            ("bound met", "yes" if self.meets_bound else "no"),
        ]
        lines += [(f"residual {key}", f"{value:.3g}") for key, value in self.certificate.items()]
        return lines


# ------------------------------------------------------------ closed forms
def simplex_frame(m: int) -> np.ndarray:
    """(m, m + 1): the vertices of a regular simplex (Helmert rows), J J^T = I, pairwise cosine -1/m."""
    rows = []
    for k in range(1, m + 1):
        row = np.zeros(m + 1)
        row[:k], row[k] = 1.0, -float(k)
        rows.append(row / math.sqrt(k * (k + 1)))
    return np.array(rows)


def harmonic_frame(m: int, n: int) -> np.ndarray:
    """(m, n): a real harmonic frame, J J^T = I and every column norm sqrt(m / n) (n > m).

    Rows sqrt(2 / n) cos(2 pi f j / n) and sqrt(2 / n) sin(2 pi f j / n)
    for the frequencies f = 1 .. floor(m / 2), and for odd m the constant
    row 1 / sqrt(n): orthonormal because 2 f < n and f + f' < n.
    """
    j = np.arange(n)
    rows = [np.full(n, 1.0 / math.sqrt(n))] if m % 2 else []
    for f in range(1, m // 2 + 1):
        rows += [math.sqrt(2 / n) * np.cos(2 * math.pi * f * j / n), math.sqrt(2 / n) * np.sin(2 * math.pi * f * j / n)]
    return np.array(rows)


# ------------------------------------------------------ numerical searches
def _revolute_columns(x):
    """x (n, 6) -> J (6, n) = [v; w], w = a / |a|, v = b minus its part along w: revolute by construction."""
    a, b = x[:, :3], x[:, 3:]
    w = a / jnp.linalg.norm(a, axis=1, keepdims=True)
    v = b - jnp.sum(b * w, axis=1, keepdims=True) * w
    return jnp.concatenate([v.T, w.T])


def _tight_frame_residuals(x):
    """The distance of revolute [v; w] from an equal-norm tight frame: J J^T - (n/3) I (upper part), |c_i|^2 - 2."""
    jac = _revolute_columns(x)
    n = jac.shape[1]
    upper = jnp.triu_indices(6)
    gram = jac @ jac.T - (n / 3) * jnp.eye(6)
    return jnp.concatenate([gram[upper], jnp.sum(jac * jac, axis=0) - 2.0])


def _tight_frame_defect(x):
    r = _tight_frame_residuals(x)
    return jnp.sum(r * r)


def _polish(x):
    """Gauss-Newton steps (least-norm, through the SVD: the residuals ignore rotations of the whole frame):
    BFGS stops near 1e-10, these go to rounding."""

    def step(_, y):
        r = _tight_frame_residuals(y)
        g = jax.jacfwd(_tight_frame_residuals)(y).reshape(r.size, -1)
        candidate = y - jnp.linalg.lstsq(g, r)[0].reshape(y.shape)
        better = _tight_frame_defect(candidate) < _tight_frame_defect(y)
        return jnp.where(better, candidate, y)

    return jax.lax.fori_loop(0, _POLISH_STEPS, step, x)


@jax.jit
def _nearest_tight_frames(starts):
    """Per start (S, n, 6): the local minimizer of the tight-frame defect and its value."""

    def one(x0):
        shape = x0.shape
        x = minimize(lambda y: _tight_frame_defect(y.reshape(shape)), x0.ravel(), method="BFGS",
                     options=dict(maxiter=_BFGS_ITERATIONS)).x.reshape(shape)  # fmt: skip
        x = _polish(x)
        return x, _tight_frame_defect(x)

    return jax.vmap(one)(starts)


@jax.jit
def _best_isotropic(starts):
    """Per start (S, n, 6): a local maximizer of K_1 over isotropic revolute [v; w] (penalty continuation)."""

    def objective(y, stage, shape):
        weight, sharpness = stage[0], stage[1]
        jac = _revolute_columns(y.reshape(shape))
        n = jac.shape[1]
        isotropy = jnp.sum((jac @ jac.T - (n / 3) * jnp.eye(6)) ** 2)
        # K_1^2 = n/3 - max |c_i|^2 for an isotropic J: push the largest column norm down.
        largest = jax.scipy.special.logsumexp(sharpness * jnp.sum(jac * jac, axis=0)) / sharpness
        return weight * isotropy + largest

    def one(x0):
        shape = x0.shape

        def stage(y, weights):
            fun = functools.partial(objective, shape=shape)
            return minimize(fun, y, args=(weights,), method="BFGS", options=dict(maxiter=_BFGS_ITERATIONS)).x, None

        # One BFGS traced once, run stage after stage: each stage starts where the last one stopped.
        y, _ = jax.lax.scan(stage, x0.ravel(), jnp.asarray(_ISOTROPIC_STAGES))
        return y.reshape(shape)

    return jax.vmap(one)(starts)


def _log_rho_squared(jac, sets):
    """log ^F rho^2 for the kept column sets ``sets`` (C, n - k): log det(^F J ^F J^T) - log det(J J^T)."""
    full = jnp.linalg.slogdet(jac @ jac.T)[1]
    kept = jac[:, sets]  # (m, C, n - k)
    reduced = jnp.linalg.slogdet(jnp.einsum("mci,lci->cml", kept, kept))[1]
    return reduced - full


@functools.partial(jax.jit, static_argnames=("shape", "revolute", "failures"))
def _soft_worst_log_rho(y, sharpness, *, shape, revolute: bool, failures: int):
    """Minus a soft minimum of log ^F rho^2 over the failure sets, and its gradient: what is minimized."""

    def objective(z):
        jac = _revolute_columns(z.reshape(shape)) if revolute else z.reshape(shape)
        n = jac.shape[1]
        kept = np.array([[j for j in range(n) if j not in f] for f in failure_sets(n, failures)], dtype=np.int32)
        return jax.scipy.special.logsumexp(-sharpness * _log_rho_squared(jac, kept)) / sharpness

    return jax.value_and_grad(objective)(y)


def _most_equal(starts: np.ndarray, *, revolute: bool, failures: int) -> np.ndarray:
    """Per start (S, n, 6) or (S, m, n): a local maximizer of the soft minimum of log ^F rho, as Jacobians.

    scipy's BFGS drives the jitted objective: JAX's own BFGS, vmapped, stalled on the many failure sets of
    k >= 3 where this converges in a few dozen iterations per stage.
    """
    shape = starts.shape[1:]
    found = []
    for x0 in starts:
        y = x0.ravel()
        for sharpness in _RHO_STAGES:

            def value_and_grad(z, sharpness=sharpness):
                value, grad = _soft_worst_log_rho(z, sharpness, shape=shape, revolute=revolute, failures=failures)
                return float(value), np.asarray(grad, dtype=np.float64)

            y = scipy.optimize.minimize(
                value_and_grad, y, jac=True, method="BFGS", options=dict(maxiter=_BFGS_ITERATIONS)
            ).x
        found.append(np.asarray(_revolute_columns(jnp.asarray(y.reshape(shape)))) if revolute else y.reshape(shape))
    return np.stack(found)


# ------------------------------------------------------------------ checks
def _check_joints(joints, m: int) -> str:
    if joints not in JOINTS:
        raise ValueError(f"joints must be one of {', '.join(map(repr, JOINTS))}, got {joints!r}")
    if joints == "revolute" and m != 6:
        raise ValueError(
            f"joints='revolute' is the full-pose problem (m = 6: columns [v; L w], |w| = 1, v . w = 0), got m={m}"
        )
    return joints


def _check_scale(length_scale, joints: str) -> float:
    if isinstance(length_scale, bool) or not isinstance(length_scale, (int, float)):
        raise TypeError(f"length_scale must be a number (length per radian), got {length_scale!r}")
    if not (math.isfinite(length_scale) and length_scale > 0):
        raise ValueError(f"length_scale must be a finite number > 0, got {length_scale!r}")
    if joints == "any" and length_scale != 1.0:
        raise ValueError(
            f"length_scale={length_scale!r} applies to joints='revolute' only: a joints='any' Jacobian is unit-free"
        )
    return float(length_scale)


def _check_seed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    return int(seed)


# ------------------------------------------------------------------ public
def optimal_jacobian(
    m: int,
    n: int,
    failures: int = 1,
    *,
    joints: str = "any",
    length_scale: float = 1.0,
    seed: int = 0,
    starts: int = DEFAULT_STARTS,
) -> OptimalJacobian:
    """The most fault-tolerant m x n Jacobian for ``failures`` locked joints, and whether it meets the bounds.

    ``m`` task coordinates (1 <= m <= 6; 6 is the full pose), ``n`` joints
    (n > m), ``failures`` k (1 <= k <= n - m, default 1).

    ``joints="any"`` (default), one failure: an equal-norm tight frame in
    closed form, exact to rounding (J J^T = I, every |c_i| = sqrt(m / n),
    every ^i sigma_m and every rho_i equal to sqrt((n - m) / n)): the
    regular simplex for n = m + 1, a harmonic frame otherwise.

    ``joints="revolute"`` (m = 6 only): every column a revolute joint's
    screw [v; L w], |w| = 1, v . w = 0, L = ``length_scale`` (length per
    radian, default 1.0).  Searched from ``starts`` random starts (default
    32, drawn with ``seed``, default 0): first the nearest equal-norm tight
    frame, which meets K_1 = L sqrt((n - 6) / 3) where it exists (n = 8:
    the published 6 x 8 design does); where none of the starts reaches it,
    the largest K_1 of an isotropic revolute Jacobian found.  ``evidence``
    keeps the smallest defect per start, so a "not met" is an observation
    over many starts, not a proof.

    ``failures`` >= 2: the worst relative manipulability is maximized (a
    soft minimum over the C(n, k) failure sets, from ``starts`` starts);
    for ``joints="any"`` the result is then made isotropic (J J^T = I,
    which keeps every rho).  ``rho_gap`` says how far it is from equal
    fault tolerance.

    Bad arguments raise a ValueError or TypeError naming the parameter.

    Example::

        best = ftws.optimal_jacobian(6, 7, joints="revolute")
        best.k, best.k_bound, best.meets_bound  # K_1 found, L sqrt(1/3), False
        best.arm().robot                        # the 7R arm with that Jacobian at its design configuration
    """
    m = as_count("m", m, minimum=1)
    if m > MAX_TASK_DIM:
        raise ValueError(f"m must be at most {MAX_TASK_DIM} (a task of position and orientation), got m={m}")
    n = as_count("n", n, minimum=1)
    rho_bound = optimal_relative_manipulability(n, m, failures)  # checks n > m and 1 <= failures <= n - m
    failures = int(failures)
    joints = _check_joints(joints, m)
    length_scale = _check_scale(length_scale, joints)
    seed = _check_seed(seed)
    starts = as_count("starts", starts, minimum=1)
    rng = np.random.default_rng(seed)
    evidence: dict = {}
    if joints == "any" and failures == 1:
        jac = simplex_frame(m) if n == m + 1 else harmonic_frame(m, n)
        method = "regular simplex (closed form)" if n == m + 1 else "harmonic frame (closed form)"
    else:
        with precision(np.float64):  # the searches run in float64 whatever JAX's default
            jac, method = _searched(m, n, failures, joints, rng, starts, evidence)
        jac = length_scale * jac
    if evidence:
        evidence.update(starts=starts, seed=seed)
    return _measured(jac, m, n, failures, joints, length_scale, method, rho_bound, evidence)


def _searched(m, n, failures, joints, rng, starts, evidence) -> tuple[np.ndarray, str]:
    """The numerical cases: revolute columns, or two or more failures (unit length scale)."""
    if joints == "revolute" and failures == 1:
        return _revolute_single(n, rng, starts, evidence)
    revolute = joints == "revolute"
    shape = (starts, n, 6) if revolute else (starts, m, n)
    found = _most_equal(rng.standard_normal(shape), revolute=revolute, failures=failures)
    best = _best_by_rho(found, failures, evidence)
    kind = "revolute " if revolute else ""
    method = (
        f"numerical: max of the worst rho over {starts} {kind}starts (scipy BFGS on JAX gradients, annealed soft "
        "minimum)"
    )
    # Any rows A J keep every rho: J J^T = I then, unless the columns must stay revolute screws.
    return (best, method) if revolute else (_isotropic(best), method + ", made isotropic")


def _isotropic(jac: np.ndarray) -> np.ndarray:
    """(J J^T)^(-1/2) J: the same relative manipulabilities, J J^T = I."""
    values, vectors = np.linalg.eigh(jac @ jac.T)
    return (vectors / np.sqrt(values)) @ vectors.T @ jac


def _best_by_rho(found: np.ndarray, failures: int, evidence: dict) -> np.ndarray:
    worst = np.min(_reduced_measures(found, failures)[1], axis=-1)
    worst = np.where(np.isfinite(worst), worst, -np.inf)
    evidence["worst_rho_per_start"] = np.sort(worst)[::-1].tolist()
    return found[int(np.argmax(worst))]


def _revolute_single(n: int, rng, starts: int, evidence: dict) -> tuple[np.ndarray, str]:
    x0 = jnp.asarray(rng.standard_normal((starts, n, 6)))
    x, defect = (np.asarray(a) for a in _nearest_tight_frames(x0))
    defect = np.where(np.isfinite(defect), defect, np.inf)
    order = np.argsort(defect)
    evidence["tight_frame_defect_per_start"] = defect[order].tolist()
    best = np.asarray(_revolute_columns(jnp.asarray(x[order[0]])))
    if np.sqrt(defect[order[0]]) <= _TIGHT_FRAME_TOL:
        return best, f"numerical: nearest equal-norm tight frame over {starts} revolute starts (BFGS, Gauss-Newton)"
    # No start reaches a tight frame: the best K_1 among isotropic revolute Jacobians, from the nearest ones.
    candidates = np.asarray(jax.vmap(_revolute_columns)(_best_isotropic(jnp.asarray(x))))
    k1 = np.min(_reduced_measures(candidates, 1)[0], axis=-1)
    k1 = np.where(np.isfinite(k1), k1, -np.inf)
    evidence["isotropic_k1_per_start"] = np.sort(k1)[::-1].tolist()
    return candidates[int(np.argmax(k1))], (
        f"numerical: no equal-norm tight frame reached from {starts} revolute starts; the largest K_1 of an "
        "isotropic revolute Jacobian found (BFGS, penalty continuation)"
    )


def _reduced_measures(jac: np.ndarray, failures: int) -> tuple[np.ndarray, np.ndarray]:
    """(^F sigma_m, ^F rho) per failure set by numpy SVD of every reduced Jacobian: any m, also m = 1."""
    n = jac.shape[-1]
    kept = np.array([[j for j in range(n) if j not in f] for f in failure_sets(n, failures)])
    reduced = np.moveaxis(jac[..., kept], -2, -3)  # (..., C, m, n - k)
    singular = np.linalg.svd(reduced, compute_uv=False)
    full = np.linalg.svd(jac, compute_uv=False)
    rho = np.prod(singular / full[..., None, :], axis=-1)
    return singular[..., -1], rho


def _measured(jac, m, n, failures, joints, length_scale, method, rho_bound, evidence) -> OptimalJacobian:
    """Every reported number measured afresh on ``jac`` (numpy float64), not taken from the search."""
    jac = np.asarray(jac, dtype=np.float64)
    sigmas, rho = _reduced_measures(jac, failures)
    k = float(np.min(sigmas))
    norms2 = np.sum(jac * jac, axis=0)
    if joints == "revolute":
        v, w = jac[:3] / length_scale, jac[3:] / length_scale
        sigma2 = n * length_scale**2 / 3
        k_bound = optimal_fault_tolerance(n, m, math.sqrt(sigma2)) if failures == 1 else None
        certificate = {
            "|w| - 1": float(np.max(np.abs(np.linalg.norm(w, axis=0) - 1))),
            "v . w": float(np.max(np.abs(np.sum(v * w, axis=0)))),
        }
    else:
        sigma2 = float(np.trace(jac @ jac.T)) / m
        k_bound = optimal_fault_tolerance(n, m, math.sqrt(sigma2)) if failures == 1 else None
        certificate = {}
    certificate["J J^T / sigma^2 - I"] = float(np.max(np.abs(jac @ jac.T / sigma2 - np.eye(m))))
    certificate["|c_i|^2 / mean - 1"] = float(np.max(np.abs(norms2 / np.mean(norms2) - 1)))
    meets = rho.min() >= rho_bound * (1 - MEET_RTOL)
    if k_bound is not None:
        meets = meets and k >= k_bound * (1 - MEET_RTOL)
    return OptimalJacobian(
        jacobian=jac,
        m=m,
        n=n,
        failures=failures,
        joints=joints,
        length_scale=length_scale,
        method=method,
        k=k,
        k_bound=k_bound,
        rho=rho,
        rho_bound=rho_bound,
        meets_bound=bool(meets),
        certificate=certificate,
        evidence=evidence,
    )


def write_jacobian(result: OptimalJacobian, path) -> pathlib.Path:
    """Write ``result`` as JSON (:meth:`OptimalJacobian.to_dict`); :func:`read_jacobian` reads it back."""
    path = pathlib.Path(path)
    if path.suffix.lower() != ".json":
        raise ValueError(f"path must end in .json, got {str(path)!r}")
    path.write_text(json.dumps(result.to_dict(), indent=2) + "\n", encoding="utf-8")
    return path


def read_jacobian(path) -> tuple[np.ndarray, float]:
    """``(jacobian (m, n), length_scale)`` from a file of :func:`write_jacobian`.

    ``ftws.arm_from_jacobian(jacobian, length_scale=length_scale)`` then
    builds the arm of a revolute one.
    """
    path = pathlib.Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ValueError(f"Jacobian file {path}: cannot read it as JSON ({exc})") from None
    if not isinstance(doc, dict) or doc.get("kind") != FILE_KIND or "jacobian" not in doc:
        raise ValueError(f"Jacobian file {path}: not a file of ftws design (no kind {FILE_KIND!r} and jacobian)")
    jac = np.asarray(doc["jacobian"], dtype=np.float64)
    if jac.ndim != 2 or not np.all(np.isfinite(jac)):
        raise ValueError(f"Jacobian file {path}: jacobian must be a finite m x n table, got shape {jac.shape}")
    return jac, float(doc.get("length_scale", 1.0))
