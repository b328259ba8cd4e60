"""The pose module: PointNet++ encoder and the actionability, orientation-proposal and affordance heads."""

from baselines.affordance.network import (
           AffordanceConfig,
           AffordanceNetwork,
           Batch,
           losses,
           normalize_cloud,
           point_context,
)
from baselines.affordance.pointnet2 import PointNet2, PointNet2Config, ball_query, farthest_point_sample

__all__ = ["AffordanceConfig", "AffordanceNetwork", "Batch", "PointNet2", "PointNet2Config", "ball_query",
           "farthest_point_sample", "losses", "normalize_cloud", "point_context"]
