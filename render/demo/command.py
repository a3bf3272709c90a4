"""The ``render demo`` command: arguments to :func:`render.demo.run.run_demo`, progress, the printed line."""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import InputError

#: ``render demo NAME`` writes into outputs/demos/NAME/ unless --out says otherwise
DEFAULT_OUT = Path("outputs") / "demos"


def demo_command(args) -> int:
    """Run ``render demo`` for parsed arguments (``name``, ``list``, ``out``, ``config``, ``quick``, ``quiet``).

    Returns
    -------
    int
        0 when every measurement agrees with its prediction within the
        demo's tolerance, 1 when one does not (the files are written all the
        same, to be looked at).
    """
    from .registry import list_lines

    if args.list:
        if args.name is not None:
            raise InputError("render demo: --list takes no NAME")
        print("\n".join(list_lines()))
        return 0
    if args.name is None:
        raise InputError("render demo: give a demonstration NAME, or --list to see them")
    from .run import run_demo

    out = args.out if args.out is not None else DEFAULT_OUT / args.name
    bar = None

    def progress(done: int, total: int) -> None:
        nonlocal bar
        if bar is None:  # only once rendering has started: a bad config prints its lines alone
            from tqdm import tqdm

            bar = tqdm(total=total, unit="render", desc=f"demo {args.name}", file=sys.stderr, leave=False)
        bar.update(done - bar.n)

    try:
        result = run_demo(args.name, out, config=args.config, quick=args.quick, progress=None if args.quiet else progress)
    finally:
        if bar is not None:
            bar.close()
    print(result.line)
    if not args.quiet:
        print(f"render: wrote {len(result.files)} files to {out}/ ({result.timings_s['total']:.1f}s)", file=sys.stderr)
    if not result.ok:
        bad = [r for r in result.rows if not r.ok]
        for r in bad:
            print(f"render: demo {args.name}: {r.quantity}: measured {r.measured:.6g} {r.unit}, predicted {r.predicted:.6g} {r.unit}: "
                  f"outside the tolerance of {r.tolerance:g} {r.unit}", file=sys.stderr)
        return 1
    return 0
