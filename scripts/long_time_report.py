"""The long runs' report (``python scripts/long_time.py --report``): figure, tables, fits.

Reads every point ``{dim}d-mu*.npz`` of ``out`` (written by scripts/long_time.py) and
writes ``long_time.png`` and ``long_time.md`` there: per point the drift of the
ensemble-mean ``Cs`` per decade of ``T`` (slope against ``log10 T`` per realization,
mean and standard error) in each decade, the asymptote of two fits to the late record
(``Cs_inf - A T^-b`` and ``a + c log10 T``; errors from 200 bootstrap resamples of the
realizations) with their reduced chi^2 on log-spaced bins (errors of a bin: the
scatter of the realizations' bins about their own means, since their offsets are
common to all bins; neighbouring bins are correlated, so chi^2 compares the forms
rather than testing either), and the coarsening: number
and mean size of the clusters and the share of clusters unchanged over ``persist``
time units, at the epochs.
"""

import itertools
import json
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from scipy.optimize import curve_fit

from taichi_slider import observe
from taichi_slider.render.ticks import log_axis

BINS_PER_DECADE = 8
BOOTSTRAP = 200


def load(out: Path) -> list[dict]:
    points = []
    for path in sorted(out.glob("*d-mu*.npz")):
        d = dict(np.load(path))
        d["name"] = path.stem
        d["scene"] = json.loads(str(d["scene"]))
        points.append(d)
    points.sort(
        key=lambda d: (d["scene"]["dim"], d["name"].split("-", 2)[2], d["scene"]["mu"])
    )
    return points


def binned(t, cs, t_from):
    """Log-spaced bins from ``t_from``: bin centres, ensemble means, standard errors,
    and the per-realization bin means ``(R, nb)``."""
    edges = t_from * 10 ** (np.arange(0, 20, 1 / BINS_PER_DECADE))
    edges = edges[edges <= t[-1] * 1.0001]
    centres, per = [], []
    for lo, hi in itertools.pairwise(edges):
        use = (t >= lo) & (t < hi)
        if use.sum():
            centres.append(np.sqrt(lo * hi))
            per.append(cs[:, use].mean(axis=1))
    per = np.array(per).T
    return (
        np.array(centres),
        per.mean(axis=0),
        per.std(axis=0, ddof=1) / np.sqrt(per.shape[0]),
        per,
    )


def power(T, c_inf, a, b):
    return c_inf - a * (T / 1e3) ** (-b)


def logarithm(T, a, c):
    return a + c * np.log10(T / 1e3)


def fit(model, p0, x, per, bounds=(-np.inf, np.inf)):
    """Fit ``model`` to the ensemble mean of the bins; errors by bootstrap over the
    realizations.  Returns (parameters, bootstrap std, reduced chi^2)."""
    y = per.mean(axis=0)
    # The realizations' offsets are common to every bin: the errors of the shape are
    # those of each realization's bins about its own mean.
    within = per - per.mean(axis=1, keepdims=True)
    se = within.std(axis=0, ddof=1) / np.sqrt(per.shape[0])
    try:
        p, _ = curve_fit(
            model, x, y, p0=p0, sigma=se, absolute_sigma=True, bounds=bounds, maxfev=20000
        )
    except (RuntimeError, ValueError):
        return None, None, float("nan")
    chi2 = float((((model(x, *p) - y) / se) ** 2).sum() / max(1, x.size - len(p)))
    rng = np.random.default_rng(0)
    boots = []
    for _ in range(BOOTSTRAP):
        pick = per[rng.integers(0, per.shape[0], per.shape[0])]
        yb = pick.mean(axis=0)
        try:
            pb, _ = curve_fit(model, x, yb, p0=p, sigma=se, bounds=bounds, maxfev=20000)
        except (RuntimeError, ValueError):
            continue
        boots.append(pb)
    return p, np.std(boots, axis=0), chi2


def fit_start(d) -> float:
    """Where the late record begins: after the old criterion's steady time, at twice
    the first time the ensemble mean came within 0.03 of its final value."""
    t, mean = d["t"], d["cs"].mean(axis=0)
    final = mean[t >= 0.9 * t[-1]].mean()
    near = np.flatnonzero(np.abs(mean - final) < 0.03)
    return float(max(200.0, 2 * t[near[0]])) if near.size else float(t[-1] / 10)


def report(out: Path) -> None:
    points = load(out)
    if not points:
        raise SystemExit(f"no points in {out}: run scripts/long_time.py first")
    lines = ["# Long runs: tables (written by scripts/long_time_report.py)", ""]
    fig = Figure(figsize=(12, 12), layout="constrained")
    axes = fig.subplots(3, 2)
    ax_cs1, ax_cs2, ax_late1, ax_late2, ax_size, ax_persist = axes.ravel()
    lines += [
        "| point | R | T end | energy change | Cs at T end (last 10%) | drift per decade of T: "
        "10^2-10^3 | 10^3-10^4 | 10^4-10^5 | late (from the fit start to the end) | old criterion: steady from T, Cs_f | new criterion: steady from T, Cs_f | wall (s) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    fits = [
        "",
        "| point | fitted from T | Cs_inf - A (T/1000)^-b: Cs_inf, A, b (chi^2/dof) | a + c log10(T/1000): c (chi^2/dof) |",
        "| --- | --- | --- | --- |",
    ]
    coarse = [
        "",
        "| point | T | clusters per realization | mean size | block-weighted size | share unchanged over the next persist |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for d in points:
        sc, t, cs = d["scene"], d["t"], d["cs"].astype(float)
        reps = cs.shape[0]
        label = f"μ = {sc['mu']:g}" + (
            "" if sc["integrator"] == "verlet" else f" ({sc['integrator']})"
        )
        ax = ax_cs1 if sc["dim"] == 1 else ax_cs2
        mean = cs.mean(axis=0)
        se = cs.std(axis=0, ddof=1) / np.sqrt(reps)
        use = t > 0
        line = ax.plot(t[use], mean[use], lw=1, label=label)[0]
        ax.fill_between(
            t[use],
            (mean - se)[use],
            (mean + se)[use],
            color=line.get_color(),
            alpha=0.3,
            lw=0,
        )
        # The late record, offsets removed: each realization's Cs less its own mean
        # over the last decade (plus the ensemble's), so the band is the drift's error.
        late_ax = ax_late1 if sc["dim"] == 1 else ax_late2
        keep = t >= fit_start(d)
        ref = cs[:, t >= t[-1] / 10].mean(axis=1, keepdims=True)
        shifted = cs - ref + ref.mean()
        lm = shifted.mean(axis=0)
        ls = shifted.std(axis=0, ddof=1) / np.sqrt(reps)
        late_ax.plot(t[keep], lm[keep], lw=1, color=line.get_color(), label=label)
        late_ax.fill_between(
            t[keep],
            (lm - ls)[keep],
            (lm + ls)[keep],
            color=line.get_color(),
            alpha=0.3,
            lw=0,
        )
        decades = []
        for lo in (1e2, 1e3, 1e4):
            if t[-1] >= lo * 9.99:
                s, e = observe.log_slope(t, cs, lo, lo * 10)
                decades.append(f"{s:+.4f} +- {e:.4f}")
            else:
                decades.append("-")
        old_txt = "not steady"
        # The old criterion as a run would have met it: the first check (every 500)
        # at which every 2000-window from some time on changed by < 0.01.
        # The long runs did not record the flags' turnover, which keeps both criteria
        # from firing in the early flat phase (docs/STEADY.md): stand in for it with
        # "churning" until the mean first comes within 0.1 of its final value.
        churn = np.where(t < rise_time(d), 1.0, 0.0)
        for end in np.arange(2500, t[-1] + 1, 500):
            keep = t <= end
            res = _old_criterion(t[keep], cs[:, keep], churn[keep])
            if res is not None:
                old_txt = f"{res[0]:g}, {res[1]:.4f}"
                break
        new_txt = "not steady"
        for end in np.arange(2500, t[-1] + 1, 500):
            keep = t <= end
            res = observe.detect_steady_state(
                t[keep], cs[:, keep], 2000, 0.01, turnover=churn[keep]
            )
            if res.reached:
                new_txt = f"{res.t_steady:g} (run to {end:g}), {res.value_mean:.4f}"
                break
        late = t >= 0.9 * t[-1]
        lines.append(
            f"| {d['name']} | {reps} | {t[-1]:g} | {float(d['energy_change']):.1e} | "
            f"{cs[:, late].mean():.4f} +- {cs[:, late].mean(axis=1).std(ddof=1) / np.sqrt(reps):.4f} | "
            + " | ".join(decades)
            + " | {:+.4f} +- {:.4f} from {:g}".format(
                *observe.log_slope(t, cs, fit_start(d), t[-1]), fit_start(d)
            )
            + f" | {old_txt} | {new_txt} | {float(d['wall_seconds']):.0f} |"
        )
        t0 = fit_start(d)
        x, y, e, per = binned(t, cs, t0)
        pp, pe, pchi = fit(
            power, (y[-1], 0.05, 0.5), x, per, bounds=([0, -1, 0.01], [1, 1, 5])
        )
        lp, le, lchi = fit(logarithm, (y[0], 0.0), x, per)
        ptxt = (
            "no fit"
            if pp is None
            else f"{pp[0]:.4f} +- {pe[0]:.4f}, {pp[1]:.3f}, {pp[2]:.2f} +- {pe[2]:.2f} ({pchi:.2f})"
        )
        ltxt = "no fit" if lp is None else f"{lp[1]:+.4f} +- {le[1]:.4f} ({lchi:.2f})"
        fits.append(f"| {d['name']} | {t0:g} | {ptxt} | {ltxt} |")
        if "snap_t" in d and len(d["snap_t"]):
            st = d["snap_t"]
            size = np.nanmean(d["mean_size"], axis=1)
            style = "o-" if sc["dim"] == 1 else "s--"
            ax_size.plot(
                st, size, style, ms=3, color=line.get_color(), label=f"{sc['dim']}D {label}"
            )
            ax_persist.plot(
                st,
                np.nanmean(d["persistence"], axis=1),
                style,
                ms=3,
                color=line.get_color(),
                label=f"{sc['dim']}D {label}",
            )
            for k in range(0, len(st), 4):
                coarse.append(
                    f"| {d['name']} | {st[k]:g} | {np.mean(d['n_clusters'][k]):.1f} | {size[k]:.2f} | "
                    f"{np.nanmean(d['weighted_size'][k]):.2f} | {np.nanmean(d['persistence'][k]):.3f} |"
                )
    for ax, title in (
        (ax_cs1, "1D, 4096 blocks, periodic"),
        (ax_cs2, "2D, 64 × 64, periodic"),
        (ax_late1, "1D, late: realizations less their last-decade means"),
        (ax_late2, "2D, late: realizations less their last-decade means"),
    ):
        log_axis(ax, "x")
        ax.set_xlabel("time T (nondimensional)")
        ax.set_ylabel("stuck fraction $C_s$ (mean ± SE, 25 realizations)")
        ax.set_title(title, fontsize=10)
        if ax.lines:
            ax.legend(fontsize=8)
    log_axis(ax_size, "x")
    ax_size.set_yscale("log")
    ax_size.set_xlabel("time T")
    ax_size.set_ylabel("mean cluster size (blocks)")
    ax_size.set_title("coarsening: mean size of the slipping clusters")
    ax_size.legend(fontsize=7, ncol=2)
    log_axis(ax_persist, "x")
    ax_persist.set_xlabel("time T")
    ax_persist.set_ylabel("share of clusters unchanged 100 time units later")
    ax_persist.set_title("cluster persistence")
    ax_persist.legend(fontsize=7, ncol=2)
    for ax in axes.ravel():
        ax.grid(alpha=0.3, which="both")
    fig.savefig(out / "long_time.png", dpi=110)
    text = "\n".join(lines + fits + coarse) + "\n"
    (out / "long_time.md").write_text(text)
    print(text)
    print(f"wrote {out / 'long_time.png'}")


def rise_time(d) -> float:
    """When the ensemble mean first comes within 0.1 of its final value."""
    t, mean = d["t"], d["cs"].mean(axis=0)
    final = mean[t >= 0.9 * t[-1]].mean()
    return float(t[np.flatnonzero(np.abs(mean - final) < 0.1)[0]])


def _old_criterion(t, cs, churn):
    """The earlier steady criterion (every 2000-window from t_s on changes by less
    than 0.01, and the flags have settled): (t_s, Cs_f) or None."""
    drifts = observe.window_drifts(t, cs.mean(axis=0), 2000)
    drifts[churn > 0] = np.inf
    valid = np.flatnonzero(~np.isnan(drifts))
    if not valid.size:
        return None
    bad = valid[drifts[valid] >= 0.01]
    if bad.size and bad[-1] == valid[-1]:
        return None
    start = valid[0] if not bad.size else bad[-1] + 1
    return float(t[start]), float(cs[:, start:].mean())
