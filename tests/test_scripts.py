"""Each figure script runs in --quick mode and writes a non-empty PNG and its data."""

import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("matplotlib")
pytest.importorskip("scipy")

ROOT = Path(__file__).resolve().parents[1]
#: (script, its figure's scene file, the files' stem): every figure of the paper and
#: the extensions, each from its scene file in taichi_slider/scenes.
FIGURES = [
    ("fig2_transient", "fig2", "fig2_transient"),
    ("fig2_transient", "fig11", "fig11_transient_2d"),
    ("fig3_steady_vs_mu", "fig3", "fig3_steady_vs_mu"),
    ("fig4_profiles", "fig4", "fig4_profiles"),
    ("fig5_spectrum", "fig5", "fig5_spectrum"),
    ("fig6_central_energy", "fig6", "fig6_central_energy"),
    ("fig6_central_energy", "fig7", "fig7_cluster_energy"),
    ("fig8_cluster_sizes", "fig8", "fig8_cluster_sizes"),
    ("fig9_mean_cluster_size", "fig8", "fig9_mean_cluster_size"),
    ("extensions", "extensions", "extensions"),
]


@pytest.mark.parametrize(
    "script, scene, name", FIGURES, ids=[f"{s}-{n}" for s, _, n in FIGURES]
)
def test_figure_script_quick(script, scene, name, tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            str(ROOT / "scripts" / f"{script}.py"),
            "--scene",
            scene,
            "--quick",
            "--no-progress",
            "--out-dir",
            str(tmp_path),
            "--cache",
            str(tmp_path / "cache"),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    png = tmp_path / f"{name}.png"
    assert png.exists(), proc.stdout[-2000:]
    assert png.stat().st_size > 5000
    assert (tmp_path / f"{name}.npz").exists() and (tmp_path / f"{name}.csv").exists()
    assert "command" in (tmp_path / f"{name}.json").read_text()


def test_accuracy_bench_quick_derives_recommendations(tmp_path):
    """bench/accuracy.py re-derives its tables, recommendations and plot from saved
    results (the full measurement is the benchmark itself, not a test)."""
    saved = ROOT / "bench" / "results" / "accuracy.json"
    proc = subprocess.run(
        [
            sys.executable,
            str(ROOT / "bench" / "accuracy.py"),
            "--from-json",
            str(saved),
            "--plot",
            str(tmp_path / "pareto.png"),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "- figure: verlet f64, dt = 0.025" in proc.stdout
    assert "- publication: rk4 f64, dt = 0.0125" in proc.stdout
    assert (tmp_path / "pareto.png").stat().st_size > 10000
    # The package's default follows the figure row.
    from taichi_slider import Scene

    assert (Scene().integrator, Scene().dtype, Scene().dt) == ("verlet", "f64", 0.025)


@pytest.mark.slow
def test_fig3_hybrid_runs_verlet_then_the_exact_solver(tmp_path):
    """--integrator exact --exact-from T: Verlet to T, the exact solver after; the
    rows say so, the exact part keeps energy to rounding."""
    import csv

    pytest.importorskip("numba")
    script = str(ROOT / "scripts" / "fig3_steady_vs_mu.py")
    base = [sys.executable, script, "--quick", "--no-progress", "--out-dir", str(tmp_path)]
    proc = subprocess.run(
        base + ["--integrator", "exact", "--exact-from", "500", "--mu", "2"],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    with open(tmp_path / "fig3_steady_vs_mu.csv") as fh:
        (row,) = list(csv.DictReader(fh))
    assert row["integrator"] == "verlet to T = 500, then exact"
    assert float(row["t_final"]) == 3000 and 0.3 < float(row["cs_f"]) < 0.7
    assert abs(float(row["energy_change"])) < 1e-10
    wrong = subprocess.run(base + ["--exact-from", "500"], capture_output=True, text=True)
    assert (
        wrong.returncode == 2 and "--exact-from: needs --integrator exact" in wrong.stderr
    )


def test_exactness_2d_transient_pairs_the_solvers_from_one_start(tmp_path):
    """scripts/exactness_2d.py --transient: each solver from the same random start,
    Cs(T) and the paired table per piece, the plot; a rerun resumes (computes
    nothing), and pieces made with other settings are refused, not mixed in."""
    import json

    pytest.importorskip("numba")
    script = str(ROOT / "scripts" / "exactness_2d.py")
    base = [
        sys.executable,
        script,
        "--transient",
        "--no-progress",
        "--out-dir",
        str(tmp_path),
    ]
    small = ["--size", "12", "--reps", "2", "--mu", "1", "--t-end", "120", "--window", "20"]
    proc = subprocess.run(base + small, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    pieces = sorted(p.name for p in tmp_path.glob("start-*.json"))
    assert pieces == [
        f"start-mu1-r{r}-{s}.json" for r in (0, 1) for s in ("exact", "figure")
    ]
    exact = json.loads((tmp_path / "start-mu1-r0-exact.json").read_text())
    figure = json.loads((tmp_path / "start-mu1-r0-figure.json").read_text())
    # The same start (the realization's seed): the same Cs at T = 0.
    assert exact["times"][0] == figure["times"][0] == 0.0
    assert exact["cs"][0] == figure["cs"][0]
    assert exact["times"][-1] == 120.0 and len(exact["cs"]) == 120 // 5 + 1
    assert abs(exact["energy_change"]) < 1e-12 < abs(figure["energy_change"])
    assert exact["events"]["slip"] > 0 and exact["cs_1000"] != exact["cs_1000"]  # NaN
    assert "exact - figure (2): cs_10 " in proc.stdout and ", t_half " in proc.stdout
    assert (tmp_path / "exactness_2d_transient.png").stat().st_size > 10000
    again = subprocess.run(base + small, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0 and " s\n" not in again.stdout.split("mu = 1:")[0]
    other = subprocess.run(
        base + [*small[:-4], "--t-end", "200", "--window", "20"],
        capture_output=True,
        text=True,
    )
    assert other.returncode == 1 and "give another --out-dir" in other.stderr


@pytest.mark.slow
def test_exact_cost_bench_reports_both_protocols(tmp_path):
    """bench/exact_cost.py --quick: the simulate protocol (ts.simulate at the default
    record interval, as users run it) and the advance protocol, each phase, the same
    events both ways; a bad --protocols is refused."""
    import json
    import math

    pytest.importorskip("numba")
    script = str(ROOT / "bench" / "exact_cost.py")
    out = tmp_path / "cost.json"
    proc = subprocess.run(
        [sys.executable, script, "--quick", "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = json.loads(out.read_text())["rows"]
    keys = [(r["phase"], r["protocol"], r["solver"]) for r in rows]
    assert keys == [
        (phase, protocol, "exact")
        for phase in ("steady", "transient")
        for protocol in ("simulate", "advance")
    ]
    for phase in ("steady", "transient"):
        simulate, advance = (r for r in rows if r["phase"] == phase)
        assert simulate["events"] == advance["events"] > 0
        # MD's simulate seconds have its fixed cost taken off: in --quick's short
        # spans they may be near 0 either way; the exact side's are whole runs.
        assert all(s > 0 for s in simulate["seconds"] + advance["seconds"])
        assert all(math.isfinite(s) for s in simulate["md_seconds_per_realization"])
    assert "| steady | simulate | exact |" in proc.stdout
    bad = subprocess.run(
        [sys.executable, script, "--quick", "--protocols", "simulate", "--chunk", "1"],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "--chunk is the advance protocol's" in bad.stderr
