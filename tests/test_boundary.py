"""The boundaries as one object (``taichi_slider.model.lattice.Boundary``) answer as
the string branches they replaced did, bit for bit, and an unknown name is one clear
error."""

import numpy as np
import pytest

from taichi_slider.model import lattice
from taichi_slider.model.lattice import BOUNDARY, Boundary, boundary_of
from taichi_slider.model.scene import BOUNDARIES, Scene


# The definitions as they were, one string comparison per boundary: the reference the
# object must reproduce.
def neighbours_by_name(x, axis, step, bc, beyond=None):
    nb = np.roll(x, -step, axis=axis)
    if bc == "periodic":
        return nb
    at = lattice.edge(x.ndim, axis, step)
    if beyond is not None:
        nb[at] = beyond
    else:
        nb[at] = 0.0 if bc == "fixed" else x[at]
    return nb


def force_by_name(x, bc, dim):
    f = np.zeros_like(x)
    for axis in range(1, dim + 1):
        for step in (-1, 1):
            f = f + (neighbours_by_name(x, axis, step, bc) - x)
    return f


def block_energy_by_name(x, v, bc, dim):
    e = 0.5 * v * v
    for axis in range(1, dim + 1):
        for step in (-1, 1):
            dx = neighbours_by_name(x, axis, step, bc) - x
            share = np.full(x.shape, 0.25)
            if bc == "fixed":
                share[lattice.edge(x.ndim, axis, step)] = 0.5
            e = e + share * dx * dx
    return e


def springs_by_name(bc, size, dim):
    if bc == "periodic":
        per_line = size if size >= 2 else 0
    elif bc == "fixed":
        per_line = size + 1
    else:
        per_line = size - 1
    return per_line * size ** (dim - 1) * dim


LATTICES = [(1, 1), (1, 2), (1, 3), (1, 7), (2, 1), (2, 2), (2, 5)]


@pytest.mark.parametrize("bc", BOUNDARIES)
@pytest.mark.parametrize("dim, size", LATTICES)
def test_each_boundary_answers_as_its_string_branch_did(bc, dim, size):
    rng = np.random.default_rng(size * 10 + dim)
    x = rng.normal(size=(3,) + (size,) * dim)
    v = rng.normal(size=x.shape)
    for axis in range(1, dim + 1):
        for step in (-1, 1):
            assert np.array_equal(
                lattice.neighbours(x, axis, step, bc),
                neighbours_by_name(x, axis, step, bc),
            )
            labels = np.arange(x.size).reshape(x.shape)
            assert np.array_equal(
                BOUNDARY[bc].neighbours(labels, axis, step, beyond=-1),
                neighbours_by_name(labels, axis, step, bc, beyond=-1),
            )
    assert np.array_equal(lattice.force(x, bc, dim), force_by_name(x, bc, dim))
    assert np.array_equal(
        lattice.block_energy(x, v, bc, dim), block_energy_by_name(x, v, bc, dim)
    )
    assert BOUNDARY[bc].n_springs(size, dim) == springs_by_name(bc, size, dim)


@pytest.mark.parametrize("bc", BOUNDARIES)
def test_a_boundary_object_and_its_name_give_the_same_numbers(bc):
    x = np.random.default_rng(1).normal(size=(2, 6, 6))
    assert np.array_equal(lattice.force(x, BOUNDARY[bc], 2), lattice.force(x, bc, 2))
    assert np.array_equal(
        lattice.neighbour_table(2, 6, BOUNDARY[bc]), lattice.neighbour_table(2, 6, bc)
    )


def test_the_boundaries_say_what_lies_beyond_an_edge():
    periodic, fixed, free = (BOUNDARY[name] for name in ("periodic", "fixed", "free"))
    assert (periodic.wraps, periodic.wall) == (True, False)
    assert (fixed.wraps, fixed.wall) == (False, True)
    assert (free.wraps, free.wall) == (False, False)
    edge_values = np.array([1.5, -2.0])
    assert np.array_equal(fixed.beyond(edge_values), [0.0, 0.0])
    assert np.array_equal(free.beyond(edge_values), edge_values)
    with pytest.raises(ValueError, match="no edge"):
        periodic.beyond(edge_values)
    assert (fixed.edge_share, free.edge_share, periodic.edge_share) == (0.5, 0.25, 0.25)
    assert [b.springs_in_line(5) for b in (periodic, fixed, free)] == [5, 6, 4]
    assert [b.cluster_room(5) for b in (periodic, fixed, free)] == [7, 5, 7]


def test_the_table_of_boundaries_is_the_scenes_list_of_names():
    assert tuple(BOUNDARY) == BOUNDARIES
    assert all(b.name == name for name, b in BOUNDARY.items())
    for scene in (Scene(dim=1, size=5, bc=bc) for bc in BOUNDARIES):
        assert boundary_of(scene.bc).n_springs(5, 1) == scene.n_springs


def test_a_boundary_object_is_its_own_boundary_and_cannot_be_changed():
    fixed = BOUNDARY["fixed"]
    assert boundary_of(fixed) is fixed
    with pytest.raises(AttributeError):
        fixed.wall = False  # type: ignore[misc]
    with pytest.raises(TypeError):
        BOUNDARY["open"] = Boundary("open", wraps=False, wall=False)  # type: ignore[index]


@pytest.mark.parametrize("name", ["open", "Periodic", "", None])
def test_an_unknown_boundary_is_one_line_naming_the_known_ones(name):
    with pytest.raises(ValueError) as info:
        boundary_of(name)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"bc = {name!r}:") and "periodic, fixed, free" in message
    with pytest.raises(ValueError, match="allowed: periodic, fixed, free"):
        lattice.force(np.zeros((1, 4)), name, 1)
