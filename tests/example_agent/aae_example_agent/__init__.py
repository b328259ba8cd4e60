"""An example third-party agent: push at the centre of the observed movable part.

It reads the robot camera's point cloud (what any agent may see), takes the movable
point nearest the part's centroid, and points the finger straight into the surface
there. The factory is called as ``CentrePush(env=env, **kwargs)``, like every agent.
"""

from __future__ import annotations

import numpy as np

from policies.poses import InteractionPose, NoPoseError, frame_along

STANDOFF = 0.01  # m off the surface, as the in-repo agents


class CentrePush:
    def __init__(self, env=None):
        self.env = env

    def propose(self, observation, context) -> list[InteractionPose]:
        cloud = self.env.unwrapped.sensor.observe(context.rng)
        points, normals = cloud["xyz"][cloud["movable_mask"]], cloud["normal"][cloud["movable_mask"]]
        if len(points) == 0:
            raise NoPoseError("the cloud shows none of the movable part")
        nearest = int(np.argmin(np.linalg.norm(points - points.mean(0), axis=1)))
        point, normal = np.asarray(points[nearest], float), np.asarray(normals[nearest], float)
        return [InteractionPose(point + normal * STANDOFF, frame_along(-normal), score=1.0)]
