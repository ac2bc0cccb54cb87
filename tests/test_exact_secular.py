"""2D cluster modes updated rather than recomputed (taichi_slider/solvers/exact/secular.py):
the updates against ``eigh`` on lattice clusters (symmetric shapes and merges of equal
ones included: deflation), the error bound that refuses a bad one, and the solver on
updated modes against the reference, event for event."""

import numpy as np
import pytest
from test_exact_fast import exact_scene, first_disagreement, reference_engine

import taichi_slider.solvers.exact.engine as exact_fast
import taichi_slider.solvers.exact.secular as secular
from taichi_slider.solvers.exact.modes import neighbour_table, spring_degree, stiffness

L = 16
NBR = neighbour_table(2, L, "periodic")
DEGREE = spring_degree(NBR)


@pytest.fixture(
    params=[
        pytest.param(False, id="numpy"),
        pytest.param(
            True,
            id="compiled",
            marks=pytest.mark.skipif(not secular.AVAILABLE, reason="needs numba"),
        ),
    ]
)
def compiled(request, monkeypatch):
    """The secular equations solved in numpy or compiled (numba)."""
    monkeypatch.setattr(secular, "COMPILED", request.param)
    return request.param


def k_of(idx):
    slipping = np.zeros(L * L, dtype=bool)
    slipping[idx] = True
    local = np.full(L * L, -1)
    local[idx] = np.arange(idx.size)
    return stiffness(NBR, DEGREE, slipping, local, np.zeros(L * L), idx)[0]


def grown(n, seed):
    """A random connected cluster of ``n`` blocks, sorted."""
    rng = np.random.default_rng(seed)
    blocks = [int(rng.integers(L * L))]
    members = set(blocks)
    while len(blocks) < n:
        b = blocks[int(rng.integers(len(blocks)))]
        nb = int(NBR[b, int(rng.integers(4))])
        if nb not in members:
            members.add(nb)
            blocks.append(nb)
    return np.array(sorted(members))


def square(x0, y0, side):
    return np.array(sorted((y0 + i) * L + x0 + j for i in range(side) for j in range(side)))


def springs(block, rows):
    return np.array([np.count_nonzero(NBR[block] == r) for r in rows], dtype=float)


def assert_modes_of(k, q, lam):
    np.testing.assert_allclose(lam, np.linalg.eigvalsh(k), rtol=0, atol=1e-12)
    np.testing.assert_allclose(k @ q, q * lam, rtol=0, atol=1e-12)
    np.testing.assert_allclose(q.T @ q, np.eye(lam.size), rtol=0, atol=1e-12)
    assert secular.update_error(k, q, lam) < secular.RESIDUAL_TOL


@pytest.mark.parametrize("n,seed", [(3, 0), (40, 1), (120, 2)])
def test_a_block_joining_a_cluster_gives_its_eigenmodes(compiled, n, seed):
    idx = grown(n, seed)
    lam, q = np.linalg.eigh(k_of(idx))
    block = int(np.setdiff1d(np.unique(NBR[idx]), idx)[0])
    q_new, lam_new = secular.join(q, lam, springs(block, idx), DEGREE[block])
    rows = np.r_[idx, block]
    order = np.argsort(rows)
    assert_modes_of(k_of(rows[order]), q_new[order], lam_new)


@pytest.mark.parametrize("n,seed", [(4, 0), (40, 1), (120, 2)])
def test_a_block_leaving_a_cluster_gives_its_eigenmodes(compiled, n, seed):
    idx = grown(n, seed)
    lam, q = np.linalg.eigh(k_of(idx))
    for j in (0, n // 2, n - 1):  # the rest may be in pieces: still its modes
        q_new, lam_new = secular.leave(q, lam, j)
        assert_modes_of(k_of(np.delete(idx, j)), q_new, lam_new)


def test_symmetric_shapes_and_equal_clusters_merging_are_deflated(compiled):
    # A 5 x 5 square's modes are degenerate and many vanish at its centre; two
    # equal squares have the same spectrum: a block between them merges both.
    a, b = square(0, 0, 5), square(6, 0, 5)
    lam_a, q_a = np.linalg.eigh(k_of(a))
    q_new, lam_new = secular.leave(q_a, lam_a, 12)
    assert_modes_of(k_of(np.delete(a, 12)), q_new, lam_new)
    block = 5  # (0, 5): next to both squares
    rows = np.r_[a, b]
    q_old = np.zeros((50, 50))
    q_old[:25, :25] = q_a
    q_old[25:, 25:] = np.linalg.eigh(k_of(b))[1]
    lam_old = np.r_[lam_a, np.linalg.eigh(k_of(b))[0]]
    q_new, lam_new = secular.join(q_old, lam_old, springs(block, rows), DEGREE[block])
    all_rows = np.r_[rows, block]
    order = np.argsort(all_rows)
    assert_modes_of(k_of(all_rows[order]), q_new[order], lam_new)


@pytest.mark.skipif(not secular.AVAILABLE, reason="needs numba")
def test_the_compiled_and_numpy_updates_are_the_same_to_rounding(monkeypatch):
    idx = grown(120, 4)
    lam, q = np.linalg.eigh(k_of(idx))
    block = int(np.setdiff1d(np.unique(NBR[idx]), idx)[-1])
    out = {}
    for flag in (False, True):
        monkeypatch.setattr(secular, "COMPILED", flag)
        out[flag] = (
            secular.join(q, lam, springs(block, idx), DEGREE[block]),
            secular.leave(q, lam, 7),
        )
    for (q_a, lam_a), (q_b, lam_b) in zip(out[False], out[True]):
        np.testing.assert_allclose(lam_a, lam_b, rtol=0, atol=1e-13)
        # The same modes up to sign (the eigenvalues here are simple).
        signs = np.sign((q_a * q_b).sum(axis=0))
        np.testing.assert_allclose(q_a, q_b * signs, rtol=0, atol=1e-11)


def test_the_error_bound_refuses_modes_that_are_off():
    idx = grown(40, 3)
    k = k_of(idx)
    lam, q = np.linalg.eigh(k)
    assert secular.update_error(k, q, lam) < secular.RESIDUAL_TOL
    off = lam.copy()
    off[7] += 1e-9  # a frequency off
    assert not secular.update_error(k, q, off) < secular.RESIDUAL_TOL
    mixed = q.copy()
    mixed[:, 3] += 1e-9 * q[:, 4]  # a mode no longer orthogonal to another
    assert not secular.update_error(k, mixed, lam) < secular.RESIDUAL_TOL


def test_the_roots_are_the_secular_equations():
    lam = np.array([1.0, 2.0, 3.5, 5.0, 7.0])
    z = np.array([0.3, -0.5, 0.2, 0.6, 0.4])
    mu, diff = secular.secular_roots(lam, z, 0)
    assert mu.size == 4 and np.all((mu > lam[:-1]) & (mu < lam[1:]))
    np.testing.assert_allclose(diff, lam[:, None] - mu[None, :], atol=1e-15)
    arrow = np.diag(np.r_[lam, 2.5])
    arrow[:5, 5] = arrow[5, :5] = -z
    mu, _ = secular.secular_roots(lam, z, 1, 2.5)
    np.testing.assert_allclose(mu, np.linalg.eigvalsh(arrow), rtol=0, atol=1e-14)


@pytest.mark.parametrize("bc", ["periodic", "fixed", "free"])
@pytest.mark.parametrize("size,seed", [(6, 1), (10, 3)])
def test_the_solver_on_updated_modes_agrees_with_the_reference(
    compiled, monkeypatch, bc, size, seed
):
    # Every cluster of 2 blocks or more updated (the default takes only large ones).
    monkeypatch.setattr(exact_fast, "UPDATE_FROM", 2)
    scene = exact_scene(dim=2, size=size, bc=bc, realizations=1, seed=seed)
    fast = exact_fast.FastExactEngine(scene, log_events=True, series=False)
    ref = reference_engine(scene)
    fast.advance(30)
    ref.advance(30)
    log_fast, log_ref = fast.event_log(0), ref.lattices[0].log
    assert len(log_ref) > 20
    assert first_disagreement(log_ref, log_fast) is None
    counts = fast.lattices[0].mode_counts
    assert counts["updated"] > len(log_ref) // 2, counts
    a, b = fast.get_state(), ref.get_state()
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.v, b.v, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.measure()[0], ref.measure()[0], rtol=1e-12)


def off_joins(monkeypatch):
    """``secular.join`` with every frequency off by 1e-6 (relative)."""
    join = secular.join

    def off_join(q, lam, a, d):
        q_new, lam_new = join(q, lam, a, d)
        return q_new, lam_new * (1 + 1e-6)

    monkeypatch.setattr(secular, "join", off_join)


def test_a_wrong_update_is_caught_by_the_agreement_test(monkeypatch):
    # Without the error bound, an update that is off shows as events that are not
    # the reference's (so the agreement test above can fail).
    monkeypatch.setattr(exact_fast, "UPDATE_FROM", 2)
    off_joins(monkeypatch)
    monkeypatch.setattr(secular, "update_error", lambda k, q, lam: 0.0)
    scene = exact_scene(dim=2, size=6, bc="periodic", realizations=1, seed=1)
    fast = exact_fast.FastExactEngine(scene, log_events=True, series=False)
    ref = reference_engine(scene)
    fast.advance(30)
    ref.advance(30)
    assert first_disagreement(ref.lattices[0].log, fast.event_log(0)) is not None


def test_the_error_bound_sends_a_wrong_update_to_eigh(monkeypatch):
    monkeypatch.setattr(exact_fast, "UPDATE_FROM", 2)
    off_joins(monkeypatch)
    scene = exact_scene(dim=2, size=6, bc="periodic", realizations=1, seed=1)
    fast = exact_fast.FastExactEngine(scene, log_events=True, series=False)
    ref = reference_engine(scene)
    fast.advance(30)
    ref.advance(30)
    assert first_disagreement(ref.lattices[0].log, fast.event_log(0)) is None
    counts = fast.lattices[0].mode_counts
    assert counts["refused"] > 0 and counts["eigh"] >= counts["refused"], counts
