"""Agents as pose proposers, their registry, and the pose module (:mod:`baselines.affordance`).

``make_agent(name, **kwargs)`` builds one; ``list_agents()`` names them;
``@register_agent("name")`` and the entry-point group ``agent_aware_envs.agents``
add more. The built-in agents are imported on the registry's first use.
"""

from baselines.registry import ENTRY_POINT_GROUP, agent_version, list_agents, make_agent, register_agent

__all__ = ["ENTRY_POINT_GROUP", "agent_version", "list_agents", "make_agent", "register_agent"]
