"""Formulas written once for numpy and Taichi alike: plain arithmetic on scalars,
vectors or arrays, used by the numpy reference directly and by the Taichi passes as
``ti.func(...)`` (Taichi compiles the same source).

Taichi-free: importing it starts nothing.
"""


def hermite(s, x0, v0, x1, v1, dt):
    """Cubic Hermite interpolant of a step at fraction ``s`` in [0, 1].

    Parameters
    ----------
    s : float or array
        Fraction of the step (0: its start, 1: its end).
    x0, v0, x1, v1 : float or array
        Displacement and velocity at the step's start and end.
    dt : float
        The step (nondimensional time).

    Returns
    -------
    float or array
        The displacement at ``s``: exact for a cubic, used to place a block at its
        turning point (the stick rule of docs/MODEL.md).
    """
    one_minus = 1 - s
    h00 = (1 + 2 * s) * one_minus * one_minus
    h10 = s * one_minus * one_minus
    h01 = s * s * (3 - 2 * s)
    h11 = s * s * (s - 1)
    return h00 * x0 + h10 * dt * v0 + h01 * x1 + h11 * dt * v1


__all__ = ["hermite"]
