"""The packages form a clean stack: each imports only the layers below it.

No modules import each other round in a circle. Read from the source, every import in a file counted, those inside
functions too.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ("agent_aware_envs", "policies", "baselines", "leaderboard", "aae")
"""Bottom to top: the envs, the controller, the agents, the leaderboard, the command line."""


def modules() -> dict[str, Path]:
    """Every module of the project's packages by dotted name (a package by its ``__init__``)."""
    found = {}
    for package in LAYERS:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


def imports(path: Path, known: dict[str, Path]) -> set[str]:
    """The project modules ``path`` imports.

    Counted are ``import a.b``, ``from a import b`` (``a.b`` where that is a module) and ``from a.b import name``.
    """
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out |= {f"{node.module}.{alias.name}" if f"{node.module}.{alias.name}" in known else node.module
                    for alias in node.names}
    return {name for name in out if name.split(".")[0] in LAYERS}


def test_each_package_imports_only_the_layers_below_it():
    known = modules()
    upward = []
    for name, path in known.items():
        layer = LAYERS.index(name.split(".")[0])
        for imported in imports(path, known):
            if LAYERS.index(imported.split(".")[0]) > layer:
                upward.append(f"{path.relative_to(ROOT)} imports {imported}")
    assert upward == []


def test_no_modules_import_each_other_in_a_circle():
    known = modules()
    graph = {name: {i for i in imports(path, known) if i in known and i != name} for name, path in known.items()}
    # Tarjan's strongly connected components: a component of two or more modules is a circle
    index, low, stack, on_stack, circles, counter = {}, {}, [], set(), [], [0]

    def visit(node: str) -> None:
        index[node] = low[node] = counter[0]
        counter[0] += 1
        stack.append(node)
        on_stack.add(node)
        for other in graph[node]:
            if other not in index:
                visit(other)
                low[node] = min(low[node], low[other])
            elif other in on_stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                circles.append(sorted(component))

    for node in graph:
        if node not in index:
            visit(node)
    assert circles == []


def test_the_rule_is_read_from_every_module():
    known = modules()
    assert {"agent_aware_envs.tasks.envs", "policies.policy", "baselines.affordance.collect", "leaderboard.cli",
            "aae.cli"} <= set(known)
    # the reader sees a function-level import, the kind a layer breach would hide in
    assert "baselines.affordance.collect" in imports(known["baselines.affordance.cli"], known)
