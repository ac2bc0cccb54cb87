"""Pictures of runs: one paint kernel feeding PNG frames, GIF/MP4 animations,
space-time diagrams, panels and the GGUI viewer; axes, titles and keys around the
pictures (:mod:`.figure`).  Needs the ``render`` extra (imageio, imageio-ffmpeg,
Pillow, matplotlib) for files."""

from .frames import Renderer, caption, describe, montage
from .paint import MODES, Painter
from .spec import KINDS, RenderSpec, render
from .writer import read_png_metadata, write_animation, write_png

__all__ = [
    "KINDS",
    "MODES",
    "Painter",
    "RenderSpec",
    "Renderer",
    "caption",
    "describe",
    "montage",
    "read_png_metadata",
    "render",
    "write_animation",
    "write_png",
]
