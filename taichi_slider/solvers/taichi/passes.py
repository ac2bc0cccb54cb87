"""Per-block Taichi functions: forces, energies, integrator passes, stick/slip rule.

Every function takes the engine (``eng``, a ``ti.template()``) whose fields it reads
and writes, and a block index ``I = (r, i)`` or ``(r, i, j)``.  Dimension, boundary
(``eng.boundary``: whether the lattice wraps, whether a wall is beyond its edges)
and integrator are compile-time (``ti.static``); the step's parameters (``dt`` and
its fractions, the time) are run-time values handed down in one struct, ``sp``
(:func:`step_params`).  The static friction threshold is 1 (eq. 8, nondimensional).

A step is a tuple of passes (``PASSES``).  Each pass reads neighbours only in fields
that the pass itself does not write, so the blocks of a pass can be visited in any
order or in parallel, and every stepping strategy gives the same numbers.  The numpy
twin of these passes is :mod:`taichi_slider.solvers.reference`.
"""

import taichi as ti

from ...model import formulas
from ...model.methods import METHODS

STUCK = 0
SLIPPING = 1
STICKING = 2  # stuck during this step; its shift is applied by the "shifts" pass

#: Named slots of the engine's 0-D options vector (run-time numbers of the scene
#: options, read only inside ``ti.static`` branches): plate stiffness, plate
#: velocity, dynamic friction, and the plate's position now.
K_PLATE, V_PLATE, F_DYNAMIC, X_PLATE = range(4)
N_OPTIONS = 4

#: The passes of one step, per time-stepping integrator (the integrator table,
#: :data:`taichi_slider.model.methods.METHODS`).
PASSES = {name: m.passes for name, m in METHODS.items() if m.solver == "taichi"}


# ---------------------------------------------------------------------- lattice
@ti.func
def neighbour(eng: ti.template(), I, d: ti.template(), step: ti.template()):
    """Index of the neighbour of block ``I`` one ``step`` (+-1) along lattice axis
    ``d`` (1 or 2); wrapped where the boundary wraps (``eng.boundary``, a
    :class:`~taichi_slider.model.lattice.Boundary`), possibly outside otherwise.
    Along ``eng.interior_axes`` (an
    :class:`~taichi_slider.solvers.taichi.engine.Interior` view of the engine) the
    block is known not to be at an edge: no wrap."""
    J = I
    J[d] = I[d] + step
    if ti.static(
        eng.boundary.wraps
        and d not in eng.interior_axes
        and (eng.size & (eng.size - 1)) == 0
    ):
        J[d] = J[d] & (eng.size - 1)  # a power of two: one AND (2D +5-8%)
    elif ti.static(eng.boundary.wraps and d not in eng.interior_axes):
        if ti.static(step < 0):
            if J[d] < 0:
                J[d] = eng.size - 1
        else:
            if J[d] >= eng.size:
                J[d] = 0
    return J


@ti.func
def inside(eng: ti.template(), J, d: ti.template()):
    return J[d] >= 0 and J[d] < eng.size


@ti.func
def spring_sum(eng: ti.template(), a: ti.template(), I):
    """``sum over neighbours j of (a_j - a_i)``: the force (eqs. 7, 25) when ``a`` is
    the displacement field.  Beyond a wall (``eng.boundary.wall``) ``a_j = 0``;
    beyond a free edge there is no spring.  Summed axis by axis, lower neighbour
    first (as ``lattice.force``).  Along ``eng.interior_axes`` both neighbours are
    known to be inside: no test."""
    ai = a[I]
    total = ai * 0
    for d in ti.static(range(1, eng.dim + 1)):
        for step in ti.static((-1, 1)):
            J = neighbour(eng, I, d, step)
            if ti.static(eng.boundary.wraps or d in eng.interior_axes):
                total = total + (a[J] - ai)
            else:
                if inside(eng, J, d):
                    total = total + (a[J] - ai)
                elif ti.static(eng.boundary.wall):
                    total = total + (-ai)
    return total


@ti.func
def plate_now(eng: ti.template()):
    """The plate's position now (``options[X_PLATE]``), state dtype; 0 without one."""
    result = ti.cast(0, eng.dtype)
    if ti.static(eng.has_plate):
        result = ti.cast(eng.options[None][X_PLATE], eng.dtype)
    return result


@ti.func
def plate_at(eng: ti.template(), t):
    """The plate's position ``v_plate * t`` at time ``t`` (f64), in the state's dtype."""
    result = ti.cast(0, eng.dtype)
    if ti.static(eng.has_plate):
        result = ti.cast(eng.options[None][V_PLATE] * t, eng.dtype)
    return result


@ti.func
def applied_force(eng: ti.template(), a: ti.template(), I, x_plate):
    """The force the friction threshold is compared with: the lattice springs
    (:func:`spring_sum`) plus, with a driver plate, ``-k_plate (a_i - x_plate)``."""
    f = spring_sum(eng, a, I)
    if ti.static(eng.has_plate):
        f = f - ti.cast(eng.options[None][K_PLATE], eng.dtype) * (a[I] - x_plate)
    return f


@ti.func
def friction(eng: ti.template()):
    """Magnitude of the dynamic friction force (``options[F_DYNAMIC]``), state dtype."""
    return ti.cast(eng.options[None][F_DYNAMIC], eng.dtype)


@ti.func
def direction_of(v, f):
    """Direction of motion in a step: sign of ``v``, or of ``f`` for a block at rest
    (a block that has just started slipping moves along its force)."""
    one = v * 0 + 1
    return ti.select(v > 0, one, ti.select(v < 0, -one, ti.select(f >= 0, one, -one)))


@ti.func
def block_energy(eng: ti.template(), I):
    """Energy of block ``I`` in f64: ``V^2/2`` plus a quarter of ``dX^2`` per spring
    (half of each spring's energy); a wall spring belongs wholly to its block
    (``Boundary.edge_share``: ``dX^2 / 2`` with ``dX = -X``)."""
    xi = ti.cast(eng.x[I], ti.f64)
    vi = ti.cast(eng.v[I], ti.f64)
    energy = 0.5 * vi * vi
    for d in ti.static(range(1, eng.dim + 1)):
        for step in ti.static((-1, 1)):
            J = neighbour(eng, I, d, step)
            if ti.static(eng.boundary.wraps):
                dx = ti.cast(eng.x[J], ti.f64) - xi
                energy = energy + 0.25 * dx * dx
            else:
                if inside(eng, J, d):
                    dx = ti.cast(eng.x[J], ti.f64) - xi
                    energy = energy + 0.25 * dx * dx
                elif ti.static(eng.boundary.wall):
                    energy = energy + 0.5 * xi * xi
    if ti.static(eng.has_plate):
        d = xi - eng.options[None][X_PLATE]
        energy = energy + 0.5 * eng.options[None][K_PLATE] * d * d
    return energy


@ti.func
def any_equal(a: ti.template(), I, value):
    """Whether field ``a`` equals ``value`` at ``I`` (in any lane)."""
    result = 0
    if ti.static(eng_lanes(a) == 1):
        result = ti.cast(a[I] == value, ti.i32)
    else:
        for k in ti.static(range(eng_lanes(a))):
            result = result | ti.cast(a[I][k] == value, ti.i32)
    return result


def eng_lanes(a) -> int:
    """Lanes of a field's elements (1 for a scalar field)."""
    return a.n if isinstance(a, ti.MatrixField) else 1


# ---------------------------------------------------------------------- stick/slip
#: The turning point's displacement (the same source as the numpy reference's).
hermite = ti.func(formulas.hermite)


@ti.func
def threshold_size(eng: ti.template(), f):
    """What is compared with the threshold 1: ``|F|`` (docs/MODEL.md), or ``F`` for
    the paper's signed reading of eqs. 8-9 (``Scene.threshold = "signed"``)."""
    size = f
    if ti.static(eng.scene.threshold != "signed"):
        size = ti.abs(f)
    return size


@ti.func
def turning_sticks(eng: ti.template(), turning, v0, v1, f0, f1):
    """Which turning blocks stick (eq. 8).  The turning-point rule compares the force
    at the turning point, ``(v0 f1 - v1 f0) / (v0 - v1)``, with 1, multiplied
    through by ``|v0 - v1|`` (signed: by ``(v0 - v1)^2``); the paper's naive rule
    (``Scene.stick_rule = "naive"``) compares the force at the step's end."""
    sticks = turning
    if ti.static(eng.scene.stick_rule == "naive"):
        sticks = turning & (threshold_size(eng, f1) < 1.0)
    elif ti.static(eng.scene.threshold == "signed"):
        num, den = v0 * f1 - v1 * f0, v0 - v1
        sticks = turning & (num * den < den * den)
    else:
        sticks = turning & (ti.abs(v0 * f1 - v1 * f0) < ti.abs(v0 - v1))
    return sticks


@ti.func
def stick_slip(eng: ti.template(), I, x0, v0, x1, v1, f0, f1, sp):
    """The stick and slip rules after one step, shared by every integrator.

    A slipping block whose velocity passed through zero in the step (``v0 != 0``,
    ``v0 * v1 <= 0``) turned at the fraction ``s = v0 / (v0 - v1)`` of the step,
    where the force, interpolated linearly, is ``(v0 f1 - v1 f0) / (v0 - v1)``.  If
    that is below the threshold 1 (eq. 8), tested without the division as
    ``|v0 f1 - v1 f0| < |v0 - v1|``, the block sticks at its turning point's
    displacement (Hermite interpolation of the step), which the "shifts" pass
    applies.  A stuck block with ``|F| > 1`` starts slipping from rest (eq. 9).
    ``sp`` holds the step's parameters (:func:`step_params`).  Writes ``v``,
    ``shift``, ``force`` (= f1) and ``flag``.

    With dynamic friction, a block that turns and slips on felt the friction in the
    wrong direction for the rest of the step after its turning point: its velocity
    and (through ``shift``) displacement are corrected for it, and the energy
    dissipated, ``f_dynamic`` times the path length, is added up.  With a driver
    plate the plate's work over the step is added up (trapezoidal rule).

    Branch-free (``ti.select``), so that it runs unchanged on scalars and on vectors
    of realizations (lanes); only where a lane sticks, which is rare, is the
    turning point located."""
    zero = x1 * 0
    slipping = eng.flag[I] == SLIPPING
    turning = slipping & (v0 != 0) & (v0 * v1 <= 0)
    sticks = turning_sticks(eng, turning, v0, v1, f0, f1)
    keeps = slipping & (sticks == 0)
    starts = (slipping == 0) & (threshold_size(eng, f1) > 1.0)
    eng.v[I] = ti.select(keeps, v1, zero)
    eng.force[I] = f1
    eng.flag[I] = ti.cast(
        ti.select(sticks, STICKING, ti.select(keeps | starts, SLIPPING, STUCK)),
        eng.flag_dtype,
    )
    if ti.static(eng.has_friction):
        frac = ti.select(turning, v0 / ti.select(turning, v0 - v1, zero + 1), zero)
        x_turn = hermite(frac, x0, v0, x1, v1, sp.dt)
        rest = (1 - frac) * sp.dt
        push = friction(eng) * eng.direction[I]
        turns = turning & (sticks == 0)
        eng.v[I] = ti.select(turns, v1 + 2 * push * rest, ti.select(keeps, v1, zero))
        shift = ti.select(sticks, x_turn - x1, ti.select(turns, push * rest * rest, zero))
        eng.shift[I] = shift
        x_final = x1 + shift
        path = ti.select(
            turning, ti.abs(x_turn - x0) + ti.abs(x_final - x_turn), ti.abs(x1 - x0)
        )
        eng.dissipated[I] = eng.dissipated[I] + ti.cast(friction(eng) * path, ti.f64)
    elif ti.static(eng.scene.stick_rule == "naive"):
        eng.shift[I] = zero  # V = 0 where the block is: no turning point
    elif any_equal(eng.flag, I, STICKING):
        s = ti.select(sticks, v0 / ti.select(sticks, v0 - v1, zero + 1), zero)
        eng.shift[I] = ti.select(sticks, hermite(s, x0, v0, x1, v1, sp.dt) - x1, zero)
    elif ti.static(not eng.lazy_shift):
        eng.shift[I] = zero
    if ti.static(eng.has_plate):
        x_end = ti.cast(x1 + eng.shift[I], ti.f64)
        t_end = sp.t_now + ti.cast(sp.dt, ti.f64)
        k, v_plate = eng.options[None][K_PLATE], eng.options[None][V_PLATE]
        gap = (v_plate * sp.t_now - ti.cast(x0, ti.f64)) + (v_plate * t_end - x_end)
        eng.work[I] = eng.work[I] + 0.5 * ti.cast(sp.dt, ti.f64) * v_plate * k * gap


# ---------------------------------------------------------------------- passes
def step_params(dtype):
    """The struct type of a step's parameters, passed to every pass as ``sp``:
    ``dt``, ``half_dt`` and ``sixth_dt`` in the state's dtype, and ``t_now``, the
    time at the step's start, in f64."""
    return ti.types.struct(dt=dtype, half_dt=dtype, sixth_dt=dtype, t_now=ti.f64)


@ti.func
def less_friction(eng: ti.template(), I, f):
    """Acceleration under the force ``f``: ``f`` less the dynamic friction in the
    step's direction of motion (``f`` itself without friction)."""
    acc = f
    if ti.static(eng.has_friction):
        acc = f - friction(eng) * eng.direction[I]
    return acc


@ti.func
def start_acceleration(eng: ti.template(), I, v, f):
    """At a step's start: fix the step's direction of motion (for the friction) from
    ``v`` and ``f``, and return the acceleration under ``f``."""
    if ti.static(eng.has_friction):
        eng.direction[I] = direction_of(v, f)
    return less_friction(eng, I, f)


@ti.func
def stage_acceleration(eng: ti.template(), a: ti.template(), I, x_plate):
    """Acceleration of block ``I`` at the stage positions ``a``: the applied force,
    less the dynamic friction in the step's direction of motion."""
    return less_friction(eng, I, applied_force(eng, a, I, x_plate))


@ti.func
def run_pass(eng: ti.template(), p: ti.template(), I, sp):
    """Run pass number ``p`` of the engine's integrator on block ``I`` (branch-free:
    a block or a vector of realizations); ``sp`` holds the step's parameters
    (:func:`step_params`: ``dt``, ``half_dt``, ``sixth_dt`` and ``t_now``, the time at the
    step's start in f64, used only by a moving plate)."""
    slipping = eng.flag[I] == SLIPPING
    t_half = sp.t_now + 0.5 * ti.cast(sp.dt, ti.f64)
    t_end = sp.t_now + ti.cast(sp.dt, ti.f64)
    if ti.static(eng.passes[p] == "verlet_drift"):
        # Kick by half a step with the stored force F(x0), then drift a full step.
        v = eng.v[I]
        x = eng.x[I]
        v_half = v + sp.half_dt * start_acceleration(eng, I, v, eng.force[I])
        eng.v[I] = ti.select(slipping, v_half, v)
        eng.x[I] = ti.select(slipping, x + sp.dt * v_half, x)
    elif ti.static(eng.passes[p] == "rules"):
        x1 = eng.x[I]
        f0 = eng.force[I]
        f1 = applied_force(eng, eng.x, I, plate_at(eng, t_end))
        if ti.static(eng.scene.integrator == "verlet"):
            v_half = eng.v[I]
            x0 = x1 - sp.dt * v_half  # the step's start, reconstructed
            v0 = v_half - sp.half_dt * less_friction(eng, I, f0)
            v1 = v_half + sp.half_dt * less_friction(eng, I, f1)  # second half kick
            stick_slip(eng, I, x0, v0, x1, v1, f0, f1, sp)
        else:
            stick_slip(
                eng,
                I,
                eng.stage_b[I],
                eng.stage_w[I],
                x1,
                eng.v[I],
                f0,
                f1,
                sp,
            )
    elif ti.static(eng.passes[p] == "shifts"):
        # Blocks that stuck move to their turning points (shift is zero elsewhere);
        # correct the forces on them and on their neighbours by the same amount: the
        # force of the shifts themselves (with a plate, its springs' part as well).
        correction = applied_force(eng, eng.shift, I, ti.cast(0, eng.dtype))
        eng.force[I] = eng.force[I] + correction
        eng.x[I] = eng.x[I] + eng.shift[I]
        flag = eng.flag[I]
        eng.flag[I] = ti.cast(ti.select(flag == STICKING, STUCK, flag), eng.flag_dtype)
    elif ti.static(eng.passes[p] == "rk_stage1"):
        x0 = eng.x[I]
        v0 = eng.v[I]
        f0 = start_acceleration(eng, I, v0, eng.force[I])
        eng.acc_x[I] = v0
        eng.acc_v[I] = f0
        eng.stage_a[I] = ti.select(slipping, x0 + sp.half_dt * v0, x0)
        eng.stage_w[I] = v0 + sp.half_dt * f0
    elif ti.static(eng.passes[p] == "rk_stage2"):
        k_v = stage_acceleration(eng, eng.stage_a, I, plate_at(eng, t_half))
        x0 = eng.x[I]
        w = eng.stage_w[I]
        eng.acc_x[I] = eng.acc_x[I] + 2 * w
        eng.acc_v[I] = eng.acc_v[I] + 2 * k_v
        eng.stage_b[I] = ti.select(slipping, x0 + sp.half_dt * w, x0)
        eng.stage_w[I] = eng.v[I] + sp.half_dt * k_v
    elif ti.static(eng.passes[p] == "rk_stage3"):
        k_v = stage_acceleration(eng, eng.stage_b, I, plate_at(eng, t_half))
        x0 = eng.x[I]
        w = eng.stage_w[I]
        eng.acc_x[I] = eng.acc_x[I] + 2 * w
        eng.acc_v[I] = eng.acc_v[I] + 2 * k_v
        eng.stage_a[I] = ti.select(slipping, x0 + sp.dt * w, x0)
        eng.stage_w[I] = eng.v[I] + sp.dt * k_v
    elif ti.static(eng.passes[p] == "rk_stage4"):
        k_v = stage_acceleration(eng, eng.stage_a, I, plate_at(eng, t_end))
        x0 = eng.x[I]
        v0 = eng.v[I]
        w = eng.stage_w[I]
        eng.stage_b[I] = x0  # the step's start, kept for the rules pass
        eng.stage_w[I] = v0
        eng.x[I] = ti.select(slipping, x0 + sp.sixth_dt * (eng.acc_x[I] + w), x0)
        eng.v[I] = ti.select(slipping, v0 + sp.sixth_dt * (eng.acc_v[I] + k_v), v0)
