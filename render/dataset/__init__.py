"""Datasets: many frames of one scene with varied cameras, resumable, local or on Dask.

:mod:`.spec` is the ``[dataset]`` table, :mod:`.sampling` draws each frame's
values from its own seed, :mod:`.plan` turns a config into validated frame
jobs (:mod:`.scene_diff` says which object changes need no scene reload),
:mod:`.worker` renders one job (the scene loaded once per process),
:mod:`.runners` run jobs in this process, in local worker processes or on a
Dask cluster, :mod:`.folder` keeps the output folder (fingerprint, manifest,
resume), :mod:`.exporters` write nerfstudio, COLMAP and BOP files and
:mod:`.run` ties them together for ``render dataset``.
"""
