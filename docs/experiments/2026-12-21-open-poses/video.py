"""Record leaderboard episodes as the runner plays them (same agent, seed and mode) to MP4 files, 10 frames a second.

Usage: python video.py SUITE AGENT OUT_DIR EPISODE_NUMBER [...]   e.g. python video.py paper-table4 agent_aware . 00000
"""

import sys
from pathlib import Path

import gymnasium as gym
import imageio.v2 as imageio
import torch

import agent_aware_envs  # noqa: F401  (registers the ids)
import baselines
from leaderboard.suites import load_suite
from policies.episode import run_episode
from policies.policy import MPPIPolicy

FPS = 10


def record(suite_name: str, agent: str, out: Path, number: str) -> None:
    """Play episode ``SUITE/number`` and write ``out/SUITE-number-AGENT.mp4``; print its outcome."""
    spec = next(e for e in load_suite(suite_name).episodes if e.id == f"{suite_name}/{number}")
    env = gym.make(spec.env_id, render_mode="rgb_array", **spec.env_kwargs)
    base = env.unwrapped
    path = out / f"{suite_name}-{number}-{agent}.mp4"
    with imageio.get_writer(path, fps=FPS, codec="libx264") as writer:
        def frame():
            if int(base.elapsed_steps[0]) % (base.control_freq // FPS) == 0:
                writer.append_data(env.render()[0].cpu().numpy())

        policy = MPPIPolicy(baselines.make_agent(agent), env, closed_loop=spec.closed_loop, seed=spec.seed)
        result = run_episode(env, policy, spec.seed, agent, max_time_s=spec.max_time_s, on_step=frame)
    env.close()
    print(path, result.success, result.reason, result.interactions, result.motions, f"{result.time_s:.1f} s",
          flush=True)


if __name__ == "__main__":
    torch.set_num_threads(1)
    for number in sys.argv[4:]:
        record(sys.argv[1], sys.argv[2], Path(sys.argv[3]), number)
