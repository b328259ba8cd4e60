"""An example third-party agent: push at the centre of the observed movable part.

It reads the robot camera's point cloud through the proposal context (what any agent
may observe), takes the movable point nearest the part's centroid, and points the
finger straight into the surface there. Its factory is called with keyword options
only, ``CentrePush(**kwargs)``, like every agent's.
"""

from __future__ import annotations

import numpy as np

from policies.poses import InteractionPose, NoPoseError, ProposalContext, frame_along

STANDOFF = 0.01  # m off the surface, as the in-repo agents


class CentrePush:
    """Push at the observed movable point nearest the part's centroid, straight into the surface."""

    def propose(self, observation, context: ProposalContext) -> list[InteractionPose]:
        """One pose on the cloud the camera sees now; :class:`NoPoseError` where it shows none of the part."""
        cloud = context.observe_cloud()
        points, normals = cloud["xyz"][cloud["movable_mask"]], cloud["normal"][cloud["movable_mask"]]
        if len(points) == 0:
            raise NoPoseError("the cloud shows none of the movable part")
        nearest = int(np.argmin(np.linalg.norm(points - points.mean(0), axis=1)))
        point, normal = np.asarray(points[nearest], float), np.asarray(normals[nearest], float)
        return [InteractionPose(point + normal * STANDOFF, frame_along(-normal), score=1.0)]
