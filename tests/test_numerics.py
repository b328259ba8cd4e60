"""The numerics record, the pinned code paths, and the part-by-part digests."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from agent_aware_envs.numerics import (
    NATIVE,
    NUMERICS_FORMAT,
    NUMPY_V2_FEATURES,
    PINNED_PATHS,
    Numerics,
    numerics,
    pin_paths,
)
from leaderboard.parts import PARTS, PartDigests, compare, digest, run_parts

CLEAN = {k: v for k, v in os.environ.items() if k not in (*PINNED_PATHS, NATIVE, "ONEDNN_MAX_CPU_ISA")}
"""This process's environment without any path-choosing variable: as a user's shell has it."""


def _numerics_of_a_new_process(environment: dict, first_import: str = "agent_aware_envs") -> dict:
    code = (f"import {first_import}, json; from agent_aware_envs.numerics import numerics; "
            "print(json.dumps(numerics().as_json()))")
    out = subprocess.run([sys.executable, "-c", code], env=environment, capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def test_the_record_names_the_cpu_and_each_librarys_path_and_reads_back():
    record = numerics()
    assert record.format == NUMERICS_FORMAT and record.cpu and record.versions["torch"].startswith("2.13.0")
    assert record.torch_capability in ("DEFAULT", "AVX2", "AVX512") and record.openblas != ""
    assert Numerics.from_json(json.loads(json.dumps(record.as_json()))) == record
    assert record.cpu in record.summary() and "Embree" in record.summary()
    with pytest.raises(ValueError, match="numerics format 99"):
        Numerics.from_json({**record.as_json(), "format": 99})


def test_importing_the_package_first_pins_every_path_and_native_keeps_the_cpus_own():
    pinned = _numerics_of_a_new_process(CLEAN)
    assert pinned["pinned"] and pinned["torch_capability"] == "DEFAULT" and pinned["numpy_simd"] == []
    assert pinned["openblas"] == PINNED_PATHS["OPENBLAS_CORETYPE"] and pinned["mkl"].endswith("(COMPATIBLE)")
    native = _numerics_of_a_new_process({**CLEAN, NATIVE: "native"})
    assert not native["pinned"] and native["environment"] == {NATIVE: "native"}


def test_numpy_loaded_first_keeps_its_own_paths_and_the_record_says_so():
    late = _numerics_of_a_new_process(CLEAN, first_import="numpy")
    assert late["torch_capability"] == "DEFAULT"  # torch reads its setting at its first computation
    if late["numpy_simd"] or late["openblas"] != PINNED_PATHS["OPENBLAS_CORETYPE"]:
        assert not late["pinned"]


def test_a_users_own_setting_wins(monkeypatch):
    monkeypatch.setenv("ATEN_CPU_CAPABILITY", "avx2")
    for key in PINNED_PATHS:
        if key != "ATEN_CPU_CAPABILITY":
            monkeypatch.delenv(key, raising=False)
    monkeypatch.delenv(NATIVE, raising=False)
    chosen = pin_paths()
    assert "ATEN_CPU_CAPABILITY" not in chosen and os.environ["ATEN_CPU_CAPABILITY"] == "avx2"
    assert set(chosen) == set(PINNED_PATHS) - {"ATEN_CPU_CAPABILITY"}


def test_a_digest_changes_with_one_bit_and_with_a_name():
    arrays = dict(a=np.arange(4, dtype=np.float32))
    flipped = dict(a=arrays["a"].copy())
    flipped["a"][2] = np.nextafter(flipped["a"][2], np.float32(9))
    assert digest(arrays) == digest(dict(a=np.arange(4, dtype=np.float32)))
    assert digest(arrays) != digest(flipped) and digest(arrays) != digest(dict(b=arrays["a"]))


def test_the_parts_run_again_give_the_same_digests_and_compare_part_by_part(tmp_path):
    names = ["physics", "pose_network"]
    first, again = run_parts(names, tmp_path), run_parts(names)
    assert set(first.digests) == set(names) and first.digests == again.digests
    assert all((tmp_path / f"{name}.npz").exists() for name in names)
    first.write(tmp_path / "mine.json")
    other = PartDigests.read(tmp_path / "mine.json")
    changed = PartDigests(other.format, other.numerics, {**other.digests, "physics": "0" * 16}, {})
    lines = compare(first, [("same", other), ("changed", changed)])
    assert "same ['physics', 'pose_network']; different none" in lines[1]
    assert "same ['pose_network']; different ['physics']" in lines[2]
    assert set(PARTS) >= set(names)


def test_the_numpy_pin_names_what_the_installed_numpy_dispatches_beyond_x86_64_v2():
    """Every such extension off (numpy 2.3 and 2.4 name them differently), and no name numpy would warn about."""
    from numpy._core._multiarray_umath import __cpu_dispatch__

    assert set(PINNED_PATHS["NPY_DISABLE_CPU_FEATURES"].split()) == set(__cpu_dispatch__) - set(NUMPY_V2_FEATURES)
