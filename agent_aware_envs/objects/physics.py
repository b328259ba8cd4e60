"""How the object joint resists: friction that holds, viscous damping, and the part's weight.

A :class:`JointPhysics` is one joint's resistance: a Coulomb friction, a viscous
damping and whether the movable part is counterbalanced (gravity off on it, as a
spring-balanced oven door) or carries its weight.

The friction holds. It is a spring anchored where the joint last stuck,
force-limited to the friction (a PhysX joint drive): below the friction the
joint stands still, deflected by at most :data:`HOLD_BAND`; at the friction the
spring saturates, the joint slips and the anchor is dragged along
(:func:`dragged_anchor`, every sub-step). So a door left under a torque below its
friction (its own weight, a light push) stands still, and above it moves at
(applied - friction) / damping.

:data:`JOINT_PHYSICS_PRESETS` name the settings an env's ``joint_physics=`` accepts, each a
revolute and a prismatic :class:`JointPhysics` (the prismatic values scaled from
the revolute ones as the calibrated pair is, friction x3 and damping x4).
:func:`resolve_joint_physics` turns a name or a ``JointPhysics`` into the joint's.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

HOLD_BAND = {"revolute": 1e-3, "prismatic": 1e-3}
"""How far (rad or m) a held joint may deflect before it slips: the holding spring's stiffness is friction / band."""
HOLD_TIME_S = 0.3
"""The holding spring's damping over its stiffness (s): it settles within the band instead of ringing."""


@dataclass(frozen=True)
class JointPhysics:
    """Resistance of the object joint.

    Attributes:
        friction: Coulomb friction (N m for revolute, N for prismatic joints); the joint holds below it.
        damping: viscous damping (N m s/rad or N s/m).
        counterbalanced: True: gravity is off on the movable part (a spring-balanced door stays where it is left
            at no cost); False: the part carries its weight, which the friction must hold.
    """

    friction: float
    damping: float
    counterbalanced: bool = True

    def __post_init__(self):
        if self.friction < 0 or self.damping < 0:
            raise ValueError(f"joint friction and damping must not be negative, got {self.friction}, {self.damping}")

    def steady_speed(self, applied: float) -> float:
        """Steady joint speed under a constant applied torque/force besides the part's weight (rad/s or m/s)."""
        excess = abs(applied) - self.friction
        if excess <= 0:
            return 0.0
        return math.inf if self.damping == 0 else excess / self.damping

    def as_json(self) -> dict:
        """The fields as a JSON-serialisable dict."""
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict) -> JointPhysics:
        """Inverse of :meth:`as_json`.

        An older export's ``stiction_damping`` (a creeping friction's slope) is dropped.
        """
        return cls(**{k: v for k, v in data.items() if k != "stiction_damping"})


@dataclass(frozen=True)
class Preset:
    """A named joint physics for both joint types.

    Attributes:
        name: what ``joint_physics=`` takes.
        revolute: doors' physics; prismatic: drawers'.
        description: one line for the docs and errors.
    """

    name: str
    revolute: JointPhysics
    prismatic: JointPhysics
    description: str

    def for_joint(self, joint_type: str) -> JointPhysics:
        """The physics of a ``joint_type`` ("revolute" or "prismatic") joint."""
        return self.revolute if joint_type == "revolute" else self.prismatic


def _preset(name: str, friction: float, damping: float, counterbalanced: bool, description: str) -> Preset:
    # prismatic from revolute as the calibrated pair: 1.0 N m -> 3.0 N, 2.0 N m s/rad -> 8.0 N s/m
    return Preset(name, JointPhysics(friction, damping, counterbalanced),
                  JointPhysics(3.0 * friction, 4.0 * damping, counterbalanced), description)


def _pair(name: str, friction: float, damping: float, what: str) -> tuple[Preset, Preset]:
    return (_preset(f"{name}-balanced", friction, damping, True, f"{what}; the part counterbalanced"),
            _preset(f"{name}-weighted", friction, damping, False, f"{what}; the part carries its weight"))


JOINT_PHYSICS_PRESETS: dict[str, Preset] = {p.name: p for p in (
    *_pair("calibrated", 1.0, 2.0, "1 N m friction, 2 N m s/rad damping (a 3.3 N push at the handle opens at 8 deg/s)"),
    *_pair("damping", 0.0, 20.0, "the paper's damping alone: no friction, 20 N m s/rad"),
    *_pair("friction", 40.0, 2.0, "the paper's friction alone: 40 N m, with the calibrated 2 N m s/rad damping"),
    *_pair("paper", 40.0, 20.0, "the paper's joint: 40 N m friction, 20 N m s/rad damping"),
    *_pair("firm", 4.0, 5.0, "4 N m friction, 5 N m s/rad damping: within what the oracle's hooked finger pulls"),
    *_pair("strong", 15.0, 10.0, "15 N m friction, 10 N m s/rad damping: within the oracle's hooked pull"),
    *_pair("sturdy", 17.5, 10.0, "17.5 N m friction, 10 N m s/rad damping: between strong and heavy"),
    *_pair("heavy", 20.0, 10.0, "20 N m friction, 10 N m s/rad damping: half the paper's joint"),
)}
"""Every preset by name (see :data:`JOINT_PHYSICS_ALIASES` for the short names)."""
JOINT_PHYSICS_ALIASES = {"calibrated": "calibrated-balanced", "paper": "paper-weighted"}
"""Short names: the calibrated joint as first built here (counterbalanced), the paper's (the door's weight on)."""
DEFAULT_JOINT_PHYSICS = "sturdy-weighted"
"""The preset of an env built without ``joint_physics=``. Chosen by the rule of
``docs/experiments/2026-12-23-joint-physics.md``: of the presets under which the oracle fully opens and fully closes
90% or more of the first 100 closed-loop ``paper-table2`` episodes, and under which a door stays where an episode
starts it, the one whose random-agent Table I rates are nearest the paper's."""


def preset_names() -> list[str]:
    """Every name ``joint_physics=`` accepts."""
    return sorted([*JOINT_PHYSICS_PRESETS, *JOINT_PHYSICS_ALIASES])


def preset(name: str) -> Preset:
    """The preset called ``name`` (an alias resolves); ValueError naming the valid ones otherwise."""
    canonical = JOINT_PHYSICS_ALIASES.get(name, name)
    if canonical not in JOINT_PHYSICS_PRESETS:
        raise ValueError(f"unknown joint_physics {name!r}; valid presets: {preset_names()}, or a JointPhysics")
    return JOINT_PHYSICS_PRESETS[canonical]


def resolve_joint_physics(value: str | JointPhysics, joint_type: str) -> tuple[str, JointPhysics]:
    """(recorded name, physics) of a ``joint_physics=`` value for a ``joint_type`` joint.

    A preset name is recorded by its canonical name; a ``JointPhysics`` as "custom".
    """
    if isinstance(value, JointPhysics):
        return "custom", value
    if not isinstance(value, str):
        raise ValueError(f"joint_physics must be a preset name or a JointPhysics, got {type(value).__name__}; "
                         f"valid presets: {preset_names()}")
    chosen = preset(value)
    return chosen.name, chosen.for_joint(joint_type)


def dragged_anchor(anchor, q, band: float):
    """Where the holding spring is anchored after the joint moved to ``q``: within ``band`` of it (same shapes).

    Works on NumPy arrays, NumPy scalars and torch tensors alike.
    """
    return anchor + ((q - band) - anchor).clip(min=0) - (anchor - (q + band)).clip(min=0)


_ZERO32 = np.float32(0.0)


def _positive_part32(x: np.float32) -> np.float32:
    """``max(x, 0)`` as NumPy's ``clip(min=0)`` gives it: NaN stays NaN, -0.0 becomes +0.0."""
    return _ZERO32 if x <= _ZERO32 else x


def dragged_anchor32(anchor: np.float32, q: np.float32, band: np.float32) -> np.float32:
    """:func:`dragged_anchor` of float32 scalars, the same operations in the same order (so the same bits).

    The one-CPU-env sub-step runs it ten times a control step, where the array calls of :func:`dragged_anchor`
    cost a fifth of the physics step beside them.
    """
    return (anchor + _positive_part32((q - band) - anchor)) - _positive_part32(anchor - (q + band))
