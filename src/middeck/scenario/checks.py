"""Checks that need a physics model, run by the schema's last validator.

The schema validates settings as data (types, ranges, consistency); some settings can be judged
only by the model they make: a force table whose net force must fall, a fan curve that must be
a fan's, a thruster geometry that must reach every axis. Those checks live with the builders
that make the models (:mod:`middeck.params.checks`), which register them here; the scenario
layer imports no physics, and :class:`~middeck.scenario.schema.Scenario` runs every registered
check once its sections are valid, so a scenario that validates is one the builders can build.
``import middeck`` registers them.

A check raises ``ValueError`` subclasses that carry a ``key`` (the dotted path of the setting)
and a message, like the schema's own.
"""

from __future__ import annotations

from collections.abc import Callable

CHECKS: list[Callable] = []
"""The registered checks, in order: each takes a :class:`~middeck.scenario.schema.Scenario`."""


def register(check: Callable) -> Callable:
    """Register a check (a decorator); registering the same function twice is a no-op."""
    if check not in CHECKS:
        CHECKS.append(check)
    return check


def run(scenario) -> None:
    """Run every registered check on a scenario whose sections are valid."""
    for check in CHECKS:
        check(scenario)
