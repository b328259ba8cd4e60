"""The agent registry: versionless names -> pose-proposer factories.

An agent is a :class:`~policies.poses.PoseProposer`. Its factory is called with
keyword options only, ``factory(**kwargs)``: what an agent may observe reaches it
through each proposal's :class:`~policies.poses.ProposalContext`, not through an
env handle.

In-repo agents register with ``@register_agent("name", version="1")``. Other
packages add agents without touching this repo through the Python entry-point group
``agent_aware_envs.agents`` (``name = "package.module:factory"``); their version is
their distribution's. Leaderboard results record the version next to the name.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from importlib.metadata import entry_points

from policies.poses import PoseProposer

ENTRY_POINT_GROUP = "agent_aware_envs.agents"
"""The entry-point group other packages name their agent factories in."""
BUILTIN_MODULES = ("baselines.proposers", "baselines.affordance.inference", "baselines.feasibility",
                   "baselines.vatmart.agent")
"""The modules whose import registers this repo's agents (imported on the registry's first use)."""

_AGENTS: dict[str, Callable[..., PoseProposer]] = {}
_VERSIONS: dict[str, str] = {}


def register_agent(name: str, version: str = "1"):
    """Class/function decorator adding a pose-proposer factory under ``name``.

    Bump ``version`` when the agent's behaviour changes (results of different versions are different agents).
    """

    def decorate(factory):
        if name in _AGENTS and _AGENTS[name] is not factory:
            raise ValueError(f"agent {name!r} is already registered (by {_AGENTS[name]!r})")
        _AGENTS[name], _VERSIONS[name] = factory, version
        return factory

    return decorate


def _load_builtin() -> None:
    for module in BUILTIN_MODULES:
        importlib.import_module(module)


def _entry_point_agents() -> dict:
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def list_agents() -> list[str]:
    """Names of every available agent: registered in this process or advertised by entry points."""
    _load_builtin()
    return sorted(set(_AGENTS) | set(_entry_point_agents()))


def agent_version(name: str) -> str:
    """The version of agent ``name``: as registered, or its distribution's for an entry-point agent."""
    _load_builtin()
    if name in _VERSIONS:
        return _VERSIONS[name]
    advertised = _entry_point_agents()
    if name not in advertised:
        raise ValueError(f"unknown agent {name!r}; valid agents: {list_agents()}")
    dist = advertised[name].dist
    return f"{dist.name} {dist.version}" if dist is not None else "unknown"


def make_agent(name: str, **kwargs) -> PoseProposer:
    """Build the agent ``name`` with its keyword options ``kwargs``."""
    _load_builtin()
    if name not in _AGENTS:
        advertised = _entry_point_agents()
        if name not in advertised:
            raise ValueError(f"unknown agent {name!r}; valid agents: {list_agents()}")
        _AGENTS[name] = advertised[name].load()
    return _AGENTS[name](**kwargs)
