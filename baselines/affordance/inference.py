"""Poses from a trained pose module, and the agents that use it.

:class:`AffordanceModel` ranks a cloud's movable points by actionability, draws many
orientation proposals at the best ones and keeps, per point, the proposal the
affordance head scores highest (paper Section IV-A, test time). The ``agent_aware``
and ``ee_aware`` agents are this with a checkpoint trained on full-robot or on
floating-finger data.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from agent_aware_envs.protocols import TASKS
from baselines.affordance.network import NOISE_SIZE, network_from_config, normalize_cloud, point_context
from baselines.registry import register_agent
from policies.poses import InteractionPose, NoPoseError, ProposalContext

CHECKPOINT_DIR = Path(__file__).with_name("checkpoints")
"""Where the shipped checkpoints live (``{agent}-{task}.pt`` and ``.md``)."""


def shipped_checkpoint(agent: str, task: str, directory: str | Path | None = None) -> Path | None:
    """The checkpoint of ``agent`` for ``task`` ("open" or "close") in ``directory``, or None when there is none.

    ``directory`` defaults to :data:`CHECKPOINT_DIR`.
    """
    if task not in TASKS:
        raise ValueError(f"task must be one of {TASKS}, got {task!r}")
    path = Path(CHECKPOINT_DIR if directory is None else directory) / f"{agent}-{task}.pt"
    return path if path.is_file() else None


def fed_points(movable_mask: np.ndarray, points: int, rng: np.random.Generator) -> np.ndarray:
    """Indices (``points``,) of the cloud points a network is fed: a uniform draw that holds a movable point.

    A movable part that fills only a sliver of the view can be missed by the draw; its points then take the draw's
    first places (all of them, up to ``points``), so the networks always have points to score.
    ``movable_mask`` (N,) must hold at least one True.
    """
    size = len(movable_mask)
    fed = rng.choice(size, size=points, replace=size < points)
    if not movable_mask[fed].any():
        movable = np.flatnonzero(movable_mask)
        taken = rng.permutation(movable)[:points]
        fed[: len(taken)] = taken
    return fed


def quaternion_to_rotation(quaternion: torch.Tensor) -> torch.Tensor:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) (w, x, y, z)."""
    w, x, y, z = quaternion.unbind(-1)
    return torch.stack([
        torch.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        torch.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        torch.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


class AffordanceModel:
    """A trained network at test time.

    Args:
        network: the trained :class:`~baselines.affordance.network.AffordanceNetwork`.
        points: cloud size fed to the encoder (the object's returns are drawn down to it).
        orientations: proposals drawn per candidate point.
        standoff: the tip's distance off the surface (m), as the collected poses had it.
    """

    def __init__(self, network, points: int = 4096, orientations: int = 100, standoff: float = 0.01):
        self.network = network.eval()
        self.points, self.orientations, self.standoff = points, orientations, standoff

    @classmethod
    def load(cls, path, **kwargs) -> AffordanceModel:
        """From a training checkpoint (``torch.load(weights_only=True)``)."""
        state = torch.load(path, weights_only=True)
        if state.get("kind", "pose_module") != "pose_module":
            raise ValueError(f"{path} holds {state['kind']} networks, "
                             "not a pose module (aae train --model pose_module)")
        network = network_from_config(state["network"])
        network.load_state_dict(state["weights"])
        return cls(network, points=state["training"]["points"], **kwargs)

    @torch.inference_mode()
    def score(self, cloud: dict, task: float, rng: np.random.Generator):
        """Actionability of the movable points of ``cloud`` (``xyz``, ``normal``, ``movable_mask``).

        Returns (the points' indices into the cloud (P,), their scores (P,)), plus the encoder's context at every fed
        point.
        """
        movable = np.flatnonzero(cloud["movable_mask"])
        if len(movable) == 0:
            raise ValueError("the cloud shows none of the movable part: no pose to propose")
        fed = fed_points(np.asarray(cloud["movable_mask"]), self.points, rng)
        xyz, _, _ = normalize_cloud(torch.as_tensor(np.asarray(cloud["xyz"])[fed], dtype=torch.float32)[None])
        on_part = np.flatnonzero(np.asarray(cloud["movable_mask"])[fed])
        context = point_context(self.network, xyz, torch.as_tensor(on_part)[None], torch.tensor([float(task)]))[0]
        return fed[on_part], self.network.actionability_score(context).numpy(), context

    @torch.inference_mode()
    def best_poses(self, cloud: dict, task: float, n: int = 1,
                   rng: np.random.Generator | None = None) -> list[InteractionPose]:
        """``n`` poses, best first: the ``n`` most actionable movable points, each with its best orientation.

        Each point gets the best of ``orientations`` proposals by the affordance head. ``task``: the signed task
        distance (o* - o) / joint range (positive opens), the network's form of the target.
        """
        rng = np.random.default_rng(0) if rng is None else rng
        index, actionability, context = self.score(cloud, task, rng)
        best = np.argsort(-actionability)[:n]
        poses = self._oriented(cloud, index[best], context[best], rng, pick=None)
        return sorted(poses, key=lambda pose: -pose.score)

    @torch.inference_mode()
    def sample_poses(self, cloud: dict, task: float, n: int, rng: np.random.Generator) -> list[InteractionPose]:
        """``n`` poses in the order a feasibility filter tries them: :meth:`best_poses`' first, then sampled ones.

        The first is the best pose (the same as ``best_poses(cloud, task, 1, rng)`` gives from the same generator
        state). Each further one is a point drawn with probability proportional to its actionability, with an
        orientation drawn among that point's ``orientations`` proposals with probability proportional to the
        affordance head's score.
        """
        index, actionability, context = self.score(cloud, task, rng)
        best = int(np.argsort(-actionability)[0])
        poses = self._oriented(cloud, index[[best]], context[[best]], rng, pick=None)
        if n > 1:
            weights = np.clip(actionability.astype(float), 1e-6, None)
            drawn = rng.choice(len(index), size=n - 1, p=weights / weights.sum())
            poses += self._oriented(cloud, index[drawn], context[drawn], rng, pick="sampled")
        return poses

    def _oriented(self, cloud: dict, points: np.ndarray, context: torch.Tensor, rng: np.random.Generator,
                  pick: str | None) -> list[InteractionPose]:
        """A pose at each cloud point of ``points`` (P,) with its encoder context (P, C), in that order.

        Each point's orientation is one of ``orientations`` proposals: the best-scored one (``pick=None``), or one
        drawn with probability proportional to its score (``pick="sampled"``).
        """
        noise = torch.as_tensor(rng.standard_normal((len(points), self.orientations, NOISE_SIZE)), dtype=torch.float32)
        repeated = context[:, None].expand(-1, self.orientations, -1)
        quaternions = self.network.propose_orientations(repeated, noise)
        scores = torch.sigmoid(self.network.affordance_logit(repeated, quaternions))
        if pick is None:
            chosen = scores.argmax(-1)
        else:
            weights = scores.double().numpy() + 1e-12
            chosen = torch.as_tensor([rng.choice(self.orientations, p=w / w.sum()) for w in weights])
        rows = torch.arange(len(points))
        rotations = quaternion_to_rotation(quaternions[rows, chosen]).numpy().astype(float)
        poses = []
        for k, i in enumerate(points):
            point, normal = np.asarray(cloud["xyz"][i], float), np.asarray(cloud["normal"][i], float)
            poses.append(InteractionPose(point + normal * self.standoff, rotations[k],
                                         score=float(scores[k, chosen[k]])))
        return poses


def observed_task(context: ProposalContext) -> tuple[dict, float]:
    """The cloud the robot's camera sees now and the signed task distance (o* - o) / joint range (positive opens).

    Raises :class:`~policies.poses.NoPoseError` where the cloud shows none of the movable part.
    """
    cloud = context.observe_cloud()
    if not np.any(cloud["movable_mask"]):
        raise NoPoseError("the cloud shows none of the movable part")
    model = context.object_model
    return cloud, (context.target - model.qpos) / (model.limits[1] - model.limits[0])


class AffordanceAgent:
    """Poses from an :class:`AffordanceModel` on the cloud the robot's camera observes when asked.

    Args:
        checkpoint: one checkpoint for every task, or None for the shipped pair (``{name}-open.pt`` and
            ``{name}-close.pt`` in :data:`CHECKPOINT_DIR`), picked by the task's
            direction at each proposal.
        orientations: orientation proposals drawn per candidate point.
    """

    name = ""
    """The agent's registered name, and the stem of its shipped checkpoints."""
    robot_data = ""
    """The robot whose interactions its training data holds, for error messages."""

    def __init__(self, checkpoint=None, orientations: int = 100):
        if checkpoint is None:
            paths = {task: shipped_checkpoint(self.name, task) for task in TASKS}
            if None in paths.values():
                missing = [f"{self.name}-{task}.pt" for task, path in paths.items() if path is None]
                raise ValueError(f"agent {self.name!r} needs checkpoint=PATH "
                                 f"(a pose module trained on {self.robot_data} data; see aae train) "
                                 f"or the shipped {', '.join(missing)} in {CHECKPOINT_DIR}")
            self.models = {task: AffordanceModel.load(path, orientations=orientations) for task, path in paths.items()}
        else:
            model = AffordanceModel.load(checkpoint, orientations=orientations)
            self.models = dict.fromkeys(TASKS, model)

    def model_for(self, task: float) -> AffordanceModel:
        """The model for a signed task distance (positive opens)."""
        return self.models["open" if task > 0 else "close"]

    def propose(self, observation, context: ProposalContext) -> list[InteractionPose]:
        """The best pose on the cloud the robot's camera sees now.

        Raises :class:`~policies.poses.NoPoseError` where that cloud shows none of the movable part.
        """
        cloud, task = observed_task(context)
        return self.model_for(task).best_poses(cloud, task, n=1, rng=context.rng)


@register_agent("agent_aware", version="2")
class AgentAwareProposer(AffordanceAgent):
    """The paper's agent-aware agent: a pose module trained on full-robot interactions.

    Version 2 ships the pair; version 1 had the opening checkpoint alone.
    """

    name, robot_data = "agent_aware", "full-robot (mobile_panda_finger)"


@register_agent("ee_aware")
class EndEffectorAwareProposer(AffordanceAgent):
    """The end-effector-aware baseline: a pose module trained on floating-finger interactions."""

    name, robot_data = "ee_aware", "floating-finger"
