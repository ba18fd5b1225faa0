"""The elapsed step of each episode as an observation feature, for GSAC's ``criterion_origin="episode"``.

Under the criterion anchored at the episode start, the policy and the level values depend on the
number ``n`` of steps taken so far in the episode. ``ElapsedStepVecEnv`` counts them per environment of
a ``VecEnv`` (reset at every episode end and at ``reset()``) and adds ``n * step_scale`` to each
observation: one more coordinate of a 1-D ``Box``, or the key ``"elapsed_step"`` of a ``Dict``. The
replay buffer, HER's relabelling and the delayed n-step targets then see ``n`` like any other part of
the state (the next observation of a transition carries ``n + 1``, an n-step window's last one
``n + k``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.utils import is_vectorized_observation
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, unwrap_vec_normalize

from sb3_delayed.gsac.options import TRUNCATED_ELAPSED_STEPS, UnsupportedSpaceError, check_choice

#: The key of the feature in dict observations.
ELAPSED_STEP_KEY = "elapsed_step"


def check_time_indexed_space(space: spaces.Space) -> None:
    """Raise ``UnsupportedSpaceError`` unless ``space`` can take the feature: a 1-D ``Box`` or a ``Dict``
    without the key ``"elapsed_step"``."""
    if isinstance(space, spaces.Box) and len(space.shape) == 1:
        return
    if isinstance(space, spaces.Dict) and ELAPSED_STEP_KEY not in space.spaces:
        return
    raise UnsupportedSpaceError(
        "criterion_origin='episode' adds the elapsed step to the observation: it needs a 1-D Box or a Dict "
        f"observation space (without the key {ELAPSED_STEP_KEY!r}), got {space}"
    )


def time_indexed_space(space: spaces.Space) -> spaces.Space:
    """``space`` with the elapsed-step feature (in ``[0, inf)``) added."""
    check_time_indexed_space(space)
    if isinstance(space, spaces.Dict):
        feature = spaces.Box(0.0, np.inf, (1,), np.float32)
        return spaces.Dict({**space.spaces, ELAPSED_STEP_KEY: feature})
    dtype = np.result_type(space.dtype, np.float32)  # an integer Box becomes a float one
    low = np.append(space.low, 0.0).astype(dtype)
    high = np.append(space.high, np.inf).astype(dtype)
    return spaces.Box(low, high, dtype=dtype)


def is_time_indexed(observation: Any, space: spaces.Space) -> bool:
    """Whether ``observation`` (one or a batch, of the user's ``space``) already has the feature."""
    if isinstance(space, spaces.Dict):
        return isinstance(observation, dict) and ELAPSED_STEP_KEY in observation
    return np.shape(observation)[-1] == space.shape[0] + 1


def add_elapsed_steps(observation: Any, steps: np.ndarray, step_scale: float) -> Any:
    """The batch ``observation`` (``(n_envs, ...)`` arrays, or a dict of them) with ``steps * step_scale``."""
    steps = np.asarray(steps, dtype=np.float64).reshape(-1, 1)
    if isinstance(observation, dict):
        return {**observation, ELAPSED_STEP_KEY: (steps * step_scale).astype(np.float32)}
    observation = np.asarray(observation)
    dtype = np.result_type(observation.dtype, np.float32)
    return np.concatenate([observation.astype(dtype), (steps * step_scale).astype(dtype)], axis=-1)


def time_indexed_batch(
    observation: Any,
    space: spaces.Space,
    state: Any,
    episode_start: np.ndarray | None,
    step_scale: float,
) -> tuple[Any, np.ndarray, bool]:
    """What ``GSAC.predict`` feeds the policy for an observation of the user's ``space`` (one or a batch):
    the batch with the elapsed steps, those steps, and whether ``observation`` was a batch.

    ``state`` holds each env's elapsed step (None: 0, an episode's first observation); ``episode_start``
    True resets an env's count to 0."""
    vectorized = is_vectorized_observation(observation, space)
    batch = observation
    if not vectorized:
        batch = (
            {key: np.asarray(value)[None] for key, value in observation.items()}
            if isinstance(observation, dict)
            else np.asarray(observation)[None]
        )
    n_envs = len(next(iter(batch.values()))) if isinstance(batch, dict) else len(batch)
    steps = np.zeros(n_envs, dtype=np.int64)
    if state is not None:
        steps = np.array(state, dtype=np.int64).reshape(n_envs)
    if episode_start is not None:
        steps[np.asarray(episode_start, dtype=bool).reshape(n_envs)] = 0
    return add_elapsed_steps(batch, steps, step_scale), steps, vectorized


def elapsed_steps(observations: th.Tensor | dict[str, th.Tensor], step_scale: float) -> th.Tensor:
    """The elapsed steps ``n`` (integers, ``(B,)``) of a batch of time-indexed observations."""
    feature = observations[ELAPSED_STEP_KEY][:, 0] if isinstance(observations, dict) else observations[:, -1]
    return th.round(feature / step_scale).long()


class ElapsedStepVecEnv(VecEnvWrapper):
    """Adds each environment's elapsed step ``n * step_scale`` to its observations (the module's doc).

    ``n`` is 0 at the first observation of an episode and counts the steps taken since; the terminal
    observation of an ending episode (``infos[i]["terminal_observation"]``) carries its final ``n``, or,
    with ``truncated_elapsed_step="last"`` and an episode cut by its time limit
    (``infos[i]["TimeLimit.truncated"]``), ``n - 1``: the count of its last step.

    :param venv: the environments
    :param step_scale: the feature's unit: ``n * step_scale`` is observed (e.g. ``1 / mean delay``)
    :param truncated_elapsed_step: ``"next"`` (default) or ``"last"``, as above
    """

    def __init__(self, venv: VecEnv, step_scale: float, truncated_elapsed_step: str = "next") -> None:
        if not step_scale > 0.0:
            raise ValueError(f"step_scale must be positive, got {step_scale}")
        super().__init__(venv, observation_space=time_indexed_space(venv.observation_space))
        self.step_scale = float(step_scale)
        self.truncated_elapsed_step = check_choice(
            truncated_elapsed_step, "truncated_elapsed_step", TRUNCATED_ELAPSED_STEPS
        )
        self.steps = np.zeros(self.num_envs, dtype=np.int64)

    def reset(self) -> Any:
        observation = self.venv.reset()
        self.steps[:] = 0
        return add_elapsed_steps(observation, self.steps, self.step_scale)

    def step_wait(self) -> tuple[Any, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        observation, rewards, dones, infos = self.venv.step_wait()
        self.steps += 1
        for index in np.flatnonzero(dones):
            terminal = infos[index].get("terminal_observation")
            if terminal is not None:  # one env's observation: a batch of one, then back
                batch = (
                    {key: value[None] for key, value in terminal.items()}
                    if isinstance(terminal, dict)
                    else terminal[None]
                )
                cut = infos[index].get("TimeLimit.truncated", False)  # by the time limit
                held_back = int(cut and self.truncated_elapsed_step == "last")
                final_step = self.steps[index : index + 1] - held_back
                timed = add_elapsed_steps(batch, final_step, self.step_scale)
                infos[index]["terminal_observation"] = (
                    {key: value[0] for key, value in timed.items()} if isinstance(timed, dict) else timed[0]
                )
        self.steps[np.asarray(dones, dtype=bool)] = 0
        return add_elapsed_steps(observation, self.steps, self.step_scale), rewards, dones, infos


def with_elapsed_steps(env: VecEnv, step_scale: float, truncated_elapsed_step: str = "next") -> VecEnv:
    """``env`` with the elapsed-step feature (``env`` itself when it has it already). Refuses a
    ``VecNormalize`` inside: its stored original observations would have no elapsed step."""
    if isinstance(env, ElapsedStepVecEnv):
        return env
    if unwrap_vec_normalize(env) is not None:
        raise ValueError(
            "criterion_origin='episode' does not support VecNormalize (its stored original observations "
            "have no elapsed step); normalise inside the environment instead"
        )
    return ElapsedStepVecEnv(env, step_scale, truncated_elapsed_step)
