"""The running simulation outside GGUI: a browser page (``view SCENE --web``) and a
notebook widget (``taichi_slider.view``).

:mod:`.session` is the simulation loop and its controls (no web code);
:mod:`.loop` the frame loop and command path both front ends share;
:mod:`.server` serves it to browsers (tornado, the ``web`` extra), :mod:`.access`
holding the token, cookie and origin checks; :mod:`.widget` shows it in a notebook
(anywidget, the ``web`` extra; made by :func:`.notebook.view`).  Both draw with the
same script, ``view.js``.
"""

from .session import CommandError, Frame, LiveSession

__all__ = ["CommandError", "Frame", "LiveSession"]
