"""The ``tiles`` stepping strategy's geometry and its view of the engine: a lattice
cut into tiles held in a GPU work group's on-chip (shared) memory.

A GPU runs the ``lattice`` strategy as a launch per pass, each reading and writing
the whole state in the device's memory: for the scenes users run (about 10^5
blocks) the launches, not the arithmetic, take the time (docs/GPU.md).  The
``tiles`` strategy gives each work group one tile of one realization: it reads the
tile and a halo around it from the device's memory once, runs many steps on them in
shared memory (every pass over the whole tile, ``ti.simt.block.sync()`` between
passes), and writes the tile's own blocks back once.

*Temporal blocking.*  Each pass but the first reads at the neighbours only what the
pass before it wrote (``passes.py``), so one step makes the blocks next to a
tile's edge wrong by ``reach = passes - 1`` blocks more (Verlet 2, RK4 5).  A tile
that runs ``steps`` steps per launch therefore carries a halo of ``steps * reach``
blocks on every side; what it writes back, its own blocks, is right.  Neighbouring
tiles read each other's blocks, so a launch reads one copy of the state and writes
the other (the engine's two buffers, swapped launch by launch).

*A whole lattice.*  Where a realization fits in one tile (``whole``), the tile is
the lattice itself: no halo, the wrap done in shared memory, and every step of an
advance in one launch that reads and writes one copy.

The passes are the CPU strategies' ``ti.func``\\ s, unchanged: :class:`TileView`
is the engine as seen from a tile, whose fields are the tile's shared arrays
(:class:`TileField` maps a block's index in the lattice to its place in the tile),
so the physics is written once.

Taichi does not report a device's shared memory; :func:`~.devices.shared_memory`
reads it from the driver (CUDA: 48 KiB per block; lavapipe: 32 KiB), or takes
Vulkan's guaranteed 16 KiB.
"""

import math
from dataclasses import dataclass
from typing import Any

import taichi as ti
from taichi.lang import impl

from ...model.scene import Scene
from . import passes
from .devices import shared_memory

#: ``auto`` picks ``tiles`` where, at one step a launch, at least this share of a
#: tile is its own blocks (the rest, the halo, is computed again by the
#: neighbouring tiles); below it, the ``lattice`` strategy.  Asked for by name,
#: ``tiles`` takes any tile with one own block.
MIN_OWN_SHARE = 0.5
#: Steps a launch: as many as keep this share of a tile its own (a halo's work is
#: done twice; past a few tens of steps a launch, launches and the device's memory
#: cost nothing more worth saving) ...
TARGET_OWN_SHARE = 0.9
#: ... and more, while a tile keeps :data:`MIN_OWN_SHARE` of its own, where a launch
#: would carry fewer block-updates than this: a launch costs about 10 us, in which a
#: current GPU makes about 10^6 of them (docs/GPU.md).
LAUNCH_UPDATES = 1_000_000
#: Threads of a work group (every device has at least 128; 256 keeps several
#: groups on each multiprocessor of a current GPU).
BLOCK_DIM = 256
#: Steps of one launch at most (a whole lattice takes every step of an advance in
#: one launch otherwise): a display GPU's watchdog stops long launches.
MAX_STEPS_PER_LAUNCH = 4096
#: A tile's flags in shared memory: 32-bit (8-bit shared arrays need a Vulkan
#: extension that not every device has).
FLAG_DTYPE = ti.i32


def state_names(scene: Scene) -> tuple[str, ...]:
    """The engine fields that carry the state from one step to the next (read into
    a tile and written back)."""
    names: tuple[str, ...] = ("x", "v", "force", "flag")
    if scene.has_plate or scene.has_friction:
        names += ("work", "dissipated")  # accumulated: a halo's share is dropped
    return names


def shared_names(scene: Scene) -> tuple[str, ...]:
    """Every engine field a pass touches, each held per tile in shared memory: the
    state, the shifts, RK4's stage buffers and friction's directions."""
    names = state_names(scene) + ("shift",)
    if scene.integrator == "rk4":
        names += ("stage_a", "stage_b", "stage_w", "acc_x", "acc_v")
    if scene.has_friction:
        names += ("direction",)
    return names


def _bytes_of(scene: Scene, name: str, *, shared: bool = True) -> int:
    """Bytes a block's ``name`` takes in a tile's shared array (``shared``) or in
    the engine's field: the flag is an i32 in a tile and an i8 in the field."""
    if name == "flag":
        return 4 if shared else 1
    if name in ("work", "dissipated"):
        return 8
    return 4 if scene.dtype == "f32" else 8


def state_bytes(scene: Scene) -> int:
    """Bytes a block's state (:func:`state_names`) takes in the engine's fields: the
    ``tiles`` strategy's second copy of the state holds this much a block."""
    return sum(_bytes_of(scene, name, shared=False) for name in state_names(scene))


def cell_bytes(scene: Scene) -> int:
    """Bytes of shared memory a block of a tile takes (every field of
    :func:`shared_names`)."""
    return sum(_bytes_of(scene, name) for name in shared_names(scene))


@dataclass(frozen=True)
class TileGeometry:
    """How a lattice is cut into tiles.

    Attributes
    ----------
    dim, size : int
        The lattice's dimension and side.
    wraps : bool
        Whether the lattice is periodic.
    ext : int
        Side of a tile in blocks, halo included (the lattice's side if ``whole``).
    own : int
        Side of a tile's own blocks, written back (``ext - 2 halo``).
    halo : int
        Blocks of halo on each side: ``steps * reach``.
    steps : int
        Steps of one launch at most.
    tiles_per_axis : int
        Tiles along each axis (the last may own fewer blocks).
    whole : bool
        One tile is the whole lattice.
    block_dim : int
        Threads of a work group.
    """

    #: Taichi keeps it as it is when it is assigned in a kernel (a compile-time
    #: description, read inside ``ti.static``).
    _data_oriented = True

    dim: int
    size: int
    wraps: bool
    ext: int
    own: int
    halo: int
    steps: int
    tiles_per_axis: int
    whole: bool
    block_dim: int

    @property
    def cells(self) -> int:
        """Blocks of a tile, halo included."""
        return self.ext**self.dim

    @property
    def n_tiles(self) -> int:
        """Tiles of one realization."""
        return self.tiles_per_axis**self.dim

    @property
    def cells_per_thread(self) -> int:
        return -(-self.cells // self.block_dim)

    @property
    def own_share(self) -> float:
        """The share of a tile's blocks that are its own."""
        return (self.own / self.ext) ** self.dim


def plan_tiles(
    scene: Scene,
    n_passes: int,
    shared_bytes: int,
    min_own_share: float = MIN_OWN_SHARE,
    block_dim: int = BLOCK_DIM,
    most_steps: int = MAX_STEPS_PER_LAUNCH,
) -> TileGeometry | None:
    """The tiles of ``scene`` for a work group of ``shared_bytes`` of shared memory;
    None where none fits (a tile of ``min_own_share`` own blocks needs more).

    A realization that fits is one tile (``whole``).  Otherwise a tile is the
    largest square (1D: segment) that fits, with as many steps per launch as keep
    its own share at least :data:`TARGET_OWN_SHARE`, and more (while it keeps
    :data:`MIN_OWN_SHARE`) where a launch would carry fewer than
    :data:`LAUNCH_UPDATES` block-updates (at least one step, at most
    ``most_steps``); None where one step leaves less than ``min_own_share``."""
    per_cell = cell_bytes(scene)
    room = shared_bytes // per_cell
    wraps = scene.boundary.wraps
    if scene.n_blocks <= room:
        return TileGeometry(
            scene.dim, scene.size, wraps, scene.size, scene.size, 0,
            MAX_STEPS_PER_LAUNCH, 1, True, min(block_dim, _threads_for(scene.n_blocks)),
        )  # fmt: skip
    side = room if scene.dim == 1 else math.isqrt(room)
    # A periodic tile is at most the lattice (each block once in a tile).
    side = min(side, scene.size)
    reach = n_passes - 1

    def own_at(steps: int) -> tuple[int, float]:
        own = side - 2 * steps * reach
        return own, (max(own, 0) / side) ** scene.dim

    steps = 1
    while steps < most_steps and own_at(steps + 1)[1] >= TARGET_OWN_SHARE:
        steps += 1
    updates = scene.n_blocks * scene.realizations  # a step of the whole ensemble
    while (
        steps < most_steps
        and steps * updates < LAUNCH_UPDATES
        and own_at(steps + 1)[1] >= MIN_OWN_SHARE
    ):
        steps += 1
    own, share = own_at(steps)
    if own < 1 or share < min_own_share:
        return None
    halo = steps * reach
    return TileGeometry(
        scene.dim, scene.size, wraps, side, own, halo, steps, -(-scene.size // own),
        False, block_dim,
    )  # fmt: skip


def _threads_for(cells: int) -> int:
    """Threads for a tile of ``cells`` blocks: a multiple of 32 (a warp)."""
    return max(32, -(-cells // 32) * 32)


def launches_of(n_steps: int, geometry: TileGeometry) -> list[int]:
    """The steps of each launch of an advance by ``n_steps``: at most
    ``geometry.steps`` each, and (tiles with halos) an even number of launches where
    ``n_steps`` allows, so that the state ends in the engine's own buffer."""
    count = -(-n_steps // geometry.steps) if n_steps else 0
    if not geometry.whole and count % 2 == 1 and n_steps > count:
        count += 1
    if count == 0:
        return []
    base, extra = divmod(n_steps, count)
    return [base + (1 if k < extra else 0) for k in range(count)]


# ---------------------------------------------------------------------- views
def _component(vector, d: int):
    """Component ``d`` of a Taichi vector expression (at compile time)."""
    return impl.subscript(None, vector, d)


class TileField:
    """A tile's shared array seen as an engine field: indexed by a block's index in
    the engine's fields, ``(realization, i)`` or ``(realization, i, j)``, which it
    maps to the block's place in the tile.

    A neighbour outside the tile (read only by blocks of the halo's outer rim,
    whose results are dropped) is read at the tile's nearest edge, so that every
    read stays in the array."""

    def __init__(self, array, geometry: TileGeometry, origin):
        self.array = array
        self.geometry = geometry
        self.origin = origin  # the tile's first block (halo included), per axis

    def local(self, index, d: int):
        """The place in the tile, along lattice axis ``d`` (1 or 2), of ``index``."""
        geometry = self.geometry
        place = _component(index, d)
        if geometry.whole:
            return place
        place = place - _component(self.origin, d - 1)
        if geometry.wraps:
            size = geometry.size
            place = place & (size - 1) if size & (size - 1) == 0 else place % size
        else:
            place = ti.max(place, 0)
        return ti.min(place, geometry.ext - 1)

    def __getitem__(self, index):
        places = [self.local(index, d) for d in range(1, self.geometry.dim + 1)]
        return self.array.subscript(*places)


class TileView:
    """The engine as one tile of one realization sees it: the fields a pass touches
    (:func:`shared_names`) are the tile's shared arrays (:class:`TileField`),
    anything else (structure, options, parameters) the engine's.  Handed to the
    passes in place of the engine, as :class:`~.engine.Interior` is.  Made inside
    a kernel (shared arrays belong to one)."""

    #: Taichi keeps an object with this mark as it is when it is assigned in a
    #: kernel (as it does the engine itself).
    _data_oriented = True
    interior_axes: tuple[int, ...] = ()
    flag_dtype = FLAG_DTYPE

    def __init__(self, engine, geometry: TileGeometry, origin):
        self._engine = engine
        self.geometry = geometry
        shape = (geometry.ext,) * geometry.dim
        for name in shared_names(engine.scene):
            dtype = FLAG_DTYPE if name == "flag" else getattr(engine, name).dtype
            array = ti.simt.block.SharedArray(shape, dtype)
            setattr(self, name, TileField(array, geometry, origin))

    def __getattr__(self, name):
        if name == "_engine":  # not set yet (a copy being made): no recursion
            raise AttributeError(name)
        return getattr(self._engine, name)

    def pairs(self, fields) -> list[tuple[TileField, object]]:
        """``(tile field, field)`` for each state field (:func:`state_names`) of
        ``fields`` (the engine or its second buffer)."""
        return [(getattr(self, n), getattr(fields, n)) for n in state_names(self.scene)]


# ---------------------------------------------------------------------- blocks
@ti.func
def tile_origin(geometry: ti.template(), tile):
    """The first block (halo included) of tile number ``tile`` of a realization,
    per axis, possibly outside the lattice (a halo beyond an edge or the wrap)."""
    origin = ti.Vector([0] * geometry.dim)
    rest = tile
    for d in ti.static(range(geometry.dim)):
        origin[geometry.dim - 1 - d] = (
            rest % geometry.tiles_per_axis
        ) * geometry.own - geometry.halo
        rest = rest // geometry.tiles_per_axis
    return origin


@ti.func
def cell_place(geometry: ti.template(), c):
    """Place in the tile, per axis, of the tile's block number ``c`` (row-major)."""
    place = ti.Vector([0] * geometry.dim)
    rest = c
    for d in ti.static(range(geometry.dim)):
        place[geometry.dim - 1 - d] = rest % geometry.ext
        rest = rest // geometry.ext
    return place


@ti.func
def in_lattice(geometry: ti.template(), origin, place):
    """Whether the tile's block at ``place`` is a block of the lattice (a periodic
    lattice's always is; a halo may reach beyond a fixed or free edge)."""
    inside = 1
    if ti.static(not geometry.wraps):
        for d in ti.static(range(geometry.dim)):
            i = origin[d] + place[d]
            inside = inside & (i >= 0) & (i < geometry.size)
    return inside


@ti.func
def is_own(geometry: ti.template(), origin, place):
    """Whether the tile's block at ``place`` is one of its own (written back)."""
    own = 1
    if ti.static(not geometry.whole):
        for d in ti.static(range(geometry.dim)):
            own = own & (place[d] >= geometry.halo)
            own = own & (place[d] < geometry.halo + geometry.own)
            own = own & (origin[d] + place[d] < geometry.size)  # the last tile's end
    return own


@ti.func
def block_index(geometry: ti.template(), r, origin, place):
    """The engine's index ``(r, i)`` or ``(r, i, j)`` of the tile's block at
    ``place`` (wrapped on a periodic lattice)."""
    index = ti.Vector([r] + [0] * geometry.dim)
    for d in ti.static(range(geometry.dim)):
        i = origin[d] + place[d]
        if ti.static(geometry.wraps and not geometry.whole):
            i = (i + geometry.size) % geometry.size
        index[d + 1] = i
    return index


# ---------------------------------------------------------------------- engine
@ti.data_oriented
class _StateBuffer:
    """A second copy of the state fields, by name."""

    def __init__(self, fields: dict):
        for name, value in fields.items():
            setattr(self, name, value)


class TilesStepping:
    """The engine's ``tiles`` strategy (a part of
    :class:`~taichi_slider.solvers.taichi.engine.Engine`): its plan, its second copy
    of the state, and its kernels."""

    tiles: TileGeometry | None
    _back: "_StateBuffer | None"
    # The engine's, read here.
    scene: Scene
    arch: str
    stepping: str
    passes: tuple[str, ...]
    realizations: int
    time: float
    x: Any
    _shared_bytes: int | None
    _step_params_of: Any

    def _plan_tiles(self) -> TileGeometry | None:
        """The tiles of the ``tiles`` strategy (None for the others); refused where
        there is no shared memory (a CPU) or where not one block fits in a tile."""
        if self.stepping != "tiles":
            return None
        if self.arch == "cpu":
            raise ValueError(
                "stepping = 'tiles' needs a GPU backend (cuda, vulkan): Taichi's CPU "
                "backend has no shared memory"
            )
        shared = self._shared_bytes or shared_memory(self.arch)
        plan = plan_tiles(self.scene, len(self.passes), shared, min_own_share=0)
        if plan is None:
            raise ValueError(
                f"stepping = 'tiles': a tile of this scene does not fit in the "
                f"{shared // 1024} KiB of shared memory of a work group "
                f"({cell_bytes(self.scene)} bytes a block); use 'lattice'"
            )
        return plan

    @property
    def tile_geometry(self) -> TileGeometry:
        """The tiles of the ``tiles`` strategy (``ValueError`` for the others)."""
        if self.tiles is None:
            raise ValueError(f"stepping = {self.stepping!r} has no tiles")
        return self.tiles

    def _second_buffer_bytes(self) -> int:
        """Bytes of the ``tiles`` strategy's second copy of the state (none for the
        others, nor for a lattice that is one tile)."""
        if self.tiles is None or self.tiles.whole:
            return 0
        return self.scene.realizations * self.scene.n_blocks * state_bytes(self.scene)

    def _allocate_second_copy(self, field) -> None:
        """The second copy of the state (``field(dtype)`` makes a field of the
        engine's layout): a launch reads one copy and writes the other, since
        neighbouring tiles read each other's blocks.  None for the other
        strategies, and for a lattice that is one tile."""
        self._back = None
        if self.tiles is not None and not self.tiles.whole:
            self._back = _StateBuffer(
                {n: field(getattr(self, n).dtype) for n in state_names(self.scene)}
            )

    def _advance_in_tiles(self, n_steps: int, dt: float) -> None:
        """The ``tiles`` strategy: launches of at most ``tiles.steps`` steps, each
        from one copy of the state to the other (a whole lattice: in place)."""
        source: TilesStepping | _StateBuffer = self
        target: TilesStepping | _StateBuffer = self._back or self
        done = 0
        for steps in launches_of(n_steps, self.tile_geometry):
            self._advance_tiles(source, target, steps, dt, self.time + done * dt)
            source, target = target, source
            done += steps
        if source is not self:  # an odd number of launches: the state back home
            self._copy_state(source, self)

    def _compile_tiles(self) -> None:
        """Compile the kernels without a step: each launch copies the tiles' own
        blocks, and the state ends where it began."""
        back = self._back or self
        self._advance_tiles(self, back, 0, self.scene.dt, 0.0)
        if back is not self:
            self._advance_tiles(back, self, 0, self.scene.dt, 0.0)
            self._copy_state(back, self)

    @ti.kernel
    def _advance_tiles(
        self,
        source: ti.template(),
        target: ti.template(),
        n_steps: ti.i32,
        dt_arg: ti.f64,
        t_start: ti.f64,
    ):
        """``n_steps`` steps of every tile of every realization (``py``): a
        work group per tile reads the tile from ``source``, runs the steps in shared
        memory, pass after pass with the group synchronised between them, and writes
        its own blocks to ``target``."""
        geometry = self.tile_geometry
        threads = ti.static(geometry.block_dim)
        ti.loop_config(block_dim=threads)
        for t in range(self.realizations * geometry.n_tiles * threads):
            thread = t % threads
            r = t // threads // geometry.n_tiles
            origin = tile_origin(geometry, t // threads % geometry.n_tiles)
            # Made in ti.static (a Python object of the compile, as the engine is).
            (view,) = ti.static((TileView(self, geometry, origin),))
            for q in range(geometry.cells_per_thread):
                c = q * threads + thread
                if c < geometry.cells:
                    place = cell_place(geometry, c)
                    if in_lattice(geometry, origin, place):
                        I = block_index(geometry, r, origin, place)
                        for pair in ti.static(view.pairs(source)):
                            pair[0][I] = pair[1][I]
            ti.simt.block.sync()
            for step in range(n_steps):
                sp = self._step_params_of(dt_arg, t_start + step * dt_arg)
                for p in ti.static(range(len(self.passes))):
                    for q in range(geometry.cells_per_thread):
                        c = q * threads + thread
                        if c < geometry.cells:
                            place = cell_place(geometry, c)
                            if in_lattice(geometry, origin, place):
                                I = block_index(geometry, r, origin, place)
                                passes.run_pass(view, p, I, sp)
                    ti.simt.block.sync()
            for q in range(geometry.cells_per_thread):
                c = q * threads + thread
                if c < geometry.cells:
                    place = cell_place(geometry, c)
                    if in_lattice(geometry, origin, place) and is_own(
                        geometry, origin, place
                    ):
                        I = block_index(geometry, r, origin, place)
                        for pair in ti.static(view.pairs(target)):
                            pair[1][I] = ti.cast(pair[0][I], pair[1].dtype)
            ti.simt.block.sync()  # before the group's next tile fills the arrays

    @ti.kernel
    def _copy_state(self, source: ti.template(), target: ti.template()):
        for I in ti.grouped(self.x):
            for name in ti.static(state_names(self.scene)):
                ti.static(getattr(target, name))[I] = ti.static(getattr(source, name))[I]


__all__ = [
    "BLOCK_DIM",
    "LAUNCH_UPDATES",
    "MIN_OWN_SHARE",
    "TARGET_OWN_SHARE",
    "TileField",
    "TileGeometry",
    "TileView",
    "TilesStepping",
    "cell_bytes",
    "launches_of",
    "plan_tiles",
    "shared_names",
    "state_bytes",
    "state_names",
]
