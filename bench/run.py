"""Run every benchmark in bench/ (``make bench``); each prints its own table."""

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

if __name__ == "__main__":
    for script in sorted(HERE.glob("*.py")):
        # the Cycles comparisons need Blender's bpy in its own environment: `make bench-cycles` runs them
        if script.name in ("run.py", "cycles.py", "cycles_showcase.py") or script.name.startswith("_"):
            continue
        print(f"\n## {script.stem}\n", flush=True)
        subprocess.run([sys.executable, str(script)], check=True)
