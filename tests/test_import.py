"""Importing the package has no side effects: no ti.init, no fields, no kernels."""

import subprocess
import sys
import textwrap


def test_import_does_not_initialise_taichi():
    code = textwrap.dedent("""
        import taichi as ti
        from taichi.lang import impl
        import taichi_slider
        runtime = impl.get_runtime()
        assert runtime.prog is None, "ti.init ran at import"
        assert not taichi_slider.solvers.taichi.runtime.is_initialized()
        print("clean")
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "clean" in out.stdout


def test_init_rejects_unknown_arch():
    import pytest

    import taichi_slider

    with pytest.raises(ValueError, match="arch = 'tpu'"):
        taichi_slider.init("tpu")
