"""The strategy registry: each name to its unit.

A strategy is a unit with a ``name`` and a ``command`` method (base.Strategy), one module each;
adding one is a new module, one entry in ``_UNITS`` and its name appended to
``ebus_bcu.strategy_names.STRATEGIES`` (the DBC value of the ``Strategy`` signals,
BCU_MotorTorqueRequest and BCU_Status, VAL_ table in ebus.dbc): append, never reorder. The
registry refuses to load if the two disagree.

Each unit is written once, as row code (strategies/base.py); `strategy_row` runs the one in
effect by its DBC code: the entry of the compiled step.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ebus_bcu.strategies.base import Strategy
from ebus_bcu.strategies.friction_only import FrictionOnly, friction_only_row
from ebus_bcu.strategies.no_abs import NoAbs, no_abs_row
from ebus_bcu.strategies.proposed import Proposed, proposed_row
from ebus_bcu.strategies.proposed_plus import ProposedPlus, proposed_plus_row
from ebus_bcu.strategies.regen_only import RegenOnly, regen_only_row
from ebus_bcu.strategy_names import FALLBACK_STRATEGY, STRATEGIES

if TYPE_CHECKING:
    from ebus_bcu.params import BcuParams

_UNITS: tuple[Strategy, ...] = (Proposed(), FrictionOnly(), RegenOnly(), NoAbs(), ProposedPlus())

#: name -> strategy unit
REGISTRY: dict[str, Strategy] = {unit.name: unit for unit in _UNITS}
if tuple(REGISTRY) != STRATEGIES:  # the names the parameters offer are the units, in DBC order
    raise RuntimeError(
        f"strategy units {tuple(REGISTRY)} differ from ebus_bcu.strategy_names {STRATEGIES}"
    )
#: DBC value of the ``Strategy`` signals
STRATEGY_CODE: dict[str, int] = {name: code for code, name in enumerate(STRATEGIES)}


#: the units' DBC codes, for `strategy_row`
PROPOSED = STRATEGY_CODE[Proposed.name]
FRICTION_ONLY = STRATEGY_CODE[FrictionOnly.name]
REGEN_ONLY = STRATEGY_CODE[RegenOnly.name]
NO_ABS = STRATEGY_CODE[NoAbs.name]
PROPOSED_PLUS = STRATEGY_CODE[ProposedPlus.name]


def strategy_row(
    code: int, y: Any, at: int, est: Any, sup: Any, u: Any, p: BcuParams, cmd: Any
) -> None:
    """One cycle of the strategy of DBC code ``code`` on the rows (strategies/base.py): the
    `ControlMemory` row at offset ``at`` of ``y`` read and updated in place, the `Estimate`,
    `Supervision` and `BcuInputs` rows read, every value of the `Command` row ``cmd`` written."""
    if code == PROPOSED:
        proposed_row(y, at, est, sup, u, p, cmd)
    elif code == FRICTION_ONLY:
        friction_only_row(y, at, est, sup, u, p, cmd)
    elif code == REGEN_ONLY:
        regen_only_row(y, at, est, sup, u, p, cmd)
    elif code == NO_ABS:
        no_abs_row(y, at, est, sup, u, p, cmd)
    elif code == PROPOSED_PLUS:
        proposed_plus_row(y, at, est, sup, u, p, cmd)
    else:
        raise ValueError("strategy_row: unknown strategy code")


def get(name: str) -> Strategy:
    """The strategy unit called ``name``; ValueError naming the choices otherwise."""
    try:
        return REGISTRY[name]
    except KeyError:
        raise ValueError(
            f"unknown strategy {name!r}; choose one of {', '.join(STRATEGIES)}"
        ) from None


__all__ = [
    "FALLBACK_STRATEGY",
    "REGISTRY",
    "STRATEGIES",
    "STRATEGY_CODE",
    "Strategy",
    "get",
    "strategy_row",
]
