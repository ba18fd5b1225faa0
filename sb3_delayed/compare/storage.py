"""What a comparison leaves on disk, written so that a process killed at any instant leaves either the
previous version of a file or the new one (temporary file, then ``os.replace``). Layout of a results
folder::

    <results>/runs/<env>/<arm>/seed_<s>/evaluations.csv   evaluation history (small: commit it)
    <results>/runs/<env>/<arm>/seed_<s>/run.json          status, budget, hyperparameters, wall time
    <results>/random_scores.csv                           uniform-random policy score per env
    <results>/models/<env>/<arm>/seed_<s>/ckpt_<steps>/   model + replay buffer (bulky: do not commit)
    <results>/models/<env>/<arm>/seed_<s>/model_<steps>.zip   each checkpoint's model (``keep_models``)
"""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import tempfile
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

HISTORY_COLUMNS = (
    "timesteps",
    "mean_return",
    "std_return",
    "mean_ep_length",
    "wall_time_s",
    "returns",
    "ep_lengths",
)
#: columns added where the env reports success (``info["is_success"]`` or ``info["success"]`` at an episode's
#: end)
SUCCESS_COLUMNS = ("success_rate", "successes")


# ----------------------------------------------------------------------------------------------
# Atomic writes
# ----------------------------------------------------------------------------------------------
def atomic_save(path: str | os.PathLike, save_fn: Callable[[str], None]) -> None:
    """
    Write a file atomically: ``save_fn(tmp_path)`` writes a temporary file in the same folder,
    which then replaces ``path`` in one ``os.replace``. If ``save_fn`` raises, ``path`` is untouched
    and the temporary file is removed.

    :param path: destination file
    :param save_fn: function writing the complete file at the path it is given
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_path = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        save_fn(tmp_path)
        with open(tmp_path, "rb+") as handle:
            os.fsync(handle.fileno())
        os.replace(tmp_path, path)
    except BaseException:
        if os.path.exists(tmp_path):
            os.remove(tmp_path)
        raise


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Atomically replace ``path`` by a text file holding ``text``."""

    def _write(tmp_path: str) -> None:
        with open(tmp_path, "w", encoding="utf-8") as handle:
            handle.write(text)

    atomic_save(path, _write)


def atomic_write_json(path: str | os.PathLike, obj: Any) -> None:
    """Atomically replace ``path`` by ``obj`` serialised as indented JSON."""
    atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=True, default=str) + "\n")


def format_row(row: dict[str, Any]) -> str:
    """``key=value, ...`` with floats to 3 significant digits (a progress line per result row)."""
    return ", ".join(
        f"{key}={value:.3g}" if isinstance(value, float) else f"{key}={value}" for key, value in row.items()
    )


def write_csv(
    path: str | os.PathLike, rows: list[dict[str, Any]], columns=None, command: str | None = None
) -> None:
    """Write ``rows`` atomically as CSV (``columns``: the first row's keys by default), its first line
    ``# <command>`` (the line that made it) when ``command`` is given."""
    text = io.StringIO()
    if command is not None:
        text.write(f"# {command}\n")
    fieldnames = list(rows[0] if columns is None else columns)
    writer = csv.DictWriter(text, fieldnames=fieldnames, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(path, text.getvalue())


def write_commented_csv(path: str | os.PathLike, rows: list[dict[str, Any]], columns, command: str) -> None:
    """Write ``rows`` atomically as CSV whose first line is ``# <command>`` (the line that made it)."""
    write_csv(path, rows, columns, command)


def read_commented_csv(path: str | os.PathLike) -> list[dict[str, str]]:
    """The rows of a CSV written by ``write_commented_csv`` (its ``#`` lines skipped); [] if it is missing."""
    if not os.path.isfile(path):
        return []
    with open(path, encoding="utf-8", newline="") as handle:
        return list(csv.DictReader(line for line in handle if not line.startswith("#")))


def read_json(path: str | os.PathLike) -> dict[str, Any] | None:
    """Read a JSON file, ``None`` when it is missing or unreadable."""
    try:
        with open(path, encoding="utf-8") as handle:
            return json.load(handle)
    except (OSError, json.JSONDecodeError):
        return None


# ----------------------------------------------------------------------------------------------
# Evaluation history
# ----------------------------------------------------------------------------------------------
@dataclass
class EvalHistory:
    """
    Evaluation history of one run: one row per evaluation, with every episode's return and length.

    :param timesteps: training steps at which each evaluation ran
    :param results: episode returns of each evaluation
    :param ep_lengths: episode lengths of each evaluation
    :param wall_time_s: training wall time (seconds, summed across resumes) at each evaluation
    :param successes: each evaluation's episode successes (1 or 0) where the env reports them, else empty
    """

    timesteps: list[int] = field(default_factory=list)
    results: list[list[float]] = field(default_factory=list)
    ep_lengths: list[list[int]] = field(default_factory=list)
    wall_time_s: list[float] = field(default_factory=list)
    successes: list[list[float]] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.timesteps)

    def to_dict(self) -> dict[str, list]:
        return {
            "timesteps": [int(t) for t in self.timesteps],
            "results": [[float(r) for r in row] for row in self.results],
            "ep_lengths": [[int(n) for n in row] for row in self.ep_lengths],
            "wall_time_s": [float(w) for w in self.wall_time_s],
            "successes": [[float(s) for s in row] for row in self.successes],
        }

    @classmethod
    def from_dict(cls, data: dict[str, list]) -> EvalHistory:
        return cls(
            timesteps=[int(t) for t in data["timesteps"]],
            results=[[float(r) for r in row] for row in data["results"]],
            ep_lengths=[[int(n) for n in row] for row in data["ep_lengths"]],
            wall_time_s=[float(w) for w in data["wall_time_s"]],
            successes=[[float(s) for s in row] for row in data.get("successes", [])],
        )

    @property
    def reports_success(self) -> bool:
        """Whether every evaluation has its episodes' successes."""
        return len(self.successes) == len(self.timesteps) > 0

    def success_rate(self, index: int) -> float | None:
        """Share of the episodes of evaluation ``index`` that succeeded; ``None`` without successes."""
        if not self.reports_success or not self.successes[index]:
            return None
        return float(np.mean(self.successes[index]))

    def to_csv_text(self) -> str:
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        with_successes = self.reports_success
        writer.writerow(HISTORY_COLUMNS + (SUCCESS_COLUMNS if with_successes else ()))
        for index, (steps, returns, lengths, wall) in enumerate(
            zip(self.timesteps, self.results, self.ep_lengths, self.wall_time_s, strict=True)
        ):
            row = [
                steps,
                f"{np.mean(returns):.6g}",
                f"{np.std(returns):.6g}",
                f"{np.mean(lengths):.6g}",
                f"{wall:.1f}",
                " ".join(f"{r:.6g}" for r in returns),
                " ".join(str(n) for n in lengths),
            ]
            if with_successes:
                successes = self.successes[index]
                row += [f"{np.mean(successes):.6g}", " ".join(f"{s:g}" for s in successes)]
            writer.writerow(row)
        return buffer.getvalue()

    def save_csv(self, path: str | os.PathLike) -> None:
        atomic_write_text(path, self.to_csv_text())

    @classmethod
    def load_csv(cls, path: str | os.PathLike) -> EvalHistory:
        history = cls()
        with open(path, encoding="utf-8", newline="") as handle:
            for row in csv.DictReader(handle):
                history.timesteps.append(int(row["timesteps"]))
                history.results.append([float(r) for r in row["returns"].split()])
                history.ep_lengths.append([int(n) for n in row["ep_lengths"].split()])
                history.wall_time_s.append(float(row["wall_time_s"]))
                if row.get("successes"):
                    history.successes.append([float(s) for s in row["successes"].split()])
        if len(history.successes) != len(history.timesteps):
            history.successes = []  # the env reported success at some evaluations only: none is kept
        return history

    def mean_returns(self) -> np.ndarray:
        return np.array([np.mean(row) for row in self.results], dtype=np.float64)


# ----------------------------------------------------------------------------------------------
# Paths
# ----------------------------------------------------------------------------------------------
#: How a namespaced env id (``sb3_delayed/UMaze-v0``) is written as one folder name, and read back.
_NAMESPACE_SEPARATOR = "__"


def env_folder(env_id: str) -> str:
    """The folder name of an env id: ``/`` of a namespace becomes ``__`` (``sb3_delayed__UMaze-v0``)."""
    return env_id.replace("/", _NAMESPACE_SEPARATOR)


def env_id_of(folder: str) -> str:
    """The env id of a folder name written by :func:`env_folder`."""
    return folder.replace(_NAMESPACE_SEPARATOR, "/")


def run_dir(results_dir: str | os.PathLike, env_id: str, arm: str, seed: int) -> Path:
    """Folder of a run's committed results (evaluation history and status)."""
    return Path(results_dir) / "runs" / env_folder(env_id) / arm / f"seed_{seed}"


def checkpoint_root(results_dir: str | os.PathLike, env_id: str, arm: str, seed: int) -> Path:
    """Folder of a run's bulky checkpoints (``models/`` is git-ignored)."""
    return Path(results_dir) / "models" / env_folder(env_id) / arm / f"seed_{seed}"


def kept_model_path(results_dir: str | os.PathLike, env_id: str, arm: str, seed: int, steps: int) -> Path:
    """Where ``keep_models`` keeps the model of a run's checkpoint at ``steps`` (``model_<steps>.zip``, the
    steps written with ten digits)."""
    return checkpoint_root(results_dir, env_id, arm, seed) / f"model_{int(steps):010d}.zip"


def keep_file(source: str | os.PathLike, target: str | os.PathLike) -> None:
    """Make ``target`` a hard link to ``source`` (a copy where the filesystem has none), atomically: the
    link is made under a temporary name, then renamed."""
    target = Path(target)
    tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    tmp.unlink(missing_ok=True)
    try:
        os.link(source, tmp)
    except OSError:
        shutil.copyfile(source, tmp)
    os.replace(tmp, target)


def iter_runs(results_dir: str | os.PathLike):
    """Yield ``(env_id, arm, seed, history_path)`` for every evaluation history under ``results_dir``."""
    for path in sorted(Path(results_dir).glob("runs/*/*/seed_*/evaluations.csv")):
        seed = int(path.parent.name.removeprefix("seed_"))
        yield env_id_of(path.parent.parent.parent.name), path.parent.parent.name, seed, path


# ----------------------------------------------------------------------------------------------
# Replay buffer checkpoints: only the filled part of each array is written
# ----------------------------------------------------------------------------------------------
def _buffer_arrays(buffer: Any) -> dict[str, np.ndarray]:
    """Numeric arrays of a buffer indexed by position (first axis of length ``buffer_size``), flattened
    names. Object arrays (HER's ``infos``, dicts of each step) are not kept: a resumed buffer has empty
    ones, which the goal environments' ``compute_reward`` does not read."""
    arrays: dict[str, np.ndarray] = {}

    def keep(value: Any) -> bool:
        return (
            isinstance(value, np.ndarray)
            and value.dtype != object
            and value.ndim >= 1
            and value.shape[0] == buffer.buffer_size
        )

    for name, value in vars(buffer).items():
        if keep(value):
            arrays[name] = value
        elif isinstance(value, dict):
            for key, sub in value.items():
                if keep(sub):
                    arrays[f"{name}/{key}"] = sub
    return arrays


def save_replay_buffer(buffer: Any, path: str | os.PathLike) -> None:
    """
    Save a SB3 replay buffer compactly (atomically): the filled rows of every per-position array plus
    ``pos`` and ``full``. A 1M-transition buffer holding 50k transitions costs 50k rows, not 1M.

    :param buffer: a ``ReplayBuffer`` (or subclass: every array whose first axis is the buffer size is kept)
    :param path: destination ``.npz`` file
    """
    n_filled = buffer.buffer_size if buffer.full else buffer.pos
    payload = {f"array:{name}": array[:n_filled] for name, array in _buffer_arrays(buffer).items()}
    if hasattr(buffer, "_current_ep_start"):  # HER: where each env's unfinished episode starts
        payload["current_ep_start"] = np.asarray(buffer._current_ep_start)
    payload["pos"] = np.array(buffer.pos)
    payload["full"] = np.array(buffer.full)
    payload["buffer_size"] = np.array(buffer.buffer_size)

    def _write(tmp_path: str) -> None:
        with open(tmp_path, "wb") as handle:
            np.savez(handle, **payload)

    atomic_save(path, _write)


def load_replay_buffer(buffer: Any, path: str | os.PathLike, end_episode: bool = True) -> None:
    """
    Restore a buffer written by :func:`save_replay_buffer` into a freshly built buffer of the same size.

    :param buffer: the (empty) buffer of the reloaded model
    :param path: the ``.npz`` file
    :param end_episode: mark the last stored transition of each env as a time-limit truncation
        (``dones = timeouts = 1``): the interrupted episode is not continued after a resume, so no
        (n-step) target may run from it into the next episode, while its one-step target still
        bootstraps from the stored next observation, exactly as before.
    """
    with np.load(path) as data:
        if int(data["buffer_size"]) != buffer.buffer_size:
            raise ValueError(
                f"buffer_size mismatch: checkpoint has {int(data['buffer_size'])}, "
                f"model has {buffer.buffer_size}"
            )
        targets = _buffer_arrays(buffer)
        for key in data.files:
            if not key.startswith("array:"):
                continue
            name = key.removeprefix("array:")
            if name not in targets:
                raise ValueError(f"replay buffer checkpoint has array {name!r} that the model's buffer lacks")
            rows = data[key]
            targets[name][: len(rows)] = rows
        buffer.pos = int(data["pos"])
        buffer.full = bool(data["full"])
        if "current_ep_start" in data.files and hasattr(buffer, "_current_ep_start"):
            buffer._current_ep_start[:] = data["current_ep_start"]
    if end_episode:
        end_last_episode(buffer)


def end_last_episode(buffer: Any) -> None:
    """Mark the newest stored transition of each env as a time-limit truncation (``dones = timeouts = 1``):
    training goes on from a fresh reset, so no (n-step) target may run from the cut episode into the next."""
    if hasattr(buffer, "truncate_last_trajectory"):  # HER: also closes the episodes' lengths
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # "the last trajectory will be truncated": meant
            buffer.truncate_last_trajectory()
        return
    if buffer.full or buffer.pos > 0:
        last = (buffer.pos - 1) % buffer.buffer_size
        for flag in ("dones", "timeouts"):
            if isinstance(getattr(buffer, flag, None), np.ndarray):
                getattr(buffer, flag)[last] = 1
