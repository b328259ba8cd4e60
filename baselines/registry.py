"""The agent registry: versionless names -> pose-proposer factories.

In-repo agents register with ``@register_agent("name", version="1")``. Other
packages add agents without touching this repo through the Python entry-point group
``agent_aware_envs.agents`` (``name = "package.module:factory"``); the factory is
called like the in-repo ones, ``factory(env=env, **kwargs)``, and its version is its
distribution's. Leaderboard results record the version next to the name.
"""

from __future__ import annotations

from collections.abc import Callable
from importlib.metadata import entry_points
from typing import Any

ENTRY_POINT_GROUP = "agent_aware_envs.agents"

_AGENTS: dict[str, Callable[..., Any]] = {}
_VERSIONS: dict[str, str] = {}


def register_agent(name: str, version: str = "1"):
    """Class/function decorator adding a pose-proposer factory under ``name``; bump ``version`` when the
    agent's behaviour changes (results of different versions are different agents)."""

    def decorate(factory):
        if name in _AGENTS and _AGENTS[name] is not factory:
            raise ValueError(f"agent {name!r} is already registered (by {_AGENTS[name]!r})")
        _AGENTS[name], _VERSIONS[name] = factory, version
        return factory

    return decorate


def _entry_point_agents() -> dict[str, Any]:
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def list_agents() -> list[str]:
    """Names of every available agent: registered in this process or advertised by entry points."""
    return sorted(set(_AGENTS) | set(_entry_point_agents()))


def agent_version(name: str) -> str:
    """The version of agent ``name``: as registered, or its distribution's for an entry-point agent."""
    if name in _VERSIONS:
        return _VERSIONS[name]
    advertised = _entry_point_agents()
    if name not in advertised:
        raise ValueError(f"unknown agent {name!r}; valid agents: {list_agents()}")
    dist = advertised[name].dist
    return f"{dist.name} {dist.version}" if dist is not None else "unknown"


def make_agent(name: str, env=None, **kwargs):
    """Build the agent ``name`` for ``env`` (the gym env; proposers read its object model)."""
    if name not in _AGENTS:
        advertised = _entry_point_agents()
        if name not in advertised:
            raise ValueError(f"unknown agent {name!r}; valid agents: {list_agents()}")
        _AGENTS[name] = advertised[name].load()
    return _AGENTS[name](env=env, **kwargs)
