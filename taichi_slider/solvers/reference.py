"""The stick-slip rules in plain numpy: slow, readable, and the tests' oracle.

:class:`ReferenceEngine` advances an ensemble with exactly the passes of the Taichi
engine (same formulas, same order of operations), vectorised over all blocks of all
realizations with ``numpy.where`` masks.  One step is:

1. the integrator advances every slipping block from ``(x0, v0)`` to ``(x1, v1)``
   with its stuck neighbours frozen (``velocity Verlet`` or classical ``RK4``);
2. the shared stick/slip rule (:func:`stick_slip`): a slipping block whose velocity
   passed through zero inside the step is taken back to its turning point (cubic
   Hermite interpolation of the step) and sticks there if ``|F| < 1`` at that
   instant (eq. 8); a stuck block with ``|F| > 1`` starts slipping from rest (eq. 9);
3. the forces are corrected for the displacement of the blocks that stuck.
"""

from __future__ import annotations

import numpy as np

from ..model.formulas import hermite
from ..model.initial import NUMPY_DTYPES, State
from ..model.lattice import force, plate_force, scene_energy
from ..model.scene import Scene
from .protocol import Clocked, require_finite, start_state


def stick_slip_naive(x0, v0, x1, v1, f0, f1, slipping, dt, threshold=1.0, signed=False):
    """The paper's MD rule (``Scene.stick_rule = "naive"``): where the velocity
    changed sign in the step and ``|F| < 1`` at the step's end, set ``V = 0`` where
    the block is.  The kinetic energy ``v1^2/2`` is lost at each such event (order
    dt^2).  ``signed``: ``F`` compared with the threshold, not ``|F|``."""
    size = f1 if signed else np.abs(f1)
    turning = slipping & (v0 != 0) & (v0 * v1 <= 0)
    sticks = turning & (size < threshold)
    v = np.where(slipping & ~sticks, v1, 0).astype(x1.dtype)
    slips = ~slipping & (size > threshold)
    return v, (slipping & ~sticks) | slips, np.zeros_like(x1)


def stick_slip(x0, v0, x1, v1, f0, f1, slipping, dt, threshold=1.0, signed=False):
    """The stick and slip rules applied after one integrator step (docs/MODEL.md).

    A slipping block whose velocity changed sign turned at ``s = v0 / (v0 - v1)`` of
    the step; it sticks there if the force interpolated linearly to that instant,
    ``(v0 f1 - v1 f0) / (v0 - v1)``, is below the threshold, and is moved to its
    turning point (cubic Hermite interpolation).

    Parameters
    ----------
    x0, v0, f0 : ndarray
        Displacement, velocity and force at the start of the step.
    x1, v1, f1 : ndarray
        The same at the end of the step, as the integrator left them.
    slipping : ndarray of bool
        Flags at the start of the step.
    dt : float
        Time step.
    threshold : float
        Static friction (1 in nondimensional units).
    signed : bool
        Compare ``F`` rather than ``|F|`` with the threshold (``Scene.threshold =
        "signed"``, the paper's eqs. 8-9 as printed).

    Returns
    -------
    v, slipping, shift : ndarray
        New velocities and flags, and the displacement ``x_turn - x1`` of every block
        that sticks at its turning point (zero elsewhere).
    """
    turning = slipping & (v0 != 0) & (v0 * v1 <= 0)
    # The force at the turning point, f0 + s (f1 - f0) = (v0 f1 - v1 f0) / (v0 - v1),
    # compared with the threshold without dividing.
    num, den = v0 * f1 - v1 * f0, v0 - v1
    if signed:  # F_turn = num / den < threshold, multiplied through by den^2 > 0
        sticks = turning & (num * den < threshold * den * den)
    else:
        sticks = turning & (np.abs(num) < threshold * np.abs(den))
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(sticks, v0 / np.where(sticks, v0 - v1, 1), 0).astype(x1.dtype)
    shift = np.where(sticks, hermite(s, x0, v0, x1, v1, dt) - x1, 0).astype(x1.dtype)
    v = np.where(slipping & ~sticks, v1, 0).astype(x1.dtype)
    slips = ~slipping & ((f1 if signed else np.abs(f1)) > threshold)
    return v, (slipping & ~sticks) | slips, shift


def direction_of(v, f):
    """Direction of motion in a step: sign of ``v``, or of ``f`` at rest (friction)."""
    one = np.ones_like(v)
    return np.where(v > 0, one, np.where(v < 0, -one, np.where(f >= 0, one, -one)))


def friction_turns(x0, v0, x1, v1, sticks, turning, v, shift, dt, push):
    """Dynamic friction at a turning point (docs/EXTENSIONS.md): a block that turns and
    slips on felt the friction the wrong way after its turning point; correct its
    velocity and displacement, and measure the step's path (for the dissipation).

    Returns ``v, shift, path``."""
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.where(turning, v0 / np.where(turning, v0 - v1, 1), 0).astype(x1.dtype)
    x_turn = hermite(frac, x0, v0, x1, v1, dt)
    rest = (1 - frac) * dt
    turns = turning & ~sticks
    v = np.where(turns, v1 + 2 * push * rest, v).astype(x1.dtype)
    shift = np.where(sticks, x_turn - x1, np.where(turns, push * rest * rest, 0)).astype(
        x1.dtype
    )
    x_final = x1 + shift
    path = np.where(
        turning, np.abs(x_turn - x0) + np.abs(x_final - x_turn), np.abs(x1 - x0)
    )
    return v, shift, path


class ReferenceEngine(Clocked):
    """Numpy twin of :class:`taichi_slider.Engine` (same state, same steps).

    With a driver plate or dynamic friction (docs/EXTENSIONS.md) it follows the
    engine's formulas too, and keeps the plate's work and the friction's dissipation
    per block (``work``, ``dissipated``, float64).

    Parameters
    ----------
    scene : Scene
    state : State, optional
        Initial state; default ``initial_state(scene)``.
    stick_rule : {"turning-point", "naive"}, optional
        Overrides ``scene.stick_rule``: ``turning-point`` (:func:`stick_slip`) or
        ``naive`` (:func:`stick_slip_naive`, the paper's MD rule).  The threshold's
        sign follows ``scene.threshold``.
    """

    STICK_RULES = {"turning-point": stick_slip, "naive": stick_slip_naive}

    def __init__(
        self, scene: Scene, state: State | None = None, stick_rule: str | None = None
    ):
        stick_rule = scene.stick_rule if stick_rule is None else stick_rule
        if stick_rule not in self.STICK_RULES:
            raise ValueError(
                f"stick_rule = {stick_rule!r}: allowed: {', '.join(self.STICK_RULES)}"
            )
        self.rule = self.STICK_RULES[stick_rule]
        self.scene = scene
        self.dtype = NUMPY_DTYPES[scene.dtype]
        self.set_state(start_state(scene, state))

    def _force(self, x):
        return force(x, self.scene.bc, self.scene.dim)

    def _applied(self, x, t):
        """Springs, plus the plate's springs at time ``t`` (as the kernels: the
        plate's position cast to the state's dtype)."""
        f = self._force(x)
        if self.scene.has_plate:
            x_plate = self.dtype(self.scene.v_plate * t)
            f = f - self.dtype(self.scene.k_plate) * (x - x_plate)
        return f

    # ------------------------------------------------------------------ the contract
    arch = "numpy"
    stepping = "reference"

    def compile(self) -> None:
        """Nothing to compile (the solver contract)."""

    def _advance(self, n_steps: int) -> None:
        start = self.time
        for k in range(n_steps):
            self._step(start + k * self.dt)

    def get_state(self) -> State:
        return self.state

    def set_state(self, state: State, time: float = 0.0, dt: float | None = None) -> None:
        """Load a state at ``time`` (with step ``dt`` if given); forces recomputed,
        flows and step count reset."""
        self.x = np.asarray(state.x).astype(self.dtype)
        self.v = np.asarray(state.v).astype(self.dtype)
        self.slipping = np.asarray(state.slipping, dtype=bool).copy()
        self._start_clock(time, dt)
        self.work = np.zeros(self.x.shape)
        self.dissipated = np.zeros(self.x.shape)
        self.f = self._applied(self.x, self.time)

    def get_slipping(self) -> np.ndarray:
        return self.slipping.copy()

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        """Total energy (float64) and stuck fraction per realization, shape (R,) each."""
        stuck = 1.0 - self.slipping.reshape(self.slipping.shape[0], -1).mean(axis=1)
        return self.energy(), stuck

    def block_energy(self) -> np.ndarray:
        from ..model.lattice import block_energy

        return block_energy(self.x, self.v, self.scene.bc, self.scene.dim)

    def energy_flows(self) -> tuple[np.ndarray, np.ndarray]:
        shape = (self.scene.realizations, -1)
        return (
            self.work.reshape(shape).sum(axis=1),
            self.dissipated.reshape(shape).sum(axis=1),
        )

    def check_finite(self, energy: np.ndarray) -> None:
        require_finite(
            energy, f"by step {self.steps_done} (T = {self.time:g}; numpy reference)"
        )

    def checkpoint(self) -> dict[str, np.ndarray]:
        return {
            "x": self.x.copy(),
            "v": self.v.copy(),
            "flag": self.slipping.copy(),
            "force": self.f.copy(),
            "work": self.work.copy(),
            "dissipated": self.dissipated.copy(),
            **self.clock.to_arrays(),
        }

    def restore(self, data: dict[str, np.ndarray]) -> None:
        for name in ("x", "v", "flag", "force"):
            if np.shape(data[name]) != self.x.shape:
                raise ValueError(
                    f"checkpoint field {name!r} has shape "
                    f"{np.shape(data[name])}, expected {self.x.shape}"
                )
        self.x = np.array(data["x"], dtype=self.dtype)
        self.v = np.array(data["v"], dtype=self.dtype)
        self.slipping = np.array(data["flag"], dtype=bool)
        self.f = np.array(data["force"], dtype=self.dtype)
        self.work = np.array(data["work"], dtype=np.float64)
        self.dissipated = np.array(data["dissipated"], dtype=np.float64)
        self.clock.restore(data)

    @property
    def state(self) -> State:
        return State(self.x.copy(), self.v.copy(), self.slipping.copy())

    def energy(self) -> np.ndarray:
        """Total energy per realization, float64, shape ``(R,)`` (with the plate's
        springs)."""
        return scene_energy(self.x, self.v, self.scene, self.time)

    def step(self, n: int = 1) -> None:
        """Advance ``n`` steps (:meth:`advance`)."""
        self.advance(n)

    def _step(self, t: float) -> None:
        scene = self.scene
        dt = self.dtype(scene.dt)
        s = self.slipping
        x, v, f0 = self.x, self.v, self.f
        half = self.dtype(scene.dt * 0.5)
        t_half, t_end = t + 0.5 * scene.dt, t + scene.dt
        fd = self.dtype(scene.f_dynamic)
        friction = scene.has_friction
        direction = direction_of(v, f0) if friction else None
        drag = fd * direction if friction else 0
        if scene.integrator == "verlet":
            a0 = f0 - drag if friction else f0
            vh = np.where(s, v + half * a0, v)  # kick
            x1 = np.where(s, x + dt * vh, x)  # drift
            f1 = self._applied(x1, t_end)
            x0 = x1 - dt * vh  # the step's start, as the
            v0 = vh - half * a0  # kernel reconstructs it
            v1 = vh + half * (f1 - drag if friction else f1)  # kick
        else:
            sixth = self.dtype(self.scene.dt / 6.0)
            x0, v0 = x, v
            a0 = f0 - drag if friction else f0

            def acceleration(p, t_stage):
                k = self._applied(p, t_stage)
                return k - drag if friction else k

            acc_x, acc_v = v0, a0
            p = np.where(s, x0 + half * v0, x0)
            w = v0 + half * a0
            k_v = acceleration(p, t_half)
            acc_x, acc_v = acc_x + 2 * w, acc_v + 2 * k_v
            p = np.where(s, x0 + half * w, x0)
            w = v0 + half * k_v
            k_v = acceleration(p, t_half)
            acc_x, acc_v = acc_x + 2 * w, acc_v + 2 * k_v
            p = np.where(s, x0 + dt * w, x0)
            w = v0 + dt * k_v
            k_v = acceleration(p, t_end)
            x1 = np.where(s, x0 + sixth * (acc_x + w), x0)
            v1 = np.where(s, v0 + sixth * (acc_v + k_v), v0)
            f1 = self._applied(x1, t_end)
        v_new, slipping, shift = self.rule(
            x0, v0, x1, v1, f0, f1, s, dt, signed=self.scene.threshold == "signed"
        )
        if friction:
            turning = s & (v0 != 0) & (v0 * v1 <= 0)
            sticks = turning & s & ~slipping
            v_new, shift, path = friction_turns(
                x0, v0, x1, v1, sticks, turning, v_new, shift, dt, fd * direction
            )
            self.dissipated = self.dissipated + (fd * path).astype(np.float64)
        if scene.has_plate:
            x_end = (x1 + shift).astype(np.float64)
            gap = (scene.v_plate * t - x0.astype(np.float64)) + (
                scene.v_plate * t_end - x_end
            )
            self.work = self.work + 0.5 * scene.dt * scene.v_plate * scene.k_plate * gap
        self.x = x1 + shift
        self.v = v_new
        correction = self._force(shift)
        if scene.has_plate:
            correction = correction + plate_force(shift, self.dtype(scene.k_plate), 0)
        self.f = f1 + correction
        self.slipping = slipping
