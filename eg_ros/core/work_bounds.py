"""Bounds on the work and memory of one request, checked before anything is computed.

Every input that sizes work or memory (a horizon, try-outs, batches, a probe, a landscape) is held
against one of these bounds by comparing logarithms: the big number is never built. A**T at
T = 2**40 has about 7.7e11 digits, and computing it to compare it froze a node for good.
docs/DESIGN.md lists every bound and the parameter or field it applies to."""

from __future__ import annotations

import math

from eg_ros.settings import MAX_SEQUENCES

#: The most hypothetical next states one gains request may carry (its probe) or draw (predictive
#: mode): candidates x draws x steps. 32 MiB as int64; the widest default request (the sequence
#: objective at T = 2, 10 try-outs) carries 500.
MAX_HYPOTHETICAL_STATES = 1 << 22
#: The most transitions one gridworld/transitions answer carries (a request for more gets these;
#: the caller asks again from where the answer ends).
MAX_TRANSITIONS_PER_ANSWER = 10_000
#: The most Blahut-Arimoto work of one landscape, in iterations x inputs x outputs summed over
#: the states' channels: about a second or two of one core. Its per-channel iterations shrink to
#: fit; a landscape that cannot give every channel MIN_LANDSCAPE_ITERATIONS is refused.
LANDSCAPE_WORK_BUDGET = 1e9
MIN_LANDSCAPE_ITERATIONS = 20


class WorkTooLargeError(ValueError):
    """An input that would make a request's work or memory exceed its bound; the message names the
    bound and what to change."""


def product_at_most(limit: float, *powers: tuple[int, int]) -> int | None:
    """The product of ``base**exponent`` over (base, exponent) ``powers`` if it is at most
    ``limit``, else None. Costs a logarithm per factor: an exponent is raised only once the
    logarithms show that the product is near ``limit`` or below it."""
    logarithm = 0.0
    for base, exponent in powers:
        if base < 0 or exponent < 0:
            raise ValueError(f"{base}**{exponent}: bases and exponents must be >= 0")
        if base == 0 and exponent > 0:
            return 0 if limit >= 0 else None
        if base > 1:
            logarithm += exponent * math.log(base)
    if logarithm > math.log(max(limit, 1.0)) + 1.0:
        return None
    product = 1
    for base, exponent in powers:
        product *= base**exponent
    return product if product <= limit else None


def power_text(base: int, exponent: int) -> str:
    """``base^exponent``, with its value where that is short: for a message about a bound."""
    value = product_at_most(1e12, (base, exponent))
    return f"{base}^{exponent}" + ("" if value is None else f" = {value}")


def gib_text(log_bytes: float) -> str:
    """A size given by its natural logarithm in bytes, in GiB, for a message about a bound."""
    log_gib = log_bytes - math.log(1024**3)
    if log_gib < math.log(1e6):
        return f"{math.exp(log_gib):.3g} GiB"
    return f"10^{log_gib / math.log(10):.0f} GiB"


def sequence_count(n_actions: int, horizon: int) -> int:
    """A**T, the action sequences of length ``horizon``; WorkTooLargeError beyond MAX_SEQUENCES."""
    if int(horizon) != horizon or horizon < 1:
        raise ValueError(f"horizon = {horizon} must be a whole number >= 1")
    count = product_at_most(MAX_SEQUENCES, (n_actions, int(horizon)))
    if count is None:
        raise WorkTooLargeError(
            f"horizon {horizon} means {power_text(n_actions, int(horizon))} action sequences,"
            f" more than the {MAX_SEQUENCES} a request may enumerate; use a shorter horizon"
        )
    return count


def check_hypothetical_states(
    n_actions: int, candidate_length: int, draws: int, length: int
) -> int:
    """The candidates (A**candidate_length) of a request whose candidates x ``draws`` x ``length``
    hypothetical states fit MAX_HYPOTHETICAL_STATES; WorkTooLargeError naming the bound
    otherwise."""
    total = product_at_most(
        MAX_HYPOTHETICAL_STATES, (n_actions, int(candidate_length)), (int(draws), 1), (length, 1)
    )
    if total is None:
        raise WorkTooLargeError(
            f"{power_text(n_actions, int(candidate_length))} candidates x {draws} try-outs x"
            f" {length} steps are more than the {MAX_HYPOTHETICAL_STATES} hypothetical states a"
            " request may carry; use fewer samples or batches, or a shorter horizon"
        )
    return n_actions**candidate_length


def fits_every_state(n_states: int, n_actions: int, horizon: int) -> bool:
    """Whether a landscape's channels composed over every state (``n_states`` outputs each) fit
    its work bound; where they do not, they are composed on the states each reaches instead, which
    gives the same capacities at more cost per unit of work."""
    floor = LANDSCAPE_WORK_BUDGET / MIN_LANDSCAPE_ITERATIONS
    return product_at_most(floor, (n_actions, int(horizon)), (n_states, 2)) is not None


def landscape_iterations(
    n_states: int, n_actions: int, channel_states: int, horizon: int, max_iterations: int
) -> int:
    """Blahut-Arimoto iterations per channel of a landscape of ``n_states`` channels of A**T
    inputs x ``channel_states`` outputs: ``max_iterations``, or fewer where LANDSCAPE_WORK_BUDGET
    binds; WorkTooLargeError where it leaves fewer than MIN_LANDSCAPE_ITERATIONS."""
    floor = LANDSCAPE_WORK_BUDGET / MIN_LANDSCAPE_ITERATIONS
    size = product_at_most(floor, (n_actions, int(horizon)), (n_states, 1), (channel_states, 1))
    if size is None:
        raise WorkTooLargeError(
            f"a landscape at horizon {horizon} on {n_states} states composes {n_states} channels"
            f" of {power_text(n_actions, int(horizon))} sequences x {channel_states} states: more"
            f" than its work bound ({LANDSCAPE_WORK_BUDGET:.0e} iterations x inputs x outputs,"
            f" {MIN_LANDSCAPE_ITERATIONS} iterations each) allows; use a shorter horizon"
        )
    return max(1, min(int(max_iterations), int(LANDSCAPE_WORK_BUDGET // size)))
