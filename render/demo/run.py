"""``render demo NAME``: load the demo's config, check it, render, measure, write the files."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

from ..io.atomic import write_text
from .base import ANIMATION, FIGURE, TABLE, csv_text, load
from .registry import demo_module

#: where the shipped demo configs are, relative to the working folder or the repository
CONFIG_FOLDER = Path("configs") / "demos"


def default_config(name: str) -> Path:
    """``configs/demos/NAME.toml`` of the working folder, else of the repository this package is in."""
    here = CONFIG_FOLDER / f"{name}.toml"
    if here.is_file():
        return here
    repo = Path(__file__).resolve().parents[2] / CONFIG_FOLDER / f"{name}.toml"
    return repo if repo.is_file() else here


@dataclass
class DemoResult:
    """What :func:`run_demo` made.

    Attributes
    ----------
    name : str
    concept : str
    rows : list of render.demo.base.Row
        The table (``measured.csv``).
    line : str
        The one printed line.
    files : dict of pathlib.Path
        ``figure``, ``table``, ``animation`` (when the demo has one) and the
        demo's own files.
    timings_s : dict of float
    """

    name: str
    concept: str
    rows: list
    line: str
    files: dict
    timings_s: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """Every measurement within its tolerance."""
        return all(r.ok for r in self.rows)


def run_demo(name: str, out: str | Path, config: Optional[str | Path] = None, quick: bool = False,
             progress: Optional[Callable[[int, int], None]] = None) -> DemoResult:
    """Run demonstration ``name`` and write its files into ``out``.

    Parameters
    ----------
    name : str
        A key of :data:`render.demo.registry.DEMOS`.
    out : path-like
        Folder for ``figure.png``, ``measured.csv`` and ``animation.gif``
        (created; nothing is written before the config and the whole plan
        have been validated).
    config : path-like, optional
        The demo's config (default :func:`default_config`).
    quick : bool
        Apply the config's ``[demo] quick`` keys (small and few samples).
    progress : callable, optional
        ``progress(done, total)`` after each render.

    Raises
    ------
    render.errors.InputError
        An unknown demo, or a config that makes the demonstration impossible
        (one ``file: key: message`` line per problem).
    """
    t0 = time.perf_counter()
    module = demo_module(name)
    ctx = load(name, module, config if config is not None else default_config(name), quick)
    plan = module.prepare(ctx)
    timings = {"plan": time.perf_counter() - t0}
    out = Path(out)
    ctx.out = out
    t1 = time.perf_counter()
    outcome = module.run(ctx, plan, progress)
    timings["render_measure"] = time.perf_counter() - t1
    t1 = time.perf_counter()
    from .plot import save_png

    files = dict(outcome.files)
    files["figure"] = out / FIGURE
    save_png(outcome.figure, files["figure"])
    if outcome.animation is not None:
        from ..dof.gif import write_gif

        pictures, captions, frame_ms = outcome.animation
        files["animation"] = out / ANIMATION
        write_gif(files["animation"], pictures, captions, frame_ms)
    files["table"] = out / TABLE
    write_text(files["table"], csv_text(outcome.rows))
    timings["write"] = time.perf_counter() - t1
    timings["total"] = time.perf_counter() - t0
    return DemoResult(name, module.CONCEPT, outcome.rows, f"{name}: {module.CONCEPT}: {outcome.line}", files, timings)
