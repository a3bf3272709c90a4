"""Start-up refuses an unusable LLVM with one clear line instead of letting Dr.Jit abort."""

import os
import subprocess
import sys

import pytest

from render.errors import EngineError
from tests.helpers import ROOT


def test_missing_llvm_is_refused_cleanly(tmp_path):
    env = dict(os.environ, DRJIT_LIBLLVM_PATH=str(tmp_path / "libLLVM-99.so"))  # no such library
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "render.cli", "image", str(ROOT / "configs/cornell_box.toml"), "--out", str(out)],
                       env=env, capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 1  # an environment failure, not bad input
    ours = [line for line in p.stderr.splitlines() if line.startswith("render:")]
    assert ours == ["render: Dr.Jit's LLVM backend needs libLLVM >= 17 (found: none); "
                    "install Debian's libllvm19 (apt-get install libllvm19) or set DRJIT_LIBLLVM_PATH"]
    assert "Traceback" not in p.stderr and not out.exists()


def test_old_llvm_is_refused_before_any_kernel(monkeypatch):
    import drjit as dr

    from render.engine import setup

    # libLLVM 15 is what Debian 12 installs by default; its first kernel aborts the process
    monkeypatch.setattr(dr.detail, "llvm_version", lambda: (15, 0, 6))
    with pytest.raises(EngineError, match=r"needs libLLVM >= 17 \(found: 15\.0\.6\)"):
        setup.start("llvm_ad_rgb", 1)


def test_find_llvm_prefers_the_newest_usable(monkeypatch):
    from render.engine import setup

    libs = ["/usr/lib/x86_64-linux-gnu/libLLVM-14.so.1", "/usr/lib/x86_64-linux-gnu/libLLVM-15.so",
            "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1", "/usr/lib/llvm-17/lib/libLLVM-17.so"]
    monkeypatch.setattr(setup.glob, "glob", lambda pattern: [p for p in libs if p.startswith(pattern.split("*")[0])])
    assert setup.find_llvm() == "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1"
    libs[:] = libs[:2]
    assert setup.find_llvm() is None
