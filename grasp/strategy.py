"""Strategy injection: "where <condition> prefer <action> by <amount>".

A condition is comparisons of named state variables (grasp.state.STATE_NAMES) with numbers, or
with another variable plus or minus a number, joined by `and`: for example
`p_PO_z < 0.06 and abs(p_PO_x) < 0.02`, or `e_PO_x > e_PO_y + 0.03` (the object reaches 3 cm
farther along the fingers than across them). A rule adds its amount to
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
_NUMBER = r"(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_VARIABLE = r"(?P<{0}abs>abs\(\s*)?(?P<{0}name>[A-Za-z_][A-Za-z0-9_]*)\s*(?({0}abs)\))"
_COMPARISON = re.compile(
    r"^\s*" + _VARIABLE.format("") + r"\s*(?P<op><=|>=|<|>)\s*"
    r"(?:(?P<value>[-+]?" + _NUMBER + r")|" + _VARIABLE.format("other_") +
    r"(?:\s*(?P<sign>[-+])\s*(?P<offset>" + _NUMBER + r"))?)\s*$")


class StrategyError(ValueError):
    """A strategy rule that cannot be read."""


@dataclass(frozen=True)
class Rule:
    where: str
    action: int
    amount: float
    # (state index, take abs, comparison, value, other state index or None, take its abs):
    # x <op> value, or x <op> other + value.
    tests: tuple

    def holds(self, state) -> bool:
        for index, take_abs, compare, value, other, other_abs in self.tests:
            x = abs(state[index]) if take_abs else state[index]
            if other is not None:
                value = value + (abs(state[other]) if other_abs else state[other])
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
            raise StrategyError(f"strategy condition {part.strip()!r} is not '<state variable> "
                                "<op> <number>' or '<state variable> <op> <state variable> "
                                "[+ or - <number>]' (op one of < <= > >=)")
        for name in (match.group("name"), match.group("other_name")):
            if name is not None and name not in STATE_NAMES:
                raise StrategyError(f"strategy condition names unknown state variable "
                                    f"{name!r}; expected one of {', '.join(STATE_NAMES)}")
        if match.group("other_name") is None:
            value, other = float(match.group("value")), None
        else:
            value = float(match.group("offset") or 0.0)
            value = -value if match.group("sign") == "-" else value
            other = STATE_NAMES.index(match.group("other_name"))
        tests.append((STATE_NAMES.index(match.group("name")), bool(match.group("abs")),
                      _OPERATORS[match.group("op")], value, other,
                      bool(match.group("other_abs"))))
    return Rule(where=where, action=ACTION_NAMES.index(prefer), amount=float(by),
                tests=tuple(tests))


def rules_from_config(strategies) -> list:
    return [parse_rule(r.where, r.prefer, r.by) for r in strategies]
