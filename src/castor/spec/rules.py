"""The rules a parameter set keeps beyond each value's range: one table for Python and C.

Each `Rule` says when it is broken (an expression of the parameters), which
parameter a refusal names, and what it allows, with the numbers it quotes.
`castor.spec.parameters.Parameters` evaluates the table here; the generator
`castor.native.rule_code` translates the same expressions and texts into C
(``castor_rules.c``), which the FMUs'
component checks with. So the Python API and both FMUs refuse the same sets in the same
words, with or without a C compiler, and no rule is written twice.

The expressions are Python syntax over the parameter names, the derived quantities of
`DERIVED`, numbers, ``and``/``or``/``not``, comparisons, ``+ - * /`` and
``cos``/``sin``/``tan``: the subset that `castor.native.layout` writes as C. The
texts are printf formats (``%g``, ``%.4g``, ``%s``) that Python's ``%`` and C's
``snprintf`` write alike, their arguments expressions too, or `OTHERS` (the rule's
other blamed parameters as ``name = value``).

A leaf module (standard library only).
"""

from __future__ import annotations

import ast
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

__all__ = ["Rule", "RULES", "WARNINGS", "DERIVED", "OTHERS", "GEOMETRY", "INERTIA_TRIPLES", "evaluate",
           "broken", "blamed", "allowed", "warnings_of"]

OTHERS = "<others>"
"""An argument of a rule's text: its blamed parameters but the one named, as 'trail = 0.08, rake = 0'."""

GEOMETRY = ("h_arm", "trail", "rake", "R_wheel")       # the hinge height's parameters, in the order blamed
INERTIA_TRIPLES = {"I_arm": ("I_arm_x", "I_arm_y", "I_arm_z"), "I_wheel": ("I_wheel_x", "I_wheel_y", "I_wheel_z")}

# derived quantities the rules use: name -> expression (offset: eq. 1, t = R tan(rake) - d / cos(rake))
DERIVED: dict[str, str] = {
    "offset": "(R_wheel * tan(rake) - trail) * cos(rake)",
    "hinge_height": "h_arm * cos(rake) - offset * sin(rake) + R_wheel",
}


@dataclass(frozen=True)
class Rule:
    """A combination the parameters must keep (or, in `WARNINGS`, one that is said)."""

    name: str
    broken: str                       # an expression: true when the parameters break the rule
    blame: tuple[str, ...]            # the parameter named: the first of these the caller set to another
    #                                   value than its default, else the first
    allowed: str                      # printf text of what is allowed (after "allowed ")
    arguments: tuple[str, ...] = ()   # expressions (or OTHERS) for the text's directives


RULES: tuple[Rule, ...] = (
    Rule("a velocity left", "rigid_camber and not tyre and rigid_lateral", ("rigid_camber",),
         "false with a rigid wheel (tyre = 0) on a rigid lateral support: the castor would have no velocity "
         "degree of freedom left; set tyre = 1 or rigid_lateral = false"),
    Rule("camber locked at 0", "rigid_camber and psi_0 != 0", ("psi_0",),
         "0 with rigid_camber (the camber is locked at psi = 0)"),
    Rule("hinge above the ground", "not (hinge_height > 0)", GEOMETRY,
         "a value that keeps the hinge above the ground: h_arm cos(rake) - d sin(rake) + R_wheel > 0 (here "
         "%.4g m with %s and the offset d = %.4g m)", ("hinge_height", OTHERS, "offset")),
)

_TRIANGLE = ("%s = %g, %s = %g, %s = %g [kg m2]: %s exceeds the sum of the other two (%g), so no rigid body has "
             "these principal inertias (triangle inequality); accepted, the mass matrix stays positive definite")
# principal inertias that no rigid body has: accepted (the mass matrix stays positive definite), and said
WARNINGS: tuple[Rule, ...] = tuple(
    Rule(f"triangle inequality of {body}", f"{names[i]} > ({' + '.join(n for n in names if n != names[i])}) * "
         "(1 + 1e-12)", (names[i],), _TRIANGLE,
         (f"'{names[0]}'", names[0], f"'{names[1]}'", names[1], f"'{names[2]}'", names[2], f"'{names[i]}'",
          " + ".join(n for n in names if n != names[i])))
    for body, names in INERTIA_TRIPLES.items() for i in range(3))

_FUNCTIONS = {"cos": math.cos, "sin": math.sin, "tan": math.tan}
_CODE: dict[str, object] = {}


def _compiled(expression: str):
    code = _CODE.get(expression)
    if code is None:
        tree = ast.parse(expression, mode="eval")
        for node in ast.walk(tree):        # the subset the C generator writes, nothing else
            if not isinstance(node, (ast.Expression, ast.BoolOp, ast.And, ast.Or, ast.UnaryOp, ast.Not, ast.USub,
                                     ast.Compare, ast.Gt, ast.GtE, ast.Lt, ast.LtE, ast.Eq, ast.NotEq, ast.BinOp,
                                     ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Name, ast.Load, ast.Constant,
                                     ast.Call)):
                raise ValueError(f"rule expression {expression!r}: {type(node).__name__} is not allowed")
        code = _CODE[expression] = compile(tree, expression, "eval")
    return code


_NAMES: dict[str, set[str]] = {}


def _names(expression: str) -> set[str]:
    """The parameter and derived names an expression reads."""
    return {node.id for node in ast.walk(ast.parse(expression, mode="eval"))
            if isinstance(node, ast.Name) and node.id not in _FUNCTIONS}


def evaluate(expression: str, values: Mapping[str, float]) -> Any:
    """The value of a rule's expression (or a quoted name, 'I_arm_x', or a name of `DERIVED`) for
    the parameter ``values``."""
    scope: dict[str, object] = dict(values)
    for name, derived in DERIVED.items():       # in order: each may use the ones before
        if name not in scope and _NAMES.setdefault(derived, _names(derived)) <= scope.keys():
            scope[name] = eval(_compiled(derived), {"__builtins__": {}, **_FUNCTIONS}, scope)
    return eval(_compiled(DERIVED.get(expression, expression)), {"__builtins__": {}, **_FUNCTIONS}, scope)


def broken(rule: Rule, values: Mapping[str, float]) -> bool:
    """True when ``values`` break ``rule``."""
    return bool(evaluate(rule.broken, values))


def blamed(rule: Rule, values: Mapping[str, float], defaults: Mapping[str, float],
           changed: set[str] | None = None) -> str:
    """The parameter a refusal names: the first of the rule's blamed parameters that the caller set
    (``changed``; None: any) to another value than its default, else the first of them set to another
    value than its default, else the rule's first."""
    for candidates in (rule.blame if changed is None else [n for n in rule.blame if n in changed], rule.blame):
        for name in candidates:
            if values[name] != defaults[name]:
                return name
    return rule.blame[0]


def allowed(rule: Rule, values: Mapping[str, float], name: str) -> str:
    """What the rule allows, its numbers filled in for ``values``; ``name``: the parameter named."""
    arguments: list[object] = []
    for argument in rule.arguments:
        if argument == OTHERS:
            arguments.append(", ".join("%s = %g" % (n, values[n]) for n in rule.blame if n != name))  # noqa: UP031 (printf, as the C writes it)
        else:
            arguments.append(evaluate(argument, values))
    return rule.allowed % tuple(arguments) if arguments else rule.allowed


def warnings_of(values: Mapping[str, float]) -> list[str]:
    """The texts of the `WARNINGS` that ``values`` raise, in table order."""
    return [allowed(w, values, w.blame[0]) for w in WARNINGS if broken(w, values)]
