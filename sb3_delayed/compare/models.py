"""The trained models a comparison leaves behind: each run's newest checkpoint and, with ``keep_models``,
the model of every checkpoint. ``load_run_model`` gives a run's model back, as its algorithm saved it::

    from sb3_delayed.compare.models import load_run_model

    model = load_run_model("results/pendulum", "Pendulum-v1", "gsac", seed=0)  # the newest checkpoint
    model = load_run_model("results/pendulum", "Pendulum-v1", "gsac", seed=0, steps=1000)  # a kept one
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from sb3_delayed.compare.runs import latest_checkpoint
from sb3_delayed.compare.storage import checkpoint_root, env_id_of, kept_model_path, read_json, run_dir


def _chosen(env_id: str, arm: str, seed: int, envs, arms, seeds) -> bool:
    """Whether a run is among the given envs, arms and seeds (``None``: any)."""
    return all(
        chosen is None or value in chosen for value, chosen in ((env_id, envs), (arm, arms), (seed, seeds))
    )


def _run_of(seed_dir: Path) -> tuple[Path, str, str, int]:
    """``(results_dir, env_id, arm, seed)`` of a run's model folder
    ``<results>/models/<env>/<arm>/seed_<s>``."""
    return (
        seed_dir.parent.parent.parent.parent,
        env_id_of(seed_dir.parent.parent.name),
        seed_dir.parent.name,
        int(seed_dir.name.removeprefix("seed_")),
    )


def newest_checkpoints(
    results_dir: str | os.PathLike,
    envs: list[str] | None = None,
    arms: list[str] | None = None,
    seeds: list[int] | None = None,
) -> Iterator[tuple[str, str, int, Path]]:
    """Yield ``(env_id, arm, seed, checkpoint_folder)``: the newest complete checkpoint of every run (of the
    given envs, arms and seeds only, when given), in the order of the run folders."""
    for seed_dir in sorted(Path(results_dir).glob("models/*/*/seed_*")):
        env_id, arm, seed = _run_of(seed_dir)[1:]
        newest = latest_checkpoint(seed_dir) if _chosen(env_id, arm, seed, envs, arms, seeds) else None
        if newest is not None:
            yield env_id, arm, seed, newest[0]


def kept_models(
    results_dir: str | os.PathLike,
    envs: list[str] | None = None,
    arms: list[str] | None = None,
    seeds: list[int] | None = None,
) -> Iterator[tuple[str, str, int, int, Path]]:
    """Yield ``(env_id, arm, seed, steps, model_path)``: every model kept by ``keep_models``
    (``model_<steps>.zip``), run by run and by steps (of the given envs, arms and seeds only, when given)."""
    found = []
    for path in Path(results_dir).glob("models/*/*/seed_*/model_*.zip"):
        env_id, arm, seed = _run_of(path.parent)[1:]
        if _chosen(env_id, arm, seed, envs, arms, seeds):
            found.append((env_id, arm, seed, int(path.stem.removeprefix("model_")), path))
    yield from sorted(found)


def _her_env(info: dict[str, Any]) -> Any:
    """The env a run's model needs to be loaded when its entry samples with ``HerReplayBuffer`` (SB3 builds
    the buffer, which computes rewards through the env, when it loads the model), else ``None``."""
    entry = info.get("entry", {})
    if "HerReplayBuffer" not in str(entry.get("replay_buffer_class", "")):
        return None
    import gymnasium as gym

    from sb3_delayed.envs.robotics import patch_if_imported

    patch_if_imported()  # gymnasium-robotics' Fetch, Hand and Kitchen on MuJoCo >= 3.12
    env_kwargs = entry.get("env_kwargs") or {}
    try:
        return gym.make(info["env_id"], **env_kwargs)
    except gym.error.Error as error:
        raise ValueError(
            f"the model of {info['env_id']} samples with HerReplayBuffer and needs its env to load, which "
            f"gymnasium cannot make ({error}): import the package that registers it first, or pass env="
        ) from error


def load_model(path: str | os.PathLike, device: str = "cpu", env: Any = None) -> Any:
    """The model of a checkpoint folder (``ckpt_<steps>/``, without its replay buffer) or of a kept
    ``model_<steps>.zip``, loaded with the algorithm its run recorded in ``run.json``. ``env`` is given to
    the algorithm's ``load``; a run whose entry samples with ``HerReplayBuffer`` needs one, and without it
    one is made from the run's env id and its entry's ``env_kwargs``."""
    from sb3_delayed.zoo import register_algorithms

    register_algorithms()
    import rl_zoo3.train

    path = Path(path)
    info = read_json(run_dir(*_run_of(path.parent)) / "run.json")
    if info is None or info.get("algo") not in rl_zoo3.train.ALGOS:
        raise FileNotFoundError(f"{path} is not inside a comparison's run (no run.json naming its algorithm)")
    return rl_zoo3.train.ALGOS[info["algo"]].load(
        path if path.suffix == ".zip" else path / "model.zip",
        env=env if env is not None else _her_env(info),
        device=device,
    )


def load_run_model(
    results_dir: str | os.PathLike,
    env_id: str,
    arm: str,
    seed: int,
    steps: int | None = None,
    device: str = "cpu",
    env: Any = None,
) -> Any:
    """The model of one run: at its newest checkpoint, or at ``steps`` (a checkpoint's, kept with
    ``keep_models``; the newest checkpoint's when it was taken at ``steps``). ``env``: as for
    :func:`load_model` (a HER run's model is loaded with an env made from its run's id when none is given).

    :raises FileNotFoundError: naming what is missing
    """
    newest = latest_checkpoint(checkpoint_root(results_dir, env_id, arm, seed))
    if steps is None and newest is None:
        raise FileNotFoundError(f"no checkpoint of {env_id} / {arm} / seed {seed} under {results_dir}")
    if newest is not None and steps in (None, newest[1]["timesteps"]):
        return load_model(newest[0], device, env)
    path = kept_model_path(results_dir, env_id, arm, seed, steps)
    if not path.is_file():
        raise FileNotFoundError(f"no model of {env_id} / {arm} / seed {seed} at {steps} steps kept: {path}")
    return load_model(path, device, env)


def run_env_wrapper(results_dir: str | os.PathLike, env_id: str, arm: str, seed: int) -> Any:
    """The wrapper a run's entry puts around its env (rl-zoo's ``env_wrapper``, e.g. a time feature), as a
    callable ``env -> wrapped env``, or ``None``: an evaluation of the run's model must wrap its env in it."""
    from rl_zoo3.utils import get_wrapper_class

    info = read_json(run_dir(results_dir, env_id, arm, seed) / "run.json") or {}
    return get_wrapper_class(info.get("entry", {}))
