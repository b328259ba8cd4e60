"""The ``aae`` commands run and print what they promise."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from conftest import synthetic_collection

from aae.cli import main
from agent_aware_envs import ENV_IDS
from agent_aware_envs.objects.physics import DEFAULT_JOINT_PHYSICS


def test_tasks_prints_a_row_per_task(capsys):
    main(["tasks", "--seconds", "0.2"])
    out = capsys.readouterr().out
    for env_id in ENV_IDS:
        assert env_id in out
    assert "sim steps/s" in out and "revolute" in out


def test_bench_env_prints_both_rates_and_their_ratio(capsys):
    main(["bench", "env", "--steps", "20"])
    out = capsys.readouterr().out
    assert "raw sapien scene.step()" in out and "env.step()" in out and "ratio" in out
    assert re.search(r"^speed line, env\.step / its raw physics: [\d.]+x \((within|over) the bound of 1\.25x; ", out,
                     flags=re.M)


@pytest.mark.parametrize("samples", [pytest.param(["12", "24"], id="small-K"),
                                     pytest.param([], id="paper-K-and-256", marks=pytest.mark.slow)])
def test_bench_controller_prints_rates_at_both_sample_counts(capsys, samples):
    main(["bench", "controller", "--seconds", "0.2", "--window", "0.1"] + (["--samples", *samples] if samples else []))
    out = capsys.readouterr().out
    assert "K =  12" in out and f"K = {int(samples[1]) if samples else 256:3d}" in out and "real-time factor" in out
    assert "kinematic rollout model" in out and "physx     rollout model" in out
    assert "start pose" in out and "at the handle" in out and "one full-open episode" in out


def test_run_prints_episodes_and_a_summary_and_repeats_itself(capsys, tmp_path):
    import json

    output = tmp_path / "episodes.jsonl"
    for _ in range(2):
        main(["run", "--agent", "oracle", "--env", "AgentAware/CloseOven-v0", "--episodes", "1", "--seed", "1",
              "--protocol", "full", "--output", str(output)])
    out = capsys.readouterr().out
    assert "AgentAware/CloseOven-v0 seed 1: success=True" in out and "success 1/1 = 100.0%" in out
    first, second = [json.loads(line) for line in output.read_text().splitlines()]
    first.pop("wall_s"), second.pop("wall_s")
    assert first == second  # same seed, same outcome, step for step
    assert first["interactions"] >= 1 and first["motions"] >= 1 and first["reached"][-1]
    assert first["reason"] == "target reached"  # the env ended it on success


@pytest.mark.parametrize("max_time", [pytest.param(3.0, id="first-3-s"),
                                      pytest.param(None, id="whole", marks=pytest.mark.slow)])
def test_demo_opens_and_closes_the_oven_plots_it_and_records_it(capsys, tmp_path, max_time):
    import imageio.v2 as imageio

    video = tmp_path / "video" / "demo.mp4"
    main(["demo", "--agent", "oracle", "--output", str(tmp_path), "--video", str(video)]
         + ([] if max_time is None else ["--max-time", str(max_time)]))
    out = capsys.readouterr().out
    assert all(f"AgentAware/{name}-v0: agent oracle (closed loop)" in out for name in ("OpenOven", "CloseOven"))
    assert "time per phase: reaching" in out
    if max_time is None:
        assert "open: success, close: success" in out
    assert (tmp_path / "demo_oven_seed1.png").stat().st_size > 10_000
    for name in ("OpenOven", "CloseOven"):
        assert (tmp_path / f"cloud_{name}_seed1.png").stat().st_size > 10_000
    # a playable H.264 MP4 at 10 fps: both episodes, and the scene moves in it
    reader = imageio.get_reader(video)
    assert reader.get_meta_data()["codec"] == "h264" and reader.get_meta_data()["fps"] == 10.0
    frames = reader.count_frames()
    assert frames > (100 if max_time is None else 2 * 10 * max_time) and str(video) in out
    first, last = reader.get_data(0), reader.get_data(frames - 1)
    assert first.shape == (512, 512, 3) and np.abs(first.astype(int) - last).mean() > 1.0


def test_bench_perception_prints_the_cloud_cost_in_env_steps(capsys):
    main(["bench", "perception", "--steps", "5"])
    out = capsys.readouterr().out
    assert "env.step, state mode:" in out and "point-cloud observation, ray cast:" in out and "env.steps" in out
    assert "point-cloud observation, SAPIEN camera:" in out


def test_run_episode_stops_at_a_time_cap():
    import gymnasium as gym

    import baselines
    from policies.episode import run_episode
    from policies.policy import MPPIPolicy

    env = gym.make("AgentAware/OpenOven-v0", protocol="full")
    result = run_episode(env, MPPIPolicy(baselines.make_agent("random"), env, seed=0), 0, "random", max_time_s=1.0)
    assert result.reason == "time cap" and result.time_s == pytest.approx(1.0, abs=0.03) and not result.success
    assert len(result.history) == 50 and result.summary().keys() == {*result.__dict__} - {"history"}


def test_assets_export_then_list(capsys, tmp_path, monkeypatch):
    main(["assets", "export", "--category", "table", "--n", "2", "--seed", "3", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert str(tmp_path / "table_3") in out and str(tmp_path / "table_4") in out
    for name in ("mobility.urdf", "meta.json", "semantics.txt", "aae.json"):
        assert (tmp_path / "table_3" / name).is_file()
    assert any((tmp_path / "table_3" / "textured_objs").glob("original-*.obj"))
    monkeypatch.setenv("AAE_ASSET_DIR", str(tmp_path))
    main(["assets", "list"])
    out = capsys.readouterr().out
    assert f"looking in: {tmp_path}" in out and "table_3" in out and "table_4" in out and "table " in out


@pytest.mark.slow
def test_bench_affordance_prints_throughput_beside_the_papers_and_latency(capsys):
    main(["bench", "affordance", "--episodes", "1"])
    out = capsys.readouterr().out
    assert out.count("episodes/h on one core") == 2 and "the paper's 200/h per core" in out
    assert "inference, one cloud (4096 points, 100 orientations), one core:" in out
    for name in ("collection episode / its physics, mobile_panda_finger",
                 "collection episode / its physics, floating_finger", "pose inference / env.step"):
        assert f"speed line, {name}: " in out, name
    for robot in ("mobile_panda_finger", "floating_finger"):  # the episode's wall time holds its physics time
        ratio = re.search(rf"speed line, collection episode / its physics, {robot}: ([\d.]+)x", out).group(1)
        assert 1.0 <= float(ratio) < 100.0, robot


def test_bench_labels_runs_each_pose_twice_and_prints_the_ceiling(capsys, tmp_path):
    main(["bench", "labels", "--robot", "floating_finger", "--episodes", "2", "--seed", "5",
          "--out", str(tmp_path / "pairs.jsonl")])
    out = capsys.readouterr().out
    assert ("labels, close, floating_finger: 2 poses run twice (env seeds 5..6, controller seeds +0 and +7919; "
            "5 s of interaction; reward interaction)"
            in out)
    assert "collection check none: 0.0% of the poses refused" in out and "the two runs disagree on" in out
    assert "ceiling on any predictor's ROC-AUC against one run" in out and "collection check ik" not in out
    assert re.search(r"the reach flag differs on \d+\.\d% of the poses; of the \d+\.\d% reached in both runs, the "
                     r"rewards differ on (\d+\.\d|nan)%", out)
    pairs = [json.loads(line) for line in (tmp_path / "pairs.jsonl").read_text().splitlines()]
    assert [pair["seed"] for pair in pairs] == [5, 6] and all(len(pair["reward"]) == 2 for pair in pairs)


def test_a_collection_check_labels_the_poses_it_refuses_failures_in_both_runs(tmp_path):
    from baselines.affordance.metrics import PRECHECK_REFUSALS, label_statistics

    pairs = [dict(reward=[1, 0], reached=[True, False], precheck="contact"),
             dict(reward=[1, 1], reached=[True, True], precheck=""),
             dict(reward=[0, 1], reached=[True, True], precheck="ik"),
             dict(reward=[0, 0], reached=[False, False], precheck="")]
    none, ik, both = (label_statistics(pairs, PRECHECK_REFUSALS[check]) for check in ("none", "ik", "ik_collision"))
    assert (none["split"], ik["split"], both["split"]) == (0.5, 0.25, 0.0)
    assert (none["refused"], ik["refused"], both["refused"]) == (0.0, 0.25, 0.5)
    assert both["rate"] == 0.25 and both["reach_split"] == 0.0 and none["reach_split"] == 0.25
    # read as Table I counts (label reached_success): a sample success of a pose never reached is a failure
    moved = [dict(pair, sample_success=[True, True]) for pair in pairs]
    assert label_statistics(moved, set(), "sample_success")["split"] == 0.0
    assert label_statistics(moved, set(), "sample_success", "reached_success")["split"] == 0.25
    from baselines.affordance.release import labels_section

    bench = tmp_path / "pairs.jsonl"
    bench.write_text("".join(json.dumps(pair) + "\n" for pair in moved))
    collections = {"data": dict(settings=dict(precheck="none", reward="sample_success"))}
    card = labels_section(collections, [bench], [], "reached_success")
    assert "| this data's (check `none`, reward `sample_success`, label `reached_success`) | 4 | 25.0% |" in card


def test_train_then_release_then_the_demo_runs_the_agent_aware_agent(capsys, tmp_path, monkeypatch):
    import dataclasses
    import json

    import torch

    from agent_aware_envs import TASKS
    from baselines.affordance import inference, release
    from baselines.affordance.cli import train_pose_module
    from baselines.affordance.config import TrainConfig
    from baselines.affordance.dataset import object_key, split_objects
    from baselines.cli import default_demo_agent

    synthetic_collection(tmp_path / "data", [i % 2 for i in range(8)])  # 8 objects, alternating rewards
    run = tmp_path / "run"
    main(["train", "--data", str(tmp_path / "data"), "--out", str(run), "--epochs", "2", "--points", "64"])
    out = capsys.readouterr().out
    assert "epoch 2: train" in out and f"{run}: 2 epochs, best validation loss" in out
    assert (run / "best.pt").is_file() and list((run / "tensorboard").glob("events.out.tfevents.*"))
    # run again at the cap: it resumes, trains no further, and the card names the command once
    main(["train", "--data", str(tmp_path / "data"), "--out", str(run), "--epochs", "2", "--points", "64"])
    assert f"{run}: 2 epochs" in capsys.readouterr().out
    # released: the best epoch without optimizer state, and a card of measured facts
    shipped = tmp_path / "checkpoints"
    monkeypatch.setattr(inference, "CHECKPOINT_DIR", shipped)
    assert [default_demo_agent(task) for task in TASKS] == [("oracle", {})] * 2
    main(["release", "--run", str(run), "--name", "agent_aware-open", "--dir", str(shipped)])
    assert f"{shipped / 'agent_aware-open.pt'} (" in capsys.readouterr().out
    state = torch.load(shipped / "agent_aware-open.pt", weights_only=True)
    best = torch.load(run / "best.pt", weights_only=True)
    assert "optimizer" not in state and state["epoch"] == best["epoch"] and state["run"]["epochs"] == 2
    assert state["run"]["stopped"] == "stopped by the 2-epoch cap"
    assert state["data"] == {str(tmp_path / "data"): dict(episodes=8, successes=4)}
    assert all(torch.equal(state["weights"][k], best["weights"][k]) for k in best["weights"])
    card = (shipped / "agent_aware-open.md").read_text()
    assert (f"aae collect --task open --robot floating_finger --episodes 8 --seed 0 --shard-size 8 --precheck ik "
            f"--reward interaction --interact-s 5 --interaction pose --joint-physics {DEFAULT_JOINT_PHYSICS} "
            f"--out {tmp_path / 'data'}") in card
    assert (card.startswith("# Pose-module checkpoint `agent_aware-open`\n\nTrained here")
            and "## Shipping gate" not in card)
    assert f"aae dataset regenerate {tmp_path / 'data'}" in card
    assert card.count("aae train ") == 1
    assert (f"aae train --data {tmp_path / 'data'} --out {run} --epochs 2 --points 64  # ran 2 times, resuming from "
            "last.pt") in card
    assert ("episodes: 8; successes 4 (50.0%) as recorded; poses reached 8 (100.0%); "
            "refused by the feasibility check 0 (0.0%)" in card)
    assert "\n\n## Data\n\n" in card and card.endswith(".\n") and "\n\n\n" not in card
    assert "0.00 h wall time for the 8 episodes timed (1800 episodes/h per worker process)" in card
    assert "| affordance_auc |" in card and "2 epochs (stopped by the 2-epoch cap)" in card
    assert "- differs from the paper's recipe in: points 64 (paper 4096)\n" in card
    assert release.recipe_deviations(dataclasses.asdict(TrainConfig(max_epochs=3))) == "the paper's recipe"
    # the gate's and the labels' files add their sections; a gate file of another checkpoint is refused
    from baselines.affordance.collect import file_sha256

    digest = file_sha256(run / "best.pt")
    gate = tmp_path / "gate.jsonl"
    # the random pose of object 7 moved the part on its way but was not reached: no success by Table I's count
    gate.write_text("".join(json.dumps(dict(index=i, seed=1_000_000 + i, model=i < 6, model_reached=True,
                                            random=i in (0, 7), random_reached=i != 7, checkpoint_sha256=digest,
                                            random_reused=i in (2, 3))) + "\n"
                            for i in range(10)))
    pairs = [dict(reward=[1, 0], sample_success=[True, True], reached=[True, True], precheck=""),
             dict(reward=[0, 0], sample_success=[False, True], reached=[True, True], precheck="contact"),
             dict(reward=[1, 1], sample_success=[True, True], reached=[True, True], precheck="ik")]
    labels = tmp_path / "pairs.jsonl"
    labels.write_text("".join(json.dumps(pair) + "\n" for pair in pairs))
    main(["release", "--run", str(run), "--name", "agent_aware-open", "--dir", str(tmp_path / "gated"), "--gate",
          str(gate), "--labels", str(labels), "--labels-before", str(labels)])
    gated = (tmp_path / "gated" / "agent_aware-open.md").read_text()
    # each section after a blank line
    assert "\n\n## Shipping gate\n\n" in gated
    assert "\n\n## Label repeatability\n\n" in gated
    # only the top proposal succeeds on objects 1-5, only the random pose on 7: P(X >= 5), X ~ B(6, 1/2) = 7/64
    assert "| 6/10 (60.0%) | 1/10 (10.0%) | 5 | 0 | p = 0.031 | does not pass (p < 0.01) |" in gated
    assert "push during the reach included): top proposal 6/10, random pose 2/10." in gated
    assert "env seeds 1000000..1000009" in gated and f"Per-object outcomes: `{gate}`." in gated
    assert "On 2 objects the random pose's outcome was taken from an earlier gate of the same settings" in gated
    # before: check ik refuses the third, reward interaction: 1 of 3 differs; this data's (ik, interaction): the same
    assert "| before: the paper's (check `ik`, reward `interaction`) | 3 | 33.3% |" in gated
    assert "| this data's (check `ik`, reward `interaction`) | 3 | 33.3% |" in gated
    gate.write_text(gate.read_text().replace(digest, "0" * 64))
    with pytest.raises(SystemExit, match="aae release: error: .* is not a gate run of"):
        main(["release", "--run", str(run), "--name", "agent_aware-open", "--dir", str(tmp_path / "gated"), "--gate",
              str(gate)])
    # the recipe's flags: the run keeps them, its card names each change, and a resume under others fails
    # before its command is recorded
    tuned = tmp_path / "tuned"
    main(["train", "--data", str(tmp_path / "data"), "--out", str(tuned), "--epochs", "1", "--points", "64",
          "--learning-rate", "0.001", "--stop-patience", "3", "--balance-by", "repeating",
          "--validation-loss", "natural"])
    assert torch.load(tuned / "last.pt", weights_only=True)["training"] | dict(
        learning_rate=1e-4, stop_patience=12, balance_by="dropping", validation_loss="balanced") == dataclasses.asdict(
        TrainConfig(max_epochs=1, points=64))
    with pytest.raises(SystemExit, match=r"other settings \(learning_rate 0.0001 here, 0.001 there; stop_patience 12 "
                       r"here, 3 there; balance_by dropping here, repeating there; validation_loss balanced here, "
                       r"natural there\)"):
        main(["train", "--data", str(tmp_path / "data"), "--out", str(tuned), "--epochs", "2", "--points", "64"])
    with pytest.raises(ValueError, match=r"no training setting \['lr'\]"):
        train_pose_module([str(tmp_path / "data")], str(tuned), 2, 64, {"lr": 0.001})
    main(["release", "--run", str(tuned), "--name", "agent_aware-open", "--dir", str(tmp_path / "tuned_checkpoints")])
    tuned_card = (tmp_path / "tuned_checkpoints" / "agent_aware-open.md").read_text()
    assert ("- differs from the paper's recipe in: learning_rate 0.001 (paper 0.0001), stop_patience 3 (paper 12), "
            "points 64 (paper 4096), balance_by repeating (paper dropping), validation_loss natural (paper balanced)\n"
            in tuned_card)
    assert (f"aae train --data {tmp_path / 'data'} --out {tuned} --epochs 1 --points 64 --learning-rate 0.001 "
            "--stop-patience 3 --balance-by repeating --validation-loss natural\naae release") in tuned_card
    # 7 training objects, 4 of one reward and 3 of the other: 3 + 3 kept by dropping, 4 + 4 by repeating
    assert "- samples: 6 training (balanced by dropping), 1 validation" in card
    assert "- samples: 8 training (balanced by repeating), 1 validation" in tuned_card
    # the held-out object's successes, from the run's split redone on the episodes' objects
    keys = [object_key(json.dumps({"width": 0.5 + i / 100, "category": "oven"})) for i in range(8)]
    _, held = split_objects(sorted(keys), 0.1, 0)
    assert f"1 validation (natural balance: {keys.index(held.pop()) % 2} successes)" in card
    # with one of the pair shipped, the demo runs the agent-aware agent on that task alone, drawing its
    # actionability map, and the oracle on the other
    assert default_demo_agent("open") == ("agent_aware", {"checkpoint": str(shipped / "agent_aware-open.pt")})
    assert default_demo_agent("close") == ("oracle", {})
    main(["demo", "--output", str(tmp_path / "one"), "--max-time", "0.5"])
    out = capsys.readouterr().out
    assert "AgentAware/OpenOven-v0: agent agent_aware (closed loop)" in out
    assert "AgentAware/CloseOven-v0: agent oracle (closed loop)" in out
    assert (tmp_path / "one" / "actionability_OpenOven_seed1.png").stat().st_size > 10_000
    assert not (tmp_path / "one" / "actionability_CloseOven_seed1.png").exists()
    # with both shipped, it runs the pair on both tasks
    main(["release", "--run", str(run), "--name", "agent_aware-close", "--dir", str(shipped)])
    assert [default_demo_agent(task) for task in TASKS] == [("agent_aware", {})] * 2
    main(["demo", "--output", str(tmp_path / "demo"), "--max-time", "0.5"])
    out = capsys.readouterr().out
    assert all(f"AgentAware/{name}-v0: agent agent_aware (closed loop)" in out for name in ("OpenOven", "CloseOven"))
    assert out.count("(time cap)") == 2
    for name in ("OpenOven", "CloseOven"):
        assert (tmp_path / "demo" / f"actionability_{name}_seed1.png").stat().st_size > 10_000


def test_the_help_of_every_command_imports_neither_torch_nor_the_simulator():
    """``aae --help`` and each command's ``--help``, in a fresh interpreter: parsing loads no heavy module."""
    import subprocess
    import sys

    code = """
import argparse, contextlib, io, sys
from aae.cli import build_parser, main

def helps(parser, words):
    yield words + ["--help"]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from helps(sub, words + [name])

commands = list(helps(build_parser(), []))
for words in commands:
    with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):
        main(words)
print(len(commands), sorted(m for m in ("torch", "sapien", "mani_skill", "open3d") if m in sys.modules))
"""
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    count, loaded = run.stdout.split(maxsplit=1)
    assert int(count) >= 20 and loaded.strip() == "[]"


def test_bench_profile_breaks_a_control_step_into_sections_that_add_up(capsys):
    main(["bench", "profile", "--seconds", "0.4"])
    out = capsys.readouterr().out
    assert "AgentAware/OpenOven-v0 seed 1, oracle closed loop (full): 20 control steps" in out
    for section in ("physics (scene.step)", "low-level controller (PI, inverse dynamics)", "observation",
                    "agent (propose)", "scheduler", "MPPI sampling", "rollout: integration", "forward kinematics",
                    "rollout: clearance", "rollout: push model", "costs", "episode loop, rest"):
        assert f"{section}  " in out, section
    # the parts of a step (env.step, policy, the loop's rest) make the whole step
    shares = dict(re.findall(r"^(env\.step|policy|episode loop, rest)\s+[\d.]+\s+([\d.]+)%", out, flags=re.M))
    assert set(shares) == {"env.step", "policy", "episode loop, rest"}
    assert abs(sum(float(share) for share in shares.values()) - 100.0) < 0.5
    assert re.search(r"^one control step\s+[\d.]+\s+100\.0%", out, flags=re.M)
    assert re.search(r"^speed line, control step / its physics: [\d.]+x \((within|over) the bound of 1\.4x; ", out,
                     flags=re.M)
