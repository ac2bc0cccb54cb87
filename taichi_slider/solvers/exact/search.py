"""The compiled event search of one cluster: dense sampling and safe stepping.

One call searches one cluster's window for its next event, with the events of
:meth:`taichi_slider.solvers.exact.engine._FastLattice._search` (numpy): the same grid,
the same candidate filters on the intervals it looks at
(:mod:`taichi_slider.solvers.exact.events`), the same refinements
(:func:`taichi_slider.solvers.exact.refine.refine`).  It streams (it stops at the
first interval that holds an event), and it steps safely: a row is sampled only
where a rigorous bound cannot rule out its event, so most grid intervals of most
rows are never looked at (after its first :data:`DENSE_FIRST` intervals, sampled
densely).  The rows over modes, the bounds and their proofs: docs/MODEL.md, "The
exact solver: derivations".
"""

from __future__ import annotations

import math

import numpy as np

from .events import search_spacing
from .jit import AVAILABLE, jit, jit_fast, jit_fast_bare, jit_fast_inline
from .refine import first_event, velocity_crosses_zero

#: The safe-stepping bounds rule an event out only with this much to spare:
#: ``|A| >= 1 + SAFE_MARGIN`` where ``V`` may vanish, ``|F| <= 1 - SAFE_MARGIN``
#: (the bounds' own rounding is ~1e-15, as the certificates').
SAFE_MARGIN = 1e-9

#: Safe stepping (docs/MODEL.md, "Safe stepping"): a row's modes are *near* its
#: leading frequency ``Omega`` in nested tiers, ``|omega_l - Omega| <= NEAR[j]``; a
#: fourth tier holds all of them.  Zero modes (free translation) are in none (tier
#: ``_TIERS``).
NEAR = (0.15, 0.4, 1.0)
_TIERS = 4

#: The phases are rotated by ``omega delta 2**b``, ``b < _POWERS`` (a jump of ``J``
#: intervals: the binary digits of ``J``), and taken afresh (``cos``, ``sin``) at
#: least every ``_ANCHOR_STEPS`` intervals or ``_ANCHOR_ROT`` rotations (error
#: ~1e-13 at most, far below the candidate filters' margins and the bounds').
_POWERS = 6
_ANCHOR_STEPS = 1024
_ANCHOR_ROT = 128

#: A sample taken for one row also samples the rows due within this many intervals
#: (their bounds may reach further from there).
_LOOKAHEAD = 3

#: A search's first intervals are sampled densely (:func:`_search_dense`): most
#: searches of the transient end there, and cost less without the bounds' set-up.
DENSE_FIRST = 32

#: The safe-stepping search gives up (for the dense one) after this many samples
#: or more where it advanced by fewer than 2 intervals a sample.
_GIVE_UP = 32

#: The dense search takes the phases afresh every this many samples and rotates
#: them by ``omega delta`` in between (error ~1e-15).
_DENSE_ANCHOR = 16


@jit_fast
def _search_dense(
    t_from, k0, m, delta, n_stick, n_own, p, c, w, q0, b0, t0, tol, margin, kinds, out
):
    """:func:`search` from sample ``k0`` on (intervals ``k0 .. m - 1``), sampling
    every row at every sample: no bounds to set up, the cheaper way through a
    search's first intervals (where most events of the transient are found) and
    where the bounds do not skip; ``out[4]`` receives the row samples, ``out[3]``
    times the rows."""
    rows = p.shape[0]
    modes = w.size
    # The work arrays, views of one allocation (most searches of the transient are
    # short: an allocation each cost more than their sampling).
    per_mode = np.empty((10, modes))  # d, d_prev, dv, ad, w2, w4, cs, sn, rot_c, rot_s
    # Per row, at the last sample (0) and this one (1): y (X or F), V or dF/dT, A;
    # and the larger |d2A/dT2| at an interval's ends.
    per_row = np.empty((7, rows))
    hits = np.empty(rows, dtype=np.int64)
    return _dense_steps(
        t_from, k0, m, delta, n_stick, n_own, p, c, w, q0, b0, t0, tol, margin, kinds,
        out, per_mode, per_row, hits,
    )  # fmt: skip


@jit_fast_bare
def _dense_steps(
    t_from, k0, m, delta, n_stick, n_own, p, c, w, q0, b0, t0, tol, margin, kinds,
    out, per_mode, per_row, hits,
):  # fmt: skip
    """The loop of :func:`_search_dense`, on the work arrays it allocated (compiled
    without reference counting, as :func:`_safe_steps`: the candidate filter
    inlined into it would otherwise count each of its arrays at every sample with
    a hit, and each swap of the last and this sample's views)."""
    rows = p.shape[0]
    modes = w.size
    d = per_mode[0]
    d_prev = per_mode[1]  # the last sample's modal displacements (for d2A/dT2)
    dv = per_mode[2]
    ad = per_mode[3]
    w2 = per_mode[4]
    w4 = per_mode[5]
    cs = per_mode[6]
    sn = per_mode[7]
    rot_c = per_mode[8]
    rot_s = per_mode[9]
    y0 = per_row[0]
    y1 = per_row[1]
    v0 = per_row[2]
    v1 = per_row[3]
    a0 = per_row[4]
    a1 = per_row[5]
    bend = per_row[6]  # the larger |d2A/dT2| at an interval's ends
    samples = 0
    for l in range(modes):
        w2[l] = w[l] * w[l]
        w4[l] = w2[l] * w2[l]
        rot_c[l] = math.cos(w[l] * delta)
        rot_s[l] = math.sin(w[l] * delta)
    k = k0
    while k <= m:
        t = t_from + delta * k
        exact = k == k0 or k % _DENSE_ANCHOR == 0
        d, d_prev = d_prev, d
        for l in range(modes):
            wl = w[l]
            if wl == 0.0:
                d[l] = q0[l] + b0[l] * (t - t0[l])
                dv[l] = b0[l]
                continue
            if exact:  # cos and sin of the phase afresh
                ph = wl * (t - t0[l])
                cs[l] = math.cos(ph)
                sn[l] = math.sin(ph)
            else:  # rotated by omega delta from the last sample
                c_prev = cs[l]
                cs[l] = c_prev * rot_c[l] - sn[l] * rot_s[l]
                sn[l] = sn[l] * rot_c[l] + c_prev * rot_s[l]
            d[l] = q0[l] * cs[l] + b0[l] * sn[l]
            dv[l] = wl * (b0[l] * cs[l] - q0[l] * sn[l])
        for l in range(modes):
            ad[l] = -w2[l] * d[l]
        n_hits = 0  # rows with a candidate, maybe, in the interval just closed
        for r in range(n_stick):  # V and A of a block: its own modes only
            v = 0.0
            a = 0.0
            for l in range(n_own):
                coef = p[r, l]
                v += coef * dv[l]
                a += coef * ad[l]
            v1[r] = v
            a1[r] = a
            if k > k0 and (v0[r] * v <= 0 or a0[r] * a < 0):
                hits[n_hits] = r
                n_hits += 1
        for r in range(n_stick, rows):  # F and dF/dT of a boundary block
            y = c[r]
            v = 0.0
            for l in range(modes):
                coef = p[r, l]
                y += coef * d[l]
                v += coef * dv[l]
            y1[r] = y
            v1[r] = v
            if k > k0 and ((abs(y) >= 1.0 and abs(y0[r]) < 1.0) or v0[r] * v < 0):
                hits[n_hits] = r
                n_hits += 1
        if n_hits:
            for h in range(n_hits):
                r = hits[h]
                if r < n_stick and velocity_crosses_zero(v0[r], v1[r]):
                    # d2A/dT2 at both ends, for the rows that need it.
                    snap0 = 0.0
                    snap1 = 0.0
                    for l in range(n_own):
                        snap0 += p[r, l] * w4[l] * d_prev[l]
                        snap1 += p[r, l] * w4[l] * d[l]
                    bend[r] = max(abs(snap0), abs(snap1))
            t_lo = t_from + delta * (k - 1)
            if first_event(
                hits,
                n_hits,
                n_stick,
                y0,
                y1,
                v0,
                v1,
                a0,
                a1,
                bend,
                t_lo,
                t,
                delta,
                tol,
                margin,
                kinds,
                p,
                c,
                w,
                q0,
                b0,
                t0,
                out,
            ):
                out[3] = samples + 1
                out[4] = (samples + 1) * rows
                return 1
        y0, y1 = y1, y0
        v0, v1 = v1, v0
        a0, a1 = a1, a0
        samples += 1
        k += 1
    out[3] = samples
    out[4] = samples * rows
    return 0


@jit_fast_inline
def _bend(r, own_end, wm, xc, xs, cs, sn, rot_c, rot_s):
    """The larger ``|d2A/dT2|`` of block row ``r`` at the ends of the interval that
    ends at the phases ``cs``, ``sn`` (the phases one interval back by the rotation
    ``rot_c[0]``, ``rot_s[0]``)."""
    snap0 = 0.0
    snap1 = 0.0
    for i in range(own_end):
        w4 = wm[i] ** 4
        c_b = cs[i] * rot_c[0, i] + sn[i] * rot_s[0, i]
        s_b = sn[i] * rot_c[0, i] - cs[i] * rot_s[0, i]
        snap0 += w4 * (xc[r, i] * c_b + xs[r, i] * s_b)
        snap1 += w4 * (xc[r, i] * cs[i] + xs[r, i] * sn[i])
    return max(abs(snap0), abs(snap1))


@jit_fast_inline
def _leading(rows, modes, n_stick, n_own, p, w, q0, b0):
    """Amplitudes ``|P_rl| R_l``, shape (rows, modes), and the leading frequency
    ``Omega`` of the rows (the largest summed ``A_l omega_l^2`` of the block rows,
    ``A_l`` of the force rows)."""
    amp = np.zeros((rows, modes))
    key = np.zeros(modes)
    for r in range(rows):
        lim = n_own if r < n_stick else modes
        for l in range(lim):
            if w[l] != 0.0 and p[r, l] != 0.0:
                a_l = abs(p[r, l]) * math.sqrt(q0[l] * q0[l] + b0[l] * b0[l])
                amp[r, l] = a_l
                key[l] += a_l * w[l] * w[l] if r < n_stick else a_l
    om = 0.0
    lead = 0.0
    for l in range(modes):
        if key[l] > lead:
            lead = key[l]
            om = w[l]
    return amp, om


@jit_fast_inline
def _tiers(modes, n_own, w, om):
    """The moving modes (``order``), own first, each part in tiers of ``|omega -
    Omega|``: part ``u``'s tier ``j`` is ``order[ends[u, j]:ends[u, j + 1]]``."""
    order = np.empty(modes, dtype=np.int64)
    ends = np.zeros((2, _TIERS + 1), dtype=np.int64)
    n_mov = 0
    for part in range(2):
        lo = 0 if part == 0 else n_own
        hi = n_own if part == 0 else modes
        ends[part, 0] = n_mov
        for j in range(_TIERS):
            for l in range(lo, hi):
                if w[l] == 0.0:
                    continue
                dist = abs(w[l] - om)
                tj = 0
                while tj < _TIERS - 1 and dist > NEAR[tj]:
                    tj += 1
                if tj == j:
                    order[n_mov] = l
                    n_mov += 1
            ends[part, j + 1] = n_mov
    return order, ends, n_mov


@jit_fast_inline
def _phases(order, n_mov, w, t0, t_from, delta, k0):
    """The moving modes' frequencies and start times, their phases at sample
    ``k0`` and the rotations by ``2**b`` intervals."""
    wm = np.empty(n_mov)
    t0m = np.empty(n_mov)
    cs = np.empty(n_mov)
    sn = np.empty(n_mov)
    rot_c = np.empty((_POWERS, n_mov))
    rot_s = np.empty((_POWERS, n_mov))
    for i in range(n_mov):
        l = order[i]
        wl = w[l]
        wm[i] = wl
        t0m[i] = t0[l]
        phase = wl * (t_from + delta * k0 - t0[l])
        cs[i] = math.cos(phase)
        sn[i] = math.sin(phase)
        rc = math.cos(wl * delta)
        rs = math.sin(wl * delta)
        for b in range(_POWERS):
            rot_c[b, i] = rc
            rot_s[b, i] = rs
            rc, rs = rc * rc - rs * rs, 2.0 * rc * rs
    return wm, t0m, cs, sn, rot_c, rot_s


@jit_fast_inline
def _row_taylor(r, is_block, lim, top, order, amp, p, c, w, q0, b0, t0, xc, xs, rb):
    """Row ``r`` over the moving modes (``xc = P q0``, ``xs = P b0``) and its
    Taylor bound (``rb[r]``: :func:`_search_safe`); returns the zero modes' summed
    ``|P b0|`` and the row's total ``sum A_l omega_l`` and ``sum A_l omega_l^2``
    (blocks; forces: ``sum A_l`` and 0)."""
    zsum = 0.0
    drift = 0.0
    drift_t = 0.0
    const = c[r]
    for l in range(lim):
        coef = p[r, l]
        if w[l] == 0.0 and coef != 0.0:
            const += coef * q0[l]
            drift += coef * b0[l]
            drift_t += coef * b0[l] * t0[l]
            zsum += abs(coef * b0[l])
    s1 = 0.0
    mt = 0.0
    tot_v = 0.0
    tot_a = 0.0
    for i in range(top):
        l = order[i]
        xc[r, i] = p[r, l] * q0[l]
        xs[r, i] = p[r, l] * b0[l]
        a_l = amp[r, l]
        wl = w[l]
        s1 += a_l * wl
        if is_block:
            mt += a_l * wl * wl * wl
            tot_v += a_l * wl
            tot_a += a_l * wl * wl
        else:
            mt += a_l * wl * wl
            tot_v += a_l
    rb[r, 0] = drift
    rb[r, 1] = drift_t
    rb[r, 2] = const
    rb[r, 3] = mt
    rb[r, 7] = 1.0 / mt if mt > 0.0 else 0.0
    rb[r, 4] = SAFE_MARGIN * (s1 + zsum)
    rb[r, 5] = abs(drift)
    return zsum, tot_v, tot_a


@jit_fast_inline
def _row_envelopes(r, is_block, order, ends, amp, w, om, zsum, tot_v, tot_a, rb, tb):
    """Row ``r``'s envelope bounds per tier (``tb[:, r]``: :func:`_search_safe`)."""
    rb[r, 6] = 1.0
    e1 = 0.0
    e2 = 0.0
    near_v = 0.0
    near_a = 0.0
    for j in range(_TIERS):
        for part in range(2 if not is_block else 1):
            for i in range(ends[part, j], ends[part, j + 1]):
                l = order[i]
                a_l = amp[r, l]
                dist = abs(w[l] - om)
                if is_block:
                    e1 += a_l * w[l] * dist
                    e2 += a_l * w[l] * dist * dist
                    near_v += a_l * w[l]
                    near_a += a_l * w[l] * w[l]
                else:
                    e1 += a_l * dist
                    e2 += a_l * dist * dist
                    near_v += a_l
        far_v = max(tot_v - near_v, 0.0) if j < _TIERS - 1 else 0.0
        far_a = max(tot_a - near_a, 0.0) if j < _TIERS - 1 else 0.0
        tb[0, r, j] = e1
        tb[2, r, j] = e2
        tb[3, r, j] = 1.0 / e1 if e1 > 0.0 else 0.0
        tb[4, r, j] = 1.0 / e2 if e2 > 0.0 else 0.0
        if is_block:
            # |A| >= Omega sqrt(Z^2 - (far V + eta)^2) - e1 - far A where |V| <= eta
            lhs = (1.0 + SAFE_MARGIN + e1 + far_a) / om
            rhs = far_v + zsum + rb[r, 4]
            tb[1, r, j] = math.sqrt(lhs * lhs + rhs * rhs)
        else:
            tb[1, r, j] = 1.0 - SAFE_MARGIN - far_v


@jit_fast_inline
def _row_bounds(
    rows, modes, n_stick, n_own, n_mov, order, ends, amp, om, p, c, w, q0, b0, t0
):
    """The rows over the moving modes and their bounds: ``xc``, ``xs``, shape (rows,
    n_mov); ``rb``, shape (rows, 8): zero modes' drift (``P b0`` summed) and its t0
    moment, constant (with the zero modes' ``P q0``), Taylor bound, eta, |drift|,
    envelope on (1/0), 1 / Taylor bound; ``tb``, shape (5, rows, tiers): envelope
    rates e1, e2, what is needed (blocks) or the room left (forces), 1 / e1, 1 / e2."""
    xc = np.zeros((rows, n_mov))
    xs = np.zeros((rows, n_mov))
    rb = np.zeros((rows, 8))
    tb = np.zeros((5, rows, _TIERS))
    for r in range(rows):
        is_block = r < n_stick
        lim = n_own if is_block else modes
        top = ends[0, _TIERS] if is_block else n_mov
        zsum, tot_v, tot_a = _row_taylor(
            r, is_block, lim, top, order, amp, p, c, w, q0, b0, t0, xc, xs, rb
        )
        if om <= 0.0 or tot_v <= 0.0:
            continue
        _row_envelopes(r, is_block, order, ends, amp, w, om, zsum, tot_v, tot_a, rb, tb)
    return xc, xs, rb, tb


@jit_fast_inline
def _turn(k, cur, anchor, n_rot, t, n_mov, wm, t0m, cs, sn, rot_c, rot_s):
    """Bring the phases ``cs``, ``sn`` from sample ``cur`` to sample ``k`` (at time
    ``t``): rotated by the binary digits of the jump, or afresh; returns the new
    ``(anchor, n_rot)``."""
    jump = k - cur
    bits = 0
    for b in range(_POWERS):
        bits += (jump >> b) & 1
    if (
        jump >= (1 << _POWERS)
        or k - anchor >= _ANCHOR_STEPS
        or (n_rot + bits > _ANCHOR_ROT)
    ):
        for i in range(n_mov):
            phase = wm[i] * (t - t0m[i])
            cs[i] = math.cos(phase)
            sn[i] = math.sin(phase)
        return k, 0
    for b in range(_POWERS):
        if (jump >> b) & 1:
            for i in range(n_mov):
                c_prev = cs[i]
                cs[i] = c_prev * rot_c[b, i] - sn[i] * rot_s[b, i]
                sn[i] = sn[i] * rot_c[b, i] + c_prev * rot_s[b, i]
            n_rot += 1
    return anchor, n_rot


@jit_fast_inline
def _block_sample(r, ends, wm, xc, xs, cs, sn, tz, rb, tb):
    """``V`` and ``A`` of block row ``r`` at the phases, and its safe length:
    ``(v, a, s)``."""
    inf = np.inf
    s = 0.0
    vn = 0.0
    un = 0.0
    an = 0.0
    bn = 0.0
    for j in range(_TIERS):
        for i in range(ends[0, j], ends[0, j + 1]):
            wl = wm[i]
            d = wl * (xc[r, i] * cs[i] + xs[r, i] * sn[i])
            q = wl * (xs[r, i] * cs[i] - xc[r, i] * sn[i])
            vn += q
            un += d
            an -= wl * d
            bn += wl * q
        tz[0, j] = vn
        tz[1, j] = un
        tz[2, j] = an
        tz[3, j] = bn
    v = rb[r, 0] + vn
    a = an
    # Taylor: |V| - |A| s - max|V''| s^2 / 2 > eta
    av = abs(v)
    eta = rb[r, 4]
    if av > eta:
        aa = abs(a)
        if rb[r, 3] > 0.0:
            s = (math.sqrt(aa * aa + 2.0 * rb[r, 3] * (av - eta)) - aa) * rb[r, 7]
        elif aa > 0.0:
            s = (av - eta) / aa
        else:
            s = inf
    if rb[r, 6] > 0.0:  # envelope: |A| > 1 wherever |V| <= eta
        for j in range(_TIERS):
            nd = tb[1, r, j]
            z2 = tz[0, j] * tz[0, j] + tz[1, j] * tz[1, j]
            if z2 <= nd * nd:
                continue
            if tb[0, r, j] <= 0.0:
                s = inf
                break
            z = math.sqrt(z2)
            gap = z - nd
            s = max(s, gap * tb[3, r, j])
            # |Z(t + s)| >= |Z| + s d|Z|/dT - e2 s^2 / 2
            dz = (tz[0, j] * tz[2, j] + tz[1, j] * tz[3, j]) / z
            e2 = tb[2, r, j]
            s = max(s, (dz + math.sqrt(dz * dz + 2.0 * e2 * gap)) * tb[4, r, j])
    return v, a, s


@jit_fast_inline
def _force_envelope(r, s, const, om, tz, rb, tb):
    """The safe length ``s`` of force row ``r``, lengthened by its envelope bound:
    ``|F| <= |const| + far + |Z| + ...``."""
    ac = abs(const)
    dzr = rb[r, 5]
    for j in range(_TIERS):
        room = tb[1, r, j] - ac
        if room <= 0.0:
            continue
        z2 = tz[0, j] * tz[0, j] + tz[1, j] * tz[1, j]
        if z2 >= room * room:
            continue
        rate = tb[0, r, j] + dzr
        if rate <= 0.0:
            return np.inf
        z = math.sqrt(z2)
        gap = room - z
        s = max(s, gap / rate)
        if z > 0.0:
            # |Z(t + s)| <= |Z| + s d|Z|/dT + s^2 (|Z'|^2 / 2|Z| + e2 / 2),
            # Z' in the frame turning at Omega
            dz = (tz[0, j] * tz[2, j] - tz[1, j] * tz[3, j]) / z
            pr = tz[2, j] - om * tz[1, j]
            pi = tz[3, j] - om * tz[0, j]
            c2 = 0.5 * ((pr * pr + pi * pi) / z + tb[2, r, j])
            b1 = dz + dzr
            if c2 > 0.0:
                s = max(s, (math.sqrt(b1 * b1 + 4.0 * c2 * gap) - b1) / (2.0 * c2))
    return s


@jit_fast_inline
def _force_sample(r, t, om, ends, wm, xc, xs, cs, sn, tz, rb, tb):
    """``F`` and ``dF/dT`` of force row ``r`` at time ``t`` and the phases, and its
    safe length: ``(y, v, s)``."""
    s = 0.0
    const = rb[r, 2] + rb[r, 0] * t - rb[r, 1]
    xn = 0.0
    qn = 0.0
    fn = 0.0
    un = 0.0
    for j in range(_TIERS):
        for part in range(2):
            for i in range(ends[part, j], ends[part, j + 1]):
                wl = wm[i]
                d = xc[r, i] * cs[i] + xs[r, i] * sn[i]
                q = xs[r, i] * cs[i] - xc[r, i] * sn[i]
                xn += d
                qn += q
                fn += wl * q
                un += wl * d
        tz[0, j] = xn
        tz[1, j] = qn
        tz[2, j] = fn
        tz[3, j] = un
    y = const + xn
    v = rb[r, 0] + fn
    # Taylor: |F| + |F'| s + max|F''| s^2 / 2 < 1 - margin
    g = 1.0 - SAFE_MARGIN - abs(y)
    if g > 0.0:
        af = abs(v)
        if rb[r, 3] > 0.0:
            s = (math.sqrt(af * af + 2.0 * rb[r, 3] * g) - af) * rb[r, 7]
        elif af > 0.0:
            s = g / af
        else:
            s = np.inf
    if rb[r, 6] > 0.0:
        s = _force_envelope(r, s, const, om, tz, rb, tb)
    return y, v, s


@jit_fast_inline
def _next_sample(r, k, m, t, s, skip, t_from, delta, inv_delta, t_end, front, nxt, chk):
    """Row ``r``'s next sample after sample ``k`` (time ``t``, safe length ``s``):
    the start of its first interval not covered (``nxt[r]``, ``chk[r]``)."""
    if skip > 0.0 and s > 0.0:
        front[r] = max(front[r], t + s * skip)
    if t_from + delta * (k + 1) <= front[r]:
        chk[r] = 0
        if front[r] >= t_end:
            nxt[r] = m + 1
        else:
            i = max(k + 1, int((front[r] - t_from) * inv_delta) - 1)
            while t_from + delta * (i + 1) <= front[r]:
                i += 1
            nxt[r] = i
    else:
        chk[r] = 1
        nxt[r] = k + 1


@jit_fast
def _search_safe(
    t_from, k0, m, delta, n_stick, n_own, p, c, w, q0, b0, t0, tol, margin, kinds, skip, out
):
    """:func:`search` with safe stepping from sample ``k0`` on (intervals ``k0 ..
    m - 1``; the grid is still ``t_from + k delta``).  Returns 2, with the sample
    reached in ``out[2]``, where it skips too little to pay for its bounds (at
    least :data:`_GIVE_UP` samples, fewer than 2 intervals a sample): the intervals
    before that sample are searched, the next ones are left to
    :func:`_search_dense`."""
    rows = p.shape[0]
    modes = w.size
    amp, om = _leading(rows, modes, n_stick, n_own, p, w, q0, b0)
    order, ends, n_mov = _tiers(modes, n_own, w, om)
    own_end = ends[0, _TIERS]
    wm, t0m, cs, sn, rot_c, rot_s = _phases(order, n_mov, w, t0, t_from, delta, k0)
    xc, xs, rb, tb = _row_bounds(
        rows, modes, n_stick, n_own, n_mov, order, ends, amp, om, p, c, w, q0, b0, t0
    )
    # ---- per row: values at its last sample (0) and this one (1), next sample
    vals = np.zeros((8, rows))  # the rows' values: see _safe_steps
    vals[6, :] = -np.inf
    ints = np.zeros((4, rows), dtype=np.int64)
    ints[0, :] = k0
    tz = np.empty((4, _TIERS))
    return _safe_steps(
        t_from, k0, m, delta, n_stick, own_end, n_mov, om, ends, wm, t0m, cs, sn, rot_c,
        rot_s, xc, xs, rb, tb, vals, ints, tz, tol, margin, kinds, skip, p, c, w, q0, b0,
        t0, out,
    )  # fmt: skip


@jit_fast_bare
def _safe_steps(
    t_from, k0, m, delta, n_stick, own_end, n_mov, om, ends, wm, t0m, cs, sn, rot_c,
    rot_s, xc, xs, rb, tb, vals, ints, tz, tol, margin, kinds, skip, p, c, w, q0, b0,
    t0, out,
):  # fmt: skip
    """The loop of :func:`_search_safe`: the rows sampled where their bounds let an
    event through, with the workspace it allocated (compiled without reference
    counting, and its helpers inlined into it: none of them allocates, and each
    row sample would otherwise count every array it reads in and out)."""
    rows = p.shape[0]
    y0 = vals[0]
    y1 = vals[1]
    v0 = vals[2]
    v1 = vals[3]
    a0 = vals[4]
    a1 = vals[5]
    front = vals[6]  # no event of the row before this time
    bend = vals[7]  # the larger |d2A/dT2| at an interval's ends
    nxt = ints[0]  # the row's next sample
    chk = ints[1]  # 1: the interval ending there is searched
    hits = ints[2]
    done = ints[3]
    samples = 0
    row_samples = 0
    cur = k0  # the sample the phases are at
    anchor = k0  # the last sample with phases afresh
    n_rot = 0
    t_end = t_from + delta * m  # covered beyond it: no sample left for the row
    inv_delta = 1.0 / delta
    while True:
        k = m + 1
        for r in range(rows):
            if nxt[r] < k:
                k = nxt[r]
        if k > m:
            break
        t = t_from + delta * k
        if k != cur:
            anchor, n_rot = _turn(
                k, cur, anchor, n_rot, t, n_mov, wm, t0m, cs, sn, rot_c, rot_s
            )
            cur = k
        samples += 1
        n_hits = 0
        n_done = 0
        for r in range(rows):
            if nxt[r] > k + _LOOKAHEAD:
                continue
            done[n_done] = r
            n_done += 1
            row_samples += 1
            if r < n_stick:  # V and A of a block: its own modes only
                v, a, s = _block_sample(r, ends, wm, xc, xs, cs, sn, tz, rb, tb)
                v1[r] = v
                a1[r] = a
                hit = v0[r] * v <= 0 or a0[r] * a < 0
            else:  # F and dF/dT of a boundary block
                y, v, s = _force_sample(r, t, om, ends, wm, xc, xs, cs, sn, tz, rb, tb)
                y1[r] = y
                v1[r] = v
                hit = (abs(y) >= 1.0 and abs(y0[r]) < 1.0) or v0[r] * v < 0
            if chk[r] and hit:
                hits[n_hits] = r
                n_hits += 1
            _next_sample(
                r, k, m, t, s, skip, t_from, delta, inv_delta, t_end, front, nxt, chk
            )
        if n_hits:
            for h in range(n_hits):
                r = hits[h]
                if r < n_stick and velocity_crosses_zero(v0[r], v1[r]):
                    bend[r] = _bend(r, own_end, wm, xc, xs, cs, sn, rot_c, rot_s)
            t_lo = t_from + delta * (k - 1)
            found = first_event(
                hits, n_hits, n_stick, y0, y1, v0, v1, a0, a1, bend, t_lo, t, delta, tol,
                margin, kinds, p, c, w, q0, b0, t0, out,
            )  # fmt: skip
            if found:
                out[3] = samples
                out[4] = row_samples
                return 1
        for h in range(n_done):
            r = done[h]
            y0[r] = y1[r]
            v0[r] = v1[r]
            a0[r] = a1[r]
        if samples >= _GIVE_UP and k - k0 < 2 * samples:
            out[2] = k
            out[3] = samples
            out[4] = row_samples
            return 2
    out[3] = samples
    out[4] = row_samples
    return 0


@jit
def search(
    t_from,
    m,
    delta,
    n_stick,
    n_own,
    p,
    c,
    w,
    q0,
    b0,
    t0,
    tol,
    margin,
    kinds,
    skip,
    first,
    out,
):
    """Search ``m`` grid intervals of length ``delta`` from ``t_from`` for the first
    event (``out``), sampling each row only where the safe-stepping bounds
    (docs/MODEL.md, "Safe stepping") cannot rule an event out.

    The first ``first`` intervals are searched densely (every row at every sample,
    :func:`_search_dense`: no bounds to set up), the rest with safe stepping
    (:func:`_search_safe`), back to dense stretches (4 times longer each time, from
    :data:`DENSE_FIRST`) where the bounds skip too little; all of them densely when
    ``skip`` is 0.

    Parameters
    ----------
    t_from : float
        Start of the window (nondimensional time).
    m : int
        Intervals to search at most.
    delta : float
        Grid spacing (``0.25 / omega_max``, the reference's).
    n_stick : int
        Rows ``0 .. n_stick - 1`` are block displacements, the rest boundary forces.
    n_own : int
        The searched cluster's modes come first: ``0 .. n_own - 1`` (a block row has
        coefficients only there).
    p : ndarray, shape (rows, modes)
        Row coefficients over the modes.
    c : ndarray, shape (rows,)
        Row constants (equilibria; stuck and wall terms of a force).
    w, q0, b0, t0 : ndarray, shape (modes,)
        Frequencies, modal coefficients (``b0 = p0 / omega``, ``p0`` for omega 0)
        and the start time of each mode's cluster.
    tol, margin : float
        Brent's absolute tolerance; the slip margin (``|F| >= 1 + margin``).
    kinds : int
        Bit mask of the candidate kinds looked for (bit ``k``: kind ``k``; 15: all;
        the tests switch the touch kinds off to show that their absence is caught).
    skip : float
        Safe lengths are taken times this: 1 (the bounds as proven), 0 (every
        sample of every row: the dense search); the tests take it above 1 to show
        that a skip past an event is caught.
    first : int
        Intervals searched densely first: :data:`DENSE_FIRST` after an event (most
        searches of the transient end there), 0 where a window ran out with nothing
        changed (the steady state's searches: long ones).
    out : ndarray, shape (5,)
        Receives ``(time, 1 stick or 2 slip, row, samples taken, row samples)``.

    Returns
    -------
    int
        1 when an event was found (in ``out``), 0 when none in the window.
    """
    if skip <= 0.0:
        return _search_dense(
            t_from, 0, m, delta, n_stick, n_own, p, c, w, q0, b0, t0, tol, margin,
            kinds, out,
        )  # fmt: skip
    samples = 0.0
    row_samples = 0.0
    k = 0
    dense = first
    while True:
        end = min(m, k + dense)
        if end > k:
            found = _search_dense(
                t_from, k, end, delta, n_stick, n_own, p, c, w, q0, b0, t0, tol,
                margin, kinds, out,
            )  # fmt: skip
            samples += out[3]
            row_samples += out[4]
            if found or end == m:
                break
        found = _search_safe(
            t_from, end, m, delta, n_stick, n_own, p, c, w, q0, b0, t0, tol, margin,
            kinds, skip, out,
        )  # fmt: skip
        samples += out[3]
        row_samples += out[4]
        if found != 2:
            break
        # The bounds do not skip here: densely for a while (longer each time),
        # from the sample they reached, then safely again.
        k = int(out[2])
        dense = 4 * max(dense, DENSE_FIRST)
    out[3] = samples
    out[4] = row_samples
    return found


def warm_up() -> None:
    """Compile the kernel (or load it from numba's cache) on a one-mode problem."""
    if not AVAILABLE:
        return
    out = np.zeros(5)
    one = np.ones(1)
    search(
        0.0,
        2,
        search_spacing(1),
        1,
        1,
        np.ones((1, 1)),
        np.zeros(1),
        one,
        one,
        one,
        np.zeros(1),
        1e-13,
        1e-12,
        15,
        1.0,
        DENSE_FIRST,
        out,
    )
