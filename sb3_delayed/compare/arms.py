"""Arms of a comparison: an rl-zoo algorithm plus hyperparameters set on top of its zoo entry.

An arm is written ``ALGO[:KEY=VALUE,KEY=VALUE...][@NAME]``: ``sac``, ``gsac``, ``sac:gamma=0.995``,
``gsac:delay_weights=[0,1]@gsac_paper``. Values are YAML (``[0, 1]``, ``0.995``, ``true``, ``'auto'``);
commas inside brackets belong to the value. ``sac:matched`` is stock SAC with the geometric discount
whose mean delay equals the comparison's GSAC arm's criterion (SPEC section 8: ``gamma / (1 - gamma)
= mean delay``), resolved per environment from that arm's entry. Without ``@NAME`` the arm's folder name
is made from its spec (``sac_gamma0.995``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

#: Keys only GSAC has: a SAC entry and a GSAC entry of the same env may differ by these alone.
GSAC_ONLY_KEYS = frozenset(
    {
        "delay",
        "gammas",
        "delay_weights",
        "delayed_update_ratio",
        "critic_layout",
        "normalize_levels",
        "entropy_scale",
        "terminal_targets",
        "criterion_origin",
        "truncated_elapsed_step",
        "backup_entropy",
    }
)
#: The override of ``sac:matched``.
MATCHED = "matched"


class ArmError(ValueError):
    """An arm spec, override or entry that cannot be used (the message says which and why)."""


class _ValueLoader(yaml.SafeLoader):
    """YAML as in the zoo's files, plus ``1e-3`` / ``3E5`` as floats (YAML 1.1 wants a dot: ``1.0e-3``)."""


_ValueLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


def parse_value(text: str, what: str) -> Any:
    """A YAML value of an override (``0.995``, ``[0, 1]``, ``1e-3``, ``'auto'``); ``ArmError`` names ``what``
    when it is not YAML or its brackets do not close."""
    if not text.strip():
        raise ArmError(f"{what}: no value after '='")
    for opening, closing in ("[]", "{}", "()"):
        if text.count(opening) != text.count(closing):
            raise ArmError(f"{what}: unbalanced {opening}{closing} in {text!r}")
    try:
        return yaml.load(text, Loader=_ValueLoader)  # noqa: S506 (a SafeLoader subclass)
    except yaml.YAMLError as error:
        raise ArmError(f"{what}: the value is not YAML: {text!r}") from error


@dataclass(frozen=True)
class Arm:
    """One arm: ``algo`` (an rl-zoo algorithm name) with ``overrides`` on top of its entry.

    :param name: the arm's folder name under ``runs/<env>/``
    :param algo: ``sac``, ``gsac`` or any algorithm rl-zoo knows
    :param overrides: hyperparameters replacing the entry's
    :param matched: ``sac:matched``: ``gamma`` is set per env to the GSAC arm's matched discount
    """

    name: str
    algo: str
    overrides: dict[str, Any] = field(default_factory=dict)
    matched: bool = False

    @property
    def is_gsac(self) -> bool:
        return self.algo == "gsac"


def _split_top_level(text: str) -> list[str]:
    """``a=1,b=[0,1]`` -> ``['a=1', 'b=[0,1]']``: commas inside brackets or braces are kept."""
    parts, depth, current = [], 0, ""
    for char in text:
        depth += char in "[{("
        depth -= char in "]})"
        if char == "," and depth == 0:
            parts.append(current)
            current = ""
        else:
            current += char
    parts.append(current)
    return [part.strip() for part in parts if part.strip()]


def _value_text(value: Any) -> str:
    if isinstance(value, (list, tuple)):
        return "-".join(_value_text(item) for item in value)
    return re.sub(r"[^A-Za-z0-9.+-]", "", str(value))


def parse_arm(spec: str, known_algos: set[str] | None = None) -> Arm:
    """The arm of a spec ``ALGO[:KEY=VALUE,...][@NAME]`` (module docstring); ``ArmError`` if malformed."""
    text, _, name = spec.partition("@")
    algo, _, options = text.partition(":")
    algo = algo.strip().lower()
    if not algo:
        raise ArmError(f"arm {spec!r}: no algorithm before ':' (e.g. 'sac', 'gsac:delay=2')")
    if known_algos is not None and algo not in known_algos:
        raise ArmError(f"arm {spec!r}: unknown algorithm {algo!r}; known: {', '.join(sorted(known_algos))}")
    overrides: dict[str, Any] = {}
    matched = False
    for part in _split_top_level(options):
        if part == MATCHED:
            if algo != "sac":
                raise ArmError(f"arm {spec!r}: 'matched' is an option of sac only (the horizon-matched SAC)")
            matched = True
            continue
        key, equals, value = part.partition("=")
        if not equals or not key.strip() or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", key.strip()):
            raise ArmError(f"arm {spec!r}: override {part!r} is not KEY=VALUE")
        overrides[key.strip()] = parse_value(value, f"arm {spec!r}, {key.strip()}")
    if matched and "gamma" in overrides:
        raise ArmError(f"arm {spec!r}: 'matched' sets gamma itself; do not give both")
    if not name:
        name = "_".join(
            [algo, *([MATCHED] if matched else []), *(f"{k}{_value_text(v)}" for k, v in overrides.items())]
        )
    if not re.fullmatch(r"[A-Za-z0-9_.+-]+", name):
        raise ArmError(f"arm {spec!r}: the name {name!r} may hold letters, digits and _ . + - only")
    return Arm(name=name, algo=algo, overrides=overrides, matched=matched)


def parse_arms(specs: list[str], known_algos: set[str] | None = None) -> list[Arm]:
    """Arms of several specs: unique names, and a GSAC arm for ``sac:matched`` to match."""
    arms = [parse_arm(spec, known_algos) for spec in specs]
    names = [arm.name for arm in arms]
    duplicated = sorted({name for name in names if names.count(name) > 1})
    if duplicated:
        raise ArmError(f"arms {duplicated} appear twice; give one a name with '@NAME'")
    if any(arm.matched for arm in arms) and not any(arm.is_gsac for arm in arms):
        raise ArmError("sac:matched matches the horizon of the comparison's GSAC arm: add a gsac arm")
    return arms


# ----------------------------------------------------------------------------------------------
# Entries
# ----------------------------------------------------------------------------------------------
def read_entry(config: Path, env_id: str, use_default: bool = True) -> dict[str, Any]:
    """The entry of ``env_id`` in an rl-zoo file, else its ``default`` entry (unless ``use_default`` is
    False); ``ArmError`` if neither."""
    try:
        with open(config) as handle:
            table = yaml.load(handle, Loader=yaml.UnsafeLoader)  # rl-zoo's own files use python tags
    except OSError as error:
        raise ArmError(f"cannot read the hyperparameter file {config}: {error.strerror}") from error
    if not isinstance(table, dict):
        raise ArmError(f"{config} is not an rl-zoo hyperparameter file (a mapping of env ids to entries)")
    if env_id in table:
        return dict(table[env_id])
    if use_default and "default" in table:
        return dict(table["default"])
    fallback = " and no 'default' entry" if use_default else ""
    raise ArmError(f"{config} has no entry for {env_id!r}{fallback}")


def arm_entry(arm: Arm, base_entry: dict[str, Any]) -> dict[str, Any]:
    """The arm's entry: the file's with the overrides on top; a ``delay`` override that does not match the
    entry's ``gammas`` repeats their last discount (e.g. delay 2 from a delay-1 entry)."""
    entry = {**base_entry, **arm.overrides}
    delay, gammas = entry.get("delay"), entry.get("gammas")
    if "delay" in arm.overrides and "gammas" not in arm.overrides and gammas is not None:
        if len(gammas) != int(delay) + 1:
            entry["gammas"] = [*gammas[: int(delay) + 1], *[gammas[-1]] * (int(delay) + 1 - len(gammas))]
    return entry


def matched_gamma(gsac_entry: dict[str, Any]) -> float:
    """The geometric discount with the mean delay of a GSAC entry's criterion (its gammas and weights,
    or GSAC's defaults for those it does not set)."""
    from sb3_delayed.discount import DelayedDiscount
    from sb3_delayed.gsac.options import _DEFAULT_GAMMA, check_delay_weights, check_level_gammas

    delay = int(gsac_entry.get("delay", 1))
    gammas = check_level_gammas(gsac_entry.get("gammas"), gsac_entry.get("gamma", _DEFAULT_GAMMA), delay)
    weights = check_delay_weights(gsac_entry.get("delay_weights"), gammas)
    return round(DelayedDiscount(gammas, weights).matched_gamma(), 6)


def entry_differences(sac_entry: dict[str, Any], gsac_entry: dict[str, Any]) -> dict[str, tuple[Any, Any]]:
    """Keys other than ``GSAC_ONLY_KEYS`` whose values differ: ``key -> (sac value, gsac value)``. SAC's
    ``gamma`` is compared with GSAC's ``gamma_0`` (``gammas[0]``, else its ``gamma``; 0.99 when unset)."""
    from sb3_delayed.gsac.options import _DEFAULT_GAMMA

    keys = (set(sac_entry) | set(gsac_entry)) - GSAC_ONLY_KEYS - {"gamma"}
    differences = {
        key: (sac_entry.get(key), gsac_entry.get(key))
        for key in sorted(keys)
        if sac_entry.get(key) != gsac_entry.get(key)
    }
    sac_gamma = sac_entry.get("gamma", _DEFAULT_GAMMA)
    gsac_gamma = (gsac_entry.get("gammas") or [gsac_entry.get("gamma", _DEFAULT_GAMMA)])[0]
    if sac_gamma != gsac_gamma:
        differences["gamma"] = (sac_gamma, gsac_gamma)
    return differences
