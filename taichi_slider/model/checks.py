"""Validation written once: the checks every frozen config (``Scene``,
``RenderSpec``, ``UntilSteady``, sweep files) applies to its fields, and the one
message form, ``Owner.field = value: what is allowed``.

Taichi-free: importing it starts nothing.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NoReturn


def is_int(value: Any) -> bool:
    """An integer, not a bool."""
    return isinstance(value, int) and not isinstance(value, bool)


def is_number(value: Any, finite: bool = True) -> bool:
    """An int or float, not a bool, not NaN (and finite unless ``finite=False``)."""
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return False
    return math.isfinite(value) if finite else not math.isnan(value)


class Checks:
    """The checks of one config, whose messages name it (``owner``)."""

    def __init__(self, owner: str):
        self.owner = owner

    def fail(self, name: str, value: Any, allowed: str) -> NoReturn:
        """Raise ``ValueError("Owner.name = value: allowed")``."""
        raise ValueError(f"{self.owner}.{name} = {value!r}: {allowed}")

    def choice(
        self, name: str, value: Any, allowed: Sequence[Any], shown: str | None = None
    ) -> None:
        """One of ``allowed``; the message lists them (or says ``shown``)."""
        if value not in allowed:
            self.fail(name, value, f"allowed: {shown or ', '.join(map(str, allowed))}")

    def integer(self, name: str, value: Any, minimum: int | None = None) -> int:
        """An integer (>= ``minimum`` if given)."""
        if not is_int(value) or (minimum is not None and value < minimum):
            more = f" >= {minimum}" if minimum is not None else ""
            self.fail(name, value, f"must be an integer{more}")
        return int(value)

    def number(
        self,
        name: str,
        value: Any,
        *,
        above: float | None = None,
        at_most: float | None = None,
        finite: bool = True,
    ) -> float:
        """A number (finite unless ``finite=False``), ``> above`` and ``<= at_most``
        where given; returned as a float."""
        if not is_number(value, finite):
            self.fail(
                name, value, "must be a finite number" if finite else "must be a number"
            )
        if above is not None and not value > above:
            self.fail(
                name,
                value,
                f"must be > {above:g}"
                if at_most is None
                else f"must be in ({above:g}, {at_most:g}]",
            )
        if at_most is not None and not value <= at_most:
            self.fail(
                name,
                value,
                f"must be <= {at_most:g}"
                if above is None
                else f"must be in ({above:g}, {at_most:g}]",
            )
        return float(value)

    def numbers(self, name: str, value: Any) -> list[float]:
        """A non-empty list of finite numbers, as floats."""
        if (
            not isinstance(value, (list, tuple))
            or not value
            or not all(is_number(v) for v in value)
        ):
            self.fail(name, value, "must be a non-empty list of finite numbers")
        return [float(v) for v in value]


__all__ = ["Checks", "is_int", "is_number"]
