"""The Taichi engine: an ensemble of slider-block lattices advanced in parallel.

State lives in Taichi fields ``x``, ``v``, the stored force ``force`` and a per-block
``flag`` (stuck, slipping, sticking), of shape ``(groups, N)`` or ``(groups, L, L)``;
with ``lanes > 1`` each element is a vector of a group's realizations.  The public
methods take and give numpy arrays of shape ``(R, N)`` or ``(R, L, L)``.

One time step is a sequence of *passes*; each pass visits every block once and
reads its neighbours only in fields that the pass does not write, so a pass may run
over the blocks in any order or in parallel (see ``passes.py``).  Three stepping
strategies run the same passes:

``"ensemble"``
    one kernel launch runs many steps: a parallel loop over groups of realizations,
    and inside it serial loops over steps and over the lattice.  The realizations of
    a group sit in the lanes of a ``ti.Vector`` (``lanes`` of them), so every block
    update is a SIMD operation over the group, and a step is one sweep with its
    passes interleaved line by line (``_pipelined_step``).  Best on a CPU (kernel
    launches are expensive there, and a launch per step would dominate).
``"bands"``
    for huge lattices on a CPU: each lattice is cut into bands of lines, one per
    thread, and each band is swept like a group of the ``ensemble`` strategy (all
    the realizations in its lanes, the passes interleaved line by line), so that the
    state streams through memory once per step.  The lines next to a cut (its seam)
    wait for the neighbouring band and are finished, pass by pass, by a second
    launch; two launches per step (``_band_sweeps``, ``_band_seams``).
``"tiles"``
    for a GPU: each work group holds a tile of one realization (and a halo around
    it) in its on-chip shared memory and runs many steps on it per launch, reading
    and writing the state in the device's memory once per launch (``tiles.py``).
``"lattice"``
    parallel loops over all blocks of all realizations, a launch for each pass
    that reads at the neighbours what the pass before it wrote (Verlet 2 a step,
    RK4 5; ``_advance_by_passes``): a GPU's strategy where a tile does not fit in
    its shared memory.

All give the numpy oracle's numbers; ``"auto"`` picks by backend and lattice size
(``choose_strategy``).
"""

import numpy as np
import taichi as ti

from ...model.initial import State, state_from_arrays
from ...model.lattice import boundary_of
from ...model.scene import Scene
from ..protocol import Clocked, SimulationError, require_finite, start_state
from . import passes, tiles
from .devices import check_device_memory, shared_memory
from .runtime import current_arch, ensure_initialized, padding_after

STUCK = passes.STUCK
SLIPPING = passes.SLIPPING

STRATEGIES = ("auto", "ensemble", "bands", "tiles", "lattice")

#: Lattices of more blocks than this are cut into bands on a CPU (``"auto"``): their
#: state no longer fits a core's L2 cache, and wide lanes matter more than groups.
BANDS_FROM = 1 << 16

#: Taichi's CPU backend cuts a top-level loop into one contiguous block per thread,
#: each of at least 512 iterations, so a loop over a few groups would run on one
#: thread.  The loops over groups therefore run over ``groups * SPREAD`` iterations
#: of which every SPREAD-th does the work of one group: the groups spread over the
#: threads while every other loop keeps Taichi's (vectorising) default.
SPREAD = 512
#: Blocks in a line (tile) of a 1D sweep: 8 measured best on the development
#: machine (against 32: 1D f64 +10%; docs/BENCHMARKS.md).
LINE_BLOCKS = 8


def choose_strategy(scene: Scene, arch: str) -> str:
    """The stepping strategy ``"auto"`` picks for ``scene`` on ``arch``: on a GPU
    ``tiles`` where a tile of at least :data:`~.tiles.MIN_OWN_SHARE` own blocks fits
    in a work group's shared memory, ``lattice`` otherwise; on a CPU ``ensemble``,
    or ``bands`` for a lattice of more than :data:`BANDS_FROM` blocks."""
    if arch != "cpu":
        plan = tiles.plan_tiles(
            scene, len(passes.PASSES[scene.integrator]), shared_memory(arch)
        )
        return "lattice" if plan is None else "tiles"
    if scene.n_blocks <= BANDS_FROM:
        return "ensemble"
    return "bands"


#: Bytes of an element of each field type the engine allocates.
_BYTES = {ti.i8: 1, ti.i32: 4, ti.i64: 8, ti.f32: 4, ti.f64: 8}

#: Bytes of the SIMD vectors the CPU backend's code generator uses (LLVM keeps to
#: 256-bit vectors on x86 even where AVX-512 is there): a group of lanes fills one.
SIMD_BYTES = 32


def choose_lanes(scene: Scene, stepping: str, threads: int = 1) -> int:
    """Realizations per SIMD group for ``stepping`` (1 means one realization per
    group, no vector lanes).  The ``lattice`` and ``tiles`` strategies always use 1.

    A group fills one SIMD vector (:data:`SIMD_BYTES`: 4 lanes in f64, 8 in f32),
    and has fewer lanes where the realizations would otherwise leave a thread
    without a group (``ensemble``: at most ``R / threads`` per group, rounded up to
    a power of two).  Narrow groups measured faster than wide ones (16 lanes) on the
    development machine: a vector per block, its group's state in the core's L2
    (docs/BENCHMARKS.md).  The ``bands`` strategy shares each lattice out among the
    threads, so its groups are as wide as the realizations allow."""
    if stepping in ("lattice", "tiles") or scene.realizations == 1:
        return 1
    vector = SIMD_BYTES // (4 if scene.dtype == "f32" else 8)
    share = scene.realizations
    if stepping == "ensemble":
        share = -(-scene.realizations // max(1, threads))
    return min(vector, 1 << (share - 1).bit_length())


class Interior:
    """The engine as seen from blocks that are not at an edge along the lattice axes
    ``axes``: the same fields and structure, but their neighbours' indices along
    those axes need no wrap and no test of the edge.  Handed to the per-block
    functions (``passes``) in place of the engine; the code is the same, less
    the edge handling.  Used for the inner lines of a 1D sweep (``axes = (1,)``)."""

    __slots__ = ("_engine", "interior_axes")

    def __init__(self, engine: "Engine", axes: tuple[int, ...]):
        self._engine = engine
        self.interior_axes = axes

    def __getattr__(self, name):
        if name in Interior.__slots__:  # not set (a copy being made): no recursion
            raise AttributeError(name)
        return getattr(self._engine, name)


@ti.data_oriented
class Engine(tiles.TilesStepping, Clocked):
    """An ensemble of lattices in Taichi fields, advanced by one integrator.

    Parameters
    ----------
    scene : Scene
        What to simulate; fixes the fields' shapes and the compiled kernels
        (dimension, boundary, integrator and dtype are compile-time structure).
    state : State, optional
        Initial state; default ``initial_state(scene)``.
    stepping : {"auto", "ensemble", "bands", "tiles", "lattice"}
        Stepping strategy (module docstring). ``auto`` picks per backend and size.
    lanes : int, optional
        Realizations per SIMD group in the ``ensemble`` and ``bands`` strategies (a
        power of two); default (``choose_lanes``): one SIMD vector (4 in f64, 8 in
        f32), fewer where a thread would otherwise get no group.
    pipeline : bool
        ``ensemble`` strategy: run a step as one sweep with its passes interleaved
        line by line (default), or pass after pass (``False``). Same numbers.
    bands : int, optional
        ``bands`` strategy: how many bands each lattice is cut into; default one per
        CPU thread (fewer when the lattice has too few lines).
    shared_bytes : int, optional
        ``tiles`` strategy: the shared memory of a work group to plan the tiles for;
        default the device's (``devices.shared_memory``).  Less makes smaller tiles
        (the tests cut small lattices into many).

    Notes
    -----
    ``taichi_slider.init`` is called with ``arch="cpu"`` if Taichi is not running yet.
    """

    #: The values each integer entry of :meth:`checkpoint` may hold (the stick/slip
    #: flags); a loaded checkpoint with another is damaged.
    checkpoint_values = {"flag": (STUCK, SLIPPING, passes.STICKING)}

    def __init__(
        self,
        scene: Scene,
        state: State | None = None,
        stepping: str = "auto",
        lanes: int | None = None,
        pipeline: bool = True,
        bands: int | None = None,
        shared_bytes: int | None = None,
    ):
        if stepping not in STRATEGIES:
            raise ValueError(f"stepping = {stepping!r}: allowed: {', '.join(STRATEGIES)}")
        self.arch = ensure_initialized()
        self.scene = scene
        self._shared_bytes = shared_bytes
        # Compile-time structure, read by ti.static in the kernels (passes.py).
        self.boundary = boundary_of(scene.bc)
        self._schedule(stepping, lanes, pipeline, bands)
        if self.arch != "cpu":  # the CPU's memory is checked by make_engine
            check_device_memory(scene, self.arch, self._second_buffer_bytes())
        self._allocate()
        self.set_state(start_state(scene, state))

    # ------------------------------------------------------------------ layout
    def _schedule(
        self, stepping: str, lanes: int | None, pipeline: bool, bands: int | None
    ) -> None:
        """The scheduling: stepping strategy, lanes and groups of realizations, the
        passes of a step, the lines of the sweep and whether they are pipelined."""
        scene = self.scene
        self.stepping = (
            choose_strategy(scene, self.arch) if stepping == "auto" else stepping
        )
        if lanes is None:
            threads = ti.cfg.cpu_max_num_threads
            lanes = choose_lanes(scene, self.stepping, threads)
        if lanes < 1 or lanes & (lanes - 1) or (lanes > 1 and self.stepping == "lattice"):
            raise ValueError(
                f"lanes = {lanes}: must be a power of two, and 1 with stepping = 'lattice'"
            )
        self.lanes = lanes
        self.groups = -(-scene.realizations // lanes)
        self.passes = passes.PASSES[scene.integrator]
        self.tiles = self._plan_tiles()
        # The single-sweep order needs room for the lag of every pass and for the
        # seam of a periodic lattice; tiny lattices run pass after pass.
        # A "line" is the unit of the sweep: a row in 2D, a tile of LINE_BLOCKS
        # blocks in 1D (fewer where the lattice is small).
        self.line_length = (
            scene.size
            if scene.dim == 2
            else next(
                t
                for t in (LINE_BLOCKS, 4, 2, 1)
                if (scene.size % t == 0 and scene.size // t >= 2 * len(self.passes) + 2)
                or t == 1
            )
        )
        self.n_lines = scene.size if scene.dim == 2 else scene.size // self.line_length
        self.pipelined = (
            self.stepping in ("ensemble", "bands")
            and pipeline
            and self.n_lines >= 2 * len(self.passes) + 2
        )
        # Bands: one per thread, each of at least 2 k + 2 lines (k passes), so that
        # its inside is not empty and the seams at its two ends do not meet.
        if self.stepping == "bands" and not self.pipelined:
            raise ValueError(
                f"stepping = 'bands' needs at least {2 * len(self.passes) + 2} lines "
                f"(and pipeline = True); this lattice has {self.n_lines}"
            )
        most = max(1, self.n_lines // (2 * len(self.passes) + 2))
        if bands is not None and not (1 <= bands <= most and self.stepping == "bands"):
            raise ValueError(
                f"bands = {bands}: needs stepping = 'bands' and 1 <= bands <= {most} "
                f"(bands of at least {2 * len(self.passes) + 2} lines)"
            )
        if self.stepping != "bands":
            self.n_bands = 1
        else:
            self.n_bands = bands or min(ti.cfg.cpu_max_num_threads, most)
        # The cuts between bands (first line of each band but the first); on a
        # periodic lattice line 0 is a cut too (the seam across the wrap).
        first = 0 if self.boundary.wraps else 1
        self.n_cuts = self.n_bands - first

    def _allocate(self) -> None:
        """The field layout: (groups, *lattice) fields, vectors of the group's
        realizations when lanes > 1; the scene options' fields only when on."""
        scene, lanes = self.scene, self.lanes
        self.dtype = ti.f32 if scene.dtype == "f32" else ti.f64
        self.step_params = passes.step_params(self.dtype)
        # Compile-time structure, read by ti.static in the kernels.
        self.dim = scene.dim
        self.size = scene.size
        self.realizations = scene.realizations
        self.lattice_shape = scene.lattice_shape
        self.interior_axes: tuple[int, ...] = ()  # every block may be at an edge
        # The view for the inner lines of a 1D sweep (no block at an edge).
        self._inner_1 = Interior(self, (1,))

        # Fields are (groups, *lattice); with lanes > 1 each element is a vector of
        # the group's realizations.
        shape = (self.groups,) + scene.lattice_shape
        self.field_shape = shape
        self._padding: list = []

        def field(dtype):
            if lanes == 1:
                made = ti.field(dtype, shape)
            else:
                made = ti.Vector.field(lanes, dtype, shape)
            self._pad_after(dtype, lanes * int(np.prod(shape)))
            return made

        self.x = field(self.dtype)
        self.v = field(self.dtype)
        self.force = field(self.dtype)
        self.shift = field(self.dtype)
        # Flags in one byte: stuck, slipping, sticking. Measured 8-13% faster than
        # flags in the state's float type (docs/BENCHMARKS.md, "Fast kernels").
        self.flag_dtype = ti.i8
        self.flag = field(self.flag_dtype)
        if scene.integrator == "rk4":
            # Stage buffers: two for stage positions (ping-pong), one for the stage
            # velocity, two accumulators of the RK4 sums.
            self.stage_a = field(self.dtype)
            self.stage_b = field(self.dtype)
            self.stage_w = field(self.dtype)
            self.acc_x = field(self.dtype)
            self.acc_v = field(self.dtype)
        # Scene options (docs/EXTENSIONS.md): compile-time switches; their numbers are
        # run-time values in a 0-D field (k_plate, v_plate, f_dynamic, plate position
        # now), allocated only when an option is on.
        self.has_plate = scene.has_plate
        self.has_friction = scene.has_friction
        if self.has_plate or self.has_friction:
            self.options = ti.Vector.field(passes.N_OPTIONS, ti.f64, ())
            values = [0.0] * passes.N_OPTIONS
            values[passes.K_PLATE] = scene.k_plate
            values[passes.V_PLATE] = scene.v_plate
            values[passes.F_DYNAMIC] = scene.f_dynamic
            self.options[None] = values
            # Energy flows per block, accumulated in f64: work done by the plate and
            # energy dissipated by dynamic friction.
            self.work = field(ti.f64)
            self.dissipated = field(ti.f64)
        if self.has_friction:
            # Direction of the friction force in the current step (+1 or -1).
            self.direction = field(self.dtype)
        # Per line (tile in 1D, row in 2D): did a block of it stick in this step?
        self.line_sticks = ti.field(ti.i32, (self.groups, self.n_lines))
        self._pad_after(ti.i32, self.groups * self.n_lines)
        # lazy_shift: the line strategies write shifts only where a block sticks,
        # one store per block less in the rules pass.  The rule that keeps them
        # right: between steps a line's shifts are nonzero only where its
        # line_sticks is 1, and the rules pass clears such a line first.  With
        # friction every turning block has a shift; the naive rule has none.
        self.lazy_shift = (
            self.stepping in ("ensemble", "bands")
            and not self.has_friction
            and scene.stick_rule != "naive"
        )
        self.energy_sum = ti.field(ti.f64, scene.realizations)
        self.stuck_count = ti.field(ti.i64, scene.realizations)
        self._allocate_second_copy(field)

    def _pad_after(self, dtype, count: int) -> None:
        """On a GPU, pad the field just made (``count`` elements of ``dtype``) to a
        multiple of 8 bytes (``runtime.padding_after``: a Taichi Vulkan fault)."""
        padding = padding_after(count * _BYTES[dtype])
        if padding is not None:
            self._padding.append(padding)

    # ------------------------------------------------------------------ state
    def set_state(self, state: State, time: float = 0.0, dt: float | None = None) -> None:
        """Load a state (numpy arrays of the ensemble shape) and compute its forces.

        The clock starts again at ``time`` (with step ``dt`` if given: a restart at
        another step size, validated as ``Scene.dt``).  Arrays of one
        realization's shape are used for every realization; ``ValueError`` for a wrong
        shape, NaN/Inf, or a stuck block with nonzero velocity."""
        state = state_from_arrays(
            self.scene, state.x, state.v, state.slipping, source="state"
        )
        np_dtype = np.float32 if self.dtype == ti.f32 else np.float64
        self.x.from_numpy(self._to_fields(state.x.astype(np_dtype)))
        self.v.from_numpy(self._to_fields(state.v.astype(np_dtype)))
        flags = np.where(state.slipping, SLIPPING, STUCK).astype(np.int8)
        self.flag.from_numpy(self._to_fields(flags))
        self._start_clock(time, dt)
        if self.has_plate or self.has_friction:
            self.work.fill(0.0)
            self.dissipated.fill(0.0)
            self._set_plate_time()
        self._init_force()

    def _set_plate_time(self, time: float | None = None) -> None:
        """Put the plate where it is at ``time`` (default: now), for forces and
        energies."""
        if self.has_plate:
            now = self.time if time is None else time
            self.options[None][passes.X_PLATE] = self.scene.v_plate * now

    def energy_flows(self) -> tuple[np.ndarray, np.ndarray]:
        """Work done by the plate and energy dissipated by friction since the state
        was set, float64, shape (R,) each (zeros when the options are off)."""
        if not (self.has_plate or self.has_friction):
            zeros = np.zeros(self.scene.realizations)
            return zeros, zeros.copy()
        shape = (self.scene.realizations, -1)
        work = self._from_fields(self.work.to_numpy()).reshape(shape).sum(axis=1)
        lost = self._from_fields(self.dissipated.to_numpy()).reshape(shape).sum(axis=1)
        return work, lost

    def checkpoint(self) -> dict[str, np.ndarray]:
        """Everything the stepping depends on, as numpy arrays in the ensemble layout:
        state, flags, the stored forces (updated incrementally, so not recomputable
        bit for bit), the energy flows and the clock.  :meth:`restore` continues
        from it exactly as if the run had not stopped."""
        data = {
            name: self._from_fields(getattr(self, name).to_numpy())
            for name in self._checkpoint_fields()
        }
        data.update(self.clock.to_arrays())
        return data

    def restore(self, data: dict[str, np.ndarray]) -> None:
        """Continue from :meth:`checkpoint` output (of an engine of the same scene)."""
        for name in self._checkpoint_fields():
            field = getattr(self, name)
            value = np.asarray(data[name])
            expected = self._from_fields(field.to_numpy()).shape
            if value.shape != expected:
                raise ValueError(
                    f"checkpoint field {name!r} has shape {value.shape}, "
                    f"expected {expected}"
                )
            np_dtype = {ti.f32: np.float32, ti.i8: np.int8}.get(field.dtype, np.float64)
            field.from_numpy(self._to_fields(value.astype(np_dtype)))
        # The shifts of the stopped run: zero them, so that line_sticks (not saved)
        # cannot leave a stale one where the rule above needs a zero.
        self.shift.fill(0)
        self.clock.restore(data)
        self._set_plate_time()

    def _checkpoint_fields(self) -> tuple[str, ...]:
        names: tuple[str, ...] = ("x", "v", "flag", "force")
        if self.has_plate or self.has_friction:
            names += ("work", "dissipated")
        return names

    def get_state(self) -> State:
        """The current state as numpy arrays (copies)."""
        return State(
            self._from_fields(self.x.to_numpy()),
            self._from_fields(self.v.to_numpy()),
            self._from_fields(self.flag.to_numpy()) == SLIPPING,
        )

    def get_slipping(self) -> np.ndarray:
        """The stick flags alone (True: slipping), shape ``(R, ...)``."""
        return self._from_fields(self.flag.to_numpy()) == SLIPPING

    def get_force(self) -> np.ndarray:
        """The stored net force on every block (eq. 7 / 25), shape ``(R, ...)``."""
        return self._from_fields(self.force.to_numpy())

    def _to_fields(self, a: np.ndarray) -> np.ndarray:
        """(R, *lattice) -> the fields' layout: padded to whole groups, lanes last.
        Padding realizations are all zero: stuck at rest, they never move."""
        if self.lanes == 1:
            return np.ascontiguousarray(a)
        padded = np.zeros((self.groups * self.lanes,) + a.shape[1:], dtype=a.dtype)
        padded[: a.shape[0]] = a
        grouped = padded.reshape((self.groups, self.lanes) + a.shape[1:])
        return np.ascontiguousarray(np.moveaxis(grouped, 1, -1))

    def _from_fields(self, a: np.ndarray) -> np.ndarray:
        """The fields' layout -> (R, *lattice)."""
        if self.lanes == 1:
            return a
        grouped = np.moveaxis(a, -1, 1)
        flat = grouped.reshape((self.groups * self.lanes,) + grouped.shape[2:])
        return np.ascontiguousarray(flat[: self.scene.realizations])

    # ------------------------------------------------------------------ stepping
    def _advance(self, n_steps: int) -> None:
        """Advance every realization by ``n_steps`` time steps (blocks until done);
        ``dt`` is a kernel argument, so a restart at another step compiles nothing."""
        dt = self.dt
        if self.stepping == "ensemble":
            self._advance_ensemble(n_steps, dt, self.time)
        elif self.stepping == "bands":
            for k in range(n_steps):
                self._band_sweeps(dt, self.time + k * dt)
                self._band_seams(dt, self.time + k * dt)
        elif self.stepping == "tiles":
            self._advance_in_tiles(n_steps, dt)
        else:
            self._advance_by_passes(n_steps, dt)
        ti.sync()
        self._set_plate_time(self.clock.step_time(n_steps))

    def _advance_by_passes(self, n_steps: int, dt: float) -> None:
        """The ``lattice`` strategy: a launch per pass that reads at the neighbours
        what the pass before it wrote (the device-wide synchronisation that needs),
        so ``passes - 1`` launches a step (Verlet 2, RK4 5).  A step's first pass
        reads and writes only its own block, so it runs in the launch of the step
        before's last pass, block by block after it."""
        if n_steps == 0:
            return
        last = len(self.passes) - 1
        self._pass_kernel(0, self.groups, dt, self.time)
        for k in range(n_steps):
            t_now = self.time + k * dt
            for p in range(1, last):
                self._pass_kernel(p, self.groups, dt, t_now)
            if k + 1 < n_steps:
                self._last_and_first_kernel(self.groups, dt, t_now)
            else:
                self._pass_kernel(last, self.groups, dt, t_now)

    def compile(self) -> None:
        """Compile every kernel of this engine without changing its state."""
        if self.stepping == "ensemble":
            self._advance_ensemble(0, self.scene.dt, 0.0)
        elif self.stepping == "tiles":
            self._compile_tiles()
        elif self.stepping == "bands":
            # Compiled on a copy of the state: a step is not free of side effects.
            data = self.checkpoint()
            self._band_sweeps(self.scene.dt, 0.0)
            self._band_seams(self.scene.dt, 0.0)
            self.restore(data)
        else:
            for p in range(len(self.passes)):
                self._pass_kernel(p, 0, self.scene.dt, 0.0)
            self._last_and_first_kernel(0, self.scene.dt, 0.0)
        self._measure()
        ti.sync()

    # ------------------------------------------------------------------ observables
    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        """Total energy (float64, accumulated in f64) and stuck fraction per realization.

        Returns
        -------
        energy : ndarray, shape (R,)
        stuck_fraction : ndarray, shape (R,)
        """
        self._measure()
        energy = self.energy_sum.to_numpy()
        stuck = self.stuck_count.to_numpy() / self.scene.n_blocks
        return energy, stuck

    def block_energy(self) -> np.ndarray:
        """Energy of every block (docs/MODEL.md), float64, shape ``(R, N)`` or
        ``(R, L, L)``."""
        shape = self.field_shape + ((self.lanes,) if self.lanes > 1 else ())
        out = np.zeros(shape, dtype=np.float64)
        self._fill_block_energy(out)
        return self._from_fields(out)

    def check_finite(self, energy: np.ndarray) -> None:
        """Raise :class:`SimulationError` naming the realizations whose state is not
        finite."""
        require_finite(
            energy,
            f"by step {self.steps_done} (T = {self.time:g}); dt = {self.dt:g} with "
            f"{self.scene.integrator} must stay below {self.scene.stability_limit:g}",
        )

    # ------------------------------------------------------------------ kernels
    @ti.func
    def _index(self, r, J):
        if ti.static(self.dim == 1):
            return ti.Vector([r, J[0]])
        else:
            return ti.Vector([r, J[0], J[1]])

    @ti.func
    def value(self, a: ti.template(), r, J):
        """Field ``a`` (an engine field) for realization ``r`` at lattice index ``J``
        (a vector of 1 or 2 ints), whatever the lane layout."""
        I = self._index(r // self.lanes, J)
        if ti.static(self.lanes == 1):
            return a[I]
        else:
            k = r % self.lanes
            result = a[I][0]
            for q in ti.static(range(1, self.lanes)):
                if k == q:
                    result = a[I][q]
            return result

    @ti.func
    def block_energy_of(self, r, J):
        """Energy of block ``J`` of realization ``r`` (f64), whatever the lane layout."""
        I = self._index(r // self.lanes, J)
        if ti.static(self.lanes == 1):
            return passes.block_energy(self, I)
        else:
            k = r % self.lanes
            energy = passes.block_energy(self, I)
            result = energy[0]
            for q in ti.static(range(1, self.lanes)):
                if k == q:
                    result = energy[q]
            return result

    @ti.kernel
    def _advance_ensemble(self, n_steps: ti.i32, dt_arg: ti.f64, t_start: ti.f64):
        for t in range(self.groups * SPREAD):
            if t % SPREAD != 0:
                continue
            g = t // SPREAD
            for step in range(n_steps):
                sp = self._step_params_of(dt_arg, t_start + step * dt_arg)
                if ti.static(self.pipelined):
                    self._pipelined_step(g, sp)
                else:
                    for p in ti.static(range(len(self.passes))):
                        for j in range(self.n_lines):
                            self._run_line(p, g, j, sp)

    @ti.func
    def _run_line(self, p: ti.template(), g, j, sp):
        """Pass ``p`` on line ``j`` of group ``g``: a tile of blocks (1D) or a row (2D).

        The rules pass records in ``line_sticks`` whether a block of the line stuck;
        the shifts pass skips a line with no sticking block on it or next to it
        (there every shift it would add is zero)."""
        if ti.static(self.passes[p] == "shifts"):
            n = ti.static(self.n_lines)
            need = self.line_sticks[g, j]
            if ti.static(self.boundary.wraps):
                need = need | self.line_sticks[g, (j + n - 1) % n]
                need = need | self.line_sticks[g, (j + 1) % n]
            else:
                if j > 0:
                    need = need | self.line_sticks[g, j - 1]
                if j < n - 1:
                    need = need | self.line_sticks[g, j + 1]
            if ti.static(self.has_friction):
                need = 1  # blocks that turn and slip on get a friction shift too
            if need:
                self._run_line_blocks(p, g, j, sp)
        elif ti.static(self.passes[p] == "rules"):
            if ti.static(self.lazy_shift):
                if self.line_sticks[g, j]:
                    self._clear_line_shift(g, j)
            self.line_sticks[g, j] = self._run_line_blocks(p, g, j, sp)
        else:
            self._run_line_blocks(p, g, j, sp)

    @ti.func
    def _run_line_blocks(self, p: ti.template(), g, j, sp):
        """Pass ``p`` on every block of line ``j``; returns 1 if one of them is sticking.

        In 1D the lines inside the lattice run the pass without the edge handling
        (:class:`Interior`): 7-18% faster.  In 2D the wrap of a row's neighbours is
        the same for the whole row (the compiler hoists it), and cutting the rows to
        spare the columns' wrap measured slower (docs/BENCHMARKS.md)."""
        sticking = 0
        if ti.static(self.dim == 1):
            n = ti.static(self.n_lines)
            if 0 < j and j < n - 1:
                sticking = self._run_blocks(p, self._inner_1, g, j, sp)
            else:
                sticking = self._run_blocks(p, self, g, j, sp)
        else:
            sticking = self._run_blocks(p, self, g, j, sp)
        return sticking

    @ti.func
    def _line_block(self, g, j, c):
        """Index of block ``c`` of line ``j`` of group ``g``."""
        if ti.static(self.dim == 1):
            return ti.Vector([g, j * self.line_length + c])
        else:
            return ti.Vector([g, j, c])

    @ti.func
    def _run_blocks(self, p: ti.template(), view: ti.template(), g, j, sp):
        """Pass ``p`` on the blocks of line ``j`` of group ``g``, with the engine seen
        as ``view`` (itself or an :class:`Interior`); returns 1 if one of them is
        sticking."""
        sticking = 0
        for c in range(self.line_length):
            I = self._line_block(g, j, c)
            passes.run_pass(view, p, I, sp)
            sticking = sticking | passes.any_equal(self.flag, I, passes.STICKING)
        return sticking

    @ti.func
    def _clear_line_shift(self, g, j):
        """Zero the shifts of line ``j`` of group ``g`` (it stuck in the step before;
        with ``lazy_shift`` the rules pass writes only the shifts of sticking
        blocks)."""
        for c in range(self.line_length):
            self.shift[self._line_block(g, j, c)] = ti.cast(0, self.dtype)

    @ti.func
    def _pipelined_step(self, g, sp):
        """One step of group ``g`` as a single sweep: pass p runs p lines behind pass
        p-1, so that a line is worked on while it is in the L1 cache.

        Pass p on line j needs pass p-1 done on lines j-1, j, j+1, and nothing else:
        each pass reads at neighbours only fields that the pass before it wrote, and
        writes nothing that an earlier pass reads at a neighbour.  The lagged order
        keeps that on every line; on a periodic lattice the lines next to the seam
        (pass p: lines N-p+1 .. N-1 and 0 .. p-1) wait for the end of the sweep and
        then run, pass by pass, across the seam."""
        k = ti.static(len(self.passes))
        n = ti.static(self.n_lines)
        for t in range(n + k - 1):
            for p in ti.static(range(k)):
                j = t - p
                lo = ti.static(p if self.boundary.wraps else 0)
                hi = ti.static(n - max(p - 1, 0) if self.boundary.wraps else n)
                if lo <= j and j < hi:
                    self._run_line(p, g, j, sp)
        if ti.static(self.boundary.wraps):
            for p in ti.static(range(1, k)):
                for q in range(2 * p - 1):
                    self._run_line(p, g, (n - (p - 1) + q) % n, sp)

    @ti.func
    def _step_params_of(self, dt_arg, t_now):
        """The step's parameters (``passes.step_params``) from the f64 step
        ``dt_arg`` and ``t_now``, the time at the step's start.

        Made inside each thread's task (the kernels' loops), not before the loop:
        there they would live in the runtime's memory and be reloaded for every
        block (docs/BENCHMARKS.md, "Fast kernels")."""
        return self.step_params(
            dt=ti.cast(dt_arg, self.dtype),
            half_dt=ti.cast(dt_arg * 0.5, self.dtype),
            sixth_dt=ti.cast(dt_arg / 6.0, self.dtype),
            t_now=t_now,
        )

    @ti.func
    def _band_edges(self, b):
        """First and one-past-last line of band ``b`` (the bands share the lines out
        evenly, in order)."""
        return b * self.n_lines // self.n_bands, (b + 1) * self.n_lines // self.n_bands

    @ti.kernel
    def _band_sweeps(self, dt_arg: ti.f64, t_now: ti.f64):
        """One step on the inside of every band of every group, one band per thread.

        Pass p runs on the lines of its band whose neighbours pass p - 1 has done in
        this band: lines ``lo + p .. hi - p - 1`` next to cuts (a lattice edge, not
        a cut, holds nothing back).  The rest is ``_band_seams``'s."""
        k = ti.static(len(self.passes))
        for t in range(self.groups * self.n_bands * SPREAD):
            if t % SPREAD != 0:
                continue
            sp = self._step_params_of(dt_arg, t_now)
            g = t // SPREAD // self.n_bands
            b = t // SPREAD % self.n_bands
            lo, hi = self._band_edges(b)
            cut_lo = 1
            cut_hi = 1
            if ti.static(not self.boundary.wraps):
                cut_lo = ti.select(b == 0, 0, 1)
                cut_hi = ti.select(b == self.n_bands - 1, 0, 1)
            for s in range(lo, hi + k - 1):
                for p in ti.static(range(k)):
                    j = s - p
                    if lo + p * cut_lo <= j and j < hi - p * cut_hi:
                        self._run_line(p, g, j, sp)

    @ti.kernel
    def _band_seams(self, dt_arg: ti.f64, t_now: ti.f64):
        """The rest of the step, at every cut: pass p on the 2 p lines around it,
        pass after pass (pass p - 1 has then done their neighbours)."""
        k = ti.static(len(self.passes))
        n = ti.static(self.n_lines)
        first = ti.static(0 if self.boundary.wraps else 1)
        for t in range(self.groups * self.n_cuts * SPREAD):
            if t % SPREAD != 0:
                continue
            sp = self._step_params_of(dt_arg, t_now)
            g = t // SPREAD // self.n_cuts
            cut, _ = self._band_edges(t // SPREAD % self.n_cuts + first)
            for p in ti.static(range(1, k)):
                for q in range(2 * p):
                    self._run_line(p, g, (cut - p + q + n) % n, sp)

    @ti.kernel
    def _pass_kernel(
        self,
        p: ti.template(),
        n_groups: ti.i32,
        dt_arg: ti.f64,
        t_now: ti.f64,
    ):
        for I in ti.grouped(ti.ndrange(n_groups, *self.lattice_shape)):
            sp = self._step_params_of(dt_arg, t_now)
            passes.run_pass(self, p, I, sp)

    @ti.kernel
    def _last_and_first_kernel(self, n_groups: ti.i32, dt_arg: ti.f64, t_now: ti.f64):
        """A step's last pass, then, on the same block, the next step's first."""
        for I in ti.grouped(ti.ndrange(n_groups, *self.lattice_shape)):
            sp = self._step_params_of(dt_arg, t_now)
            passes.run_pass(self, ti.static(len(self.passes) - 1), I, sp)
            sp_next = self._step_params_of(dt_arg, t_now + dt_arg)
            passes.run_pass(self, 0, I, sp_next)

    @ti.kernel
    def _init_force(self):
        for I in ti.grouped(self.x):
            self.force[I] = passes.applied_force(self, self.x, I, passes.plate_now(self))
            self.shift[I] = ti.cast(0, self.dtype)

    @ti.kernel
    def _measure(self):
        if ti.static(self.stepping in ("ensemble", "bands")):
            # One group per thread, summed in a fixed order: deterministic.
            for t in range(self.groups * SPREAD):
                if t % SPREAD != 0:
                    continue
                g = t // SPREAD
                energy = (
                    ti.cast(self.x[self._index(g, ti.Vector([0] * self.dim))], ti.f64) * 0
                )
                stuck = (
                    ti.cast(self.flag[self._index(g, ti.Vector([0] * self.dim))], ti.i64)
                    * 0
                )
                for J in ti.grouped(ti.ndrange(*self.lattice_shape)):
                    I = self._index(g, J)
                    energy = energy + passes.block_energy(self, I)
                    stuck = stuck + ti.cast(self.flag[I] != SLIPPING, ti.i64)
                if ti.static(self.lanes == 1):
                    self.energy_sum[g] = energy
                    self.stuck_count[g] = stuck
                else:
                    for k in ti.static(range(self.lanes)):
                        r = g * self.lanes + k
                        if r < self.realizations:
                            self.energy_sum[r] = energy[k]
                            self.stuck_count[r] = stuck[k]
        else:
            for r in range(self.realizations):
                self.energy_sum[r] = 0.0
                self.stuck_count[r] = 0
            for I in ti.grouped(self.x):
                self.energy_sum[I[0]] += passes.block_energy(self, I)
                if self.flag[I] != SLIPPING:
                    self.stuck_count[I[0]] += 1

    @ti.kernel
    def _fill_block_energy(self, out: ti.types.ndarray()):
        for I in ti.grouped(self.x):
            energy = passes.block_energy(self, I)
            if ti.static(self.lanes == 1):
                out[I] = energy
            else:
                for k in ti.static(range(self.lanes)):
                    if ti.static(self.dim == 1):
                        out[I[0], I[1], k] = energy[k]
                    else:
                        out[I[0], I[1], I[2], k] = energy[k]


__all__ = [
    "STRATEGIES",
    "Engine",
    "SimulationError",
    "choose_lanes",
    "choose_strategy",
    "current_arch",
]
