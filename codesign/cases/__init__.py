"""The cases: each one kind of plant-and-controller setup behind the one
interface of :mod:`codesign.cases.base`.  A scenario picks its case by its
tables (the first case in :data:`CASES` that claims them); an episode finds
the case of its run-time setup by ``setup.case``.  A new case is a module
here and an entry in CASES; the core does not change (docs/architecture.md).
"""
from .base import Case, LoopParts
from .bat import BatFlight
from .external import ExternalCase
from .generic import GenericCase

__all__ = ["Case", "LoopParts", "CASES", "case_for_scenario", "case_of"]

#: in the order they are asked to claim a scenario; the last claims what the others leave
CASES = {case.name: case for case in (ExternalCase(), GenericCase(), BatFlight())}


def case_for_scenario(data: dict) -> Case:
    """The case a scenario's TOML table selects."""
    for case in CASES.values():
        if case.claims(data):
            return case
    raise ValueError("no case claims this scenario")  # BatFlight claims every table without [control]


def case_of(setup) -> Case:
    """The case of a run-time setup (EpisodeConfig.control)."""
    return CASES[setup.case]
