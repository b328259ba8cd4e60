"""The leaderboard: frozen suites, the resumable runner (local and Ray), validation, tables, new agents."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import baselines
from aae.cli import main
from agent_aware_envs.objects.physics import preset
from leaderboard import tables
from leaderboard.outcome import EpisodeOutcome
from leaderboard.results import COMMITTED_DIR, UNDER_WAY_DIR, results_dir, validate, wilson_interval
from leaderboard.runner import _run_local, outcomes, read_result_file
from leaderboard.suites import (
    GENERATORS,
    SUITE_DIR,
    SUITE_JOINT_PHYSICS,
    SUITE_VERSION,
    load_suite,
    suite_versions,
    write_suites,
)

REPO = Path(__file__).resolve().parent.parent


def test_committed_suites_are_the_generators_output_and_carry_their_hash(tmp_path):
    for path in write_suites(tmp_path):
        assert path.read_text() == (SUITE_DIR / path.name).read_text(), f"{path.name}: regenerate the suites"
    assert set(tables.BUILDERS) == set(GENERATORS)  # every suite has its table
    sizes = {name: len(load_suite(name).episodes) for name in GENERATORS}
    assert sizes == {"smoke": 10, "paper-table1": 1000, "paper-table2": 1000, "paper-table3": 800, "paper-table4": 200,
                     "behaviour": 40}
    table1 = load_suite("paper-table1")
    assert [(e.task, e.category) for e in table1.limited(4)] == [
        ("open", "oven"), ("close", "oven"), ("open", "dishwasher"), ("close", "dishwasher")]
    assert all(not e.closed_loop and e.env_kwargs == {"protocol": "sample", "joint_physics": SUITE_JOINT_PHYSICS}
               for e in table1.episodes)
    ids = [e.id for name in GENERATORS for e in load_suite(name).episodes]
    seeds = [e.seed for name in GENERATORS for e in load_suite(name).episodes]
    assert len(set(ids)) == len(ids) and len(set(seeds)) == len(seeds) and min(seeds) >= 1_000_000
    drawers = [e for e in load_suite("paper-table3").episodes if e.joint_type == "prismatic"]
    assert len(drawers) == 400 and {e.category for e in drawers} == {"table"}
    # a hand-edited suite no longer matches its hash
    edited = json.loads((SUITE_DIR / "smoke.json").read_text())
    edited["episodes"][0]["seed"] += 1
    (tmp_path / "smoke.json").write_text(json.dumps(edited))
    with pytest.raises(ValueError, match="do not match its recorded hash"):
        load_suite("smoke", tmp_path)
    with pytest.raises(ValueError, match="unknown suite 'nope'; valid suites"):
        load_suite("nope")


def test_older_suite_versions_load_with_the_env_kwargs_they_ran_under():
    """Version 1 (kept beside its results) ran under the envs' default then; version 2 names its physics."""
    assert suite_versions() == [1, SUITE_VERSION] == [1, 2]
    old, new = load_suite("paper-table1", version=1), load_suite("paper-table1")
    assert old.version == 1 and new.version == 2 and old.hash != new.hash
    assert old.episodes[0].env_kwargs == {"protocol": "sample"}
    assert old.run_specs(1)[0]["env_kwargs"] == {"protocol": "sample", "joint_physics": "calibrated-balanced"}
    assert [s["seed"] for s in old.run_specs(10)] == [s["seed"] for s in new.run_specs(10)]
    assert old.joint_physics == "calibrated-balanced" and new.joint_physics == SUITE_JOINT_PHYSICS
    with pytest.raises(ValueError, match="no version 7; versions: \\[1, 2\\]"):
        load_suite("smoke", version=7)
    for path in sorted(results_dir(1).glob("*/*.jsonl")):  # the version-1 results validate against version 1
        header, _ = validate(path)
        assert "suite_version" not in header


def test_a_suites_joint_types_are_the_objects_its_episodes_build():
    import gymnasium as gym

    for spec in [e for e in load_suite("paper-table3").episodes if e.category == "table"][:2] + [
            e for e in load_suite("paper-table3").episodes if e.category == "table" and e.joint_type == "revolute"][:1]:
        env = gym.make(spec.env_id, **spec.env_kwargs)
        env.reset(seed=spec.seed)
        assert env.unwrapped.object_spec.joint.type == spec.joint_type
        env.close()


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    """The ``random`` agent on the first 2 episodes of smoke with the local backend, two workers."""
    out = tmp_path_factory.mktemp("local")
    main(["leaderboard", "run", "--agent", "random", "--suite", "smoke", "--limit", "2", "--workers", "2",
          "--out", str(out)])
    return out / "smoke" / "random.jsonl"


def test_smoke_run_then_table_then_validate_and_the_same_run_again_gives_the_same_outcomes(smoke_run, tmp_path, capsys):
    header, episodes = validate(smoke_run)
    assert (header["agent"] == "random" and header["agent_version"] == baselines.agent_version("random")
            and header["suite_hash"] == load_suite("smoke").hash)
    assert header["commit"] and header["packages"]["sapien"] == "3.0.3" and header["machine"]["cpus"] >= 1
    assert header["format"] == 3 and header["numerics"]["cpu"] and "torch_capability" in header["numerics"]
    assert header["suite_version"] == SUITE_VERSION and header["env_overrides"] == {}
    assert header["joint_physics"] == {preset(SUITE_JOINT_PHYSICS).name: {
        joint: preset(SUITE_JOINT_PHYSICS).for_joint(joint).as_json() for joint in ("revolute", "prismatic")}}
    assert len(episodes) == 2 and all(e.error is None and e.sim_s <= 12.0 + 1e-6 for e in episodes)
    main(["leaderboard", "table", "--suite", "smoke", "--results", str(smoke_run.parent.parent)])
    out = capsys.readouterr().out
    assert f"random v{header['agent_version']} (" in out and "first 2" in out and "%" in out
    main(["leaderboard", "validate", str(smoke_run)])
    assert f"valid (random {header['agent_version']} on smoke v2, first 2 episodes: 2)" in capsys.readouterr().out
    main(["leaderboard", "run", "--agent", "random", "--suite", "smoke", "--limit", "1", "--out", str(tmp_path)])
    again = outcomes(read_result_file(tmp_path / "smoke" / "random.jsonl")[1])
    assert len(again) == 1 and again == {key: value for key, value in outcomes(episodes).items() if key in again}
    # a file of another version of the agent is not resumed
    older = tmp_path / "smoke" / "random.jsonl"
    older.write_text(older.read_text().replace(f'"agent_version": "{header["agent_version"]}"', '"agent_version": "0"',
                                               1))
    with pytest.raises(SystemExit, match="aae leaderboard run: error: .*agent_version='0', not"):
        main(["leaderboard", "run", "--agent", "random", "--suite", "smoke", "--limit", "2", "--out", str(tmp_path)])


def test_a_replay_on_the_same_machine_is_identical_and_says_what_ran_each(smoke_run, tmp_path, capsys):
    main(["leaderboard", "replay", str(smoke_run), "--episodes", "1"])
    out = capsys.readouterr().out
    assert "smoke/00000: identical" in out and "1 episodes replayed: 1 identical, 0 same outcome, 0 different" in out
    assert f"recorded: commit {read_result_file(smoke_run)[0]['commit'][:12]}" in out and "replayed: commit" in out
    # an older file, without its numerics, replays too and says so
    header, episodes = read_result_file(smoke_run)
    old = tmp_path / "old.jsonl"
    old_header = {k: v for k, v in header.items() if k != "numerics"} | {"format": 1}
    old.write_text("".join(json.dumps(line) + "\n" for line in [dict(header=old_header),
                                                                 *(dict(episode=e.to_json()) for e in episodes)]))
    validate(old)
    first = next(e.to_json() for e in episodes if e.id == "smoke/00000")  # a replay takes the suite's first episodes
    other = dict(first, success=not first["success"], reason="time out")
    old.write_text(old.read_text().replace(json.dumps(dict(episode=first)), json.dumps(dict(episode=other))))
    main(["leaderboard", "replay", str(old), "--episodes", "1"])
    out = capsys.readouterr().out
    assert "smoke/00000: different" in out and "CPU and code paths not recorded (a format 1 file)" in out


def test_a_run_resumed_under_other_numerics_adds_them_to_its_header(smoke_run, tmp_path):
    copy = tmp_path / "smoke" / "random.jsonl"
    copy.parent.mkdir()
    header, episodes = read_result_file(smoke_run)
    elsewhere = dict(header["numerics"], cpu="another CPU")
    lines = [dict(header=dict(header, numerics=elsewhere)), *(dict(episode=e.to_json()) for e in episodes[:1])]
    copy.write_text("".join(json.dumps(line) + "\n" for line in lines))
    from leaderboard.runner import _open_result_file, make_header

    # what `run` does on resuming, before its next episode
    finished = _open_result_file(copy, make_header("random", {}, load_suite("smoke"), header["limit"]))
    resumed, again = validate(copy, complete=False)
    assert resumed["numerics"]["cpu"] == "another CPU" and resumed["resumed_numerics"] == [header["numerics"]]
    assert finished == {episodes[0].id} and again == episodes[:1]


@pytest.mark.slow
def test_the_ray_backend_gives_the_local_outcomes(smoke_run, tmp_path):
    pytest.importorskip("ray")
    main(["leaderboard", "run", "--agent", "random", "--suite", "smoke", "--workers", "2", "--backend", "ray",
          "--limit", "2", "--out", str(tmp_path)])
    _, ray_episodes = validate(tmp_path / "smoke" / "random.jsonl")
    ray, local = outcomes(ray_episodes), outcomes(read_result_file(smoke_run)[1])
    assert len(ray) == 2 and ray == {key: local[key] for key in ray}


def test_killed_mid_way_and_restarted_holds_every_episode_once(tmp_path):
    command = [sys.executable, "-m", "aae", "leaderboard", "run", "--agent", "random", "--suite",
               "smoke", "--limit", "2", "--out", str(tmp_path)]
    path = tmp_path / "smoke" / "random.jsonl"
    run = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 300
    while time.time() < deadline and not (path.exists() and path.read_text().count("\n") >= 2):
        time.sleep(0.05)
    os.killpg(run.pid, signal.SIGKILL)  # mid-way: one episode written, one not
    run.wait()
    assert path.read_text().count("\n") == 2
    with open(path, "a") as handle:  # as if killed in the middle of writing a line
        handle.write('{"episode": {"id": "smoke/0000')
    subprocess.run(command, check=True, timeout=600, capture_output=True)
    header, episodes = validate(path)
    assert header["limit"] == 2 and sorted(e.id for e in episodes) == [f"smoke/{i:05d}" for i in range(2)]


def crash_on_second(spec: dict, agent: str, agent_kwargs: dict) -> EpisodeOutcome:
    """An episode function whose worker process dies on smoke/00001 (a segfault, say)."""
    if spec["id"] == "smoke/00001":
        os._exit(3)
    return EpisodeOutcome(spec["id"], True, 0.0)


def test_a_crashed_worker_fails_its_episode_and_the_run_goes_on():
    from dataclasses import asdict

    todo = [asdict(e) for e in load_suite("smoke").limited(4)]
    lines = []
    _run_local(todo, "random", {}, 2, lines.append, episode=crash_on_second)
    by_id = {line.id: line for line in lines}
    assert sorted(by_id) == [f"smoke/{i:05d}" for i in range(4)]
    assert by_id["smoke/00001"].error == "worker crashed (exit code 3)" and not by_id["smoke/00001"].success
    assert all(by_id[f"smoke/{i:05d}"].success for i in (0, 2, 3))


def _result_file(path: Path, suite: str, episodes: list[dict], limit=None, suite_hash=None, agent="random") -> Path:
    header = dict(format=3, agent=agent, agent_version="1", agent_kwargs={}, suite=suite, suite_version=SUITE_VERSION,
                  suite_hash=suite_hash or load_suite(suite).hash, limit=limit, env_overrides={})
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(json.dumps(x) for x in [dict(header=header)] + [dict(episode=e) for e in episodes])
                    + "\n")
    return path


def _episode(i: int, success: bool) -> dict:
    return dict(id=f"paper-table2/{i:05d}", success=success, wall_s=1.0, error=None, sim_s=30.0, reached=[True],
                interactions=1, motions=1)


def test_validate_rejects_a_foreign_hash_and_duplicate_missing_or_foreign_episodes(tmp_path, capsys):
    good = _result_file(tmp_path / "a.jsonl", "paper-table2", [_episode(i, True) for i in range(3)], limit=3)
    assert len(validate(good)[1]) == 3
    cases = {
        "suite hash 'feed' differs": dict(episodes=[_episode(i, True) for i in range(3)], suite_hash="feed"),
        "1 duplicate episodes": dict(episodes=[_episode(0, True), _episode(0, True), _episode(1, True),
                                               _episode(2, True)]),
        "1 missing episodes: ['paper-table2/00002']": dict(episodes=[_episode(0, True), _episode(1, True)]),
        "1 episodes not in the suite's first 3": dict(episodes=[_episode(i, True) for i in (0, 1, 2, 7)]),
        "episode 'paper-table2/00001' lacks ['wall_s']": dict(episodes=[
            _episode(0, True), {k: v for k, v in _episode(1, True).items() if k != "wall_s"}, _episode(2, True)]),
        "episode 'paper-table2/00002' has unknown fields ['colour']": dict(episodes=[
            _episode(0, True), _episode(1, True), dict(_episode(2, True), colour="red")]),
    }
    for message, case in cases.items():
        path = _result_file(tmp_path / "b.jsonl", "paper-table2", case["episodes"], 3, case.get("suite_hash"))
        with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
            validate(path)
    under_way = _result_file(tmp_path / "c.jsonl", "paper-table2", [_episode(0, True)], 3)
    with pytest.raises(SystemExit, match="invalid: .*missing episodes"):
        main(["leaderboard", "validate", str(under_way)])
    # a run still going: its episodes so far are checked, the rest may be missing
    main(["leaderboard", "validate", str(under_way), "--under-way"])
    assert capsys.readouterr().out.endswith("first 3 episodes: 1 of 3 so far)\n")
    with pytest.raises(SystemExit, match="invalid: .*1 duplicate episodes"):
        main(["leaderboard", "validate", "--under-way", str(_result_file(
            tmp_path / "d.jsonl", "paper-table2", [_episode(0, True), _episode(0, True)], 3))])


def test_wilson_intervals():
    low, high = wilson_interval(0, 10)
    assert low == 0.0 and high == pytest.approx(0.2775, abs=1e-4)
    assert wilson_interval(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    assert wilson_interval(10, 10)[1] == pytest.approx(1.0) and all(math.isnan(v) for v in wilson_interval(0, 0))
    intervals = [(k / n, wilson_interval(k, n)) for n in range(1, 401) for k in range(n + 1)]
    assert all(low <= rate <= high for rate, (low, high) in intervals)


def test_tables_count_each_cell_and_put_the_papers_numbers_beside(tmp_path, capsys):
    suite = load_suite("paper-table2")
    # the first 8 episodes: two per (task, mode) cell; successes on the open ones only
    episodes = [_episode(i, suite.episodes[i].task == "open") for i in range(8)]
    _result_file(tmp_path / "paper-table2" / "random.jsonl", "paper-table2", episodes, limit=8)
    table = tables.suite_table("paper-table2", [("mine", tmp_path)])
    rows = {tuple(r[:2]): r for r in table.rows}
    closed = rows[("closed loop", "random v1 (mine, first 8)")]
    assert closed[2] == "100.0% [34.2, 100.0] (n=2)" and closed[3] == "-" and closed[4] == "0.0% [0.0, 65.8] (n=2)"
    assert (rows[("closed loop", "(paper) Agent-aware")][3] == "88.6%"
            and rows[("fixed pose", "(paper) EE-aware")][5] == "44.1%")
    main(["leaderboard", "html", "--out", str(tmp_path / "page"), "--results", str(tmp_path)])
    page = (tmp_path / "page" / "index.html").read_text()
    assert "Table II" in page and "88.6%" in page and (tmp_path / "page" / "paper-table2.png").stat().st_size > 5_000
    # a run under way shows its progress; a file of another suite version is refused
    _result_file(tmp_path / "paper-table1" / "random.jsonl", "paper-table1", [
        dict(_episode(0, True), id="paper-table1/00000"),
        dict(_episode(1, True), id="paper-table1/00001", reached=[False])],
        limit=4)
    table1 = tables.suite_table("paper-table1", [("mine", tmp_path)])
    assert table1.header[1:5] == ["open s. success r.", "paper open s. success r.", "open s. reach r.",
                                  "paper open s. reach r."]
    one = next(r for r in table1.rows if r[0].startswith("random"))
    assert one[0] == "random v1 (mine, first 4, 2 of 4 done)" and one[1] == "100.0% [20.7, 100.0] (n=1)"
    assert one[2:5] == ["15.5%", "100.0% [20.7, 100.0]", "68.5%"]
    # a door knocked 5 deg while the pose was never reached is no sample success
    assert one[5].startswith("0.0%") and one[7].startswith("0.0%") and one[6:9:2] == ["21.0%", "61.5%"]
    # the paper's agents without a result: one row each, both tasks, "-" where the paper has no number
    paper = {r[0]: r[1:] for r in table1.rows if r[0].startswith("(paper)")}
    assert paper["(paper) EE-aware + IK check"] == ["-", "-", "-", "-", "-", "51.7%", "-", "65.0%"]
    assert paper["(paper) Agent-aware"] == ["-", "92.1%", "-", "99.9%", "-", "76.1%", "-", "92.0%"]
    _result_file(tmp_path / "paper-table3" / "random.jsonl", "paper-table3", [], suite_hash="feed")
    with pytest.raises(SystemExit, match="error: .*suite hash 'feed' differs"):
        main(["leaderboard", "table", "--suite", "paper-table3", "--results", str(tmp_path)])
    four = tables.suite_table("paper-table4", [("mine", tmp_path)])
    assert four.rows[-1] == ["(paper) Agent-aware, sim", "100%", "50 ± 52", "2.0 ± 1.6", "1.0 ± 0.2",
                             "93%", "39 ± 29", "1.9 ± 1.2", "1.2 ± 0.5"]
    # time, interactions and motions are those of the successes: two opens (one failed), two closes
    runs = [dict(_episode(i, i != 2), id=f"paper-table4/{i:05d}", sim_s=10.0 * (i + 1), interactions=i + 1)
            for i in range(4)]
    _result_file(tmp_path / "t4" / "paper-table4" / "agent_aware.jsonl", "paper-table4", runs, limit=4,
                 agent="agent_aware")
    measured = tables.suite_table("paper-table4", [("mine", tmp_path / "t4")]).rows[0]
    assert measured == ["agent_aware v1 (mine, first 4)", "50.0% [9.5, 90.5] (n=2)", "10.0 ± 0.0", "1.0 ± 0.0",
                        "1.0 ± 0.0", "100.0% [34.2, 100.0] (n=2)", "30.0 ± 10.0", "3.0 ± 1.0", "1.0 ± 0.0"]
    # each agent with a paper row stands beside it; VAT-Mart's (one trajectory, never re-planned) beside fixed pose
    three = load_suite("paper-table3")
    _result_file(tmp_path / "vat" / "paper-table3" / "vat_mart.jsonl", "paper-table3",
                 [dict(_episode(i, False), id=three.episodes[i].id) for i in range(8)], limit=8, agent="vat_mart")
    rows = {tuple(r[:2]): r for r in tables.suite_table("paper-table3", [("mine", tmp_path / "vat")]).rows}
    assert rows[("fixed pose", "vat_mart v1 (mine, first 8)")][3:10:2] == ["36.5%", "14.3%", "38.3%", "31.1%"]
    assert rows[("closed loop", "vat_mart v1 (mine, first 8)")][3:10:2] == ["-"] * 4
    assert not any("(paper) VAT-Mart" in name for _, name in rows)
    _result_file(tmp_path / "ik" / "paper-table1" / "ee_aware_ik.jsonl", "paper-table1",
                 [dict(_episode(i, False), id=f"paper-table1/{i:05d}") for i in range(2)], limit=2, agent="ee_aware_ik")
    one = {r[0]: r for r in tables.suite_table("paper-table1", [("mine", tmp_path / "ik")]).rows}
    assert one["ee_aware_ik v1 (mine, first 2)"][2:9:2] == ["-", "-", "51.7%", "65.0%"]
    assert "(paper) EE-aware + IK check" not in one


def test_an_entry_point_agent_is_listed_and_runs_on_smoke(tmp_path, capsys):
    import tomllib

    import baselines

    project = tomllib.loads((REPO / "tests" / "example_agent" / "pyproject.toml").read_text())["project"]
    expected = f"{project['name']} {project['version']}"  # its version is its distribution's
    assert "centre_push" in baselines.list_agents(), "scripts/setup.sh installs tests/example_agent"
    assert baselines.agent_version("centre_push") == expected
    main(["leaderboard", "run", "--agent", "centre_push", "--suite", "smoke", "--limit", "1",
          "--out", str(tmp_path)])
    header, episodes = validate(tmp_path / "smoke" / "centre_push.jsonl")
    assert header["agent_version"] == expected
    assert len(episodes) == 1 and all(e.error is None for e in episodes)
    assert all(len(e.reached) >= 1 for e in episodes)  # it proposed poses, the controller went for them


def test_the_readme_table_is_the_committed_results(tmp_path, capsys, monkeypatch):
    text = (REPO / "README.md").read_text()
    section = text.split(tables.README_START, 1)[1].split(tables.README_END, 1)[0]
    assert section.strip() == tables.readme_section().strip(), "run: aae leaderboard readme"
    main(["leaderboard", "readme", "--readme", str(REPO / "README.md")])
    assert f"{REPO / 'README.md'} already up to date" in capsys.readouterr().out
    # by default, the README.md of the directory it runs in
    monkeypatch.chdir(tmp_path)
    (tmp_path / "README.md").write_text(f"{tables.README_START}\n{tables.README_END}\n")
    main(["leaderboard", "readme"])
    assert ("README.md updated" in capsys.readouterr().out
            and tables.readme_section() in (tmp_path / "README.md").read_text())
    page = tmp_path / "page.md"
    page.write_text(f"intro\n{tables.README_START}\nold\n{tables.README_END}\noutro\n")
    assert tables.update_readme(page) and not tables.update_readme(page)
    assert page.read_text() == f"intro\n{tables.README_START}\n{tables.readme_section()}\n{tables.README_END}\noutro\n"
    page.write_text("no markers")
    with pytest.raises(ValueError, match="lacks the markers"):
        tables.update_readme(page)
    committed = sorted(tables.COMMITTED_DIR.rglob("*.jsonl"))  # every version's
    assert committed and all(validate(path) for path in committed)  # whole runs only


@pytest.mark.parametrize("path", sorted(UNDER_WAY_DIR.glob("*/*.jsonl")),
                         ids=lambda path: path.parent.name + "/" + path.stem)
def test_a_committed_run_under_way_is_valid_so_far_and_unfinished(path):
    header, episodes = validate(path, complete=False)
    wanted = len(load_suite(header["suite"]).limited(header["limit"]))
    assert 0 < len(episodes) < wanted  # a finished run belongs in results/
    assert not (COMMITTED_DIR / path.parent.name / path.name).exists()
    # the tables read it by default, labelled with its progress
    labels = [result.label for result in tables.load_results(header["suite"])]
    assert any(label.startswith(f"{header['agent']} v{header['agent_version']} (under way")
               and label.endswith(f" of {wanted} done)") for label in labels)


def test_a_run_under_another_joint_physics_is_recorded_as_a_variant_and_never_mixed(tmp_path):
    from leaderboard.runner import _open_result_file, make_header

    suite = load_suite("smoke")
    header = make_header("random", {}, suite, 2, dict(joint_physics="calibrated"))
    assert header["env_overrides"] == dict(joint_physics="calibrated")
    assert list(header["joint_physics"]) == ["calibrated-balanced"]
    path = tmp_path / "smoke" / "random.jsonl"
    assert _open_result_file(path, header) == set()
    with pytest.raises(ValueError, match="env_overrides"):  # resumed under the suite's own physics
        _open_result_file(path, make_header("random", {}, suite, 2))
    with pytest.raises(ValueError, match="a variant of the suite, not one of its results"):
        validate(path, complete=False)
    with pytest.raises(SystemExit, match="aae leaderboard run: error: unknown joint_physics 'heavy'; valid presets"):
        main(["leaderboard", "run", "--agent", "random", "--suite", "smoke", "--joint-physics", "heavy",
              "--out", str(tmp_path)])


def test_every_committed_result_file_reads_as_typed_outcomes_that_write_back_its_lines():
    from leaderboard.results import COMMITTED_DIR, UNDER_WAY_DIR

    files = sorted(COMMITTED_DIR.rglob("*.jsonl")) + sorted(UNDER_WAY_DIR.rglob("*.jsonl"))
    formats = set()
    for path in files:
        header, episodes = read_result_file(path)
        formats.add(header["format"])
        lines = [json.loads(line)["episode"] for line in path.read_text().splitlines()[1:]]
        # every line is an EpisodeOutcome, and writes back as it was read (format 1, 2 and 3 alike)
        assert [e.to_json() for e in episodes] == lines, path
    assert len(files) >= 20 and formats >= {2, 3}
