"""Depth-of-field demonstrations (``render dof``): a sweep over f-numbers and focus
distances, the blur of every target measured from the renders beside the
thin-lens formula.

Modules: :mod:`.plan` (targets, windows, per-panel cameras, near/far limits),
:mod:`.measure` (blur from second moments), :mod:`.table` (rows, CSV),
:mod:`.display`, :mod:`.sheet` (contact sheet), :mod:`.plot` (blur against
depth), :mod:`.gif` (focus pull), :mod:`.run` (:func:`run_dof`).
"""

from .run import DofResult, run_dof

__all__ = ["DofResult", "run_dof"]
