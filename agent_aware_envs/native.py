"""Native kernels: C sources compiled on first use with the system C compiler and loaded with ctypes.

A source is compiled with ``$CC`` (default ``cc``) into the suite's cache folder
(``$AAE_CACHE_DIR``, else ``$XDG_CACHE_HOME/agent_aware_envs``, else
``~/.cache/agent_aware_envs``); a changed source or compiler gets a new file. Without a
compiler, or where the build fails, :func:`load` warns and returns None, and each
caller runs its Python code, which defines what its kernel computes. A build may be for the
machine's own CPU (``-march=native``), so the cache key includes the CPU's features.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

FLAGS = ("-O3", "-fno-fast-math", "-fno-math-errno", "-ffp-contract=off", "-shared", "-fPIC")
"""Every build's flags; a caller may add its own (the controller's kernels: ``-march=native``).

``-fno-math-errno`` comes after ``-fno-fast-math``, which would turn errno back on: with it, sqrtf is one instruction
that loops can vectorize, and the results are the same. ``-ffp-contract=off``: no multiply and add fused into one
FMA, which rounds once where the two round twice and exists on some CPUs only; without FMAs and without
reassociation, every vector width rounds as the plain C does, so a build for any CPU gives the same bits."""


def cache_dir() -> Path:
    """The suite's cache folder (generated robot files, compiled kernels); it is not created here."""
    root = os.environ.get("AAE_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "agent_aware_envs"
    )
    return Path(root)


def _processor() -> str:
    """What ``-march=native`` builds for: the CPU's feature flags (a cache moved to another CPU builds anew)."""
    try:
        with open("/proc/cpuinfo") as info:
            return next((line for line in info if line.startswith(("flags", "Features"))), platform.processor())
    except OSError:
        return platform.machine() + platform.processor()


def _compile(compiler: str, source: Path, flags: tuple[str, ...]) -> Path:
    text = source.read_bytes()
    cpu = _processor() if "-march=native" in flags else ""
    key = hashlib.sha256(text + " ".join((compiler, *flags, cpu)).encode()).hexdigest()[:16]
    target = cache_dir() / f"{source.stem}-{key}.so"
    if not target.exists():
        target.parent.mkdir(parents=True, exist_ok=True)
        # build beside the target and rename: parallel processes never load a half-written file
        with tempfile.TemporaryDirectory(dir=target.parent) as scratch:
            built = Path(scratch) / target.name
            subprocess.run([compiler, *flags, "-o", str(built), str(source), "-lm"], check=True, capture_output=True)
            os.replace(built, target)
    return target


def load(source: Path, fallback: str, extra_flags: tuple[str, ...] = ()) -> ctypes.CDLL | None:
    """The compiled ``source`` (:data:`FLAGS` plus ``extra_flags``), or None with a warning naming ``fallback``.

    ``fallback`` says what runs instead.
    """
    compiler = os.environ.get("CC", "cc")
    if shutil.which(compiler) is None:
        warnings.warn(f"no C compiler {compiler!r}: {fallback}", stacklevel=3)
        return None
    try:
        path = _compile(compiler, source, (*FLAGS, *extra_flags))
    except (OSError, subprocess.CalledProcessError) as error:
        detail = getattr(error, "stderr", b"") or b""
        warnings.warn(f"building {source.name} failed ({error}; {detail.decode(errors='replace')[:500]}): {fallback}",
                      stacklevel=3)
        return None
    return ctypes.CDLL(str(path))
