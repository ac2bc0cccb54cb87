"""A cluster's normal modes updated, not recomputed, when one block joins or leaves it.

A 2D cluster's modes come from ``eigh`` of its stiffness ``K`` (eq. 7 / eq. 25), which
costs ``O(n^3)`` with a large constant: in a 2D steady state a cluster of hundreds of
blocks lives long and gains or loses one block at a time, and every such event paid a
fresh ``eigh``.  Both changes are small in the modes' own coordinates
(docs/MODEL.md, "Updating the modes"):

* a block ``b`` **joins** (it slips next to the clusters ``K_1 .. K_m``, which merge):
  in the modes of the old clusters (``Q = diag(Q_1 .. Q_m)``) the new stiffness is
  the arrowhead ``[[Lambda, -z], [-z^T, d]]``, ``z = Q^T a`` (``a`` the springs from
  ``b`` to the old blocks, ``d`` its degree); its eigenvalues are the roots of
  ``mu - d + sum_i z_i^2 / (lambda_i - mu) = 0``, one in every gap of the old ones
  and one beyond either end, and its eigenvectors ``[z_i / (lambda_i - mu); 1]``;
* a block ``j`` **leaves** (it sticks and the cluster stays connected): the new
  stiffness is ``K`` without row and column ``j``, whose eigenvalues are the roots of
  ``sum_i z_i^2 / (lambda_i - mu) = 0``, ``z = Q^T e_j``, one in every gap, and its
  eigenvectors ``Q (Lambda - mu)^-1 z`` without row ``j``.

Modes that ``z`` does not reach (``|z_i|`` at rounding) and equal eigenvalues (a
lattice's symmetries) are *deflated* first: kept as they are, after a reflection
within each group of equal eigenvalues puts all of the group's coupling onto one of
its modes.  The roots are found in every gap at once (a two-pole rational model,
bracketed), each relative to its nearer pole so that ``lambda_i - mu`` is accurate,
and the couplings are taken afresh from the roots (Loewner's formula; Gu and
Eisenstat), which keeps the new eigenvectors orthogonal to rounding.  The cost is
``O(n^2)`` and one matrix product.

The caller (:meth:`taichi_slider.solvers.exact.engine._FastLattice._modes_general`)
takes an update only where its error bound holds: the residual ``|K Q - Q Lambda|``
and the loss of orthogonality, both measured, below :data:`RESIDUAL_TOL`; elsewhere
(and for a cluster that splits, or has a zero mode) a fresh ``eigh``.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import AVAILABLE, jit

#: Eigenvalues closer than this (times ``max(1, |lambda|)``) are one group
#: (deflated by a reflection).
GAP_TOL = 1e-13

#: Couplings ``|z_i|`` below this (times ``max(1, |lambda|)``) are deflated: the mode
#: is kept as it is.
COUPLING_TOL = 1e-14

#: An update is taken only where ``max |K Q - Q Lambda|`` and ``max |Q^T Q r - r|``
#: (``r`` random unit vectors) are both below this; ``eigh``'s own are ~1e-15.
RESIDUAL_TOL = 1e-11

#: Iterations of the root finder at most (it converges in a few; bisection
#: safeguards it, so this many always reach rounding).
MAX_ITERATIONS = 80

_EPS = np.finfo(np.float64).eps


def _deflate(q, lam, z):
    """Sort the modes by eigenvalue, reflect each group of equal eigenvalues so that
    one of its modes carries the group's coupling; returns ``(q, lam, z, keep)``
    (``keep``: the modes the secular equation is solved for), copies."""
    order = np.argsort(lam, kind="stable")
    q, lam, z = q[:, order], lam[order], z[order].copy()
    scale = max(1.0, float(np.abs(lam).max(initial=0.0)))
    close = np.diff(lam) <= GAP_TOL * scale
    if close.any():
        starts = np.flatnonzero(np.concatenate([[True], ~close]))
        ends = np.concatenate([starts[1:], [lam.size]])
        for i, j in zip(starts, ends):
            if j - i < 2:
                continue
            zg = z[i:j].copy()
            norm = float(np.sqrt(zg @ zg))
            if norm <= COUPLING_TOL * scale:
                continue
            v = zg.copy()
            v[0] += np.copysign(norm, zg[0])
            beta = 2.0 / float(v @ v)
            q[:, i:j] -= beta * np.outer(q[:, i:j] @ v, v)
            z[i:j] = 0.0
            z[i] = -np.copysign(norm, zg[0])
    keep = np.abs(z) > COUPLING_TOL * scale
    return q, lam, z, keep


def _model_step(terms, dk, g, t, lo, hi, ak, bk, ha, hb, rho):
    """:func:`secular_roots`' next iterates (roots ``k`` at once): the root of the
    local rational model nearer the iterate inside its bracket ``(lo, hi)``, or the
    bracket's middle; ``terms``, ``dk``: each pole's ``z^2 / (lambda - mu)`` and
    ``lambda - mu``, ``g`` the equation's value, ``ak, bk`` the poles beside each
    root (``ha, hb``: whether they exist)."""
    p = dk.shape[0]
    t2 = np.cumsum(terms / dk, axis=0)  # sum of z^2 / (lambda - mu)^2 up to row i
    total = t2[-1]
    psi_d = np.where(ha, t2[np.clip(ak, 0, p - 1), np.arange(t.size)], 0.0)
    phi_d = total - psi_d
    da = np.where(ha, dk[np.clip(ak, 0, p - 1), np.arange(t.size)], -np.inf)
    db = np.where(hb, dk[np.clip(bk, 0, p - 1), np.arange(t.size)], np.inf)
    with np.errstate(all="ignore"):
        # g(x + eta) ~ c + s / (da - eta) + S / (db - eta) (+ eta at an open end).
        s = np.where(ha, da * da * psi_d, 0.0)
        inner = ha & hb
        big_s = np.where(hb, db * db * (phi_d + np.where(inner, rho, 0.0)), 0.0)
        c = g - np.where(ha, s / da, 0.0) - np.where(hb, big_s / db, 0.0)
        # Interior: c eta^2 - (c (da + db) + s + S) eta + c da db + s db + S da.
        # Outer (one pole e, weight w, with the linear term): the model
        # c' + eta + w / (e - eta), c' = g - w / e: -eta^2 + (e - c') eta + c' e + w.
        e = np.where(ha, da, db)
        w = np.where(ha, s, big_s)
        c_out = g - w / e
        a2 = np.where(inner, c, -1.0)
        a1 = np.where(inner, -(c * (da + db) + s + big_s), e - c_out)
        a0 = np.where(inner, c * da * db + s * db + big_s * da, c_out * e + w)
        root = np.sqrt(np.maximum(a1 * a1 - 4.0 * a2 * a0, 0.0))
        qq = -0.5 * (a1 + np.copysign(root, a1))
        r1 = qq / a2
        r2 = a0 / qq
    t1, t2n = t + r1, t + r2
    in1 = np.isfinite(t1) & (t1 > lo) & (t1 < hi)
    in2 = np.isfinite(t2n) & (t2n > lo) & (t2n < hi)
    # Of the model's roots in the bracket, the one nearer the iterate.
    pick = np.where(in1 & in2, np.where(np.abs(r1) <= np.abs(r2), t1, t2n), t1)
    new = np.where(in1 | in2, np.where(in1 & ~in2, t1, np.where(in2 & ~in1, t2n, pick)),
                   0.5 * (lo + hi))  # fmt: skip
    return new


def secular_roots(lam, z, rho, d=0.0):
    """The roots of ``rho (mu - d) + sum_i z_i^2 / (lambda_i - mu) = 0``.

    ``lam`` ascending and distinct, ``z`` nonzero; ``rho`` 0 (a block leaves: the
    ``p - 1`` roots in the gaps) or 1 (a block joins: also one below ``lam[0]`` and one
    above ``lam[-1]``, ``p + 1``).  Returns ``(mu, diff)``, ``diff[i, k] = lambda_i -
    mu_k`` to high relative accuracy (each root is found relative to its nearer pole).
    """
    p = lam.size
    z2 = z * z
    if rho:
        # Root k in (pole a, pole b): a = k - 1, b = k; -1 and p for the outer ends.
        a = np.arange(-1, p)
        b = np.arange(0, p + 1)
    else:
        a = np.arange(0, p - 1)
        b = np.arange(1, p)
    n_roots = a.size
    znorm = float(np.sqrt(z2.sum()))
    low = min(float(lam[0]), d if rho else float(lam[0])) - znorm - 1.0
    high = max(float(lam[-1]), d if rho else float(lam[-1])) + znorm + 1.0
    has_a, has_b = a >= 0, b < p
    lam_a = np.where(has_a, lam[np.clip(a, 0, p - 1)], low)
    lam_b = np.where(has_b, lam[np.clip(b, 0, p - 1)], high)

    def g_at(mu_abs):
        return rho * (mu_abs - d) + (z2[:, None] / (lam[:, None] - mu_abs[None, :])).sum(0)

    # The origin: the nearer pole (interior: by the sign at the middle).
    mid = 0.5 * (lam_a + lam_b)
    g_mid = g_at(mid)
    left = np.where(has_a & has_b, g_mid >= 0, has_a)
    origin = np.where(left, a, b)
    lam_o = lam[origin]
    delta = lam[:, None] - lam_o[None, :]  # lambda_i - lambda_origin, exact at i = o
    lo = np.where(left, 0.0, lam_a - lam_o)
    hi = np.where(left, lam_b - lam_o, 0.0)
    lo = np.where(left & has_b, 0.0, lo)
    hi = np.where(left & has_b, 0.5 * (lam_b - lam_a), hi)
    lo = np.where(~left & has_a, -0.5 * (lam_b - lam_a), lo)
    tau = 0.5 * (lo + hi)
    cols = np.arange(n_roots)
    active = np.ones(n_roots, dtype=bool)
    for _ in range(MAX_ITERATIONS):
        k = cols[active]
        if k.size == 0:
            break
        t = tau[k]
        dk = delta[:, k] - t  # lambda_i - mu
        terms = z2[:, None] / dk
        linear = rho * (lam_o[k] + t - d)
        g = linear + terms.sum(0)
        # |g| at the rounding of its own sum: as close to the root as it can tell.
        flat = np.abs(g) <= 8.0 * _EPS * (np.abs(terms).sum(0) + np.abs(linear))
        lo[k] = np.where(g < 0, t, lo[k])
        hi[k] = np.where(g > 0, t, hi[k])
        new = _model_step(
            terms, dk, g, t, lo[k], hi[k], a[k], b[k], has_a[k], has_b[k], rho
        )
        new = np.where(flat | (g == 0), t, new)
        step = np.abs(new - t)
        tiny = 4.0 * _EPS * np.maximum(np.abs(new), 1e-300)
        width = hi[k] - lo[k]
        done = flat | (g == 0) | (step <= tiny) | (width <= 2.0 * _EPS * np.maximum(
            np.abs(lo[k]), np.abs(hi[k])))  # fmt: skip
        tau[k] = new
        active[k[done]] = False
    if active.any():
        raise ArithmeticError("the secular equation's roots did not converge")
    diff = delta - tau[None, :]
    return lam_o + tau, diff


def _loewner(lam, diff, z, rho):
    """The couplings whose secular equation has exactly the roots found (``diff``):
    Loewner's formula (Gu and Eisenstat), signs from ``z``; for ``rho = 0`` scaled to
    ``|z|``.  The products pair each root with a pole beside it (ratios below 1 in
    size), in logarithms only where a product underflows."""
    p = lam.size
    i = np.arange(p)[:, None]
    k = np.arange(diff.shape[1])[None, :]
    num = np.abs(diff)
    if rho:
        # Root k lies between poles k - 1 and k: roots i and i + 1 are beside pole
        # i, unpaired; the others against poles k (below) and k - 1 (above).
        partner = np.where(k < i, k, k - 1)
        alone = (k == i) | (k == i + 1)
    else:
        # Root k lies between poles k and k + 1: against k (below i), k + 1 (above).
        partner = np.where(k < i, k, k + 1)
        alone = np.zeros(num.shape, dtype=bool)
    den = np.abs(lam[np.clip(partner, 0, p - 1)] - lam[:, None])
    ratio = np.where(alone, num, num / np.where(alone, 1.0, den))
    z2 = np.prod(ratio, axis=1)
    if not np.all(np.isfinite(z2) & (z2 > 0)):
        gaps = lam[None, :] - lam[:, None]
        np.fill_diagonal(gaps, 1.0)
        log_z2 = np.log(np.abs(diff)).sum(axis=1) - np.log(np.abs(gaps)).sum(axis=1)
        top = 0.0 if rho else log_z2.max(initial=0.0)
        z2 = np.exp(log_z2 - top)
    z_abs = np.sqrt(z2)
    if not rho:
        z_abs *= np.sqrt(float(z @ z)) / np.sqrt(float(z_abs @ z_abs))
    return np.copysign(z_abs, z)


@jit
def _couplings_and_vectors(lam, z, rho, znorm, origin, tau, u):
    """:func:`_roots_and_vectors`'s second half: Loewner's couplings for the roots
    ``lam[origin] + tau`` and the normalized eigenvectors into ``u``."""
    p = lam.size
    n_roots = tau.size
    # Loewner's couplings (the pairing of _loewner), products rescaled as they go.
    log_z2 = np.empty(p)
    scale = 1e150
    log_scale = math.log(scale)
    for i in range(p):
        prod = 1.0
        ex = 0
        for k in range(n_roots):
            num = abs((lam[i] - lam[origin[k]]) - tau[k])
            if rho:
                if k == i or k == i + 1:
                    r = num
                else:
                    r = num / abs(lam[k if k < i else k - 1] - lam[i])
            else:
                r = num / abs(lam[k if k < i else k + 1] - lam[i])
            prod *= r
            if prod < 1.0 / scale:
                prod *= scale
                ex -= 1
            elif prod > scale:
                prod /= scale
                ex += 1
        log_z2[i] = math.log(prod) + ex * log_scale
    top = 0.0 if rho else log_z2.max()
    zh = np.empty(p)
    total = 0.0
    for i in range(p):
        zh[i] = math.exp(0.5 * (log_z2[i] - top))
        total += zh[i] * zh[i]
    factor = 1.0 if rho else znorm / math.sqrt(total)
    for i in range(p):
        zh[i] = math.copysign(zh[i] * factor, z[i])
    for k in range(n_roots):
        norm = 0.0
        for i in range(p):
            v = zh[i] / ((lam[i] - lam[origin[k]]) - tau[k])
            u[i, k] = v
            norm += v * v
        if rho:
            u[p, k] = 1.0
            norm += 1.0
        norm = 1.0 / math.sqrt(norm)
        for i in range(p + rho):
            u[i, k] *= norm


@jit
def _roots_and_vectors(lam, z, rho, d, max_iterations, mu, u):
    """:func:`secular_roots`, :func:`_loewner` and the eigenvectors in one compiled
    pass (the same model, brackets, stopping rules and pairing, root by root):
    ``mu`` (n_roots,) and ``u`` (p + rho, n_roots), normalized columns, are written;
    returns False where a root did not converge."""
    p = lam.size
    n_roots = mu.size
    eps = 2.220446049250313e-16
    z2 = z * z
    znorm = math.sqrt(z2.sum())
    low = min(lam[0], d if rho else lam[0]) - znorm - 1.0
    high = max(lam[p - 1], d if rho else lam[p - 1]) + znorm + 1.0
    origin = np.empty(n_roots, dtype=np.int64)
    tau = np.empty(n_roots)
    for k in range(n_roots):
        a = k - 1 if rho else k
        b = a + 1
        has_a = a >= 0
        has_b = b < p
        la = lam[a] if has_a else low
        lb = lam[b] if has_b else high
        if has_a and has_b:
            mid = 0.5 * (la + lb)
            g_mid = rho * (mid - d)
            for i in range(p):
                g_mid += z2[i] / (lam[i] - mid)
            left = g_mid >= 0
        else:
            left = has_a
        o = a if left else b
        lam_o = lam[o]
        if left:
            lo = 0.0
            hi = 0.5 * (lb - la) if has_b else lb - lam_o
        else:
            hi = 0.0
            lo = -0.5 * (lb - la) if has_a else la - lam_o
        t = 0.5 * (lo + hi)
        done = False
        for _ in range(max_iterations):
            linear = rho * (lam_o + t - d)
            g = linear
            absum = abs(linear)
            psi_d = 0.0
            phi_d = 0.0
            da = -math.inf
            db = math.inf
            for i in range(p):
                di = (lam[i] - lam_o) - t
                term = z2[i] / di
                g += term
                absum += abs(term)
                if i <= a:
                    psi_d += term / di
                else:
                    phi_d += term / di
                if i == a:
                    da = di
                if i == b:
                    db = di
            if g == 0.0 or abs(g) <= 8.0 * eps * absum:
                done = True
                break
            if g < 0:
                lo = t
            else:
                hi = t
            inner = has_a and has_b
            s = da * da * psi_d if has_a else 0.0
            big_s = db * db * (phi_d + (rho if inner else 0.0)) if has_b else 0.0
            if inner:
                c = g - s / da - big_s / db
                a2 = c
                a1 = -(c * (da + db) + s + big_s)
                a0 = c * da * db + s * db + big_s * da
            else:
                e = da if has_a else db
                w = s if has_a else big_s
                c_out = g - w / e
                a2 = -1.0
                a1 = e - c_out
                a0 = c_out * e + w
            root = math.sqrt(max(a1 * a1 - 4.0 * a2 * a0, 0.0))
            qq = -0.5 * (a1 + math.copysign(root, a1))
            r1 = qq / a2 if a2 != 0.0 else math.inf
            r2 = a0 / qq if qq != 0.0 else math.inf
            t1 = t + r1
            t2 = t + r2
            in1 = math.isfinite(t1) and lo < t1 < hi
            in2 = math.isfinite(t2) and lo < t2 < hi
            if in1 and in2:
                new = t1 if abs(r1) <= abs(r2) else t2
            elif in1:
                new = t1
            elif in2:
                new = t2
            else:
                new = 0.5 * (lo + hi)
            step = abs(new - t)
            t = new
            if step <= 4.0 * eps * max(abs(new), 1e-300) or hi - lo <= 2.0 * eps * max(
                abs(lo), abs(hi)
            ):
                done = True
                break
        if not done:
            return False
        origin[k] = o
        tau[k] = t
        mu[k] = lam_o + t
    _couplings_and_vectors(lam, z, rho, znorm, origin, tau, u)
    return True


#: Solve the secular equations compiled (numba) where it is installed; the numpy
#: functions above otherwise (the same roots and vectors to rounding; the tests
#: compare the two).
COMPILED = AVAILABLE


def _secular_vectors(q, lam, z, rho, d):
    """``(q_kept, lam_kept, mu, u, q_defl, lam_defl)``: the deflated modes as they are,
    the kept ones' roots ``mu`` and eigenvectors ``u`` in their coordinates."""
    q, lam, z, keep = _deflate(q, lam, z)
    qk, lk, zk = q[:, keep], lam[keep], z[keep]
    if lk.size == 0:
        mu = np.array([d]) if rho else np.zeros(0)
        u = np.ones((1, 1)) if rho else np.zeros((0, 0))
        return qk, lk, mu, u, q[:, ~keep], lam[~keep]
    if COMPILED:
        n_roots = lk.size - 1 + 2 * rho
        mu = np.empty(n_roots)
        u = np.empty((lk.size + rho, n_roots))
        if not _roots_and_vectors(lk, zk, rho, float(d), MAX_ITERATIONS, mu, u):
            raise ArithmeticError("the secular equation's roots did not converge")
        return qk, lk, mu, u, q[:, ~keep], lam[~keep]
    mu, diff = secular_roots(lk, zk, rho, d)
    zh = _loewner(lk, diff, zk, rho)
    u = zh[:, None] / diff
    if rho:
        u = np.vstack([u, np.ones((1, mu.size))])
    u /= np.sqrt((u * u).sum(axis=0))
    return qk, lk, mu, u, q[:, ~keep], lam[~keep]


def _sorted(q, lam):
    order = np.argsort(lam, kind="stable")
    return q[:, order], lam[order]


def join(q, lam, a, d):
    """The modes after one block joins: ``q`` (m, m) and ``lam`` (m,) the old
    clusters' modes (block diagonal, rows in any order), ``a`` (m,) the springs from
    the new block to the old rows, ``d`` its degree; returns ``(q, lam)``, the new
    block's row last, eigenvalues ascending."""
    m = lam.size
    z = q.T @ a
    qk, _, mu, u, qd, ld = _secular_vectors(q, lam, z, 1, float(d))
    kept = np.vstack([qk @ u[:-1], u[-1:]])
    defl = np.vstack([qd, np.zeros((1, qd.shape[1]))])
    out = np.empty((m + 1, m + 1))
    out[:, : kept.shape[1]] = kept
    out[:, kept.shape[1] :] = defl
    return _sorted(out, np.concatenate([mu, ld]))


def leave(q, lam, j):
    """The modes after row ``j``'s block leaves: ``q`` (m, m), ``lam`` (m,); returns
    ``(q, lam)`` of the ``m - 1`` blocks left (rows in their order), ascending."""
    m = lam.size
    z = q[j].copy()
    qk, _, mu, u, qd, ld = _secular_vectors(q, lam, z, 0, 0.0)
    vec = qk @ u
    rows = np.r_[0:j, j + 1 : m]
    vec = vec[rows]
    vec /= np.sqrt((vec * vec).sum(axis=0))
    out = np.empty((m - 1, m - 1))
    out[:, : vec.shape[1]] = vec
    out[:, vec.shape[1] :] = qd[rows]
    return _sorted(out, np.concatenate([mu, ld]))


def update_error(k, q, lam, probes=2, seed=0):
    """The measured error of modes ``q``, ``lam`` of ``K``: the larger of ``max |K Q - Q
    Lambda|`` (``K`` sparse: its nonzeros only) and ``max |Q^T Q r - r|`` over
    ``probes`` random unit vectors ``r`` (products without BLAS: matrix-vector ones
    gain nothing from its threads, which on a loaded machine cost more than they
    take)."""
    from scipy import sparse

    n = lam.size
    flat = np.flatnonzero(k)
    kq = sparse.csr_matrix((k.flat[flat], (flat // n, flat % n)), shape=k.shape) @ q
    residual = float(np.abs(kq - q * lam[None, :]).max(initial=0.0))
    rng = np.random.default_rng(seed)
    ortho = 0.0
    for _ in range(probes):
        r = rng.standard_normal(n)
        r /= np.sqrt(r @ r)
        back = np.einsum("ji,j->i", q, np.einsum("ij,j->i", q, r))
        ortho = max(ortho, float(np.abs(back - r).max(initial=0.0)))
    return max(residual, ortho)


__all__ = ["RESIDUAL_TOL", "join", "leave", "secular_roots", "update_error"]
