"""Sphinx configuration of the sb3-delayed documentation (``make docs``; warnings are errors)."""

from __future__ import annotations

import logging
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import sb3_delayed  # noqa: E402

# a Sphinx theme dependency (a11y_pygments) sets the root logger to INFO at import; PyOpenGL (imported by
# MuJoCo's renderer when the maze pages import gymnasium-robotics) then logs an INFO line into the build
logging.getLogger("OpenGL").setLevel(logging.WARNING)

project = "sb3-delayed"
author = "the sb3-delayed contributors"
copyright = "sb3-delayed contributors, MIT licence"
release = sb3_delayed.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.viewcode",
    "sphinx.ext.mathjax",
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build"]

myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

# the API reference: every documented name shows its docstring and its signature
autodoc_default_options = {"members": True, "member-order": "bysource", "show-inheritance": True}
autodoc_typehints = "signature"
autodoc_preserve_defaults = True
autodoc_class_signature = "mixed"
# a method without a docstring of its own shows none (not gymnasium's or SB3's, written for theirs)
autodoc_inherit_docstrings = False

# every cross-reference must resolve (a broken one is a warning, and warnings fail the build);
# names of other libraries have no target here (no network for intersphinx), so they are let through
nitpicky = True
nitpick_ignore_regex = [
    (r"py:.*", r"(np|numpy|th|torch|nn|sp|scipy|gym|gymnasium|spaces|optuna|matplotlib|rl_zoo3|"
     r"stable_baselines3|pd|pandas|ray|mujoco|gymnasium_robotics)(\..*)?"),
    (r"py:.*", r"(Axes|AxesImage|Figure|Schedule|GymEnv|MaybeCallback|ActionNoise|BasePolicy|"
     r"BaseAlgorithm|ReplayBuffer|ReplayBufferSamples|VecEnv|VecNormalize|BaseModel|ContinuousCritic|"
     r"BaseFeaturesExtractor|SACPolicy|SAC|NStepReplayBuffer|ExperimentManager|TrialState|Trial|"
     r"EzPickle|Maze|PointEnv|Env|Space|ActType|ObsType|Self[A-Za-z]*)"),
    (r"py:class", r"(collections\.abc|typing|pathlib|argparse|os|enum|types)\..*"),
    # dataclass fields typed dict[str, Any] / tuple[str, ...]: Sphinx splits their type at the comma
    (r"py:class", r"(dict|tuple)\[str"),
    (r"py:class", r"(Path|PathLike|Sequence|Mapping|Callable|Iterable|Iterator|Any)"),
]

html_theme = "furo"
html_title = f"sb3-delayed {release}"
html_static_path: list[str] = []
# the figures live under results/ (each next to the data and command that made it); pages point at
# them with relative paths, and Sphinx copies each one it finds into the built site
