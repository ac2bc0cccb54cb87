"""The running simulation outside GGUI: a browser page (``view SCENE --web``).

:mod:`.session` is the simulation loop and its controls (no web code, reusable by a
notebook widget); :mod:`.server` serves it (tornado, the ``web`` extra);
:mod:`.access` holds the token, cookie and origin checks.
"""

from .session import CommandError, Frame, LiveSession

__all__ = ["CommandError", "Frame", "LiveSession"]
