"""The package's import structure: no import circle between modules, and layers only import downward.

Every ``import`` / ``from ... import`` statement under ``sb3_delayed/`` counts, also those inside
functions and under ``if TYPE_CHECKING:`` (a lazy import still ties the two modules together).
The layers, lowest first (``docs/architecture.md`` draws them):

    0  discount                      the weighting Phi_D and its matrix Gamma
    1  tabular, gsac                 exact solvers; the deep-RL algorithm (peers, neither imports the other)
    2  envs                          gymnasium environments (tabular ones build their MDP with tabular)
    3  evaluation                    per-cell evaluation
    4  zoo                           rl-zoo integration, tuning, plots, the demo
    5  compare                       arms x envs x seeds, resumable; the report
    6  experiments                   the paper's experiments; the maze study's tables
    7  cli                           the command line ``sb3-delayed``
    8  __main__, the package         ``python -m sb3_delayed``; the public facade ``sb3_delayed``
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = "sb3_delayed"
ROOT = Path(__file__).resolve().parents[1] / PACKAGE

LAYERS: dict[str, int] = {
    "discount": 0,
    "plot_layout": 0,  # figures readable alone: checks and helpers on matplotlib only
    "tabular": 1,
    "gsac": 1,
    "envs": 2,
    "evaluation": 3,
    "zoo": 4,
    "compare": 5,
    "experiments": 6,  # the paper's experiments use the library (the maze study its comparison's helpers)
    "cli": 7,
    "__main__": 8,
    "": 8,  # the package itself (sb3_delayed/__init__.py)
}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def all_modules() -> dict[str, Path]:
    return {module_name(path): path for path in sorted(ROOT.rglob("*.py"))}


def imported_modules(path: Path, modules: dict[str, Path]) -> set[str]:
    """The package modules that ``path`` imports (``from a import b`` counts ``a.b`` if it is a module)."""
    this = module_name(path)
    is_package = path.name == "__init__.py"
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative import
                base = this.split(".")
                base = base[: len(base) - node.level + (1 if is_package else 0)]
                origin = ".".join(base + ([node.module] if node.module else []))
            else:
                origin = node.module or ""
            names = [origin] + [f"{origin}.{alias.name}" for alias in node.names]
            names = [name for name in names[1:] if name in modules] or [origin]
        else:
            continue
        for name in names:
            # `import a.b.c` names a.b.c; keep the longest prefix that is one of our modules
            while name and name not in modules:
                name = name.rpartition(".")[0]
            if name and name != this:
                found.add(name)
    return found


def import_graph() -> dict[str, set[str]]:
    modules = all_modules()
    return {name: imported_modules(path, modules) for name, path in modules.items()}


def layer_key(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle, as a list of modules, or None (iterative depth-first search)."""
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    for root in sorted(graph):
        if state.get(root):
            continue
        stack = [(root, iter(sorted(graph[root])))]
        path = [root]
        state[root] = 1
        while stack:
            node, children = stack[-1]
            child = next(children, None)
            if child is None:
                stack.pop()
                path.pop()
                state[node] = 2
            elif state.get(child) == 1:
                return path[path.index(child) :] + [child]
            elif not state.get(child):
                state[child] = 1
                path.append(child)
                stack.append((child, iter(sorted(graph[child]))))
    return None


def test_the_parser_sees_the_imports_it_should():
    graph = import_graph()
    assert "sb3_delayed.tabular.mdp" in graph["sb3_delayed.envs.grid_maze"]
    assert "sb3_delayed.discount" in graph["sb3_delayed.tabular.evaluation"]
    assert "sb3_delayed.gsac" in graph["sb3_delayed"]  # a lazy import inside __getattr__
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_every_top_level_module_has_a_layer():
    keys = {layer_key(module) for module in all_modules()}
    missing = keys - set(LAYERS)
    assert not missing, f"modules without a layer (add them to LAYERS and the docs): {missing}"


def test_no_import_circle():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import circle: " + " -> ".join(cycle or [])


@pytest.mark.parametrize("module", sorted(all_modules()))
def test_layers_only_import_downward(module):
    graph = import_graph()
    mine = layer_key(module)
    for target in sorted(graph[module]):
        theirs = layer_key(target)
        if theirs == mine:
            continue  # inside one subpackage: only the no-circle rule
        assert LAYERS[theirs] < LAYERS[mine], (
            f"{module} (layer {LAYERS[mine]}, {mine or PACKAGE}) imports {target} "
            f"(layer {LAYERS[theirs]}, {theirs or PACKAGE}): layers may only import the layers below"
        )
