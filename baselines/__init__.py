"""Agents as pose proposers, and their registry.

``make_agent(name, env, **kwargs)`` builds one; ``list_agents()`` names them;
``@register_agent("name")`` and the entry-point group ``agent_aware_envs.agents``
add more.
"""

from baselines import proposers as _proposers  # noqa: F401  (registers random and oracle)
from baselines.affordance import inference as _inference  # noqa: F401  (registers agent_aware and ee_aware)
from baselines.registry import ENTRY_POINT_GROUP, agent_version, list_agents, make_agent, register_agent

__all__ = ["ENTRY_POINT_GROUP", "agent_version", "list_agents", "make_agent", "register_agent"]
