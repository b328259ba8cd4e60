"""Run one episode of an ``MPPIPolicy`` in a task env and report what happened.

The env decides success (its protocol); the policy's scheduler supplies the
counts of the paper's tables (interactions, motions, reached proposals, time).
The episode ends when the env terminates or truncates, when the scheduler is
done (target reached, poses or interactions used up), or when the caller's ``stop``
hook says so (the pose module's collection ends its interaction window that way).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

from policies.scheduler import Phase


@dataclass
class EpisodeResult:
    """One finished episode.

    Attributes:
        env_id, seed, protocol, agent: what ran.
        success: the env's protocol success at the end.
        joint_type: "revolute" or "prismatic".
        start, target, final: object joint values (rad or m).
        interactions, motions: the scheduler's counts.
        reached: per proposed pose, whether the controller reached it.
        time_s: simulated time; wall_s: wall-clock time.
        reason: why the episode stopped: the scheduler's reason ("interactions used up", "no pose: ...", ...)
            or the env's ("target reached", "physics check failed", "time out").
        history: per control step: time, object value, phase, best rollout cost.
    """

    env_id: str
    seed: int
    protocol: str
    agent: str
    success: bool
    joint_type: str
    start: float
    target: float
    final: float
    interactions: int
    motions: int
    reached: list[bool]
    time_s: float
    wall_s: float
    reason: str
    history: list[dict] = field(default_factory=list, repr=False)

    @property
    def reach_rate(self) -> float:
        """Reached proposals / proposals (the paper's sample reach rate, per episode); nan without proposals."""
        return sum(self.reached) / len(self.reached) if self.reached else math.nan

    def summary(self) -> dict:
        """The result without its history (one JSON line)."""
        out = asdict(self)
        out.pop("history")
        return out


def run_episode(env, policy, seed: int, agent: str = "", max_time_s: float | None = None,
                on_step: Callable[[], None] | None = None,
                stop: Callable[[float], str | None] | None = None) -> EpisodeResult:
    """Reset ``env`` with ``seed``, act with ``policy`` until the episode ends, return its result.

    See :func:`run_policy` for the arguments.
    """
    obs, info = env.reset(seed=seed)
    return run_policy(env, policy, obs, info, seed, agent, max_time_s, on_step, stop)


def run_policy(env, policy, obs, info, seed: int, agent: str = "", max_time_s: float | None = None,
               on_step: Callable[[], None] | None = None,
               stop: Callable[[float], str | None] | None = None) -> EpisodeResult:
    """Act with ``policy`` in ``env``, reset with ``seed`` to ``obs`` and ``info``, until the episode ends.

    Args:
        env: the task env.
        policy: an :class:`~policies.policy.MPPIPolicy` for it.
        obs: the observation the reset returned (or the observation after the caller set the scene up further).
        info: the info the reset returned.
        seed: the reset's seed, for the result.
        agent: the agent's name, for the result.
        max_time_s: end the episode after this much simulated time (reason ``time cap``).
        on_step: called now and after every step (e.g. to record video frames).
        stop: called after every step with the simulated time (s); a reason it returns ends the episode.
    """
    policy.reset(obs, info)
    view = policy.view
    if on_step is not None:
        on_step()
    start_wall = time.perf_counter()
    while True:
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        if on_step is not None:
            on_step()
        time_s = float(view.elapsed_steps()) / view.control_freq
        capped = max_time_s is not None and time_s >= max_time_s
        stopped = None if stop is None else stop(time_s)
        if bool(terminated[0]) or bool(truncated[0]) or capped or stopped or policy.scheduler.phase is Phase.DONE:
            break
    final = float(info["object_qpos"][0])
    # the env ends an episode on success, or when its physics check fails (a task the scheduler ended keeps its reason)
    terminated_reason = "target reached" if bool(info["success"][0]) else "physics check failed"
    reason = (terminated_reason if bool(terminated[0]) else "time out" if bool(truncated[0])
              else "time cap" if capped else stopped or "time cap")
    policy.scheduler.finish(time_s, final, reason)
    report = policy.report
    return EpisodeResult(
        env_id=view.env_id, seed=seed, protocol=view.protocol, agent=agent, success=bool(info["success"][0]),
        joint_type=view.object_model.spec.joint.type,
        start=float(info["start_qpos"][0]), target=float(info["target_qpos"][0]), final=final,
        interactions=report.interactions, motions=report.motions, reached=list(report.reached),
        time_s=time_s, wall_s=time.perf_counter() - start_wall, reason=report.reason, history=list(policy.history),
    )
