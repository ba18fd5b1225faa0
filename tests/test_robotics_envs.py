"""gymnasium-robotics in the project's install: every family is made, reset and stepped, with the joint-type
patch of ``sb3_delayed.envs.robotics`` where the installed MuJoCo needs it (and only there)."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import types  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

pytest.importorskip("gymnasium_robotics", reason="gymnasium-robotics is not installed (extra 'mujoco')")

import gymnasium as gym  # noqa: E402
import gymnasium_robotics  # noqa: E402
import mujoco  # noqa: E402
from gymnasium_robotics.utils import mujoco_utils  # noqa: E402

from sb3_delayed.envs import import_gym_packages, robotics  # noqa: E402

gym.register_envs(gymnasium_robotics)

# one env of each family: Fetch, Shadow Hand, Franka Kitchen call the joint helpers; the mazes do not
FAMILIES = ["FetchReach-v4", "HandReach-v3", "FrankaKitchen-v1", "PointMaze_UMaze-v3", "AntMaze_UMaze-v5"]
HINGE_XML = (
    '<mujoco><worldbody><body><joint name="hinge" type="hinge"/><geom size="0.1"/></body>'
    "</worldbody></mujoco>"
)


@pytest.fixture
def unpatched():
    """gymnasium-robotics' helpers with the real ``mujoco``; the patch is put back afterwards."""
    was_patched = robotics.unpatch_mujoco_utils()
    yield
    robotics.unpatch_mujoco_utils()
    if was_patched:
        robotics.patch_mujoco_utils()


def hinge_model() -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = mujoco.MjModel.from_xml_string(HINGE_XML)
    return model, mujoco.MjData(model)


class _StrictJoint:
    """A joint-type member that, like MuJoCo >= 3.12's, equals a Python int but not a numpy integer."""

    def __init__(self, value: int) -> None:
        self.value = value

    def __int__(self) -> int:
        return self.value

    def __eq__(self, other: object) -> bool:
        return (type(other) is int or isinstance(other, _StrictJoint)) and int(other) == self.value

    __hash__ = None  # type: ignore[assignment]


def strict_mujoco() -> types.ModuleType:
    """A ``mujoco`` whose ``mjtJoint`` behaves as MuJoCo >= 3.12's, whatever MuJoCo is installed."""
    members = {name: _StrictJoint(int(member)) for name, member in mujoco.mjtJoint.__members__.items()}
    module = types.ModuleType("mujoco")
    module.mjtJoint = types.SimpleNamespace(__members__=members, **members)
    return module


def test_the_check_fails_with_strict_joint_types_and_passes_with_the_stand_in():
    # independent of the installed MuJoCo: the failure mode of 3.12+, and the stand-in's answer to it
    strict = strict_mujoco()
    assert robotics.joint_type_check_fails(strict)
    assert not robotics.joint_type_check_fails(robotics._MujocoWithIntJointTypes(strict))


def test_the_installed_mujoco_needs_the_patch_and_the_raw_helper_fails(unpatched):
    if not robotics.joint_type_check_fails():
        pytest.skip(f"MuJoCo {mujoco.__version__}: numpy joint types compare equal, no patch needed")
    model, data = hinge_model()
    joint_type = model.jnt_type[0]
    assert isinstance(joint_type, np.integer)
    assert joint_type not in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)  # the raw check
    assert joint_type == mujoco.mjtJoint.mjJNT_HINGE  # (numpy on the left still compares)
    with pytest.raises(AssertionError):
        mujoco_utils.get_joint_qpos(model, data, "hinge")


def test_the_patch_makes_the_helpers_work_and_is_idempotent_and_reversible(unpatched):
    real = mujoco_utils.mujoco
    needed = robotics.joint_type_check_fails()
    assert robotics.patch_mujoco_utils() is needed
    assert robotics.is_patched() is needed
    if not needed:
        assert mujoco_utils.mujoco is real
        return
    stand_in = mujoco_utils.mujoco
    assert robotics.patch_mujoco_utils() is True and mujoco_utils.mujoco is stand_in  # idempotent
    assert stand_in.mj_name2id is real.mj_name2id and stand_in.mjtObj is real.mjtObj  # all else is mujoco's
    assert {m.name: int(m) for m in stand_in.mjtJoint} == {
        name: int(member) for name, member in real.mjtJoint.__members__.items()
    }
    assert mujoco.mjtJoint is real.mjtJoint  # the real module is untouched
    model, data = hinge_model()
    mujoco_utils.set_joint_qpos(model, data, "hinge", 0.25)
    mujoco_utils.set_joint_qvel(model, data, "hinge", -1.5)
    np.testing.assert_array_equal(mujoco_utils.get_joint_qpos(model, data, "hinge"), [0.25])
    np.testing.assert_array_equal(mujoco_utils.get_joint_qvel(model, data, "hinge"), [-1.5])
    assert robotics.unpatch_mujoco_utils() is True and mujoco_utils.mujoco is real
    assert robotics.unpatch_mujoco_utils() is False


def test_importing_gymnasium_robotics_as_a_gym_package_applies_the_patch(unpatched):
    import_gym_packages(["gymnasium_robotics"])
    assert robotics.is_patched() is robotics.joint_type_check_fails()
    with pytest.raises(TypeError, match="sequence of module names"):
        import_gym_packages("gymnasium_robotics")
    with pytest.raises(ImportError, match="no_such_package"):
        import_gym_packages(["no_such_package"])


@pytest.mark.parametrize("env_id", FAMILIES)
@pytest.mark.filterwarnings("ignore:.*share an object:UserWarning")  # Franka Kitchen's own observations
def test_every_family_is_made_reset_and_stepped(env_id):
    import_gym_packages(["gymnasium_robotics"])
    env = gym.make(env_id)
    try:
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs)
        env.action_space.seed(0)
        for _ in range(3):
            obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            assert np.isfinite(reward)
        assert env.observation_space.contains(obs)
    finally:
        env.close()


def test_the_versions_benchmark_reports_every_family_built_through_the_patch():
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "benchmarks" / "robotics_versions.py"
    lines = subprocess.run(
        [sys.executable, str(script), "patched"], capture_output=True, text=True, check=True
    ).stdout.split()
    rows = [line.split(",") for line in lines]
    assert len(rows) == 6 and {row[4] for row in rows} == {"ok"}
    assert {row[0] for row in rows} == {mujoco.__version__}
    # the patch is applied exactly where this MuJoCo fails the check
    assert {row[2] for row in rows} == {str(robotics.joint_type_check_fails(mujoco))}
