"""Shared fixtures: Taichi on the CPU once per session, small scenes."""

import pytest


@pytest.fixture(scope="session")
def ts():
    """The package with Taichi initialised on the CPU (once per test session)."""
    import taichi_slider

    taichi_slider.init("cpu")
    return taichi_slider


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    """The test's temporary folder, made the working folder."""
    monkeypatch.chdir(tmp_path)
    return tmp_path
