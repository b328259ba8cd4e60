"""Trajectories from trained VAT-Mart networks, and the agent that proposes them.

At test time, as VAT-Mart does: the movable point of the observed cloud with the
highest actionability, the best-scored of ``proposals`` decoded trajectories there,
executed open loop by the robot (the policy tracks the start pose, then each waypoint
in turn, and never re-plans).
"""

from __future__ import annotations

import numpy as np
import torch

from baselines.affordance.inference import CHECKPOINT_DIR, fed_points, observed_task
from baselines.affordance.network import normalize_cloud
from baselines.registry import register_agent
from baselines.vatmart.network import VatMartNetwork, network_from_config, orientation_from_columns
from baselines.vatmart.trajectory import WAYPOINTS, waypoint_poses
from policies.poses import InteractionPose, ProposalContext


class VatMartModel:
    """Trained VAT-Mart networks at test time.

    Args:
        network: the trained :class:`~baselines.vatmart.network.VatMartNetwork`.
        points: cloud size fed to the encoder.
        proposals: trajectories decoded at the chosen point (VAT-Mart: 100).
        standoff: the tip's distance off the surface (m), as the collected trajectories started.
    """

    def __init__(self, network: VatMartNetwork, points: int = 4096, proposals: int = 100, standoff: float = 0.01):
        self.network = network.eval()
        self.points, self.proposals, self.standoff = points, proposals, standoff

    @classmethod
    def load(cls, path, **kwargs) -> VatMartModel:
        """From a ``aae train --model vatmart`` checkpoint (``torch.load(weights_only=True)``)."""
        state = torch.load(path, weights_only=True)
        if state.get("kind") != "vatmart":
            raise ValueError(f"{path} holds a {state.get('kind', 'pose_module')} checkpoint, not VAT-Mart networks "
                             "(aae train --model vatmart)")
        network = network_from_config(state["network"])
        network.load_state_dict(state["weights"])
        return cls(network, points=state["training"]["points"], **kwargs)

    @torch.inference_mode()
    def best_trajectory(self, cloud: dict, task: float, rng: np.random.Generator) -> InteractionPose:
        """The most actionable movable point's best-scored trajectory, as a pose with its waypoints.

        ``cloud``: ``xyz`` (N, 3), ``normal`` (N, 3), ``movable_mask`` (N,); ``task``: the signed task distance over
        the joint's range. The pose's score is the scorer's success probability of the trajectory.
        """
        movable = np.asarray(cloud["movable_mask"])
        if not movable.any():
            raise ValueError("the cloud shows none of the movable part: no trajectory to propose")
        xyz_all = np.asarray(cloud["xyz"])
        fed = fed_points(movable, self.points, rng)
        xyz, _, scale = normalize_cloud(torch.as_tensor(xyz_all[fed], dtype=torch.float32)[None])
        on_part = np.flatnonzero(movable[fed])
        context = self.network.context(xyz, torch.as_tensor(on_part)[None], torch.tensor([float(task)]))[0]
        best = int(self.network.actionability_score(context).argmax())
        generator = torch.Generator().manual_seed(int(rng.integers(2**62)))
        proposals = self.network.propose(context[best], self.proposals, generator)  # (M, D)
        scores = torch.sigmoid(self.network.score_logit(context[best].expand(len(proposals), -1), proposals))
        chosen = proposals[int(scores.argmax())].double()
        rotation = orientation_from_columns(chosen[:6]).numpy()
        offsets = chosen[6:].reshape(WAYPOINTS, 6).numpy().copy()
        offsets[:, :3] *= float(scale[0])
        index = fed[on_part[best]]
        point = xyz_all[index].astype(float) + np.asarray(cloud["normal"][index], float) * self.standoff
        return InteractionPose(point, rotation, score=float(scores.max()),
                               waypoints=tuple(waypoint_poses(point, rotation, offsets)))


SHIPPED_NAME = "vat_mart"
"""The shipped networks' stem in :data:`~baselines.affordance.inference.CHECKPOINT_DIR` (one for both tasks)."""


@register_agent("vat_mart", version="2")
class VatMartProposer:
    """The VAT-Mart-style agent: one trajectory from trained VAT-Mart networks (see the module docstring).

    Args:
        checkpoint: an ``aae train --model vatmart`` checkpoint, or None for the shipped ``vat_mart.pt`` in
            :data:`~baselines.affordance.inference.CHECKPOINT_DIR` (conditioned on the task: it opens and closes).
        proposals: trajectories decoded at the chosen point.
    """

    def __init__(self, checkpoint=None, proposals: int = 100):
        if checkpoint is None:
            checkpoint = CHECKPOINT_DIR / f"{SHIPPED_NAME}.pt"
            if not checkpoint.is_file():
                raise ValueError(f"agent 'vat_mart' needs checkpoint=PATH (aae train --model vatmart) or the shipped "
                                 f"{checkpoint}")
        self.model = VatMartModel.load(checkpoint, proposals=proposals)

    def propose(self, observation, context: ProposalContext) -> list[InteractionPose]:
        """The best trajectory on the cloud the robot's camera sees now.

        Raises :class:`~policies.poses.NoPoseError` where that cloud shows none of the movable part.
        """
        cloud, task = observed_task(context)
        return [self.model.best_trajectory(cloud, task, context.rng)]
