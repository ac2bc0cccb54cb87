"""The Taichi engine: an ensemble of slider-block lattices advanced in parallel.

State lives in Taichi fields of shape ``(R, N)`` (1D) or ``(R, L, L)`` (2D):
``x``, ``v``, the stored force ``force`` and a per-block ``flag`` (stuck, slipping).

One time step is a sequence of *passes*; each pass visits every block once and
reads its neighbours only in fields that the pass does not write, so a pass may run
over the blocks in any order or in parallel (see ``integrators.py``).  Two stepping
strategies run the same passes:

``"ensemble"``
    one kernel launch runs many steps: a parallel loop over groups of realizations,
    and inside it serial loops over steps, passes and blocks.  The realizations of a
    group sit in the lanes of a ``ti.Vector`` (``lanes`` of them), so every block
    update is a SIMD operation over the group.  Best on a CPU (kernel launches are
    expensive there, and a launch per step would dominate).
``"lattice"``
    a launch per pass, each a parallel loop over all blocks of all realizations.
    Best on a GPU, and for one huge lattice on a CPU.

Both give the same numbers; ``"auto"`` picks by backend and ensemble shape.
"""


import numpy as np
import taichi as ti

from . import integrators
from .initial import State, initial_state, state_from_arrays
from .runtime import current_arch, ensure_initialized
from .scene import Scene

STUCK = integrators.STUCK
SLIPPING = integrators.SLIPPING

STRATEGIES = ("auto", "ensemble", "lattice")


class SimulationError(RuntimeError):
    """The state became non-finite (NaN or Inf)."""


def choose_strategy(scene: Scene, arch: str) -> str:
    """The stepping strategy ``"auto"`` picks for ``scene`` on ``arch``."""
    if arch != "cpu":
        return "lattice"
    if scene.realizations >= 2 or scene.n_blocks <= 1 << 16:
        return "ensemble"
    return "lattice"


def choose_lanes(scene: Scene, stepping: str) -> int:
    """Realizations per SIMD group for ``stepping`` (1 means one realization per
    group, no vector lanes).  The ``lattice`` strategy always uses 1."""
    if stepping != "ensemble" or scene.realizations == 1:
        return 1
    width = 4 if scene.dtype == "f64" else 8
    return min(width, 1 << (scene.realizations - 1).bit_length())


@ti.data_oriented
class Engine:
    """An ensemble of lattices in Taichi fields, advanced by one integrator.

    Parameters
    ----------
    scene : Scene
        What to simulate; fixes the fields' shapes and the compiled kernels
        (dimension, boundary, integrator and dtype are compile-time structure).
    state : State, optional
        Initial state; default ``initial_state(scene)``.
    stepping : {"auto", "ensemble", "lattice"}
        Stepping strategy (module docstring). ``auto`` picks per backend.
    lanes : int, optional
        Realizations per SIMD group in the ``ensemble`` strategy (a power of two);
        default by dtype (4 for f64, 8 for f32, fewer for small ensembles).

    Notes
    -----
    ``taichi_slider.init`` is called with ``arch="cpu"`` if Taichi is not running yet.
    """

    def __init__(self, scene: Scene, state: State | None = None, stepping: str = "auto",
                 lanes: int | None = None):
        if stepping not in STRATEGIES:
            raise ValueError(f"stepping = {stepping!r}: allowed: {', '.join(STRATEGIES)}")
        self.arch = ensure_initialized()
        self.scene = scene
        self.stepping = choose_strategy(scene, self.arch) if stepping == "auto" else stepping
        if lanes is None:
            lanes = choose_lanes(scene, self.stepping)
        if lanes < 1 or lanes & (lanes - 1) or (lanes > 1 and self.stepping != "ensemble"):
            raise ValueError(f"lanes = {lanes}: must be a power of two, and 1 unless "
                             f"stepping = 'ensemble'")
        self.lanes = lanes
        self.groups = -(-scene.realizations // lanes)
        self.dtype = ti.f32 if scene.dtype == "f32" else ti.f64
        # Compile-time structure, read by ti.static in the kernels.
        self.dim = scene.dim
        self.size = scene.size
        self.bc = scene.bc
        self.realizations = scene.realizations
        self.lattice_shape = scene.lattice_shape
        self.passes = integrators.PASSES[scene.integrator]

        # Fields are (groups, *lattice); with lanes > 1 each element is a vector of
        # the group's realizations.
        shape = (self.groups,) + scene.lattice_shape
        self.field_shape = shape

        def field(dtype):
            if lanes == 1:
                return ti.field(dtype, shape)
            return ti.Vector.field(lanes, dtype, shape)

        self.x = field(self.dtype)
        self.v = field(self.dtype)
        self.force = field(self.dtype)
        self.shift = field(self.dtype)
        self.flag = field(ti.i8)
        if scene.integrator == "rk4":
            # Stage buffers: two for stage positions (ping-pong), one for the stage
            # velocity, two accumulators of the RK4 sums.
            self.stage_a = field(self.dtype)
            self.stage_b = field(self.dtype)
            self.stage_w = field(self.dtype)
            self.acc_x = field(self.dtype)
            self.acc_v = field(self.dtype)
        self.energy_sum = ti.field(ti.f64, scene.realizations)
        self.stuck_count = ti.field(ti.i64, scene.realizations)
        self._dt = scene.dt
        self.set_state(state if state is not None else initial_state(scene))

    # ------------------------------------------------------------------ state
    def set_state(self, state: State, time: float = 0.0) -> None:
        """Load a state (numpy arrays of the ensemble shape) and compute its forces.

        The clock is set to ``time`` and the step count to 0.  Arrays of one
        realization's shape are used for every realization; ``ValueError`` for a wrong
        shape, NaN/Inf, or a stuck block with nonzero velocity."""
        state = state_from_arrays(self.scene, state.x, state.v, state.slipping,
                                  source="state")
        np_dtype = np.float32 if self.dtype == ti.f32 else np.float64
        self.x.from_numpy(self._to_fields(state.x.astype(np_dtype)))
        self.v.from_numpy(self._to_fields(state.v.astype(np_dtype)))
        flags = np.where(state.slipping, SLIPPING, STUCK).astype(np.int8)
        self.flag.from_numpy(self._to_fields(flags))
        self._init_force()
        self.steps_done = 0
        self.time = float(time)

    def get_state(self) -> State:
        """The current state as numpy arrays (copies)."""
        return State(self._from_fields(self.x.to_numpy()),
                     self._from_fields(self.v.to_numpy()),
                     self._from_fields(self.flag.to_numpy()) == SLIPPING)

    def get_force(self) -> np.ndarray:
        """The stored net force on every block (eq. 7 / 25), shape ``(R, ...)``."""
        return self._from_fields(self.force.to_numpy())

    def _to_fields(self, a: np.ndarray) -> np.ndarray:
        """(R, *lattice) -> the fields' layout: padded to whole groups, lanes last.
        Padding realizations are all zero: stuck at rest, they never move."""
        if self.lanes == 1:
            return np.ascontiguousarray(a)
        padded = np.zeros((self.groups * self.lanes,) + a.shape[1:], dtype=a.dtype)
        padded[:a.shape[0]] = a
        grouped = padded.reshape((self.groups, self.lanes) + a.shape[1:])
        return np.ascontiguousarray(np.moveaxis(grouped, 1, -1))

    def _from_fields(self, a: np.ndarray) -> np.ndarray:
        """The fields' layout -> (R, *lattice)."""
        if self.lanes == 1:
            return a
        grouped = np.moveaxis(a, -1, 1)
        flat = grouped.reshape((self.groups * self.lanes,) + grouped.shape[2:])
        return np.ascontiguousarray(flat[:self.scene.realizations])

    @property
    def dt(self) -> float:
        """Time step used by :meth:`advance`: a run-time number (a kernel argument),
        initially ``scene.dt``; may be changed between calls within the scheme's
        stability limit."""
        return self._dt

    @dt.setter
    def dt(self, value: float) -> None:
        limit = self.scene.stability_limit
        if not 0 < value < limit:
            raise ValueError(f"dt = {value!r}: must satisfy 0 < dt < {limit:.6g} "
                             f"({self.scene.integrator}, {self.dim}D)")
        self._dt = float(value)

    # ------------------------------------------------------------------ stepping
    def advance(self, n_steps: int) -> None:
        """Advance every realization by ``n_steps`` time steps (blocks until done)."""
        if n_steps < 0:
            raise ValueError(f"n_steps = {n_steps}: must be >= 0")
        if n_steps == 0:
            return
        dt = self._dt
        if self.stepping == "ensemble":
            self._advance_ensemble(n_steps, dt, 1.0)
        else:
            for _ in range(n_steps):
                for p in range(len(self.passes)):
                    self._pass_kernel(p, self.groups, dt, 1.0)
        ti.sync()
        self.steps_done += n_steps
        self.time += n_steps * dt

    def compile(self) -> None:
        """Compile every kernel of this engine without changing its state."""
        if self.stepping == "ensemble":
            self._advance_ensemble(0, self.scene.dt, 1.0)
        else:
            for p in range(len(self.passes)):
                self._pass_kernel(p, 0, self.scene.dt, 1.0)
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
        """Energy of every block (MODEL.md), float64, shape ``(R, N)`` or ``(R, L, L)``."""
        shape = self.field_shape + ((self.lanes,) if self.lanes > 1 else ())
        out = np.zeros(shape, dtype=np.float64)
        self._fill_block_energy(out)
        return self._from_fields(out)

    def check_finite(self, energy: np.ndarray) -> None:
        """Raise :class:`SimulationError` naming the realizations whose state is not finite."""
        bad = np.flatnonzero(~np.isfinite(energy))
        if bad.size:
            raise SimulationError(
                f"non-finite state (NaN or Inf) in realization(s) {bad.tolist()[:10]} "
                f"by step {self.steps_done} (T = {self.time:g}); dt = {self._dt:g} "
                f"with {self.scene.integrator} must stay below "
                f"{self.scene.stability_limit:g}")

    # ------------------------------------------------------------------ kernels
    @ti.func
    def _index(self, r, J):
        if ti.static(self.dim == 1):
            return ti.Vector([r, J[0]])
        else:
            return ti.Vector([r, J[0], J[1]])

    @ti.func
    def _run_pass(self, p: ti.template(), I, dt, half_dt, sixth_dt, threshold):
        integrators.run_pass(self, p, I, dt, half_dt, sixth_dt, threshold)

    @ti.kernel
    def _advance_ensemble(self, n_steps: ti.i32, dt_arg: ti.f64, threshold_arg: ti.f64):
        dt = ti.cast(dt_arg, self.dtype)
        half_dt = ti.cast(dt_arg * 0.5, self.dtype)
        sixth_dt = ti.cast(dt_arg / 6.0, self.dtype)
        threshold = ti.cast(threshold_arg, self.dtype)
        ti.loop_config(block_dim=1)
        for r in range(self.groups):
            for _ in range(n_steps):
                for p in ti.static(range(len(self.passes))):
                    for J in ti.grouped(ti.ndrange(*self.lattice_shape)):
                        self._run_pass(p, self._index(r, J), dt, half_dt, sixth_dt,
                                       threshold)

    @ti.kernel
    def _pass_kernel(self, p: ti.template(), n_real: ti.i32, dt_arg: ti.f64,
                     threshold_arg: ti.f64):
        dt = ti.cast(dt_arg, self.dtype)
        half_dt = ti.cast(dt_arg * 0.5, self.dtype)
        sixth_dt = ti.cast(dt_arg / 6.0, self.dtype)
        threshold = ti.cast(threshold_arg, self.dtype)
        for I in ti.grouped(ti.ndrange(n_real, *self.lattice_shape)):
            self._run_pass(p, I, dt, half_dt, sixth_dt, threshold)

    @ti.kernel
    def _init_force(self):
        for I in ti.grouped(self.x):
            self.force[I] = integrators.spring_sum(self, self.x, I)
            self.shift[I] = ti.cast(0, self.dtype)

    @ti.kernel
    def _measure(self):
        if ti.static(self.stepping == "ensemble"):
            # One group per thread, summed in a fixed order: deterministic.
            ti.loop_config(block_dim=1)
            for g in range(self.groups):
                energy = ti.cast(self.x[self._index(g, ti.Vector([0] * self.dim))], ti.f64) * 0
                stuck = ti.cast(self.flag[self._index(g, ti.Vector([0] * self.dim))], ti.i64) * 0
                for J in ti.grouped(ti.ndrange(*self.lattice_shape)):
                    I = self._index(g, J)
                    energy = energy + integrators.block_energy(self, I)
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
                self.energy_sum[I[0]] += integrators.block_energy(self, I)
                if self.flag[I] != SLIPPING:
                    self.stuck_count[I[0]] += 1

    @ti.kernel
    def _fill_block_energy(self, out: ti.types.ndarray()):
        for I in ti.grouped(self.x):
            energy = integrators.block_energy(self, I)
            if ti.static(self.lanes == 1):
                out[I] = energy
            else:
                for k in ti.static(range(self.lanes)):
                    if ti.static(self.dim == 1):
                        out[I[0], I[1], k] = energy[k]
                    else:
                        out[I[0], I[1], I[2], k] = energy[k]


__all__ = ["Engine", "SimulationError", "choose_lanes", "choose_strategy", "STRATEGIES",
           "current_arch"]
