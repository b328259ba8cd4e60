"""Start/target sampling and success of the three protocols (paper appendix)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from agent_aware_envs import PROTOCOLS, TASKS
from agent_aware_envs.protocols import get_protocol, per_degree

REVOLUTE = ("revolute", (0.0, math.pi / 2))
PRISMATIC = ("prismatic", (0.0, 0.4))


def _draws(protocol, task, joint, n=400):
    rng = np.random.default_rng(0)
    joint_type, limits = joint
    return np.array([PROTOCOLS[protocol].sample_task(rng, task, joint_type, limits) for _ in range(n)])


@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("joint", [REVOLUTE, PRISMATIC], ids=["revolute", "prismatic"])
def test_sample_protocol(task, joint):
    joint_type, (lo, hi) = joint
    unit = per_degree(joint_type, hi - lo)
    draws = _draws("sample", task, joint)
    start, target = draws[:, 0], draws[:, 1]
    sign = 1 if task == "open" else -1
    rest = lo if task == "open" else hi
    assert np.all(sign * (target - start) >= 20 * unit - 1e-9)
    assert np.all((draws >= lo - 1e-9) & (draws <= hi + 1e-9))
    at_rest = np.isclose(start, rest).mean()
    assert 0.4 < at_rest < 0.6


@pytest.mark.parametrize("task", TASKS)
def test_full_protocol_spans_the_range(task):
    draws = _draws("full", task, REVOLUTE, n=3)
    expected = (0.0, math.pi / 2) if task == "open" else (math.pi / 2, 0.0)
    assert np.allclose(draws, expected)


@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("joint", [REVOLUTE, PRISMATIC], ids=["revolute", "prismatic"])
def test_vatmart_protocol(task, joint):
    joint_type, (lo, hi) = joint
    draws = _draws("vatmart", task, joint)
    delta = np.abs(draws[:, 1] - draws[:, 0])
    if joint_type == "revolute":
        low, high = math.radians(10), math.radians(70)
    else:
        low, high = 0.1 * (hi - lo), 0.7 * (hi - lo)
    assert np.all((delta >= low - 1e-9) & (delta <= high + 1e-9))
    assert np.all((draws >= lo - 1e-9) & (draws <= hi + 1e-9))
    assert np.all(np.sign(draws[:, 1] - draws[:, 0]) == (1 if task == "open" else -1))


def test_success_rules():
    unit = torch.tensor([math.radians(1.0)])
    start, target = torch.tensor([0.0]), torch.tensor([math.radians(60)])
    at = lambda deg: torch.tensor([math.radians(deg)])  # noqa: E731
    sample, full, vatmart = (get_protocol(name) for name in ("sample", "full", "vatmart"))
    assert not sample.success(start, target, at(4.9), unit) and sample.success(start, target, at(5.1), unit)
    assert not full.success(start, target, at(54.9), unit) and full.success(start, target, at(55.1), unit)
    # vatmart: within 15% of the 60 degree task, i.e. 9 degrees
    assert not vatmart.success(start, target, at(50.9), unit) and vatmart.success(start, target, at(51.1), unit)


@pytest.mark.parametrize("name", sorted(PROTOCOLS))
@pytest.mark.parametrize("task_deg", [10.0, 30.0, 60.0])
def test_the_target_tolerance_is_where_the_protocol_counts_success(name, task_deg):
    unit = math.radians(1.0)
    start, target = 0.0, math.radians(task_deg)
    protocol = get_protocol(name)
    tolerance = protocol.target_tolerance(start, target, unit)
    judged = lambda error: bool(protocol.success(start, target, target - error, unit))  # noqa: E731
    assert judged(0.99 * tolerance)  # a controller that stops within the tolerance has succeeded
    if name != "sample":  # sample's success (5 degrees moved) comes earlier, far from the target
        assert not judged(1.01 * tolerance)


def test_protocol_time_budgets():
    assert PROTOCOLS["sample"].time_limit_s == 70.0
    assert PROTOCOLS["full"].time_limit_s == 340.0
    assert PROTOCOLS["vatmart"].time_limit_s == 340.0


def test_unknown_protocol():
    with pytest.raises(ValueError, match="valid protocols"):
        get_protocol("quick")
