"""Randomisation: one participant's plan (block order, trial orders, A/B sides, choice order).

Pure: no Flask, no database. ``plans`` draws a participant's whole plan from a stored seed;
``constrained_order`` orders the trials of one block under ``max_run`` constraints (the search
lives there alone); ``counterbalancing`` rotates block order, choice order and A/B sides across
participants and balances lists.
"""

from avlab_core.design.constrained_order import PlanError, max_run_length, order_block
from avlab_core.design.counterbalancing import (
    balance_ab,
    balanced_latin_square,
    choose_list,
    counterbalanced_order,
    new_seed,
)
from avlab_core.design.plans import (
    Plan,
    PlanItem,
    build_plan,
    counterbalancing_schemes,
    participants_for_balance,
)

__all__ = [
    "Plan",
    "PlanError",
    "PlanItem",
    "balance_ab",
    "balanced_latin_square",
    "build_plan",
    "choose_list",
    "counterbalancing_schemes",
    "participants_for_balance",
    "counterbalanced_order",
    "max_run_length",
    "new_seed",
    "order_block",
]
