"""Local fault-tolerance measures of one Jacobian: reduced sigma_min, K_k, relative manipulability.

For k locked joints there are C(n, k) failure sets F, in
``itertools.combinations(range(n), k)`` order.  The reduced Jacobian ^F J
drops the columns in F; ^F sigma_m is its smallest singular value and
K_k = min_F ^F sigma_m.

The closed forms share work between failure sets: every quantity they need
is a sum, over the *kept* columns (or pairs, or triples of kept columns), of
a per-column (pair, triple) term.  So the terms are computed once per
configuration and each failure set is one row of a 0/1 mask matrix; a
matmul then gives all sets at once.  Because every term is a square (a
Binet-Cauchy expansion), the sums have no cancellation and the smallest
singular value keeps full *relative* accuracy near singularities, where the
textbook ``lambda_min = tr/2 - sqrt(...)`` loses it.

The package, by concept: :mod:`~ftws.kernel.measures.combinatorics` (failure sets and masks),
:mod:`~ftws.kernel.measures.minors` (squared minors), :mod:`~ftws.kernel.measures.closed_forms` (m = 2, 3),
:mod:`~ftws.kernel.measures.gram` (m >= 4), :mod:`~ftws.kernel.measures.columns` (the kinematics once, then
the kernel of its m), :mod:`~ftws.kernel.measures.policy` (dtype and chunks), :mod:`~ftws.kernel.measures.scaling`
(powers of two that keep a kernel in range), :mod:`~ftws.kernel.measures.traces` and
:mod:`~ftws.kernel.measures.batched` (the public functions and their jitted cores).  Every public name is
re-exported here, so ``ftws.kernel.measures.NAME`` works for each; a private (``_name``) one stays in its
module, used only inside this package.

Shapes in the docstrings: ``(*batch, n)`` an array with any leading batch shape, ``n x m x (*batch)`` the
column form (a list of n tuples of m arrays, each broadcastable to the batch), C = C(n, k) failure sets.
"""

from ftws.kernel.measures.batched import fault_tolerance as fault_tolerance
from ftws.kernel.measures.batched import fault_tolerance_of as fault_tolerance_of
from ftws.kernel.measures.batched import reduced_sigmas as reduced_sigmas
from ftws.kernel.measures.batched import reduced_sigmas_of as reduced_sigmas_of
from ftws.kernel.measures.batched import relative_manipulability as relative_manipulability
from ftws.kernel.measures.batched import relative_manipulability_of as relative_manipulability_of
from ftws.kernel.measures.batched import singular_values as singular_values
from ftws.kernel.measures.columns import columns_of as columns_of
from ftws.kernel.measures.columns import fault_tolerance_and_tip as fault_tolerance_and_tip
from ftws.kernel.measures.columns import fault_tolerance_columns as fault_tolerance_columns
from ftws.kernel.measures.columns import jacobian_columns_once as jacobian_columns_once
from ftws.kernel.measures.columns import reduced_sigma_min_columns as reduced_sigma_min_columns
from ftws.kernel.measures.columns import reduced_sigma_min_single as reduced_sigma_min_single
from ftws.kernel.measures.columns import reduced_sigmas_and_tip as reduced_sigmas_and_tip
from ftws.kernel.measures.columns import relative_manipulability_single as relative_manipulability_single
from ftws.kernel.measures.combinatorics import failure_label as failure_label
from ftws.kernel.measures.combinatorics import failure_sets as failure_sets
from ftws.kernel.measures.combinatorics import keep_masks as keep_masks
from ftws.kernel.measures.gram import DETERMINANT_BELOW as DETERMINANT_BELOW
from ftws.kernel.measures.gram import JACOBI_SWEEPS as JACOBI_SWEEPS
from ftws.kernel.measures.gram import SECULAR_STEPS as SECULAR_STEPS
from ftws.kernel.measures.policy import CPU_CHUNK_GRAM as CPU_CHUNK_GRAM
from ftws.kernel.measures.policy import cpu_chunk_limit as cpu_chunk_limit
from ftws.kernel.measures.policy import kernel_dtype as kernel_dtype
from ftws.kernel.measures.policy import precision as precision
from ftws.kernel.measures.policy import uses_lapack as uses_lapack
from ftws.kernel.measures.scaling import unit_robot as unit_robot
from ftws.kernel.measures.traces import counting as counting
from ftws.kernel.measures.traces import structure_only as structure_only
from ftws.kernel.measures.traces import traced as traced
