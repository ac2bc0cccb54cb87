"""bench/exact_profile.py: the pieces that do not need perf (names, the perf map,
addresses to functions, the refusal without perf)."""

import json
import sys
from pathlib import Path

import pytest

pytest.importorskip("numba")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import exact_profile


def test_short_names_of_numba_symbols():
    mangled = (
        "_ZN13taichi_slider7solvers5exact6search13_search_denseB4v121B88c8tJTIeFIjxB2IKS"
        "gI4CrvQClYb5wBbdC9XqRcCUUpyfrK6joJ6cn1dSlJhcol6rCQzUIphmpNQEFtEEAA_3d_3dE"
    )
    assert exact_profile.short_name(mangled) == "_search_dense"
    listed = "_ZN5numba5typed10listobject12impl_getitem12_3clocals_3e21integer_non"
    assert exact_profile.short_name(listed) == "typed list impl_getitem"
    assert exact_profile.short_name("NRT_incref") == "NRT_incref"


def test_perf_map_and_symbol_table(tmp_path):
    functions = [
        (0x1000, "_ZN13taichi_slider7solvers5exact4loop6_stickB4v1E"),
        (0x1400, "b"),
    ]
    path = tmp_path / "perf.map"
    exact_profile.write_perf_map(functions, path)
    lines = path.read_text().splitlines()
    assert lines[0] == "1000 400 _ZN13taichi_slider7solvers5exact4loop6_stickB4v1E"
    assert lines[1].startswith("1400 10000 b")
    symbols = exact_profile.SymbolTable(functions)
    assert symbols(0x1000) == "_stick"
    assert symbols(0x13FF) == "_stick"
    assert symbols(0x1400) == "b"
    assert symbols(0xFFF) is None
    assert symbols(0x1400 + 65536) is None


def test_compiled_functions_are_listed_from_a_fresh_compile():
    # Functions compiled in this process keep their names (loaded from numba's
    # cache, they would not: the script compiles into a fresh cache).
    from numba import njit

    @njit
    def twice(x):
        return 2 * x

    twice(1)

    class Module:
        pass

    module = Module()
    module.twice = twice
    found = exact_profile.compiled_functions([module])
    assert any("twice" in name for _, name in found)
    assert all(address > 0 for address, _ in found)


def test_refuses_without_perf(monkeypatch, capsys):
    monkeypatch.setattr(exact_profile.shutil, "which", lambda name: None)
    with pytest.raises(SystemExit) as raised:
        exact_profile.main(["--phase", "steady"])
    assert raised.value.code == 2
    assert "perf" in capsys.readouterr().err


def test_2d_without_perf_is_refused_unless_cprofile_is_asked(monkeypatch, capsys):
    # 2D runs the compiled series tier: perf profiles it, as the 1D loop.
    monkeypatch.setattr(exact_profile.shutil, "which", lambda name: None)
    with pytest.raises(SystemExit) as raised:
        exact_profile.main(["--dim", "2", "--size", "6", "--phase", "transient"])
    assert raised.value.code == 2
    assert "perf" in capsys.readouterr().err


def test_2d_profile_runs_under_cprofile_without_perf(monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(exact_profile.shutil, "which", lambda name: None)
    out = tmp_path / "profile.json"
    code = exact_profile.main(
        [
            "--dim",
            "2",
            "--cprofile",
            "--size",
            "6",
            "--phase",
            "transient",
            "--t",
            "5",
            "--json",
            str(out),
        ]
    )
    assert code == 0
    printed = capsys.readouterr().out
    assert "2D 6 x 6 periodic" in printed
    assert "| function | calls | own time | share |" in printed

    saved = json.loads(out.read_text())
    assert saved["events"]["stick"] + saved["events"]["slip"] > 0
    assert saved["own_seconds"]
