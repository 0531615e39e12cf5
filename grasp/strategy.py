"""Strategy injection: "where <condition> prefer <action> by <amount>".

A condition is comparisons of named state variables (grasp.state.STATE_NAMES) with numbers,
joined by `and`, for example `p_PO_z < 0.06 and abs(p_PO_x) < 0.02`. A rule adds its amount to
Q(s, action) for every stored state s where the condition holds, and for states stored there
later (the Q-function applies its rules to each new state); training then refines the values.
"""

import operator
import re
from dataclasses import dataclass

import numpy as np

from grasp.actions import ACTION_NAMES
from grasp.state import STATE_NAMES

_OPERATORS = {"<=": operator.le, ">=": operator.ge, "<": operator.lt, ">": operator.gt}
_COMPARISON = re.compile(
    r"^\s*(?P<abs>abs\(\s*)?(?P<name>[A-Za-z_][A-Za-z0-9_]*)\s*(?(abs)\))\s*"
    r"(?P<op><=|>=|<|>)\s*(?P<value>[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?)\s*$")


class StrategyError(ValueError):
    """A strategy rule that cannot be read."""


@dataclass(frozen=True)
class Rule:
    where: str
    action: int
    amount: float
    tests: tuple  # (state index, take abs, comparison, value)

    def holds(self, state) -> bool:
        for index, take_abs, compare, value in self.tests:
            x = abs(state[index]) if take_abs else state[index]
            if not compare(x, value):
                return False
        return True


def parse_rule(where: str, prefer: str, by: float) -> Rule:
    if prefer not in ACTION_NAMES:
        raise StrategyError(f"strategy prefers unknown action {prefer!r}; expected one of "
                            f"{', '.join(ACTION_NAMES)}")
    if not np.isfinite(by):
        raise StrategyError(f"strategy amount must be a finite number, got {by}")
    tests = []
    for part in re.split(r"\band\b", where):
        match = _COMPARISON.match(part)
        if not match:
            raise StrategyError(f"strategy condition {part.strip()!r} is not "
                                "'<state variable> <op> <number>' (op one of < <= > >=)")
        name = match.group("name")
        if name not in STATE_NAMES:
            raise StrategyError(f"strategy condition names unknown state variable {name!r}; "
                                f"expected one of {', '.join(STATE_NAMES)}")
        tests.append((STATE_NAMES.index(name), bool(match.group("abs")),
                      _OPERATORS[match.group("op")], float(match.group("value"))))
    return Rule(where=where, action=ACTION_NAMES.index(prefer), amount=float(by),
                tests=tuple(tests))


def rules_from_config(strategies) -> list:
    return [parse_rule(r.where, r.prefer, r.by) for r in strategies]
