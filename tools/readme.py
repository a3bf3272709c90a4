"""Assemble README.md from docs/readme_parts/*.md (in file-name order) with a table of contents.

Usage: ``.venv/bin/python tools/readme.py`` (run after editing a part).
"""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ORDER = ["00_intro", "ground_truth", "config", "scene", "camera", "sensor_isp", "rolling_shutter",
         "dataset", "dof", "90_performance", "95_layout"]


def main():
    parts = [(ROOT / "docs/readme_parts" / f"{name}.md").read_text().strip() for name in ORDER]
    intro, rest = parts[0], parts[1:]
    toc = ["## Contents", ""]
    for text in rest:
        for line in text.splitlines():
            m = re.match(r"^(##) (.+)$", line)
            if m:
                title = m.group(2)
                anchor = re.sub(r"[^\w\- ]", "", title.lower()).strip().replace(" ", "-")
                toc.append(f"- [{title}](#{anchor})")
    head, _, tail = intro.partition("\n## ")
    body = "\n\n".join([head.strip(), "\n".join(toc), "## " + tail] + rest)
    (ROOT / "README.md").write_text(body + "\n")


if __name__ == "__main__":
    main()
