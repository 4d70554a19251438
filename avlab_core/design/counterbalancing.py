"""Counterbalancing across participants: block order, choice order, A/B sides, lists.

Block order and choice order use the rows of a balanced Latin square (Williams design); the A/B
sides of pairwise trials alternate across participants and across pairs. The schemes are
*crossed*, not confounded: the participant index is read as a mixed-radix number whose digits
select each scheme's row (``crossed_rows``), so over ``complete_set`` consecutive participants
every combination of rows occurs exactly once, and each scheme on its own is balanced over
every run of (its period x the periods before it) participants. Rotating every scheme on the
same index would tie, e.g., choice order 2 to block order 2 for everybody.
"""

from __future__ import annotations

import secrets
from collections.abc import Mapping, Sequence

# --- counterbalancing and A/B sides ------------------------------------------------------------


def balance_ab(
    pair_ids: Sequence[str], stimuli: Mapping[str, tuple[str, str]], participant_index: int
) -> dict[str, str]:
    """Return pair id -> the stimulus shown first, balanced across participants and pairs.

    Pair ``j`` (in definition order) shows stimulus ``(participant_index + j) % 2`` first: over
    any 2k consecutive participants each stimulus is first k times, and within one participant
    the first side alternates from pair to pair.
    """
    return {
        pair_id: stimuli[pair_id][(participant_index + j) % 2] for j, pair_id in enumerate(pair_ids)
    }


def crossed_rows(periods: Sequence[int], participant_index: int) -> tuple[int, ...]:
    """Return each scheme's row for this participant: the digits of the index in mixed radix.

    Scheme ``k`` takes row ``(participant_index // prod(periods[:k])) % periods[k]``.
    """
    rows = []
    stride = 1
    for period in periods:
        if period < 1:
            raise ValueError(f"a counterbalancing period must be at least 1, not {period}")
        rows.append((participant_index // stride) % period)
        stride *= period
    return tuple(rows)


def complete_set(periods: Sequence[int]) -> int:
    """Return how many participants complete the crossed balance (the product of the periods)."""
    n = 1
    for period in periods:
        n *= period
    return n


def latin_rows(n: int) -> int:
    """Return how many rows the balanced Latin square over ``n`` items has."""
    return n if n % 2 == 0 else 2 * n


def balanced_latin_square(n: int) -> list[list[int]]:
    """Return the rows of a Williams design over items ``0..n-1``.

    Every row is a permutation and every item takes every position equally often. For even
    ``n`` there are ``n`` rows and each item immediately precedes each other item exactly once;
    for odd ``n`` the ``n`` rows are followed by their reverses (``2n`` rows), each ordered
    neighbour pair then occurring exactly twice.
    """
    if n < 1:
        raise ValueError(f"a Latin square needs at least one item, not {n}")
    # First row 0, 1, n-1, 2, n-2, ...: its successive differences are all distinct mod n
    # (for even n), so the cyclic shifts give each ordered pair as neighbours once.
    first = [0]
    low, high = 1, n - 1
    while len(first) < n:
        first.append(low)
        low += 1
        if len(first) < n:
            first.append(high)
            high -= 1
    rows = [[(item + shift) % n for item in first] for shift in range(n)]
    if n % 2:
        rows += [row[::-1] for row in rows]
    return rows


def counterbalanced_order(items: Sequence[str], participant_index: int) -> tuple[str, ...]:
    """Return ``items`` in the order of balanced-Latin-square row ``participant_index % rows``.

    ``participant_index`` may be a scheme's row from ``crossed_rows``.
    """
    if not items:
        return ()
    rows = balanced_latin_square(len(items))
    return tuple(items[i] for i in rows[participant_index % len(rows)])


def choose_list(list_ids: Sequence[str], load: Mapping[str, int]) -> str:
    """Return the list with the fewest participants (completed plus recently started).

    Ties go to the list that comes first in ``list_ids`` (definition order); a list missing
    from ``load`` counts as 0.
    """
    if not list_ids:
        raise ValueError("there is no list to choose from")
    return min(enumerate(list_ids), key=lambda item: (load.get(item[1], 0), item[0]))[1]


def new_seed() -> int:
    """Return a fresh 63-bit seed (fits a signed 64-bit column) from the OS's secure source."""
    return secrets.randbits(63)
