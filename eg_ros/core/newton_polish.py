"""Newton's method on an active set: a capacity-achieving source refined from a Blahut-Arimoto
iterate.

BA converges linearly at a rate set by how close the best unused input comes to the capacity, which
on the near-degenerate channels of a learnt model means thousands of iterations. The polish here
takes the inputs holding at least ``mass_share`` of the largest mass as an active set, removes
affinely dependent rows (along which I is linear), solves the capacity problem on the set by
Newton's method, and lets inputs whose divergence exceeds the capacity join until the KKT
conditions hold. The caller keeps whichever source has the better bounds, so an answer stays
certified either way.

Compiled with numba: the channels are small (up to 5^T x S) and a polish runs dozens of Newton
steps of a few small-matrix operations each, so in numpy the per-call cost, not the arithmetic, set
its price (a polish took 1-2 ms, the largest share of the lava and state-noise runs' time). The
first call in a fresh checkout compiles the functions and caches the machine code beside this file;
set-up does that once, with the core's other kernels (:func:`eg_ros.core.criteria.compile_kernels`,
about 25 s)."""

from __future__ import annotations

import numpy as np

from .lazy_jit import njit

#: Levenberg-Marquardt damping of the Newton step, relative to the Hessian's largest diagonal
#: entry: where it starts, and where it gives up (the step is then the gradient's, scaled by
#: 1/damping).
DAMPING_START, DAMPING_CAP = 1e-8, 1e4
#: A step blocked by an input's mass before SHORT_STEP of its length is damped first; a step
#: that would empty the input that has just joined goes JOINING_STEP_SHARE of the way to the
#: boundary instead.
SHORT_STEP, JOINING_STEP_SHARE = 1e-2, 0.5
#: Newton stops once the active inputs' divergences agree to this many nats (KKT on the active set:
#: each equals the capacity there). Rounding keeps the steps near 1e-13 for ever on some channels,
#: so waiting for a 1e-14 step alone ran all 50 steps on most of them.
KKT_SPREAD = 1e-13
#: The rows are taken as affinely dependent where a singular value is below RANK_TOLERANCE times
#: the largest. FULL_RANK_MARGIN: the ratio a cheap bound must prove before that SVD is skipped
#: (far above the tolerance and above the Gram matrix's rounding, so the SVD could only have
#: agreed).
#: QR_RANK_MARGIN: the same for the Householder bound tried next, which works on the matrix rather
#: than its Gram matrix (so a ratio of 1e-10 is far above its rounding, about m n eps).
RANK_TOLERANCE, FULL_RANK_MARGIN, QR_RANK_MARGIN = 1e-12, 1e-5, 1e-10
#: The Newton iteration's own arithmetic: reassociation lets LLVM vectorise its short sums, which
#: otherwise wait on every addition. Only the answer's bounds must be exact, and the caller
#: evaluates those with _information.
NEWTON_FASTMATH = {"reassoc", "contract"}
#: A joining input's share is bisected in (0, JOINING_SHARE_MAX], this many times.
JOINING_SHARE_MAX, JOINING_SHARE_BISECTIONS = 0.5, 20


@njit(cache=True)
def _information(
    channel: np.ndarray, neg_entropy: np.ndarray, source: np.ndarray
) -> tuple[float, np.ndarray]:
    """I(source) in nats and the (X,) divergences KL(p(.|x) || q) of one (X, Y) channel;
    ``neg_entropy`` (X,) holds sum_y p log p of each row. The divergence of an unused input that
    reaches an output with q = 0 is infinite (see :func:`_unreached_outputs_diverge`)."""
    # BLAS products, as numpy's and BA's iteration: the caller keeps a polished source by comparing
    # its I with BA's bound to 1e-15, so both must round alike.
    output = source @ channel
    log_output = np.zeros(len(output))
    for y in range(len(output)):
        if output[y] > 0.0:
            log_output[y] = np.log(output[y])
    divergence = neg_entropy - channel @ log_output
    value = source @ divergence
    _unreached_outputs_diverge(channel, output, divergence)
    return value, divergence


@njit(cache=True, fastmath=NEWTON_FASTMATH)
def _active_information(
    rows: np.ndarray, neg_entropy: np.ndarray, source: np.ndarray
) -> tuple[float, np.ndarray]:
    """:func:`_information` on the few active rows of a polish, in plain loops: BLAS's call costs
    more than these products."""
    n, n_outputs = rows.shape
    output = np.zeros(n_outputs)
    for x in range(n):
        mass = source[x]
        for y in range(n_outputs):
            output[y] += mass * rows[x, y]
    log_output = np.zeros(n_outputs)
    for y in range(n_outputs):
        if output[y] > 0.0:
            log_output[y] = np.log(output[y])
    divergence = np.empty(n)
    value = 0.0
    for x in range(n):
        total = neg_entropy[x]
        for y in range(n_outputs):
            total -= rows[x, y] * log_output[y]
        divergence[x] = total
        value += source[x] * total
    _unreached_outputs_diverge(rows, output, divergence)
    return value, divergence


@njit(cache=True)
def _unreached_outputs_diverge(
    channel: np.ndarray, output: np.ndarray, divergence: np.ndarray
) -> None:
    """Set to +inf, in place, the divergence of every input that reaches an output y with q(y) = 0.

    Such an input is unused (a used one would give q(y) > 0), so I, which the caller has computed
    with 0 for these outputs, is right; but max_x KL is an upper bound of the capacity only with
    these terms. Without them a source with exact zeros (a polish's, on a channel with zeros) was
    certified below the capacity: ln 2 for two perfect symbols and an input (0.45, 0.45, 0.1),
    whose capacity is 0.693185."""
    for y in range(len(output)):
        if output[y] == 0.0:
            for x in range(len(divergence)):
                if channel[x, y] > 0.0:
                    divergence[x] = np.inf


@njit(cache=True)
def _distinct_rows(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(first index of each distinct row, (n,) group of every row) of an (n, Y) array, groups
    numbered in order of first appearance. Rows are compared by a fixed projection first, then
    exactly."""
    n_rows, width = rows.shape
    projection = np.empty(width)
    for y in range(width):
        projection[y] = 0.5 + ((y + 1) * 0.6180339887498949) % 1.0
    keys = rows @ projection
    first = np.empty(n_rows, dtype=np.int64)
    group = np.empty(n_rows, dtype=np.int64)
    n_groups = 0
    for i in range(n_rows):
        found = -1
        for g in range(n_groups):
            r = first[g]
            if keys[r] == keys[i]:
                same = True
                for y in range(width):
                    if rows[r, y] != rows[i, y]:
                        same = False
                        break
                if same:
                    found = g
                    break
        if found < 0:
            first[n_groups] = i
            group[i] = n_groups
            n_groups += 1
        else:
            group[i] = found
    return first[:n_groups], group


@njit(cache=True)
def _drop_column(matrix: np.ndarray, column: int) -> np.ndarray:
    kept = np.empty((matrix.shape[0], matrix.shape[1] - 1))
    kept[:, :column] = matrix[:, :column]
    kept[:, column:] = matrix[:, column + 1:]
    return kept


@njit(cache=True)
def _drop_row(matrix: np.ndarray, row: int) -> np.ndarray:
    kept = np.empty((matrix.shape[0] - 1, matrix.shape[1]))
    kept[:row] = matrix[:row]
    kept[row:] = matrix[row + 1:]
    return kept


@njit(cache=True)
def _drop(values, index: int):
    kept = np.empty(len(values) - 1, dtype=values.dtype)
    kept[:index] = values[:index]
    kept[index:] = values[index + 1:]
    return kept


@njit(cache=True)
def _surely_independent(matrix: np.ndarray) -> bool:
    """Whether the n columns of an (m, n) matrix, m >= n, are proven independent with a wide
    margin: its smallest singular value above FULL_RANK_MARGIN times its largest. The proof:
    sigma_min^2 = lambda_min(G) >= 1 / ||L^-1||_F^2 for the Cholesky factor L of G = M^T M, and
    sigma_max^2 <= trace G. False means "not proven", not "dependent". About n^3 / 3 operations on
    the (n, n) Gram matrix, with no LAPACK call."""
    gram = matrix.T @ matrix
    n = len(gram)
    floor = FULL_RANK_MARGIN**2 * np.trace(gram)
    factor = np.zeros((n, n))
    for j in range(n):
        pivot = gram[j, j]
        for k in range(j):
            pivot -= factor[j, k] ** 2
        if not pivot > floor:  # a pivot bounds lambda_min from above: not provable
            return False
        factor[j, j] = np.sqrt(pivot)
        for i in range(j + 1, n):
            value = gram[i, j]
            for k in range(j):
                value -= factor[i, k] * factor[j, k]
            factor[i, j] = value / factor[j, j]
    # ||L^-1||_F^2, column by column of the inverse (forward substitution).
    inverse_norm = 0.0
    column = np.empty(n)
    for c in range(n):
        for i in range(c, n):
            value = 1.0 if i == c else 0.0
            for k in range(c, i):
                value -= factor[i, k] * column[k]
            column[i] = value / factor[i, i]
            inverse_norm += column[i] ** 2
    return 1.0 / inverse_norm > floor


@njit(cache=True, fastmath=NEWTON_FASTMATH)
def _independent_by_qr(matrix: np.ndarray) -> bool:
    """Whether the n columns of an (m, n) matrix, m >= n, are proven independent with a wide
    margin: sigma_min above QR_RANK_MARGIN times its Frobenius norm, which bounds sigma_max.

    The proof: Householder's R is exactly that of the matrix plus an error E with ||E||_F about m
    n eps ||matrix||_F (backward stability), and sigma_min(R) >= 1 / ||R^-1||_F, so sigma_min >=
    1 / ||R^-1||_F - ||E||_F. False means "not proven", not "dependent". About 2 m n^2
    operations, with no LAPACK call (an SVD of this size costs several times more)."""
    m, n = matrix.shape
    work = matrix.copy()
    size = np.sqrt((matrix * matrix).sum())
    if not size > 0.0:
        return False
    reflector = np.empty(m)
    for k in range(n):
        norm = 0.0
        for i in range(k, m):
            norm += work[i, k] * work[i, k]
        norm = np.sqrt(norm)
        if not norm > 0.0:
            return False
        alpha = -norm if work[k, k] >= 0.0 else norm
        length = 0.0
        for i in range(k, m):
            reflector[i] = work[i, k]
        reflector[k] -= alpha
        for i in range(k, m):
            length += reflector[i] * reflector[i]
        work[k, k] = alpha
        for j in range(k + 1, n):
            dot = 0.0
            for i in range(k, m):
                dot += reflector[i] * work[i, j]
            factor = 2.0 * dot / length
            for i in range(k, m):
                work[i, j] -= factor * reflector[i]
    # ||R^-1||_F^2, column by column of the inverse (back substitution).
    inverse_norm = 0.0
    column = np.empty(n)
    for c in range(n):
        for i in range(c, -1, -1):
            value = 1.0 if i == c else 0.0
            for k in range(i + 1, c + 1):
                value -= work[i, k] * column[k]
            column[i] = value / work[i, i]
            inverse_norm += column[i] ** 2
    return 1.0 / np.sqrt(inverse_norm) > QR_RANK_MARGIN * size


@njit(cache=True)
def _without_dependent_rows(
    channel: np.ndarray, neg_entropy: np.ndarray, active: np.ndarray, source: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """While the active rows are affinely dependent, move the source along a direction that keeps
    the output (hence every divergence) fixed and does not lower I, until an input's mass reaches
    0, and drop it.

    One SVD finds the null space {n : n W_A = 0, sum n = 0}; each drop then removes one dimension
    from it by elimination, so k dependent rows cost one SVD and k small updates. Returns (active,
    source)."""
    n = len(active)
    if n < 2:
        return active, source
    rows = channel[active]
    n_outputs = rows.shape[1]
    constraints = np.ones((n_outputs + 1, n))
    constraints[:n_outputs] = rows.T
    if n <= n_outputs + 1 and (
        _surely_independent(constraints) or _independent_by_qr(constraints)
    ):
        # The usual case (well-conditioned constraints): the SVD below would find no null space,
        # and costs far more than this test.
        return active, source / source.sum()
    # vt is (n, n) either way while there are at least n constraints; the thin SVD skips the (Y+1,
    # Y+1) U.
    _, singular, vt = np.linalg.svd(constraints, n > n_outputs + 1)
    rank = 0
    for value in singular:
        if value > RANK_TOLERANCE * singular[0]:
            rank += 1
    null = np.ascontiguousarray(vt[rank:])  # (k, n), orthonormal rows
    # Along the null space the output is fixed, so the divergences are too: I is linear there.
    _, divergence = _information(rows, neg_entropy[active], source)
    source = source.copy()
    while null.shape[0] > 0:
        direction = null.T @ (null @ divergence)
        if np.abs(direction).max() < 1e-14:
            direction = null[0].copy()  # I is flat here: any dependent input may go
        if not (direction < 0).any():
            direction = -direction
        hit, ratio = -1, np.inf
        for i in range(len(direction)):
            if direction[i] < 0 and -source[i] / direction[i] < ratio:
                hit, ratio = i, -source[i] / direction[i]
        source = np.maximum(source + ratio * direction, 0.0)
        source[hit] = 0.0
        # The null space of the remaining inputs: combinations of the rows with no weight on
        # ``hit``.
        column = null[:, hit].copy()
        pivot = int(np.argmax(np.abs(column)))
        if abs(column[pivot]) > 1e-14:
            null = _drop_row(null - np.outer(column / column[pivot], null[pivot]), pivot)
        null = _drop_column(null, hit)
        active, source, divergence = _drop(active, hit), _drop(source, hit), _drop(divergence, hit)
        if null.shape[0] > 0:
            q, _ = np.linalg.qr(np.ascontiguousarray(null.T))
            null = np.ascontiguousarray(q.T)  # orthonormal again
    return active, source / source.sum()


@njit(cache=True, fastmath=NEWTON_FASTMATH)
def _curvature(rows: np.ndarray, source: np.ndarray) -> tuple[np.ndarray, float]:
    """(n, n) minus the Hessian of I at ``source`` on the (n, Y) active rows,
    sum_y p(y|x) p(y|x') / q(y), and its largest diagonal entry."""
    n, n_outputs = rows.shape
    inverse_output = np.zeros(n_outputs)
    for y in range(n_outputs):
        total = 0.0
        for x in range(n):
            total += source[x] * rows[x, y]
        if total > 0.0:
            inverse_output[y] = 1.0 / total
    curvature = np.empty((n, n))
    scale = 0.0
    for i in range(n):
        for j in range(i + 1):
            total = 0.0
            for y in range(n_outputs):
                total += rows[i, y] * rows[j, y] * inverse_output[y]
            curvature[i, j] = total
            curvature[j, i] = total
        scale = max(scale, curvature[i, i])
    return curvature, scale


@njit(cache=True, fastmath=NEWTON_FASTMATH)
def _kkt_step(
    curvature: np.ndarray, divergence: np.ndarray, damping: float
) -> tuple[np.ndarray, bool]:
    """Newton's step (n,) on the simplex: (M + damping I) s = divergence - lambda, sum s = 0, for
    the (n, n) ``curvature`` M, by Cholesky; False where a pivot is not positive."""
    n = len(divergence)
    factor = np.zeros((n, n))
    for j in range(n):
        pivot = curvature[j, j] + damping
        for k in range(j):
            pivot -= factor[j, k] * factor[j, k]
        if not pivot > 0.0:
            return np.zeros(n), False
        root = np.sqrt(pivot)
        factor[j, j] = root
        for i in range(j + 1, n):
            value = curvature[i, j]
            for k in range(j):
                value -= factor[i, k] * factor[j, k]
            factor[i, j] = value / root
    # M^-1 divergence and M^-1 1, by forward then back substitution.
    solutions = np.empty((2, n))
    for r in range(2):
        column = solutions[r]
        for i in range(n):
            value = divergence[i] if r == 0 else 1.0
            for k in range(i):
                value -= factor[i, k] * column[k]
            column[i] = value / factor[i, i]
        for i in range(n - 1, -1, -1):
            value = column[i]
            for k in range(i + 1, n):
                value -= factor[k, i] * column[k]
            column[i] = value / factor[i, i]
    multiplier = solutions[0].sum() / solutions[1].sum()
    return solutions[0] - multiplier * solutions[1], True


@njit(cache=True, fastmath=NEWTON_FASTMATH)
def _joining_share(rows: np.ndarray, neg_entropy: np.ndarray, source: np.ndarray) -> float:
    """The share t of the joining input, the last of the (n, Y) ``rows``, on the segment from
    ``source`` (n,), whose last mass is 0, to that input alone: a point where I still rises, found
    by bisecting the sign of dI/dt = D_last - sum_x source_x D_x (I is concave along the segment,
    and rises at t = 0 since the input's divergence beats the capacity). So I at the start of
    the next round exceeds this round's, and no pair of inputs can take turns for ever."""
    n = len(source)
    low, high = 0.0, JOINING_SHARE_MAX
    trial = np.empty(n)
    for _ in range(JOINING_SHARE_BISECTIONS):
        middle = 0.5 * (low + high)
        for x in range(n - 1):
            trial[x] = (1.0 - middle) * source[x]
        trial[n - 1] = middle
        _, divergence = _active_information(rows, neg_entropy, trial)
        slope = divergence[n - 1]
        for x in range(n - 1):
            slope -= source[x] * divergence[x]
        if slope > 0.0:
            low = middle
        else:
            high = middle
    return low if low > 0.0 else JOINING_SHARE_MAX * 0.5 ** JOINING_SHARE_BISECTIONS


@njit(cache=True)
def _more_damping(damping: float, scale: float) -> float:
    """The next Levenberg-Marquardt damping: ten times the last, starting at DAMPING_START of the
    Hessian's largest diagonal entry ``scale``."""
    return max(10.0 * damping, DAMPING_START * scale)


@njit(cache=True)
def _polish_source(
    channel: np.ndarray,
    neg_entropy: np.ndarray,
    source: np.ndarray,
    mass_share: float = 0.01,
    rounds: int = 32,
    newton_steps: int = 50,
) -> np.ndarray:
    """A capacity-achieving source (X,) of one (X, Y) channel, refined from a Blahut-Arimoto
    iterate (X,) (see the module docstring); ``neg_entropy`` (X,) holds sum_y p log p of each row.
    """
    peak = source.max()
    active = np.flatnonzero(source >= mass_share * peak)
    # Identical rows are one input: keep the first of each, holding their mass.
    first, group = _distinct_rows(channel[active])
    p = np.zeros(len(first))
    for i in range(len(group)):
        p[group[i]] += source[active[i]]
    active = active[first]
    limit = channel.shape[1] + 1
    if len(active) > limit:
        # More inputs than outputs + 1 are affinely dependent for sure, and removing them one by
        # one costs an SVD of the whole set and a QR per input, which grows with the spread of
        # the source. Some capacity-achieving source uses at most as many inputs as there are
        # outputs, so the heaviest of them start, and the others may join.
        heaviest = np.argsort(-p, kind="mergesort")[:limit]
        active, p = active[heaviest], p[heaviest]
    p = p / p.sum()
    polished = source.copy()
    joining = -1  # the input that joined this round (a state index)
    for _ in range(rounds):
        # Independent rows stay independent as inputs leave; only a joining input can make them
        # dependent.
        active, p = _without_dependent_rows(channel, neg_entropy, active, p)
        damping = 0.0
        # The rows, I and divergences of the current iterate, carried from one Newton step to the
        # next (an input whose mass reaches 0 leaves the output, hence every other divergence,
        # unchanged).
        rows, negative = channel[active], neg_entropy[active]
        value, divergence = _active_information(rows, negative, p)
        for _ in range(newton_steps):
            n = rows.shape[0]
            curvature, scale = _curvature(rows, p)
            step, solved = _kkt_step(curvature, divergence, damping)
            if not solved:
                system = np.zeros((n + 1, n + 1))
                system[:n, :n] = -curvature
                system[:n, n] = -1.0
                system[n, :n] = 1.0
                for i in range(n):
                    system[i, i] -= damping
                right = np.zeros(n + 1)
                right[:n] = -divergence
                solved = True
                try:
                    step = np.linalg.solve(system, right)[:n]
                except Exception:  # a singular system (numba raises LinAlgError)
                    solved = False
            if not solved or not np.isfinite(step).all():
                # Damping makes the system regular (the Hessian is negative semidefinite).
                if damping < DAMPING_CAP * scale:
                    damping = _more_damping(damping, scale)
                    continue
                return polished
            # The longest step (at most Newton's) that keeps every mass >= 0; then halve while I
            # falls.
            size, hit = 1.0, -1
            ratio = np.inf
            for i in range(n):
                if step[i] < 0 and -p[i] / step[i] < ratio:
                    hit, ratio = i, -p[i] / step[i]
            if hit >= 0 and ratio >= 1.0:
                hit = -1
            elif hit >= 0:
                size = ratio
            if hit >= 0 and ratio < SHORT_STEP and damping < DAMPING_CAP * scale:
                # Near-dependent rows make Newton's step long along an almost flat direction, so
                # that an input's mass blocks it after a sliver of its length, and the step would
                # empty that input for almost no gain in I. Damping turns the step towards the
                # gradient (Levenberg-Marquardt).
                damping = _more_damping(damping, scale)
                continue
            if hit >= 0 and active[hit] == joining:
                # Emptying the input that has just joined would repeat the same join every round,
                # and leave BA, which cannot revive a mass of 0, a source without an input whose
                # divergence exceeds the capacity: a gap that never closes. The step stops short
                # of the boundary instead (the fraction-to-the-boundary rule of interior-point
                # methods).
                size, hit = JOINING_STEP_SHARE * ratio, -1
            damping /= 10.0
            while True:
                trial = p + size * step
                if hit >= 0:
                    trial[hit] = 0.0
                trial = np.maximum(trial, 0.0)
                trial /= trial.sum()
                trial_value, trial_divergence = _active_information(rows, negative, trial)
                if trial_value >= value - 1e-15 or size < 1e-12:
                    break
                size, hit = size / 2, -1
            keep = trial > 0
            if keep.all():
                p, value, divergence = trial, trial_value, trial_divergence
            else:
                active, rows, negative = active[keep], rows[keep], negative[keep]
                p, value, divergence = trial[keep], trial_value, trial_divergence[keep]
            if hit < 0 and (
                np.abs(size * step).max() < 1e-14
                or divergence.max() - divergence.min() <= KKT_SPREAD
            ):
                break
        polished = np.zeros(len(source))
        polished[active] = p
        capacity, divergence = _information(channel, neg_entropy, polished)
        joining, worst = -1, -np.inf
        in_set = np.zeros(len(source), dtype=np.bool_)
        in_set[active] = True
        for x in range(len(source)):
            if not in_set[x] and divergence[x] > capacity + 1e-14 and divergence[x] > worst:
                joining, worst = x, divergence[x]
        if joining < 0:
            break
        grown = np.empty(len(active) + 1, dtype=np.int64)
        grown[:-1], grown[-1] = active, joining
        weights = np.zeros(len(p) + 1)
        weights[:-1] = p
        share = _joining_share(channel[grown], neg_entropy[grown], weights)
        weights[:-1], weights[-1] = p * (1 - share), share
        active, p = grown, weights
    return polished


def _float_array(values: np.ndarray) -> np.ndarray:
    # One compiled version serves every call: numba compiles anew (seconds) for each array layout
    # and dtype.
    return np.ascontiguousarray(values, dtype=np.float64)


def information(
    channel: np.ndarray, neg_entropy: np.ndarray, source: np.ndarray
) -> tuple[float, np.ndarray]:
    """I(source) in nats and the (X,) divergences KL(p(.|x) || q) of one (X, Y) channel;
    ``neg_entropy`` (X,) holds sum_y p log p of each row."""
    value, divergence = _information(
        _float_array(channel), _float_array(neg_entropy), _float_array(source)
    )
    return float(value), divergence


def polish_source(
    channel: np.ndarray,
    neg_entropy: np.ndarray,
    source: np.ndarray,
    mass_share: float | None = None,
    rounds: int | None = None,
    newton_steps: int | None = None,
) -> np.ndarray:
    """A capacity-achieving source (X,) of one (X, Y) channel, refined from a Blahut-Arimoto
    iterate ``source`` (X,) by Newton's method on an active set (see the module docstring);
    ``neg_entropy`` (X,) holds sum_y p log p of each row. ``rounds`` bounds the inputs that may
    join, ``newton_steps`` the steps per round; None keeps the kernel's default."""
    arrays = (_float_array(channel), _float_array(neg_entropy), _float_array(source))
    if mass_share is None and rounds is None and newton_steps is None:
        # The call of the compiled BA loop, whose machine code set-up caches: any other argument
        # types compile anew, for about half a minute.
        return _polish_source(*arrays)
    defaults = _polish_source.py_func.__defaults__
    given = (mass_share, rounds, newton_steps)
    mass_share, rounds, newton_steps = (d if g is None else g for g, d in zip(given, defaults))
    return _polish_source(*arrays, float(mass_share), int(rounds), int(newton_steps))
