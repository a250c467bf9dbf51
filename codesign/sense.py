"""The sense of an objective: minimised or maximised.  One check, used by
the scenario, the inner-loop laws and the outer-loop strategies."""
from __future__ import annotations

__all__ = ["SENSES", "check_sense"]

#: The senses an objective may have.
SENSES = ("min", "max")


def check_sense(sense: str) -> str:
    """``sense`` itself when it is "min" or "max", else a ValueError naming it."""
    if sense not in SENSES:
        raise ValueError(f"sense: expected 'min' or 'max', got {sense!r}")
    return sense
