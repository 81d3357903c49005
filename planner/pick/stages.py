"""The stages of a pick, what each one does, and where the palms are between them.

A pick takes both arms from a start posture to holding the box ``lift_m`` above where it
was, in named stages (:class:`Stage`), each a joint trajectory of both arms:

1. ``reach``: from the start posture to the *pre-grasp*, both palms ``standoff_m`` back
   from their faces along the palm normals, clear of everything (the only stage whose
   path is free: :mod:`planner.pick.motion` plans it);
2. ``approach``: both palms straight along their normals onto the faces, simultaneously,
   orientation held;
3. ``squeeze``: both palms ``squeeze_m`` further along their normals, the box held still
   (geometrically the palms sink ``squeeze_m`` into its faces: the compression a
   compliant controller turns into the grip force);
4. ``lift``: box and palms straight up by ``lift_m`` together, the palm-to-box poses
   fixed, so the closure margin of the contacts (each palm where its face is, the
   squeeze being the controller's compression) is the grasp's at every instant;
5. ``hold``: the lifted posture held for ``hold_s``; or, with ``retreat=True``,
   ``place`` (the lift backwards: the box set down where it was) and ``retreat`` (the
   squeeze and the approach backwards: the palms released and back at the pre-grasp).

Stages 2-5 move the palms along straight lines (:mod:`planner.pick.cartesian`); their
palm poses follow from the grasp's contact poses ``T_k`` (:class:`PalmTargets`).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from ..exceptions import InputError
from ..validation import as_nonnegative, as_number, as_positive


class Stage(StrEnum):
    """A stage of a pick, by its name in the trajectory file."""

    REACH = "reach"
    """Start posture to pre-grasp, clear of the box, the table, the obstacles and the robot."""
    APPROACH = "approach"
    """Both palms straight along their normals onto their faces."""
    SQUEEZE = "squeeze"
    """Both palms ``squeeze_m`` further along their normals (the box does not move)."""
    LIFT = "lift"
    """Box and palms up by ``lift_m``, palm-to-box poses fixed."""
    HOLD = "hold"
    """The lifted posture held."""
    PLACE = "place"
    """The lift backwards: the box set down where it was."""
    RETREAT = "retreat"
    """The squeeze and the approach backwards: palms released, back at the pre-grasp."""

    @property
    def carries_box(self) -> bool:
        """The box moves with the palms in this stage (or is held up by them)."""
        return self in (Stage.LIFT, Stage.HOLD, Stage.PLACE)


MAX_SQUEEZE_M = 0.05
"""Largest squeeze accepted [m]: beyond a few centimetres it is no longer a squeeze."""


@dataclass(frozen=True)
class PickParameters:
    """How far the palms move in each stage (validated when made).

    The standoff has a desired and a minimum value, as MoveIt's approach motions have
    (``desired_distance`` and ``min_distance``): near the edge of the arms' reach a palm
    on a far face cannot back off as far as desired; the pick then starts its approach
    from as far back as the arms reach, and fails only below ``min_standoff_m``.

    Attributes:
        standoff_m: Desired distance of the pre-grasp palms from their faces, along the normals [m], > 0.
        min_standoff_m: Smallest standoff accepted [m], in (0, ``standoff_m``]; None: a
            quarter of ``standoff_m``.
        squeeze_m: How far the palms press past the faces [m], in [0, :data:`MAX_SQUEEZE_M`].
        lift_m: How high box and palms are lifted [m], > 0.
        retreat: After the lift, set the box down and retreat (``place``, ``retreat``)
            instead of holding it (``hold``).
        hold_s: How long the lifted posture is held [s], >= 0 (without ``retreat``).

    Raises:
        InputError: A value out of range (the message names it).
    """

    standoff_m: float = 0.08
    min_standoff_m: float | None = None
    squeeze_m: float = 0.005
    lift_m: float = 0.10
    retreat: bool = False
    hold_s: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "standoff_m", as_positive(self.standoff_m, "standoff_m", unit="m"))
        minimum = 0.25 * self.standoff_m if self.min_standoff_m is None else self.min_standoff_m
        object.__setattr__(self, "min_standoff_m", as_number(minimum, "min_standoff_m", positive=True,
                                                             within=(0.0, self.standoff_m), unit="m"))
        object.__setattr__(self, "squeeze_m", as_number(self.squeeze_m, "squeeze_m", within=(0.0, MAX_SQUEEZE_M),
                                                        unit="m"))
        object.__setattr__(self, "lift_m", as_positive(self.lift_m, "lift_m", unit="m"))
        object.__setattr__(self, "hold_s", as_nonnegative(self.hold_s, "hold_s", unit="s"))
        if not isinstance(self.retreat, bool):
            raise InputError("retreat", f"must be True or False, got {self.retreat!r}")

    @property
    def stages(self) -> tuple[Stage, ...]:
        """The stages in order."""
        tail = (Stage.PLACE, Stage.RETREAT) if self.retreat else (Stage.HOLD,)
        return (Stage.REACH, Stage.APPROACH, Stage.SQUEEZE, Stage.LIFT, *tail)

    @property
    def lift_vector(self) -> np.ndarray:
        """The lift's displacement [m] (world z up)."""
        return np.array([0.0, 0.0, self.lift_m])

    def to_dict(self) -> dict:
        """Plain JSON types."""
        return {"standoff_m": self.standoff_m, "min_standoff_m": self.min_standoff_m, "squeeze_m": self.squeeze_m,
                "lift_m": self.lift_m,
                "retreat": self.retreat, "hold_s": self.hold_s}


def shifted(T: np.ndarray, d: np.ndarray) -> np.ndarray:
    """The pose ``T`` translated by ``d`` [m] (world frame), orientation unchanged."""
    out = np.array(T, dtype=float)
    out[:3, 3] += d
    return out


@dataclass(frozen=True)
class PalmTargets:
    """The palm poses between the stages, from the contact poses (4x4 per arm, world frame).

    Attributes:
        contact: On the faces (the grasp's palm poses).
        pre_grasp: ``standoff_m`` back along each palm normal.
        squeezed: ``squeeze_m`` forward along each palm normal.
        lifted: The squeezed poses raised by ``lift_m``.
    """

    contact: dict[str, np.ndarray]
    pre_grasp: dict[str, np.ndarray]
    squeezed: dict[str, np.ndarray]
    lifted: dict[str, np.ndarray]

    @classmethod
    def of(cls, contact: dict[str, np.ndarray], params: PickParameters, standoff_m: float | None = None) -> PalmTargets:
        """The targets of ``params`` around the contact poses ``contact`` (with ``standoff_m``
        instead of the desired standoff, if given)."""
        def along(d: float) -> dict[str, np.ndarray]:
            return {arm: shifted(T, d * T[:3, 2]) for arm, T in contact.items()}

        squeezed = along(params.squeeze_m)
        return cls(contact={arm: np.array(T, dtype=float) for arm, T in contact.items()},
                   pre_grasp=along(-(params.standoff_m if standoff_m is None else standoff_m)), squeezed=squeezed,
                   lifted={arm: shifted(T, params.lift_vector) for arm, T in squeezed.items()})
