"""README.md as a user reads it: its main command, run exactly as written, and every Python code block.

The tests take the commands and code from README.md itself, so they follow the README when it changes.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
SETUP = "bash scripts/setup.sh"


def fenced_blocks(language: str | None = None) -> list[str]:
    """The README's fenced code blocks, in order; only those of ``language`` when given ("" = no language)."""
    blocks = re.findall(r"^```(\w*)\n(.*?)^```", README.read_text(), flags=re.M | re.S)
    return [body for lang, body in blocks if language is None or lang == language]


def main_command() -> str:
    """The README's first command: the setup, then the main job."""
    return fenced_blocks()[0].strip()


def test_the_readme_opens_with_the_setup_then_the_main_job_then_the_setup_then_the_tests():
    first, second = (block.strip() for block in fenced_blocks()[:2])
    assert first.startswith(f"{SETUP} && ") and second == f"{SETUP} && .venv/bin/python -m pytest"


def test_the_main_command_runs_as_written(tmp_path):
    """The main job exactly as the README gives it, from a fresh directory.

    It runs after the setup this suite itself was installed by; it exits 0, reports both tasks and writes every file
    it names.
    """
    job = main_command().removeprefix(f"{SETUP} && ")
    (tmp_path / ".venv").symlink_to(ROOT / ".venv")
    run = subprocess.run(job, shell=True, cwd=tmp_path, capture_output=True, text=True, timeout=900,
                         env={**os.environ, "PYTHONUNBUFFERED": "1"})
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    out = run.stdout
    for env_id in ("AgentAware/OpenOven-v0", "AgentAware/CloseOven-v0"):
        assert re.search(rf"^{env_id}: agent \w+ \(closed loop\)$", out, flags=re.M), out
        assert re.search(rf"^{env_id} seed \d+: success=(True|False) .*\)$", out, flags=re.M), out
    assert re.search(r"^open: (success|failure), close: (success|failure); plot: \S+\.png$", out, flags=re.M), out
    written = re.findall(r"(\S+\.(?:png|mp4))\b", out)
    assert any(name.endswith(".png") and "demo_oven" in name for name in written), out
    for name in written:
        assert (tmp_path / name).stat().st_size > 10_000, name


@pytest.mark.parametrize("index", range(len(fenced_blocks("python"))))
def test_each_python_block_runs(index, tmp_path):
    """Each Python block of the README, on its own, in a fresh interpreter."""
    code = fenced_blocks("python")[index]
    run = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, f"README Python block {index + 1}:\n{code}\n{run.stderr[-3000:]}"


def test_the_readme_is_a_guide_of_300_lines_or_fewer():
    """Reference material lives in docs/; the README keeps to installing, using and extending the suite."""
    assert len(README.read_text().splitlines()) <= 300
