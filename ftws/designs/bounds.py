"""The best local fault tolerance any m x n Jacobian can have: the bounds optimal designs are measured against.

For an m x n Jacobian J of rank m and a failure set F of k columns, the
relative manipulability is ^F rho = sqrt(det(^F J ^F J^T) / det(J J^T)).  By
the Binet-Cauchy formula, the squared ^F rho summed over all C(n, k) failure
sets is C(n - m, k) whatever the geometry, so the worst case can be at most
the equal share: min_F ^F rho <= sqrt(C(n - k, m) / C(n, m)), with equality
exactly when every set keeps the same rho.

For one failure and an isotropic J (J J^T = sigma^2 I), removing column i
leaves ^i sigma_m^2 = sigma^2 - |c_i|^2; as the column norms sum to
m sigma^2, the worst failure keeps at most K_1 = sigma sqrt((n - m) / n),
with equality exactly when every column has norm sigma sqrt(m / n).  These
are the values serial arms (joints) and parallel platforms (struts) are
both compared with: a strut failure removes a column of J = M^T.
"""

from __future__ import annotations

import math

from ftws.validation import as_count, failure_count, finite_number


def _check(n, m, k) -> tuple[int, int, int]:
    n, m = as_count("n", n, minimum=1), as_count("m", m, minimum=1)
    if n <= m:
        raise ValueError(f"n must exceed m (a redundant Jacobian), got n={n}, m={m}")
    # with more than n - m failures, rank m is lost for sure
    return n, m, failure_count(k, n, m, f"a {m} x {n} Jacobian")


def optimal_relative_manipulability(n: int, m: int, failures: int = 1) -> float:
    """The largest worst-case relative manipulability after ``failures`` failures: sqrt(C(n - k, m) / C(n, m)).

    ``n`` joints (or struts), ``m`` task coordinates (6 for a full pose),
    1 <= ``failures`` = k <= n - m.  Met with equality exactly when every
    failure set of size k keeps the same relative manipulability (equal fault
    tolerance).  For m = 6: 0.378 (n = 7, k = 1), 0.5 (n = 8, k = 1),
    0.189 (n = 8, k = 2), 0.577 (n = 9, k = 1).
    """
    n, m, k = _check(n, m, failures)
    return math.sqrt(math.comb(n - k, m) / math.comb(n, m))


def optimal_fault_tolerance(n: int, m: int, sigma: float = 1.0) -> float:
    """The largest K_1 of an isotropic m x n Jacobian with singular values ``sigma``: sigma sqrt((n - m) / n).

    K_1 is the worst-case smallest singular value after one failure.  Met
    exactly by equal column norms (an equal-norm tight frame).
    """
    n, m, _ = _check(n, m, 1)
    return finite_number("sigma", sigma, above=0) * math.sqrt((n - m) / n)
