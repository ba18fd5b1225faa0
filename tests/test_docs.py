"""The API reference covers every public name of the package's stable surface (SPEC section 5).

``make docs`` (part of ``make test``) builds the site with warnings as errors; this test checks, without
building, that each name has an autodoc entry and that the entry has a docstring to show.
"""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
API = ROOT / "docs" / "api"
DIRECTIVE = re.compile(r"^\.\. auto(?:class|function|exception|module|data)::\s+(\S+)", re.M)

# the public names users and tests rely on, by the path under which the docs show them
PUBLIC = [
    "sb3_delayed.DelayedDiscount",
    "sb3_delayed.tabular.TabularMDP",
    "sb3_delayed.tabular.DelayedPolicyIteration",
    "sb3_delayed.tabular.PolicyIterationResult",
    "sb3_delayed.tabular.HCloseControl",
    "sb3_delayed.tabular.HCloseResult",
    "sb3_delayed.GSAC",
    "sb3_delayed.envs.corridor",  # CorridorEnv (sb3_delayed/Corridor-v0)
    "sb3_delayed.envs.grid_maze",  # GridUMazeEnv, GridTMazeEnv, GridRandomMazeEnv
    "sb3_delayed.envs.point_maze",  # SMazeEnv, UMazeEnv
    "sb3_delayed.cli.main",  # the console script sb3-delayed
]
# members SPEC section 5 names, which must carry a docstring (or a #: doc comment)
MEMBERS = {
    "sb3_delayed.DelayedDiscount": ["delay", "phi", "eta", "gamma_matrix", "shifted", "mass"],
    "sb3_delayed.tabular.DelayedPolicyIteration": ["solve"],
    "sb3_delayed.tabular.HCloseControl": ["solve"],
    "sb3_delayed.envs.grid_maze.GridMazeEnv": ["to_mdp", "reset"],
    "sb3_delayed.envs.corridor.CorridorEnv": ["to_mdp", "reset"],
    "sb3_delayed.envs.point_maze.DeceptivePointMazeEnv": ["start_cells", "reset"],
}


def documented() -> set[str]:
    return {match for page in API.glob("*.md") for match in DIRECTIVE.findall(page.read_text())}


def resolve(name: str) -> object:
    module, _, attribute = name.rpartition(".")
    try:
        return importlib.import_module(name)
    except ImportError:
        return getattr(importlib.import_module(module), attribute)


@pytest.mark.parametrize("name", PUBLIC)
def test_public_name_has_an_api_entry_with_a_docstring(name):
    assert name in documented(), f"no autodoc entry for {name} under docs/api/"
    assert (resolve(name).__doc__ or "").strip(), f"{name} has no docstring"


@pytest.mark.parametrize("owner", sorted(MEMBERS))
def test_spec_members_have_docstrings(owner):
    cls = resolve(owner)
    for member in MEMBERS[owner]:
        assert (getattr(cls, member).__doc__ or "").strip(), f"{owner}.{member} has no docstring"


def test_instance_attributes_named_by_the_spec_have_doc_comments():
    for path, names in (
        (ROOT / "sb3_delayed" / "discount.py", ["gammas", "weights"]),
        (
            ROOT / "sb3_delayed" / "tabular" / "mdp.py",
            ["n_states", "n_actions", "transitions", "rewards", "initial"],
        ),
    ):
        source = path.read_text()
        for name in names:
            has_comment = re.search(rf"#: .+\n\s+self\.{name}\b", source)
            assert has_comment, f"{path.name}: self.{name} needs a #: doc comment"


def test_every_figure_the_docs_show_exists():
    missing = []
    for page in (ROOT / "docs").rglob("*.md"):
        for target in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", page.read_text()):
            if not (page.parent / target).resolve().is_file():
                missing.append(f"{page.relative_to(ROOT)}: {target}")
    assert not missing, missing
