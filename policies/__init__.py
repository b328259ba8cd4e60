"""The shared whole-body controller: MPPI over rollout models, the cost terms, the task scheduler and the policy.

The policy, :class:`~policies.policy.MPPIPolicy`, turns any pose proposer (:class:`~policies.poses.PoseProposer`)
into a policy; :func:`~policies.episode.run_episode` runs one episode of it.
"""
