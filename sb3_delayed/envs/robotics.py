"""gymnasium-robotics on newer MuJoCo releases: a narrow compatibility patch of its joint helpers.

**What fails.** gymnasium-robotics' helpers ``get_joint_qpos``, ``get_joint_qvel``, ``set_joint_qpos`` and
``set_joint_qvel`` (module ``gymnasium_robotics.utils.mujoco_utils``) read a joint's type from
``model.jnt_type`` (a numpy integer) and end with ``assert joint_type in (mujoco.mjtJoint.mjJNT_HINGE,
mujoco.mjtJoint.mjJNT_SLIDE)``. A tuple's ``in`` calls each *member's* ``==``, and from MuJoCo 3.12 on the
``mjtJoint`` members compare equal to a Python ``int`` but no longer to a numpy integer (``member ==
np.int32(3)`` is ``False``; ``np.int32(3) == member`` still holds). So the assertion fails on every hinge
and slide joint, and Fetch, Shadow Hand and Franka Kitchen cannot even be made; PointMaze and AntMaze never
call these helpers and work.

**The patch.** :func:`patch_mujoco_utils` leaves gymnasium-robotics' functions as they are and changes only
what they see under the name ``mujoco``: a stand-in for the ``mujoco`` module that hands out every
attribute of the real one, except ``mjtJoint``, which it gives as an :class:`enum.IntEnum` with the same
member names and values. An ``IntEnum`` member is an ``int``, so the comparisons above hold with numpy
integers again and every helper takes the branch it took on MuJoCo 3.11: the environments behave as
before, nothing else in gymnasium-robotics or MuJoCo changes, and the real ``mujoco`` module is untouched.

**When.** Only where it is needed: :func:`joint_type_check_fails` builds a one-hinge MuJoCo model and runs
the helpers' very check (``model.jnt_type[0] in (HINGE, SLIDE)``); no version string is read. The patch is
idempotent (a second call changes nothing) and :func:`unpatch_mujoco_utils` takes it back. sb3-delayed
applies it (:func:`patch_if_imported`) wherever it imports ``--gym-packages`` (``compare``, its runs,
``report``, ``train``), and on ``import sb3_delayed`` when gymnasium-robotics is already imported; a
script that imports gymnasium-robotics after sb3-delayed calls :func:`patch_mujoco_utils` itself.

Checked with gymnasium-robotics 1.4.2 and MuJoCo 4.2.0 (the project's install): the check fails, and with the
patch Fetch, Shadow Hand and Franka Kitchen are made, reset and stepped (``tests/test_robotics_envs.py``,
which also simulates the failure on any MuJoCo). Releases before 3.12 pass the check and are left alone.
"""

from __future__ import annotations

import enum
import sys
import types
from typing import Any

#: The module whose helpers compare joint types (imported by ``gymnasium_robotics`` itself).
MUJOCO_UTILS = "gymnasium_robotics.utils.mujoco_utils"
_HINGE_XML = (
    '<mujoco><worldbody><body><joint name="hinge" type="hinge"/><geom size="0.1"/></body>'
    "</worldbody></mujoco>"
)


class _MujocoWithIntJointTypes(types.ModuleType):
    """The ``mujoco`` module as the patched helpers see it: every attribute is the real module's, except
    ``mjtJoint``, an ``IntEnum`` with the same members (so a numpy joint type compares equal to them)."""

    #: marks the stand-in (``is_patched`` looks for it, which also holds after this module is reloaded)
    _sb3_delayed_int_joint_types = True

    def __init__(self, mujoco: types.ModuleType) -> None:
        super().__init__(mujoco.__name__, mujoco.__doc__)
        self.__wrapped__ = mujoco
        members = {name: int(member) for name, member in mujoco.mjtJoint.__members__.items()}
        self.mjtJoint = enum.IntEnum("mjtJoint", members)

    def __getattr__(self, name: str) -> Any:  # only called for what this object does not hold itself
        return getattr(self.__wrapped__, name)


def _mujoco_utils() -> types.ModuleType:
    try:
        import gymnasium_robotics.utils.mujoco_utils as mujoco_utils
    except ImportError as error:
        raise ImportError(
            f"gymnasium-robotics is not installed ({error}): pip install 'sb3-delayed[mujoco]'"
        ) from error
    return mujoco_utils


def joint_type_check_fails(mujoco: types.ModuleType | None = None) -> bool:
    """Whether gymnasium-robotics' joint-type check fails with this MuJoCo: a hinge joint's type, read from
    a model as the helpers read it, is not found ``in (mjJNT_HINGE, mjJNT_SLIDE)``.

    :param mujoco: the module whose ``mjtJoint`` is tested (default: the installed ``mujoco``; the patched
        helpers' stand-in passes)
    """
    import mujoco as real_mujoco

    namespace = mujoco if mujoco is not None else real_mujoco
    model = real_mujoco.MjModel.from_xml_string(_HINGE_XML)
    joint_type = model.jnt_type[0]
    return joint_type not in (namespace.mjtJoint.mjJNT_HINGE, namespace.mjtJoint.mjJNT_SLIDE)


def is_patched() -> bool:
    """Whether gymnasium-robotics' joint helpers already see the patched ``mujoco`` (False when
    gymnasium-robotics is not imported)."""
    module = sys.modules.get(MUJOCO_UTILS)
    stand_in = getattr(module, "mujoco", None)
    return bool(stand_in is not None and getattr(stand_in, "_sb3_delayed_int_joint_types", False))


def patch_mujoco_utils() -> bool:
    """Make gymnasium-robotics' joint helpers work with the installed MuJoCo (module docstring), if they need
    it. Idempotent.

    :return: True when the patch is in place (applied now or before), False when this MuJoCo does not need it
    :raises ImportError: gymnasium-robotics is not installed
    :raises RuntimeError: the check still fails with the patch (a MuJoCo change this patch does not cover)
    """
    mujoco_utils = _mujoco_utils()
    if is_patched():
        return True
    if not joint_type_check_fails(mujoco_utils.mujoco):
        return False
    stand_in = _MujocoWithIntJointTypes(mujoco_utils.mujoco)
    if joint_type_check_fails(stand_in):
        raise RuntimeError(
            "gymnasium-robotics' joint-type check fails with this MuJoCo even with integer joint types; "
            "sb3_delayed.envs.robotics does not cover this MuJoCo release"
        )
    mujoco_utils.mujoco = stand_in
    return True


def unpatch_mujoco_utils() -> bool:
    """Give gymnasium-robotics' helpers the real ``mujoco`` back.

    :return: True when a patch was removed, False when none was in place
    """
    if not is_patched():
        return False
    module = sys.modules[MUJOCO_UTILS]
    module.mujoco = module.mujoco.__wrapped__
    return True


def patch_if_imported() -> bool:
    """:func:`patch_mujoco_utils` when gymnasium-robotics is already imported; otherwise nothing (this never
    imports gymnasium-robotics, so it costs nothing to those who do not use it).

    :return: True when the patch is in place
    """
    if "gymnasium_robotics" not in sys.modules:
        return False
    return patch_mujoco_utils()
