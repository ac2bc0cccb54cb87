"""The fast exact solver (taichi_slider/solvers/exact/engine.py) against the reference
(taichi_slider/solvers/exact/plain.py): closed-form modes, event-for-event agreement, safe
bracketing (tests that a missed event fails), sound certificates, and the reference's
own tests re-run on it."""

import math

import numpy as np
import pytest
import test_exact as base
from scipy.optimize import brentq

import taichi_slider.solvers.exact.engine as exact_fast
import taichi_slider.solvers.exact.events as exact_events
import taichi_slider.solvers.exact.plain as exact
import taichi_slider.solvers.exact.search as exact_search
from taichi_slider import Scene, State
from taichi_slider.model.initial import initial_state
from taichi_slider.solvers.exact.engine import FastExactEngine, chain_modes
from taichi_slider.solvers.exact.plain import ExactEngine, _ExactLattice
from taichi_slider.solvers.registry import make_engine

#: Event times of the two solvers agree to this (absolute, nondimensional time).
TIME_TOL = 1e-9


class _LoggedLattice(_ExactLattice):
    """The reference lattice, logging its events as the fast one does."""

    def __init__(self, *args, **kwargs):
        self.log = []
        super().__init__(*args, **kwargs)

    def _stick(self, cid, block, t):
        self.log.append((float(t), "stick", int(block)))
        super()._stick(cid, block, t)

    def _slip(self, block, t):
        self.log.append((float(t), "slip", int(block)))
        super()._slip(block, t)


def reference_engine(scene, state=None):
    """The reference solver with event logs (``engine.lattices[r].log``)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(exact, "_ExactLattice", _LoggedLattice)
        return ExactEngine(scene, state=state)


def first_disagreement(log_a, log_b):
    """Index of the first event that differs in kind, block or time (beyond
    :data:`TIME_TOL`), or None when the logs are the same."""
    for i, (a, b) in enumerate(zip(log_a, log_b)):
        if a[1:] != b[1:] or abs(a[0] - b[0]) > TIME_TOL:
            return i
    return None if len(log_a) == len(log_b) else min(len(log_a), len(log_b))


def exact_scene(**kw):
    base_kw = dict(integrator="exact", dt=1.0, t_end=30.0, mu=2.0)
    base_kw.update(kw)
    return Scene(**base_kw)


# ---------------------------------------------------------------- closed-form modes
@pytest.mark.parametrize("n", [1, 2, 3, 8, 33])
@pytest.mark.parametrize(
    "ends", [(True, True), (True, False), (False, True), (False, False)]
)
def test_chain_modes_are_the_eigenmodes_of_the_chain(n, ends):
    left, right = ends
    k = 2.0 * np.eye(n) - np.eye(n, k=1) - np.eye(n, k=-1)
    k[0, 0] -= 0 if left else 1
    k[-1, -1] -= 0 if right else 1
    q, omega = chain_modes(n, left, right)
    np.testing.assert_allclose(k @ q, q * omega**2, atol=1e-13)
    np.testing.assert_allclose(q.T @ q, np.eye(n), atol=1e-13)
    np.testing.assert_allclose(np.sort(omega**2), np.linalg.eigvalsh(k), atol=1e-13)


@pytest.mark.skipif(not exact_search.AVAILABLE, reason="needs numba")
@pytest.mark.parametrize("n", [3, 4, 7, 10])
def test_compiled_modes_match_the_closed_forms_and_the_ring(n):
    from taichi_slider.solvers.exact import modes as exact_modes

    for kind, ends in enumerate(
        [(True, True), (True, False), (False, True), (False, False)]
    ):
        q, omega = exact_modes.compiled_chain_modes(n, kind)
        q_ref, omega_ref = chain_modes(n, *ends)
        np.testing.assert_allclose(q, q_ref, atol=1e-14)
        np.testing.assert_allclose(omega, omega_ref, atol=1e-14)
    k = 2.0 * np.eye(n) - np.roll(np.eye(n), 1, axis=1) - np.roll(np.eye(n), -1, axis=1)
    q, omega = exact_modes.compiled_chain_modes(n, exact_modes.RING)
    np.testing.assert_allclose(k @ q, q * omega**2, atol=1e-13)
    np.testing.assert_allclose(q.T @ q, np.eye(n), atol=1e-13)


def test_1d_clusters_use_closed_form_modes_and_2d_reuse_cached_ones():
    scene = exact_scene(dim=1, size=64, bc="periodic", seed=2)
    lattice = FastExactEngine(scene, compiled=False).lattices[0]
    assert lattice.mode_cache == {}  # no eigh in 1D
    scene_2d = exact_scene(dim=2, size=8, bc="fixed", seed=2)
    engine = FastExactEngine(scene_2d, series=False)  # the cluster-mode tier
    engine.advance(10)
    lattice = engine.lattices[0]
    made = lattice.next_id
    assert 0 < len(lattice.mode_cache) < made  # patterns repeat: modes reused


def test_2d_mode_cache_keeps_to_its_byte_budget_and_changes_no_event(monkeypatch):
    from taichi_slider.solvers.exact import engine as exact_fast

    scene = exact_scene(dim=2, size=8, bc="fixed", seed=2)
    free = FastExactEngine(scene, log_events=True, series=False)
    free.advance(10)
    monkeypatch.setattr(exact_fast, "MODE_CACHE_BYTES", 200_000)
    tight = FastExactEngine(scene, log_events=True, series=False)
    tight.advance(10)
    lattice = tight.lattices[0]
    held = sum(len(k) + q.nbytes + w.nbytes for k, (q, w) in lattice.mode_cache.items())
    assert held == lattice.mode_cache_bytes <= 200_000 and held > 0
    assert len(lattice.mode_cache) < len(free.lattices[0].mode_cache)
    assert tight.event_log(0) == free.event_log(0)


# ---------------------------------------------------------------- agreement
#: Solver variants: the numpy searches, and the compiled ones (1D: the whole loop).
VARIANTS = [
    pytest.param(False, id="numpy"),
    pytest.param(
        True,
        id="compiled",
        marks=pytest.mark.skipif(not exact_search.AVAILABLE, reason="needs numba"),
    ),
]


@pytest.mark.parametrize("compiled", VARIANTS)
@pytest.mark.parametrize("bc", ["periodic", "fixed", "free"])
@pytest.mark.parametrize("dim,size,seed", [(1, 48, 1), (1, 96, 7), (2, 6, 1)])
def test_agrees_with_the_reference_event_for_event(dim, size, seed, bc, compiled):
    scene = exact_scene(dim=dim, size=size, bc=bc, realizations=2, seed=seed)
    fast = FastExactEngine(scene, log_events=True, compiled=compiled)
    ref = reference_engine(scene)
    fast.advance(30)
    ref.advance(30)
    for r in range(scene.realizations):
        log_fast, log_ref = fast.event_log(r), ref.lattices[r].log
        assert len(log_ref) > 20
        assert first_disagreement(log_ref, log_fast) is None
    a, b = fast.get_state(), ref.get_state()
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.v, b.v, rtol=0, atol=1e-9)
    assert np.array_equal(a.slipping, b.slipping)
    np.testing.assert_allclose(fast.measure()[0], ref.measure()[0], rtol=1e-12)


@pytest.mark.parametrize("compiled", VARIANTS)
def test_agrees_on_a_whole_slipping_ring_and_its_breakup(compiled):
    # Every block of a periodic chain slips: one ring cluster (Fourier modes, a free
    # translation), then a chain of N - 1 when one block sticks, and so on.
    rng = np.random.default_rng(4)
    n = 20
    x = 0.8 * rng.standard_normal((1, n))
    v = 0.3 * rng.standard_normal((1, n))
    v -= v.mean()
    state = State(x, v, np.ones((1, n), dtype=bool))
    scene = exact_scene(dim=1, size=n, bc="periodic")
    fast = FastExactEngine(scene, state=state, log_events=True, compiled=compiled)
    ref = reference_engine(scene, state=state)
    fast.advance(30)
    ref.advance(30)
    log_ref = ref.lattices[0].log
    assert len(log_ref) > 10 and log_ref[0][1] == "stick"
    assert first_disagreement(log_ref, fast.event_log(0)) is None
    np.testing.assert_allclose(fast.get_state().x, ref.get_state().x, atol=1e-9)


@pytest.mark.parametrize("compiled", VARIANTS)
def test_agrees_from_a_late_state_with_long_lived_clusters(compiled):
    # After the transient most clusters are certified and idle: the events that
    # remain are the rare ones, and they must be the reference's.
    scene = exact_scene(dim=1, size=128, bc="periodic", seed=3)
    ref = ExactEngine(scene)
    ref.advance(60)
    state = ref.get_state()
    fast = FastExactEngine(scene, state=state, log_events=True, compiled=compiled)
    ref = reference_engine(scene, state=state)
    fast.advance(80)
    ref.advance(80)
    log_ref = ref.lattices[0].log
    assert len(log_ref) > 3
    assert first_disagreement(log_ref, fast.event_log(0)) is None


def test_default_exact_solver_is_the_fast_one_and_the_reference_is_kept():
    scene = exact_scene(dim=1, size=16, bc="fixed")
    assert type(make_engine(scene)) is FastExactEngine
    assert type(make_engine(scene, solver="exact-reference")) is ExactEngine


@pytest.mark.skipif(not exact_search.AVAILABLE, reason="needs numba")
def test_realizations_in_threads_or_in_turn_give_the_same_states(monkeypatch):
    # FastExactEngine.advance hands the realizations to threads when the last
    # advance was long (THREADS_FROM), else runs them in turn: the same arithmetic.
    scene = exact_scene(dim=1, size=48, bc="periodic", realizations=4, seed=5)
    monkeypatch.setattr(exact_fast.os, "cpu_count", lambda: 2)
    states, pools = {}, {}
    for mode, threads_from in (("threads", 0.0), ("in turn", math.inf)):
        monkeypatch.setattr(exact_fast, "THREADS_FROM", threads_from)
        engine = FastExactEngine(scene)
        engine._core_seconds = 0.0  # no threaded first advance either
        for _ in range(6):
            engine.advance(5)
        states[mode] = engine.get_state()
        pools[mode] = engine._pool
    assert pools["threads"] is not None and pools["in turn"] is None
    np.testing.assert_array_equal(states["threads"].x, states["in turn"].x)
    np.testing.assert_array_equal(states["threads"].v, states["in turn"].v)
    np.testing.assert_array_equal(states["threads"].slipping, states["in turn"].slipping)


@pytest.mark.skipif(not exact_search.AVAILABLE, reason="needs numba")
def test_short_advances_run_in_turn_and_long_ones_in_threads(monkeypatch):
    scene = exact_scene(dim=1, size=48, bc="periodic", realizations=3, seed=5)
    engine = FastExactEngine(scene)
    monkeypatch.setattr(exact_fast.os, "cpu_count", lambda: 2)
    engine.advance(1)  # the first advance: threaded (no measurement yet)
    assert engine._pool is not None
    monkeypatch.setattr(exact_fast, "THREADS_FROM", math.inf)
    engine.advance(1)  # measured below the threshold: in turn from now on
    pool = engine._pool
    calls = []
    monkeypatch.setattr(pool, "map", lambda *a: calls.append(a) or [])
    engine.advance(1)
    assert calls == []
    monkeypatch.setattr(exact_fast, "THREADS_FROM", 0.0)
    engine.advance(1)
    assert len(calls) == 1
    # One group of realizations a core, each group in turn: one handover a core.
    _, groups = calls[0]
    assert [list(g) for g in groups] == [engine.lattices[0::2], engine.lattices[1::2]]
    # The threshold is on the last advance's core seconds, all realizations together.
    monkeypatch.setattr(exact_fast, "THREADS_FROM", 1.0)
    engine._core_seconds = 1.2  # 0.4 a realization
    engine.advance(1)
    assert len(calls) == 2
    engine._core_seconds = 0.9  # 0.3 a realization
    engine.advance(1)
    assert len(calls) == 2


@pytest.mark.skipif(not exact_search.AVAILABLE, reason="needs numba")
def test_the_compiled_loop_runs_1d_and_grants_the_same_certificates():
    from taichi_slider.solvers.exact.lattice import LoopLattice

    scene = exact_scene(dim=1, size=24, bc="fixed", initial="mode", mode_size=12)
    mode = initial_state(scene)
    rng = np.random.default_rng(1)
    noise = 0.1 * rng.standard_normal((2,) + mode.x.shape)
    s = mode.slipping
    state = State(np.where(s, mode.x + noise[0], 0.0), np.where(s, noise[1], 0.0), s)
    loop = FastExactEngine(scene, state=state).lattices[0]
    plain = FastExactEngine(scene, state=state, compiled=False).lattices[0]
    assert isinstance(loop, LoopLattice)
    (c,) = plain.clusters.values()
    calm, amp = loop.st.calm, loop.st.amp
    assert np.array_equal(calm[c.idx], c.calm) and c.calm.sum() > 3
    np.testing.assert_allclose(amp[c.idx], c.amp, rtol=1e-12)


# ---------------------------------------------------------------- safe bracketing
def slip_touch_case():
    """Fixed chain of 3: block 0 slips (``x0'' = -2 x0``), blocks 1 and 2 stuck at 0,
    ``F_1 = x_0``; ``|F_1|`` exceeds 1 only for 0.02 time units around ``t_peak``,
    between two samples of the search grid (spacing 0.125): only the touch
    candidate (``dF/dT`` changes sign) brackets it."""
    amplitude, t_peak, w = 1.0 + 1e-4, 1.0625, math.sqrt(2.0)
    x0 = amplitude * math.cos(-w * t_peak)
    v0 = -w * amplitude * math.sin(-w * t_peak)
    state = State(
        np.array([[x0, 0.0, 0.0]]),
        np.array([[v0, 0.0, 0.0]]),
        np.array([[True, False, False]]),
    )
    t_slip = t_peak - math.acos(1.0 / amplitude) / w
    return exact_scene(dim=1, size=3, bc="fixed", t_end=2.0), state, ("slip", 1, t_slip)


def stick_touch_case():
    """Fixed chain of 3, blocks 0 and 1 slipping against a wall and block 2 (stuck at
    0, ``|F_2| = |x_1| < 0.7``), modes ``(1, 1)/sqrt 2`` (omega 1) and ``(1, -1)/sqrt
    2`` (omega sqrt 3): block 0's velocity dips through zero and back within [1.0456,
    1.0794], inside one sample interval ([1, 1.125]) with ``|a| ~ 0.01``: only the
    touch candidate (``a`` changes sign) brackets its stick.  (Block 1 turns at T =
    0.2057 with ``|a| = 1.012``: no stick, a near miss.)"""
    c1, c2, phase = 0.5660964138726372, 0.3, 2.5609641535935888
    w2 = math.sqrt(3.0)
    x = np.array([c1 + c2 * math.cos(phase), c1 - c2 * math.cos(phase), 0.0]) / math.sqrt(2)
    v = np.array([-c2 * w2 * math.sin(phase), c2 * w2 * math.sin(phase), 0.0]) / math.sqrt(
        2
    )
    state = State(x[None], v[None], np.array([[True, True, False]]))

    def v0(t):
        return -(c1 * math.sin(t) + c2 * w2 * math.sin(w2 * t + phase)) / math.sqrt(2)

    t_stick = brentq(v0, 1.0, 1.0625, xtol=1e-15)
    return exact_scene(dim=1, size=3, bc="fixed", t_end=2.0), state, ("stick", 0, t_stick)


def first_event(variant, case):
    """The first event of a case: ``variant`` "reference", or a fast solver with
    ``compiled`` False or True."""
    scene, state, _ = case()
    if variant == "reference":
        engine = reference_engine(scene, state=state)
        engine.advance(2)
        log = engine.lattices[0].log
    else:
        engine = FastExactEngine(scene, state=state, log_events=True, compiled=variant)
        engine.advance(2)
        log = engine.event_log(0)
    return log[0] if log else None


SOLVERS_TOUCH = [pytest.param("reference", id="reference"), *VARIANTS]


@pytest.mark.parametrize("case", [slip_touch_case, stick_touch_case])
@pytest.mark.parametrize("variant", SOLVERS_TOUCH)
def test_an_event_inside_one_sample_interval_is_found(variant, case):
    _, _, (kind, block, t_true) = case()
    event = first_event(variant, case)
    assert event is not None, "missed event"
    assert event[1:] == (kind, block)
    assert event[0] == pytest.approx(t_true, abs=TIME_TOL)


@pytest.mark.parametrize("compiled", VARIANTS)
@pytest.mark.parametrize(
    "case,touch,plain",
    [(slip_touch_case, "SLIP_TOUCH", "SLIP"), (stick_touch_case, "STICK_TOUCH", "STICK")],
)
def test_the_bracketing_tests_catch_a_solver_without_the_touch_candidates(
    monkeypatch, case, touch, plain, compiled
):
    # A solver that brackets only sampled sign changes misses both events: the
    # test above would fail on it.
    # numpy searches: the shared scans, touches reported as sign changes
    scan = "slip_candidates" if touch == "SLIP_TOUCH" else "stick_candidates"
    shared = getattr(exact_fast, scan)

    def no_touch(*args):
        return [
            (
                k,
                getattr(exact_events, plain)
                if kind == getattr(exact_events, touch)
                else kind,
                j,
            )
            for k, kind, j in shared(*args)
        ]

    monkeypatch.setattr(exact_fast, scan, no_touch)
    no_touch = (1 << exact_events.STICK) | (1 << exact_events.SLIP)
    monkeypatch.setattr(exact_fast, "CANDIDATE_KINDS", no_touch)  # compiled ones
    _, _, (kind, block, t_true) = case()
    event = first_event(compiled, case)
    assert event is None or abs(event[0] - t_true) > 1e-3 or event[1:] != (kind, block)


@pytest.mark.parametrize("compiled", VARIANTS)
def test_the_agreement_test_catches_unsound_certificates(monkeypatch, compiled):
    # Certificates granted too easily (a margin of -5) suppress real events:
    # the event-for-event comparison sees it.
    monkeypatch.setattr(exact_fast, "CERTIFY_MARGIN", -5.0)
    scene = exact_scene(dim=1, size=48, bc="periodic", seed=1)
    fast = FastExactEngine(scene, log_events=True, compiled=compiled)
    ref = reference_engine(scene)
    fast.advance(30)
    ref.advance(30)
    assert first_disagreement(ref.lattices[0].log, fast.event_log(0)) is not None


# ---------------------------------------------------------------- certificates
@pytest.mark.parametrize(
    "dim,size,bc,n,scale",
    [(1, 24, "periodic", 12, 0.1), (1, 24, "fixed", 12, 0.1), (2, 9, "periodic", 5, 0.05)],
)
def test_certificates_are_sound_on_dense_trajectories(dim, size, bc, n, scale):
    # Clusters near a high mode (docs/MODEL.md's exact modes, perturbed at random)
    # earn certificates.  Every certified block, followed densely over 60 time units
    # of its cluster's exact trajectory, has |a| >= 1 wherever its velocity changes
    # sign; every boundary the solver does not sample keeps |F| < 1.
    scene = exact_scene(dim=dim, size=size, bc=bc, initial="mode", mode_size=n)
    mode = initial_state(scene)
    calm_blocks = certified_boundaries = 0
    for seed in range(4):
        rng = np.random.default_rng(seed)
        s = mode.slipping
        noise = scale * rng.standard_normal((2,) + s.shape)
        state = State(np.where(s, mode.x + noise[0], 0.0), np.where(s, noise[1], 0.0), s)
        lattice = FastExactEngine(scene, state=state, compiled=False).lattices[0]
        for c in lattice.clusters.values():
            times = np.arange(0.0, 60.0, 2e-3)
            _, v, a = c.at(times)
            for j in np.flatnonzero(c.calm):
                turn = np.flatnonzero(v[j, :-1] * v[j, 1:] <= 0)
                assert turn.size > 10
                a_turn = np.minimum(np.abs(a[j, turn]), np.abs(a[j, turn + 1]))
                assert (a_turn >= 1.0).all()
                calm_blocks += 1
            unsampled = np.setdiff1d(
                np.arange(c.boundary.size), lattice._open_boundaries(c)
            )
            for bi in unsampled:
                f = lattice._force_series(int(c.boundary[bi]))
                values = np.array([f.value(t) for t in times[::10]])
                assert (np.abs(values) < 1.0).all()
                certified_boundaries += 1
    assert calm_blocks > 20
    assert certified_boundaries > (4 if dim == 1 and bc == "periodic" else 0)


# ---------------------------------------------------------------- safe stepping
COMPILED = pytest.mark.skipif(not exact_search.AVAILABLE, reason="needs numba")


def mode_states(dim, size, bc, n, scale, seeds):
    """Clusters near an exact mode (docs/MODEL.md), perturbed at random: long-lived
    ones, whose searches sample ~100 intervals before their first event."""
    scene = exact_scene(dim=dim, size=size, bc=bc, initial="mode", mode_size=n)
    mode = initial_state(scene)
    s = mode.slipping
    for seed in seeds:
        noise = scale * np.random.default_rng(seed).standard_normal((2,) + s.shape)
        state = State(np.where(s, mode.x + noise[0], 0.0), np.where(s, noise[1], 0.0), s)
        yield scene, state


def search_problems():
    """The compiled search's problems (``_FastLattice._kernel_args``) of every
    cluster with something to sample, from three start times each: mode states in
    1D (periodic, fixed; some with no event for long) and 2D, a random start (short
    searches), a whole slipping ring and a free chain (zero modes: free
    translation)."""
    states = [
        *mode_states(1, 24, "periodic", 12, 0.3, range(8)),
        *mode_states(1, 40, "fixed", 20, 0.5, range(4)),
        *mode_states(2, 9, "periodic", 5, 0.2, range(4)),
        *mode_states(1, 24, "fixed", 12, 0.12, range(4)),
    ]
    scene = exact_scene(dim=1, size=128, bc="periodic", seed=5)
    states.append((scene, initial_state(scene)))
    rng = np.random.default_rng(4)
    x, v = 0.8 * rng.standard_normal((1, 20)), 0.3 * rng.standard_normal((1, 20))
    for bc in ("periodic", "free"):
        states.append(
            (exact_scene(dim=1, size=20, bc=bc), State(x, v, np.ones((1, 20), dtype=bool)))
        )
    problems = []
    for scene, state in states:
        lattice = FastExactEngine(scene, state=state, compiled=False).lattices[0]
        for cid, c in lattice.clusters.items():
            args = lattice._kernel_args(c, cid)
            if args[0] is None:
                continue
            _, n_stick, p, const, w, q0, b0, t0 = args
            for offset in (0.0, 7.3, 21.1):
                problems.append(
                    (c.t0 + offset, n_stick, c.omega.size, p, const, w, q0, b0, t0)
                )
    return problems, lattice.delta


def first_events(problems, delta, skip, intervals=800, first=None):
    """Each problem's first event ``(time, kind, row)`` or None, and the samples the
    searches took (``first`` intervals dense first: the kernel's default)."""
    first = exact_search.DENSE_FIRST if first is None else first
    events, samples = [], 0
    for t_from, n_stick, n_own, p, const, w, q0, b0, t0 in problems:
        out = np.zeros(5)
        found = exact_search.search(
            t_from, intervals, delta, n_stick, n_own, p, const, w, q0, b0, t0,
            exact.ROOT_TOL, exact.SLIP_MARGIN, exact_fast.CANDIDATE_KINDS, skip, first,
            out,
        )  # fmt: skip
        events.append((out[0], int(out[1]), int(out[2])) if found else None)
        samples += int(out[3])
    return events, samples


def same_event(a, b):
    if a is None or b is None:
        return a is b
    return a[1:] == b[1:] and abs(a[0] - b[0]) <= 1e-12


@COMPILED
def test_safe_stepping_finds_the_dense_searchs_events_with_fewer_samples():
    # skip = 0 samples every interval of every row (the reference's grid); skip = 1
    # skips what the bounds rule out (after the dense start).  Same first event on
    # every problem, with or without one in the window.
    problems, delta = search_problems()
    dense, dense_samples = first_events(problems, delta, 0.0)
    safe, safe_samples = first_events(problems, delta, 1.0)
    assert len(problems) > 100 and sum(e is not None for e in dense) > 80
    assert all(same_event(a, b) for a, b in zip(dense, safe))
    assert safe_samples < 0.7 * dense_samples


@COMPILED
def test_the_tests_catch_a_skip_past_an_event(monkeypatch):
    # Safe lengths taken 30 times too long skip past events: the first events found
    # after the dense start of a search differ from the dense search's, and the
    # event-for-event comparison with the reference fails, on the compiled loop (1D)
    # and on the compiled searches (2D).
    problems, delta = search_problems()
    dense, _ = first_events(problems, delta, 0.0)
    broken, _ = first_events(problems, delta, 30.0)
    late = [  # events after the first, dense, intervals of a search
        i
        for i, (problem, event) in enumerate(zip(problems, dense))
        if event is not None and event[0] - problem[0] > exact_search.DENSE_FIRST * delta
    ]
    assert len(late) > 20
    assert sum(not same_event(dense[i], broken[i]) for i in late) > len(late) // 2
    monkeypatch.setattr(exact_fast, "SKIP_SCALE", 30.0)
    for scene, state in long_searches():
        fast = FastExactEngine(
            scene, state=state, log_events=True, compiled=True, series=False
        )
        ref = reference_engine(scene, state=state)
        fast.advance(30)
        ref.advance(30)
        assert first_disagreement(ref.lattices[0].log, fast.event_log(0)) is not None


def long_searches():
    """Mode states in 1D and 2D whose searches run past their dense start (few
    events: 8 and 37 in 200 time units)."""
    return [
        next(mode_states(1, 24, "periodic", 12, 0.3, [0])),
        next(mode_states(2, 9, "periodic", 5, 0.2, [1])),
    ]


@pytest.mark.parametrize("compiled", VARIANTS)
def test_agrees_on_long_searches(compiled):
    for scene, state in long_searches():
        fast = FastExactEngine(scene, state=state, log_events=True, compiled=compiled)
        ref = reference_engine(scene, state=state)
        fast.advance(200)
        ref.advance(200)
        log_ref = ref.lattices[0].log
        assert len(log_ref) > 5
        assert first_disagreement(log_ref, fast.event_log(0)) is None


# ---------------------------------------------------------------- the reference's tests
@pytest.fixture
def fast_as_exact(monkeypatch):
    monkeypatch.setattr(base, "ExactEngine", FastExactEngine)


@pytest.mark.parametrize("dim,size,mode", [(1, 14, 8), (2, 7, 3)])
def test_cluster_mode_is_exact_after_long_time(fast_as_exact, dim, size, mode):
    base.test_cluster_mode_is_exact_after_long_time(dim, size, mode)


def test_single_block_tests(fast_as_exact):
    base.test_single_block_between_walls_sticks_at_its_turning_point()
    base.test_single_block_over_the_threshold_never_sticks()


@pytest.mark.parametrize("bc", ["periodic", "fixed", "free"])
@pytest.mark.parametrize("dim,size", [(1, 48), (2, 6)])
def test_energy_is_conserved_to_rounding_through_many_events(fast_as_exact, dim, size, bc):
    base.test_energy_is_conserved_to_rounding_through_many_events(dim, size, bc)


def test_fine_rk4_converges_to_it_before_chaos(fast_as_exact):
    base.test_fine_rk4_converges_to_it_before_chaos()
