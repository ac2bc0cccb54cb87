"""``summary.json``'s text: a run's summary as valid JSON."""

from __future__ import annotations

import json
from typing import Any

from ..io.outputs import json_safe


def summary_json(summary: dict[str, Any]) -> str:
    """``summary.json``'s text: always valid JSON.  A number that is undefined for the
    run (NaN or Inf, e.g. a relative change of a zero energy) is written ``null``, and
    ``undefined`` maps its key to the reason."""
    reasons: dict[str, str] = {}
    clean = json_safe(summary, reasons)
    if summary.get("energy_initial_mean") == 0:
        for key in reasons:
            if key.startswith("energy_"):
                reasons[key] = (
                    "E(0) = 0: a change relative to the initial energy is undefined"
                )
    if reasons:
        clean["undefined"] = {**clean.get("undefined", {}), **reasons}
    return json.dumps(clean, indent=2, allow_nan=False) + "\n"


__all__ = ["summary_json"]
