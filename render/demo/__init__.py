"""Lecture demonstrations (``render demo NAME``): a camera concept rendered, measured and set beside its formula.

Each demonstration renders its own config (``configs/demos/NAME.toml``) and
writes ``figure.png`` (a labelled figure for a slide), ``measured.csv``
(``quantity, predicted, measured, error, unit``) and, where motion tells the
story, ``animation.gif``; it prints one line with the prediction, the
measurement and the error. Modules: :mod:`.registry` (the demos),
:mod:`.base` (config, cameras, renders, table), :mod:`.measure` (edges,
stripes, lines on pixels), :mod:`.plot` and :mod:`.figures`, :mod:`.run`
(:func:`run_demo`), :mod:`.command` (the CLI), and one module per demo.
"""

from .registry import DEMOS, demo_module, list_lines
from .run import DemoResult, run_demo

__all__ = ["DEMOS", "DemoResult", "demo_module", "list_lines", "run_demo"]
