"""Initial states of an ensemble, built in numpy from a :class:`Scene`.

The engine and the numpy reference start from the very same arrays, so that they
can be compared step for step.
"""

from __future__ import annotations

import math
import stat
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .lattice import applied_force, exceeds_threshold, plate_energy, spring_energy
from .scene import Scene

NUMPY_DTYPES = {"f32": np.float32, "f64": np.float64}


@dataclass
class State:
    """An ensemble state, numpy arrays of shape ``(R, N)`` or ``(R, L, L)``.

    Attributes
    ----------
    x : ndarray of float
        Displacements X (nondimensional, eq. 5).
    v : ndarray of float
        Velocities V = dX/dT.
    slipping : ndarray of bool
        True for slipping blocks, False for stuck ones (which have V = 0).
    """

    x: np.ndarray
    v: np.ndarray
    slipping: np.ndarray

    def copy(self) -> State:
        return State(self.x.copy(), self.v.copy(), self.slipping.copy())


def realization_rng(seed: int, realization: int) -> np.random.Generator:
    """The random generator of one realization: independent of the ensemble size."""
    return np.random.default_rng([seed, realization])


def random_state(scene: Scene) -> State:
    """docs/MODEL.md's default: ``V = 0``, ``X`` i.i.d. Gaussian (or uniform, with
    ``scene.random_distribution``) scaled so that the spring energy is exactly
    ``N * mu`` in every realization; ``|F| > 1`` slips (eq. 9)."""
    x = np.empty(scene.shape, dtype=np.float64)
    for r in range(scene.realizations):
        rng = realization_rng(scene.seed, r)
        if scene.random_distribution == "uniform":
            x[r] = rng.uniform(-1.0, 1.0, scene.lattice_shape)
        else:
            x[r] = rng.standard_normal(scene.lattice_shape)
    energy = spring_energy(x, scene.bc, scene.dim)
    if scene.k_plate > 0:
        # mu is the whole energy per block at T = 0: plate springs included.
        energy = energy + plate_energy(x, scene.k_plate, 0.0)
    x *= np.sqrt(scene.n_blocks * scene.mu / energy).reshape((-1,) + (1,) * scene.dim)
    return _finish(scene, x, np.zeros_like(x), None)


def cluster_size(scene: Scene) -> int:
    """The exact mode's cluster size ``n`` (1D) or side ``m`` (2D)."""
    if scene.mode_size is None:
        raise ValueError("the scene has no exact mode (initial = 'mode' sets mode_size)")
    return scene.mode_size


def mode_frequency(scene: Scene) -> float:
    """Angular frequency of the exact mode of ``scene`` (``initial = "mode"``).

    1D: ``omega_l = 2 sin(l pi / (2(n+1)))`` (eq. 12). 2D, p = q = l on an m x m
    patch: ``omega^2 = 8 sin^2(l pi / (2(m+1)))``.  With a driver plate,
    ``omega^2 + k_plate``.
    """
    n = cluster_size(scene)
    index = scene.mode_index or n
    one = 2.0 * math.sin(index * math.pi / (2 * (n + 1)))
    omega = one if scene.dim == 1 else math.sqrt(2.0) * one
    # A driver plate adds its stiffness to every block: omega^2 + k_plate.
    return math.sqrt(omega * omega + scene.k_plate) if scene.k_plate else omega


def mode_amplitude(scene: Scene) -> float:
    """Amplitude of the exact mode: ``C_n = 1 / (2 sin(pi/(n+1)))`` by default (eq. 15)."""
    if scene.mode_amplitude is not None:
        return scene.mode_amplitude
    return 1.0 / (2.0 * math.sin(math.pi / (cluster_size(scene) + 1)))


def mode_offset(scene: Scene) -> int:
    """Index of the cluster's first block along each axis (the cluster is centred)."""
    return (scene.size - cluster_size(scene)) // 2


def mode_shape(scene: Scene) -> np.ndarray:
    """``X(0)`` of the exact mode on the whole lattice, shape ``scene.lattice_shape``.

    1D: ``X_k = C sin(l k pi / (n+1))`` for the cluster's blocks k = 1..n (eq. 13),
    zero elsewhere. 2D: ``X_ij = C sin(p pi i/(m+1)) sin(q pi j/(m+1))``, p = q = l.
    """
    n = cluster_size(scene)
    index = scene.mode_index or n
    k = np.arange(1, n + 1)
    profile = np.sin(index * k * math.pi / (n + 1))
    lattice = np.zeros(scene.lattice_shape)
    start = mode_offset(scene)
    inside = slice(start, start + n)
    if scene.dim == 1:
        lattice[inside] = profile
    else:
        lattice[inside, inside] = np.outer(profile, profile)
    return mode_amplitude(scene) * lattice


def mode_state(scene: Scene) -> State:
    """The exact normal mode at rest: cluster blocks slipping, all others stuck at 0."""
    shape = mode_shape(scene)
    x = np.broadcast_to(shape, scene.shape).copy()
    slipping = np.zeros(scene.lattice_shape, dtype=bool)
    start = mode_offset(scene)
    inside = slice(start, start + cluster_size(scene))
    slipping[(inside,) * scene.dim] = True
    return _finish(
        scene, x, np.zeros_like(x), np.broadcast_to(slipping, scene.shape).copy()
    )


def file_state(scene: Scene) -> State:
    """Arrays from ``scene.initial_file``: ``.npy`` (x) or ``.npz`` (x, v, slipping).

    Each array has the ensemble shape ``(R, ...)`` or one realization's shape, which
    is then used for every realization.  Missing ``v`` is zero; missing ``slipping``
    is ``|F| > 1`` or ``V != 0``.  The file must be a regular file (a FIFO or a
    device is refused before it is opened, so that nothing blocks) and hold plain
    arrays of numbers (no pickled objects: ``allow_pickle=False``); everything
    :func:`state_from_arrays` checks is then checked.  ``ValueError`` in one line
    naming the file otherwise.
    """
    name = str(scene.initial_file or "")
    path = Path(name)
    where = f"Scene.initial_file = {name!r}"
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        raise ValueError(f"{where}: no such file") from None
    except OSError as exc:
        raise ValueError(f"{where}: {exc.strerror or exc}") from None
    if not stat.S_ISREG(mode):
        what = "a folder" if stat.S_ISDIR(mode) else "not a regular file"
        raise ValueError(f"{where}: {what}; give a .npy or .npz file")
    try:
        if path.suffix == ".npy":
            arrays = {"x": np.load(path, allow_pickle=False)}
        else:
            with np.load(path, allow_pickle=False) as data:
                if not hasattr(data, "files"):
                    raise ValueError("one array, not an .npz archive of x, v, slipping")
                arrays = {k: data[k] for k in data.files}
    except Exception as exc:  # numpy raises several kinds for bad files
        text = " ".join(str(exc).split())
        raise ValueError(f"{where}: cannot read: {text}") from None
    unknown = sorted(set(arrays) - {"x", "v", "slipping"})
    if unknown:
        raise ValueError(
            f"{where}: arrays {', '.join(map(repr, unknown))} are not x, v or slipping"
        )
    return state_from_arrays(
        scene, arrays.get("x"), arrays.get("v"), arrays.get("slipping"), source=name
    )


#: The kinds of numpy arrays a state's array may be given in: booleans, integers and
#: real floats (not complex, strings, objects or structured records).
NUMBER_KINDS = "biuf"


def state_from_arrays(scene: Scene, x, v=None, slipping=None, source="array") -> State:
    """Validate user arrays and broadcast them to the ensemble shape.

    Each must be a plain array of real numbers (booleans and integers included;
    ``slipping`` booleans, or integers 0 and 1), of the ensemble's or one
    realization's shape, and finite.  Raises ``ValueError`` naming ``source`` and
    the array otherwise, or for a stuck block with nonzero velocity.
    """

    def shaped(name, value, dtype):
        if value is None:
            return None
        try:
            value = np.asarray(value)
        except (ValueError, TypeError, RecursionError) as exc:
            text = " ".join(str(exc).split())
            raise ValueError(
                f"{source}: '{name}' is not an array of numbers ({text})"
            ) from None
        if value.dtype.kind not in NUMBER_KINDS:
            raise ValueError(
                f"{source}: '{name}' is an array of dtype {value.dtype}; a plain "
                f"array of real numbers belongs"
            )
        if value.shape not in (scene.shape, scene.lattice_shape):
            raise ValueError(
                f"{source}: '{name}' has shape {value.shape}; expected "
                f"{scene.shape} or {scene.lattice_shape}"
            )
        if dtype is bool and value.dtype.kind != "b" and not np.all(np.isin(value, (0, 1))):
            raise ValueError(f"{source}: '{name}' holds values other than 0 and 1")
        if value.dtype.kind == "f" and not np.all(np.isfinite(value)):
            raise ValueError(f"{source}: '{name}' holds NaN or Inf")
        value = np.broadcast_to(value.astype(dtype), scene.shape).copy()
        if dtype is np.float64 and not np.all(np.isfinite(value)):
            raise ValueError(f"{source}: '{name}' holds NaN or Inf")
        return value

    if x is None:
        raise ValueError(f"{source}: no array 'x' (displacements)")
    x = shaped("x", x, np.float64)
    v = shaped("v", v, np.float64)
    slipping = shaped("slipping", slipping, bool)
    v = np.zeros_like(x) if v is None else v
    if slipping is not None and np.any(v[~slipping] != 0):
        raise ValueError(f"{source}: stuck blocks (slipping = False) must have v = 0")
    return _finish(scene, x, v, slipping)


def _finish(scene: Scene, x: np.ndarray, v: np.ndarray, slipping) -> State:
    dtype = NUMPY_DTYPES[scene.dtype]
    x = x.astype(dtype)
    v = v.astype(dtype)
    if slipping is None:
        slipping = exceeds_threshold(applied_force(x, scene), scene.threshold) | (v != 0)
    return State(x, v, np.asarray(slipping, dtype=bool))


def initial_state(scene: Scene) -> State:
    """The initial ensemble state the scene asks for."""
    if scene.initial == "random":
        return random_state(scene)
    if scene.initial == "mode":
        return mode_state(scene)
    return file_state(scene)
