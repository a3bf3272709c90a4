"""Placement: assets dropped onto a support with a rigid-body engine, or scattered without collisions (docs/placement.md).

Engine-free (numpy, PyBullet, CoACD, python-fcl: the ``placement`` extra):
:mod:`.config` the ``[placement]`` keys, :mod:`.meshes` the meshes and the
support's exact shape, :mod:`.decompose` the cached convex decomposition,
:mod:`.physics` the drop, :mod:`.scatter` the collision-free poses,
:mod:`.place` the front (:func:`~.place.load_placement`, :func:`~.place.place`).
"""
