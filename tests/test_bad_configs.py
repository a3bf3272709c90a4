"""The bad-config corpus (``tests/bad_configs/``): every case is refused cleanly.

Each ``*.toml`` there is one bad input; its comment header says what the
error must name::

    # <what is wrong>
    # expect: camera.lens.focus_distance_m    the key (first field after the file name)
    # says: focal length                      optional: a word the message must contain
    # file: scenes/broken_toml.toml           optional: the file the line names (default: the config)
    # lines: 3                                optional: how many lines (default: 1)
    # command: dataset                        optional: the command that runs it (image, dataset, sequence
                                              or dof; default: image)

That command and ``render check`` must exit with status 2, print exactly
those lines on stderr (``<file>: <key>...``), no traceback, nothing on
stdout, and write no output folder; and the two must print the same lines
(``render check`` refuses what the run refuses, with the run's words, every
frame of a dataset or sequence included). Most runs call
:func:`render.cli.main` in-process (fast); a few run the real command in a
subprocess, and one subprocess runs the whole corpus to prove that refusing
a config never imports Mitsuba or Dr.Jit.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from render.cli import main

ROOT = Path(__file__).resolve().parents[1]
CORPUS = Path(__file__).resolve().parent / "bad_configs"
CASES = sorted(CORPUS.glob("*.toml"))
#: the commands a case may target (``# command:``)
COMMANDS = ("image", "dataset", "sequence", "dof")
GOOD = """
[scene]
file = "scenes/ok.toml"
[camera]
width = 64
height = 48
fx = 60.0
position = [0.0, 0.0, 3.0]
look_at = [0.0, 0.0, 0.0]
"""


def header(case: Path) -> dict:
    """The ``# key: value`` lines at the top of a case (the rest may be any bytes)."""
    meta = {}
    for raw in case.read_bytes().split(b"\n"):
        if not raw.startswith(b"#"):
            break
        m = re.match(r"# (expect|says|file|lines|command): (.*)$", raw.decode("utf-8", "replace"))
        if m:
            meta[m.group(1)] = m.group(2)
    assert "expect" in meta, f"{case.name} has no '# expect:' line"
    assert meta.setdefault("command", "image") in COMMANDS, f"{case.name}: unknown '# command: {meta['command']}'"
    return meta


def run_argv(case: Path, out: Path) -> list[str]:
    """The command line of the run that the case targets (``# command:``), writing into ``out``."""
    return [header(case)["command"], str(case), "--out", str(out)]


def check_refusal(case: Path, status: int, stdout: str, stderr: str, out: Path | None):
    """Status 2, the expected lines on stderr, nothing on stdout, no output folder."""
    meta = header(case)
    named = str((CORPUS / meta["file"]).resolve()) if "file" in meta else str(case)
    lines = stderr.splitlines()
    assert status == 2, stderr
    assert "Traceback" not in stderr
    assert stdout == ""
    assert len(lines) == int(meta.get("lines", 1)), stderr
    for line in lines:
        assert line.startswith(named + ": "), line
        rest = line[len(named) + 2:]
        key = rest.split(": ", 1)[0]
        assert key == meta["expect"] or key.startswith((meta["expect"] + "[", meta["expect"] + " ")), line
        assert meta.get("says", "") in rest, line
    if out is not None:
        assert not out.exists()


@pytest.mark.parametrize("case", CASES, ids=[c.stem for c in CASES])
def test_run_refuses(case, tmp_path, capsys):
    """``render image`` (or the case's ``# command:``) refuses the case."""
    out = tmp_path / "out"
    status = main([*run_argv(case, out), "--quiet"])
    captured = capsys.readouterr()
    check_refusal(case, status, captured.out, captured.err, out)


@pytest.mark.parametrize("case", CASES, ids=[c.stem for c in CASES])
def test_check_refuses(case, capsys):
    status = main(["check", str(case)])
    captured = capsys.readouterr()
    check_refusal(case, status, captured.out, captured.err, None)


@pytest.mark.parametrize("case", CASES, ids=[c.stem for c in CASES])
def test_check_refuses_what_the_run_refuses(case, tmp_path, capsys):
    """The run and ``render check`` refuse every case alike: the same status and the same lines, byte for byte."""
    out = tmp_path / "out"
    run = main([*run_argv(case, out), "--quiet"]), capsys.readouterr()
    check = main(["check", str(case)]), capsys.readouterr()
    assert run[0] == check[0] == 2, (run, check)
    assert check[1].err == run[1].err and run[1].out == check[1].out == ""
    assert not out.exists()


#: end to end through ``python -m render.cli``: unreadable bytes, a broken scene
#: file, impossible optics, an absurd size, an override error
SUBPROCESS_CASES = ["garbage_bytes", "scene_garbage", "focus_inside_focal", "width_huge", "override_unknown_field"]


@pytest.mark.parametrize("name", SUBPROCESS_CASES)
def test_cli_process_refuses(name, tmp_path):
    case = CORPUS / f"{name}.toml"
    out = tmp_path / "out"
    for args in (["image", str(case), "--out", str(out)], ["check", str(case)]):
        p = subprocess.run([sys.executable, "-m", "render.cli", *args], capture_output=True, text=True, cwd=tmp_path, timeout=120)
        check_refusal(case, p.returncode, p.stdout, p.stderr, out)


def _limit_memory():
    import resource

    # 512 MiB of address space: the process needs ~160 MiB to validate a config
    # (measured: VmPeak of `render check`); one 16384 x 16384 RGB float image is 3 GiB
    resource.setrlimit(resource.RLIMIT_AS, (512 << 20, 512 << 20))


@pytest.mark.parametrize("name", ["width_huge", "too_many_pixels"])
def test_absurd_sizes_refused_before_allocation(name, tmp_path):
    """Under a 512 MiB memory limit an attempt to allocate the image would end in
    MemoryError (exit status 1); status 2 shows the size was refused first."""
    case = CORPUS / f"{name}.toml"
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "render.cli", "image", str(case), "--out", str(out)],
                       capture_output=True, text=True, cwd=tmp_path, timeout=120, preexec_fn=_limit_memory)
    check_refusal(case, p.returncode, p.stdout, p.stderr, out)


#: Mitsuba XML scenes that only Mitsuba's own loader can judge (an unknown plugin, a
#: missing mesh, a self-including file): refusing them loads the scene with Mitsuba
MITSUBA_JUDGES = {"scene_xml_self_include", "scene_xml_unknown_plugin", "scene_xml_missing_mesh", "dataset_xml_unknown_plugin"}


def test_refusing_never_imports_the_engine():
    """One process refuses every case (its run and check) without importing mitsuba or drjit (but :data:`MITSUBA_JUDGES`)."""
    script = f"""
import contextlib, io, json, sys
from render.cli import main
status = {{}}
for case, run in {json.dumps([(str(c), run_argv(c, Path("/nonexistent/never/out"))) for c in CASES if c.stem not in MITSUBA_JUDGES])}:
    for cmd in (run, ["check", case]):
        with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
            status[cmd[0] + " " + case] = main(cmd)
print(json.dumps({{"status": status, "engine": sorted(m for m in sys.modules if m.split(".")[0] in ("mitsuba", "drjit"))}}))
"""
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert p.returncode == 0, p.stderr
    result = json.loads(p.stdout)
    assert set(result["status"].values()) == {2}
    assert result["engine"] == []


# ---------------------------------------------------------------- command-line flags


@pytest.mark.parametrize("flags, key", [(["--spp", "0"], "render.spp"), (["--seed", "-1"], "seed")])
def test_bad_flag_values_name_the_key(flags, key, tmp_path, capsys):
    """A flag that overrides a config key is validated like the key: one line naming it."""
    cfg = tmp_path / "good.toml"
    cfg.write_text(GOOD.replace("scenes/ok.toml", str(CORPUS / "scenes" / "ok.toml")))
    out = tmp_path / "out"
    status = main(["image", str(cfg), "--out", str(out), *flags])
    err = capsys.readouterr().err.splitlines()
    assert status == 2 and len(err) == 1 and err[0].startswith(f"{cfg}: {key}: ")
    assert not out.exists()


@pytest.mark.parametrize("argv", [["image"], ["image", "x.toml", "--spp", "many"], ["paint", "x.toml"], ["check", "x.toml", "--bogus"]])
def test_bad_flags_are_one_line(argv, capsys):
    status = main(argv)
    captured = capsys.readouterr()
    assert status == 2 and captured.out == ""
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("render") and "--help" in lines[0]
