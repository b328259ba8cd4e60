"""README.md and docs/ as a user reads them.

Every ``aae`` command in their code blocks is one the command line takes, every module they run with
``python -m`` exists, every Python block of docs/ runs, every relative link leads to a file, and the
experiments index lists every record.
(tests/test_readme.py runs the README's own main command and Python blocks.)
"""

from __future__ import annotations

import importlib.util
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from aae.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def fenced_blocks(page: Path) -> list[tuple[str, str]]:
    """(language, body) of each fenced code block of ``page``."""
    return re.findall(r"^```(\w*)\n(.*?)^```", page.read_text(), flags=re.M | re.S)


def shell_commands(page: Path) -> list[str]:
    """The command lines of the page's shell blocks (untagged, ``bash`` or ``console``), each ``&&`` part apart."""
    lines = []
    for language, body in fenced_blocks(page):
        if language in ("", "bash", "console"):
            for line in body.splitlines():
                line = line.split(" #", 1)[0].strip().removeprefix("$ ")
                lines += [part.strip() for part in line.split("&&") if part.strip()]
    return lines


def aae_commands() -> list[tuple[str, str]]:
    """(page, command) for every ``aae`` command in the pages' shell blocks."""
    return [(page.relative_to(ROOT).as_posix(), line) for page in PAGES for line in shell_commands(page)
            if re.match(r"^(\.venv/bin/)?aae\b", line)]


def test_the_pages_hold_commands():
    assert len(aae_commands()) >= 15  # the check below has something to check


@pytest.mark.parametrize(("page", "command"), aae_commands(), ids=lambda value: value)
def test_every_aae_command_in_the_docs_is_one_the_command_line_takes(page, command):
    words = shlex.split(command)[1:]
    args = build_parser().parse_args(words)  # argparse exits on a command or flag it does not know
    assert callable(args.func)


def test_every_module_the_docs_run_exists():
    modules = {match for page in PAGES for line in shell_commands(page)
               for match in re.findall(r"python -m ([\w.]+)", line)}
    assert modules, "the pages run modules (pytest, the replay tool)"
    assert [name for name in sorted(modules) if importlib.util.find_spec(name) is None] == []


DOC_PYTHON = [(page.relative_to(ROOT).as_posix(), body) for page in PAGES if page.name != "README.md"
              for language, body in fenced_blocks(page) if language == "python"]


@pytest.mark.parametrize(("page", "code"), DOC_PYTHON, ids=[f"{page}-{i}" for i, (page, _) in enumerate(DOC_PYTHON)])
def test_each_python_block_of_the_docs_runs(page, code, tmp_path):
    run = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, f"{page}:\n{run.stdout[-2000:]}{run.stderr[-3000:]}"


def test_every_relative_link_leads_to_a_file():
    broken = []
    for page in PAGES:
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text()):
            if not re.match(r"^[a-z]+:", target) and not (page.parent / target).exists():
                broken.append(f"{page.relative_to(ROOT)} -> {target}")
    assert broken == []


def test_the_experiments_index_lists_every_record():
    index = (ROOT / "docs" / "experiments" / "README.md").read_text()
    records = sorted(p.name for p in (ROOT / "docs" / "experiments").glob("*.md") if p.name != "README.md")
    assert [r for r in records if f"]({r})" not in index] == []
