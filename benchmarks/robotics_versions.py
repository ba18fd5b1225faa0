"""Which gymnasium-robotics families construct, reset and step under the installed MuJoCo, without and with
the package's joint-type patch (``sb3_delayed.envs.robotics``): one line per family and mode.

Run it once per MuJoCo version, each in an environment that has that version (e.g. a venv with
``pip install mujoco==3.12.0`` in front of the project's packages):

    python benchmarks/robotics_versions.py plain      # gymnasium-robotics as it is
    python benchmarks/robotics_versions.py patched    # through sb3_delayed.envs.import_gym_packages

It prints ``<mujoco version>,<mode>,<patch applied>,<env id>,<ok or the exception's type>`` lines (CSV).
"""

from __future__ import annotations

import os
import sys
import warnings

# benchmarks/ holds scripts named like libraries (mujoco.py): keep them from shadowing imports
_here = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [path for path in sys.path if os.path.abspath(path or os.curdir) != _here]

import gymnasium as gym  # noqa: E402
import mujoco  # noqa: E402

#: one task of each family (the project's tests make the same ones)
FAMILIES = (
    "FetchReach-v4",
    "FetchPush-v4",
    "HandReach-v3",
    "FrankaKitchen-v1",
    "PointMaze_UMaze-v3",
    "AntMaze_UMaze-v5",
)


def main() -> None:
    mode = sys.argv[1] if len(sys.argv) > 1 else "plain"
    if mode not in ("plain", "patched"):
        raise SystemExit(f"mode must be 'plain' or 'patched', got {mode!r}")
    warnings.filterwarnings("ignore")
    if mode == "patched":
        from sb3_delayed.envs import import_gym_packages

        import_gym_packages(["gymnasium_robotics"])
    import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    outcomes = {}
    for env_id in FAMILIES:
        try:
            env = gym.make(env_id)
            env.reset(seed=0)
            env.step(env.action_space.sample())
            env.close()
            outcome = "ok"
        except Exception as error:  # noqa: BLE001 (the outcome is what is measured)
            outcome = type(error).__name__
        outcomes[env_id] = outcome
    # imported only now: importing sb3_delayed.envs patches gymnasium-robotics when it is imported
    from sb3_delayed.envs.robotics import is_patched

    patched = is_patched() if mode == "patched" else False
    for env_id, outcome in outcomes.items():
        print(f"{mujoco.__version__},{mode},{patched},{env_id},{outcome}")


if __name__ == "__main__":
    main()
