"""Offscreen output: PNG frames, GIF and MP4 animations (no display, no Vulkan).

Files are written through :func:`taichi_slider.io.outputs.writing` (a temporary
name, renamed when complete), so an interrupted render leaves nothing half-written.
PNGs carry their provenance, tagged ``"written_by": "taichi-slider"``, in a
``taichi-slider`` text chunk; animations end with our tag (a GIF comment, an MP4
``free`` box: :mod:`taichi_slider.io.pictures`) and get a tagged ``.json`` sidecar.
"""

import json
from collections.abc import Iterable
from pathlib import Path

import numpy as np

SUFFIXES = (".png", ".gif", ".mp4")


def check_suffix(path) -> str:
    """The output kind from the file name; ``ValueError`` for anything else."""
    suffix = Path(path).suffix.lower()
    if suffix not in SUFFIXES:
        raise ValueError(
            f"output {str(path)!r}: unknown suffix {suffix or '(none)'!r}; "
            f"allowed: {', '.join(SUFFIXES)}"
        )
    return suffix


def write_png(path, image: np.ndarray, metadata: dict | None = None) -> Path:
    """Write an (H, W, 3) uint8 image as PNG, with ``metadata`` as a JSON text chunk."""
    from PIL import Image, PngImagePlugin

    from ..io.outputs import tag, writing

    path = Path(path)
    info = PngImagePlugin.PngInfo()
    info.add_text("taichi-slider", json.dumps({**tag("picture"), **(metadata or {})}))
    with writing(path, suffix=".png") as tmp:
        Image.fromarray(np.ascontiguousarray(image)).save(tmp, format="PNG", pnginfo=info)
    return path


def read_png_metadata(path) -> dict:
    """The ``taichi-slider`` metadata of a PNG written by :func:`write_png`, as it
    was given (without our ``written_by`` tag)."""
    from PIL import Image

    from ..io.outputs import tag

    with Image.open(path) as im:
        text = im.info.get("taichi-slider")
    data = json.loads(text) if text else {}
    return {k: v for k, v in data.items() if tag("picture").get(k) != v}


def _even(image: np.ndarray) -> np.ndarray:
    """Pad to even height and width (H.264 with yuv420p needs them)."""
    h, w = image.shape[:2]
    if h % 2 or w % 2:
        image = np.pad(image, ((0, h % 2), (0, w % 2), (0, 0)), constant_values=255)
    return image


def write_animation(
    path,
    frames: Iterable[np.ndarray],
    fps: float = 15,
    metadata: dict | None = None,
    progress=None,
) -> tuple[Path, int]:
    """Write frames, (H, W, 3) uint8 each, as a GIF (Pillow) or an MP4 (H.264 through
    imageio's ffmpeg).  Returns the path and the number of frames written.

    A GIF merges identical consecutive frames into one longer frame (Pillow's
    encoder); frames captioned with their time never are identical."""
    import imageio.v2 as imageio

    from ..io.outputs import tag, write_text_atomically, writing
    from ..io.pictures import mark_animation

    path = Path(path)
    suffix = check_suffix(path)
    if suffix == ".png":
        raise ValueError(f"output {str(path)!r}: an animation needs .gif or .mp4")
    count = 0
    with writing(path, suffix=suffix) as tmp:
        if suffix == ".gif":
            images: list = []
            for frame in frames:
                images.append(frame)
                count += 1
                if progress is not None:
                    progress.update(1)
            imageio.mimsave(tmp, images, format="GIF", duration=1000.0 / fps, loop=0)
        else:
            writer = imageio.get_writer(
                tmp,
                format="FFMPEG",
                mode="I",
                fps=fps,
                codec="libx264",
                quality=8,
                macro_block_size=1,
                pixelformat="yuv420p",
            )
            try:
                for frame in frames:
                    writer.append_data(_even(frame))
                    count += 1
                    if progress is not None:
                        progress.update(1)
            finally:
                writer.close()
        mark_animation(tmp)  # ours even before its sidecar is in place
    record = {**tag("picture"), **(metadata or {}), "frames": count, "fps": fps}
    write_text_atomically(Path(str(path) + ".json"), json.dumps(record, indent=2) + "\n")
    return path, count
