"""Every ``aae`` command ends a bad input with one line that says what to do, and a non-zero exit, never a traceback."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from asset_models import write_models

from aae.cli import main

BAD_INPUTS = {  # name: (arguments, with {tmp} and {models} filled in; what the one line must say)
    "unknown agent for run": (["run", "--agent", "nosuch", "--env", "AgentAware/OpenOven-v0"],
                              "aae run: error: unknown agent 'nosuch'; valid agents: ['agent_aware'"),
    "unknown agent for leaderboard run": (["leaderboard", "run", "--agent", "nosuch", "--suite", "smoke",
                                           "--out", "{tmp}"],
                                          "aae leaderboard run: error: unknown agent 'nosuch'; valid agents:"),
    "unknown suite": (["leaderboard", "run", "--agent", "random", "--suite", "nosuch", "--out", "{tmp}"],
                      "aae leaderboard run: error: unknown suite 'nosuch'; valid suites: ['behaviour'"),
    "unknown joint physics": (["leaderboard", "run", "--agent", "random", "--suite", "smoke", "--limit", "1",
                               "--joint-physics", "nosuch", "--out", "{tmp}"],
                              "aae leaderboard run: error: unknown joint_physics 'nosuch'; valid presets:"),
    "missing result file": (["leaderboard", "validate", "{tmp}/nosuch.jsonl"],
                            "aae leaderboard validate: error: {tmp}/nosuch.jsonl: no such result file"),
    "missing dataset for verify": (["dataset", "verify", "{tmp}/nosuch"],
                                   "aae dataset verify: error: {tmp}/nosuch holds no dataset ({tmp}/nosuch/config.json "
                                   "is missing; aae collect writes it)"),
    "missing dataset for train": (["train", "--data", "{tmp}/nosuch", "--out", "{tmp}/run"],
                                  "aae train: error: {tmp}/nosuch holds no dataset"),
    "missing checkpoint for gate": (["gate", "--checkpoint", "{tmp}/nosuch.pt", "--task", "open"],
                                    "aae gate: error: {tmp}/nosuch.pt: No such file or directory"),
    "missing model": (["assets", "check", "{tmp}/nosuch"],
                      "aae assets check: error: {tmp}/nosuch: no such model directory or URDF file"),
    "bare URDF without a category": (["assets", "check", "{models}/bar_oven_40/mobility.urdf"],
                                     "aae assets check: error: {models}/bar_oven_40/mobility.urdf: "
                                     "a bare URDF names no category; "
                                     "give one of oven, dishwasher, safe, table, washing_machine (--category"),
    "unknown joint of a model": (["assets", "check", "{models}/bar_oven_40", "--joint", "nosuch"],
                                 "aae assets check: error: {models}/bar_oven_40/mobility.urdf: "
                                 "no movable joint 'nosuch'"),
    "unknown env id": (["run", "--agent", "random", "--env", "AgentAware/OpenFridge-v0"],
                       "aae run: error: argument --env: invalid choice: 'AgentAware/OpenFridge-v0'"),
    "no episodes": (["run", "--agent", "random", "--env", "AgentAware/OpenOven-v0", "--episodes", "0"],
                    "aae run: error: argument --episodes: 0 is not 1 or more"),
}


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    return tmp_path_factory.mktemp("models")


@pytest.mark.parametrize("name", BAD_INPUTS)
def test_a_bad_input_ends_in_one_line_and_a_non_zero_exit(name, tmp_path, models, capsys, monkeypatch):
    monkeypatch.delenv("AAE_TRACEBACK", raising=False)
    write_models(models)
    arguments, expected = BAD_INPUTS[name]
    fill = dict(tmp=str(tmp_path), models=str(models))
    with pytest.raises(SystemExit) as ended:
        main([a.format(**fill) for a in arguments])
    code, err = ended.value.code, capsys.readouterr().err
    assert code not in (0, None) and "Traceback" not in err
    if isinstance(code, str):  # the command's own error: the one line is the exit message
        assert code.startswith(expected.format(**fill)) and "\n" not in code and not err.strip(), (code, err)
    else:  # argparse's: its usage, then the one line
        assert code == 2 and err.splitlines()[-1].startswith(expected.format(**fill)), err


def test_the_installed_command_prints_no_traceback_and_aae_traceback_shows_one(tmp_path):
    command = [sys.executable, "-m", "aae", "leaderboard", "validate", str(tmp_path / "nosuch.jsonl")]
    env = {k: v for k, v in os.environ.items() if k != "AAE_TRACEBACK"}
    ended = subprocess.run(command, capture_output=True, text=True, env=env)
    assert ended.returncode == 1 and ended.stderr.strip().splitlines() == [
        f"aae leaderboard validate: error: {tmp_path}/nosuch.jsonl: "
        "no such result file (aae leaderboard run writes them)"]
    shown = subprocess.run(command, capture_output=True, text=True, env=dict(env, AAE_TRACEBACK="1"))
    assert shown.returncode == 1 and "Traceback" in shown.stderr and "FileNotFoundError" in shown.stderr
