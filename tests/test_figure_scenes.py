"""The figure scripts' scenes are TOML files shipped in taichi_slider/scenes: each
reads in full and quick mode, the figures that share runs share one scene, and the
scripts kept under a figure's old name run their pair's script with its scene."""

import math
import runpy
import sys
import types
from pathlib import Path

import pytest

from taichi_slider import Scene, scenes
from taichi_slider.render import paper

ROOT = Path(__file__).resolve().parents[1]
FIGURE_SCENES = ["fig2", "fig3", "fig4", "fig5", "fig6", "fig7", "fig8", "fig11"]


@pytest.fixture(scope="module")
def figcommon():
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import figcommon
    finally:
        sys.path.remove(str(ROOT / "scripts"))
    return figcommon


@pytest.mark.parametrize("name", FIGURE_SCENES + ["extensions"])
def test_each_figure_scene_reads_in_full_and_quick_mode(figcommon, name):
    full, quick = figcommon.setup(name), figcommon.setup(name, quick=True)
    assert full.source == scenes.path(name)
    assert full.scene == Scene.from_toml(scenes.path(name))  # what `run NAME` runs
    assert quick.scene.n_blocks <= full.scene.n_blocks
    assert quick.scene.realizations <= full.scene.realizations
    assert quick.figure.keys() == full.figure.keys()
    if name != "extensions":
        assert full.until is not None and quick.until is not None
        assert quick.until.window < full.until.window
        assert math.isfinite(quick.until.t_cap)


def test_the_figures_run_at_the_papers_sizes(figcommon):
    chains = [figcommon.setup(name).scene for name in FIGURE_SCENES if name != "fig4"]
    assert all(s.dim == 1 and s.size == 4096 for s in chains if s.mu != 0.4)
    fig11 = figcommon.setup("fig11").scene
    assert (fig11.dim, fig11.size, fig11.realizations) == (2, 64, 8)
    assert figcommon.setup("fig2").figure["mu"] == [0.5, 1, 2, 4, 8, 16]
    assert figcommon.setup("fig11").figure["paper_stuck_fraction"] == 0.76


def test_figs_6_and_7_share_one_scene_the_one_the_library_runs(figcommon):
    fig6, fig7 = figcommon.setup("fig6"), figcommon.setup("fig7")
    assert fig6.scene == fig7.scene and fig6.steady == fig7.steady
    assert (fig6.figure["energy"], fig7.figure["energy"]) == ("kem", "cl")
    for setup, seed in ((fig6, 6), (figcommon.setup("fig8", quick=True), 5)):
        config = figcommon.chain_config(setup)
        # paper.cluster_samples and paper.steady_sizes build the chain themselves.
        built = paper._chain(config, setup.scene.mu, seed=seed)
        assert built == setup.scene


def test_the_chain_config_is_the_one_the_figures_recorded(figcommon):
    assert figcommon.chain_config(figcommon.setup("fig6", quick=True)) == dict(
        size=512, realizations=4, until=dict(window=300, tolerance=0.03, t_cap=3000)
    )
    sizes = figcommon.chain_config(figcommon.setup("fig8"), with_mu=True)
    assert list(sizes) == ["size", "realizations", "mus", "until"]
    assert sizes["mus"] == [0.5, 1, 2, 4]
    assert figcommon.setup("fig8").figure["fig9_mu"] == [0.5, 1, 2, 4, 8, 16]


@pytest.mark.parametrize(
    "alias, script, scene",
    [
        ("fig11_transient_2d", "fig2_transient", "fig11"),
        ("fig7_cluster_energy", "fig6_central_energy", "fig7"),
    ],
)
def test_a_figures_old_name_runs_its_pairs_script_with_its_scene(
    alias, script, scene, monkeypatch
):
    seen = []
    fake = types.ModuleType(script)
    fake.main = seen.append  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, script, fake)
    monkeypatch.setattr(sys, "argv", [f"{alias}.py", "--quick"])
    runpy.run_path(str(ROOT / "scripts" / f"{alias}.py"), run_name="__main__")
    assert seen == [["--scene", scene, "--quick"]]


def test_a_scene_file_without_a_figure_is_one_clear_error(figcommon, tmp_path):
    plain = tmp_path / "plain.toml"
    plain.write_text("size = 8\n")
    with pytest.raises(ValueError, match=r"\[figure\] missing"):
        figcommon.setup(str(plain))
    extra = tmp_path / "extra.toml"
    extra.write_text("[scene]\nsize = 8\n[figure]\nmu = [1]\n[plot]\nx = 1\n")
    with pytest.raises(ValueError, match="unknown: plot"):
        figcommon.setup(str(extra))
    bad = tmp_path / "bad.toml"
    bad.write_text("[scene]\nsize = 8\n[figure]\n[quick.scene]\nmue = 1\n")
    with pytest.raises(ValueError, match=r"\[quick.scene\].*mue"):
        figcommon.setup(str(bad), quick=True)


@pytest.mark.parametrize("sweep, figure", [("fig3", "fig3"), ("fig9", "fig8")])
def test_the_figures_sweep_files_run_the_figures_scene(figcommon, sweep, figure):
    from taichi_slider.model.scene import read_toml

    table = read_toml(ROOT / "scripts" / "sweeps" / f"{sweep}.toml")
    setup = figcommon.setup(figure)
    assert Scene.from_dict(table["scene"]) == setup.scene.replace(mu=Scene().mu)
    assert table["sweep"]["mu"] == setup.figure.get("fig9_mu", setup.figure["mu"])


def test_a_figures_scene_runs_by_name_from_the_command_line(ts, tmp_path):
    import json

    from taichi_slider.cli.main import main

    out = tmp_path / "fig11"
    args = ["run", "fig11", "--size", "4", "--t-end", "1", "--out", str(out)]
    assert main([*args, "--no-progress", "-q"]) == 0
    scene = json.loads((out / "summary.json").read_text())["scene"]
    assert (scene["dim"], scene["mu"], scene["seed"], scene["realizations"]) == (
        2,
        0.4,
        3,
        8,
    )
