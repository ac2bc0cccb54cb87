"""The model: what is simulated, Taichi-free.

The frozen :class:`~.scene.Scene` and its validation, the integrator table and the
accuracy levels (:mod:`.methods`), the lattice's neighbours, boundaries, forces and
energies in numpy (:mod:`.lattice`), formulas shared by numpy and Taichi
(:mod:`.formulas`) and the initial states (:mod:`.initial`).  Nothing here imports a
solver.
"""
