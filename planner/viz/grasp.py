"""A palm pair as drawn: both palms, their friction cones, the critical rim point, the verdict.

The drawing shows why a grasp holds: each palm is a thin disk of the real radius at its
palm pose, and each palm's friction cone (:func:`planner.geometry.cones.friction_cone`;
ERRATA, "exact geometry"; paper eqs 8 and 24a) is drawn from its focal point, long enough
to pass the other palm. The configuration is a force-closure grasp configuration (FCGC)
exactly when each palm lies inside the other palm's cone; a cone is drawn green when it
contains the other palm's whole rim and red when it does not. The rim point that sets the
closure margin (:func:`planner.geometry.margin.closure_margin_details`) is marked with a
small sphere, and a label states the verdict. A failed plan is still drawn (what the
solver reached) with red cones and the label "NOT A GRASP".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..exceptions import InputError
from ..geometry.cones import FrictionCone, friction_cone
from ..geometry.margin import MarginDetails, as_grasp, closure_margin_details
from ..transforms import as_transform
from ..validation import as_positive
from .label import draw_label, fit
from .paths import CRITICAL_PATH, NOT_A_GRASP_PATH
from .primitives import CRITICAL_COLOUR, GREEN, RED, check_name, check_vis, draw_cone, draw_palm, draw_point


@dataclass(frozen=True)
class GraspDrawing:
    """What :func:`draw_grasp` drew, and why it coloured it so.

    Attributes:
        names: The two palm names, in the order (palm 1, palm 2) of the checker.
        palm_poses: Name -> 4x4 palm pose.
        cones: Name -> :class:`FrictionCone`.
        contains_other: Name -> True when that palm's cone contains the other palm's rim
            (margin > 0 in that direction); None where the verdict does not record it
            (see :class:`Verdict`).
        margin: Exact closure margin [m] (> 0: FCGC).
        fcgc: ``margin > 0``.
        is_grasp: What the label says: ``fcgc`` and not overridden by a failed plan.
        critical_point: World position [m] of the rim point that sets the margin.
        critical_palm: Name of the palm that rim point belongs to; None where the verdict
            does not record it.
        colours: Scene path -> colour (0xRRGGBB) of the cones.
        label: The verdict: ``"FCGC  margin <m> mm"`` or ``"NOT A GRASP: <full reason>"``
            (the scene shows the headline and the reason's first clause).
        paths: Role -> scene path of every node drawn.
        label_position: Where the verdict label is centred [m] (None when not drawn).
    """

    names: tuple[str, str]
    palm_poses: dict[str, np.ndarray]
    cones: dict[str, FrictionCone]
    contains_other: dict[str, bool | None]
    margin: float
    fcgc: bool
    is_grasp: bool
    critical_point: np.ndarray
    critical_palm: str | None
    colours: dict[str, int]
    label: str
    paths: dict[str, str] = field(default_factory=dict)
    label_position: np.ndarray | None = None


@dataclass(frozen=True)
class Verdict:
    """What a drawing says about a palm pair's closure: the margin and the rim point that sets it.

    Either computed from the poses (:meth:`of_details`, what :func:`draw_grasp` does for a
    raw palm pair) or taken from a record that already holds it (:meth:`recorded`: a
    plan's verified margin and critical point, drawn without computing them again).

    Attributes:
        margin: Exact closure margin [m] (> 0: FCGC).
        critical_point: World position [m] of the rim point that sets the margin, shape (3,).
        critical_palm: Name of the palm that rim point belongs to; None when not recorded.
        contains_other: Palm name -> whether that palm's cone contains the other palm's
            whole rim; None when not recorded.
    """

    margin: float
    critical_point: np.ndarray
    critical_palm: str | None
    contains_other: dict[str, bool | None]

    @classmethod
    def of_details(cls, details: MarginDetails, names: tuple[str, str]) -> Verdict:
        """From :func:`planner.geometry.margin.closure_margin_details` of (palm 1, palm 2) = ``names``."""
        n1, n2 = names
        return cls(margin=details.margin, critical_point=np.array(details.critical_point),
                   critical_palm=n2 if details.critical_palm == 2 else n1,
                   contains_other={n1: details.margin_2_in_1 > 0.0, n2: details.margin_1_in_2 > 0.0})

    @classmethod
    def recorded(cls, margin: float, critical_point: object, names: tuple[str, str]) -> Verdict:
        """From a recorded closure margin and its critical point (e.g. a plan's verification).

        The closure margin is the smaller of the two directional margins, so a positive one
        means that both cones contain the other palm; a record of it does not say which
        cone fails when it is not positive, nor which palm the point is on (both None).

        Raises:
            InputError: A non-finite margin or a critical point that is not a finite 3-vector.
        """
        margin = float(margin)
        p = np.array(critical_point, dtype=float)
        if not math.isfinite(margin):
            raise InputError("margin", f"expected a finite closure margin [m], got {margin!r}")
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise InputError("critical_point", f"expected a finite 3-vector [m], got {p.tolist()}")
        contains = margin > 0.0 or None
        return cls(margin=margin, critical_point=p, critical_palm=None,
                   contains_other={n: contains for n in names})


def check_names(names: object) -> tuple[str, str]:
    """Two different scene names for the two palms.

    Raises:
        InputError: If ``names`` is not two valid, different names.
    """
    if not isinstance(names, (tuple, list)) or len(names) != 2:
        raise InputError("names", f"expected two palm names, got {names!r}")
    a, b = (check_name(n) for n in names)
    if a == b:
        raise InputError("names", f"the two palm names must differ, got {a!r} twice")
    return a, b


def draw_grasp(vis: Any, T1: object, T2: object, palm_radius: float, mu: float, *,
               grasp: str = "outside-in", names: tuple[str, str] = ("palm1", "palm2"),
               failed: str | None = None, failed_short: str | None = None, label: bool = True,
               verdict: Verdict | None = None, load_line: str | None = None) -> GraspDrawing:
    """Draw two palms, their friction cones, the critical rim point and the verdict.

    Cone ``i`` is green when it contains palm ``j``'s whole rim (directional margin > 0
    from :func:`planner.geometry.margin.closure_margin_details`, or as ``verdict``
    records it) and red when it does not or that is not recorded; both are red when
    ``failed`` is given. The rim point that sets the closure margin is a gold sphere at
    :data:`planner.viz.paths.CRITICAL_PATH`.

    Args:
        vis: A ``meshcat.Visualizer``.
        T1: Pose of palm 1 (4x4, z = palm normal towards the object).
        T2: Pose of palm 2.
        palm_radius: Palm radius ``a`` [m], > 0.
        mu: Friction coefficient, > 0.
        grasp: ``"outside-in"`` (front cones, eq 24a) or ``"inside-out"`` (rear, eq 24b).
        names: Scene names of palm 1 and palm 2 (e.g. the arm names).
        failed: When the drawing shows a failed plan: the reason. Cones are then red and
            the label reads "NOT A GRASP: <reason>".
        failed_short: The label's second line for ``failed`` (default: ``failed`` cut to fit,
            :func:`planner.viz.label.fit`).
        label: Draw the verdict label above the palms.
        load_line: The label's second line under a grasp's headline (issue 15: the plan's
            load, :meth:`planner.load.LoadAnalysis.label`); ignored when it is not a grasp.
        verdict: The margin and critical point when the caller already holds them (a
            plan's verification, :meth:`Verdict.recorded`, keyed by ``names``); None
            computes them from the poses.

    Returns:
        :class:`GraspDrawing`.

    Raises:
        InputError: Bad poses, radius, mu, grasp or names, or a verdict about other palms.
    """
    vis = check_vis(vis)
    n1, n2 = check_names(names)
    A = as_transform(T1, "T1")
    B = as_transform(T2, "T2")
    a = as_positive(palm_radius, "palm_radius", unit="m")
    mu = as_positive(mu, "mu")
    grasp = as_grasp(grasp)
    if verdict is None:
        verdict = Verdict.of_details(closure_margin_details(A, B, a, mu, grasp=grasp), (n1, n2))
    elif set(verdict.contains_other) != {n1, n2}:
        raise InputError("verdict", f"expected a verdict about the palms {[n1, n2]}, "
                                    f"got one about {sorted(verdict.contains_other)}")
    fcgc = verdict.margin > 0.0
    is_grasp = fcgc and failed is None
    contains = {n1: verdict.contains_other[n1], n2: verdict.contains_other[n2]}
    cones = {n1: friction_cone(A, a, mu, reach=B, grasp=grasp),
             n2: friction_cone(B, a, mu, reach=A, grasp=grasp)}
    poses = {n1: A, n2: B}
    paths: dict[str, str] = {}
    colours: dict[str, int] = {}
    for name in (n1, n2):
        paths[f"palm:{name}"] = draw_palm(vis, name, poses[name], a)
        c = cones[name]
        colour = GREEN if contains[name] and failed is None else RED
        path = draw_cone(vis, name, c.apex, c.axis, c.half_angle, c.length, colour,
                         x_hint=c.T_world_cone[:3, 0])
        paths[f"cone:{name}"] = path
        colours[path] = colour
    paths["critical"] = draw_point(vis, CRITICAL_PATH, verdict.critical_point, max(0.006, 0.12 * a),
                                   CRITICAL_COLOUR)
    margin_mm = 1000.0 * verdict.margin
    if is_grasp:
        headline = text = f"FCGC  margin {margin_mm:.1f} mm"
        detail = fit(load_line) if load_line else None
    else:
        why = failed if failed is not None else f"margin {margin_mm:.1f} mm"
        headline, text = "NOT A GRASP", f"NOT A GRASP: {why}"
        detail = fit(failed_short if failed is not None and failed_short is not None else why)
        vis[NOT_A_GRASP_PATH].set_transform(np.eye(4))  # an empty, named node tests and users can find
        paths["not_a_grasp"] = NOT_A_GRASP_PATH
    label_position = None
    if label:
        top = max(A[2, 3], B[2, 3]) + max(c.base_radius for c in cones.values()) + 0.05
        centre = 0.5 * (A[:3, 3] + B[:3, 3])
        label_position = np.array([centre[0], centre[1], top])
        paths["label"] = draw_label(vis, headline, label_position, detail=detail,
                                    colour=GREEN if is_grasp else RED)
    return GraspDrawing(names=(n1, n2), palm_poses=poses, cones=cones, contains_other=contains,
                        margin=verdict.margin, fcgc=fcgc, is_grasp=is_grasp,
                        critical_point=np.array(verdict.critical_point), critical_palm=verdict.critical_palm,
                        colours=colours, label=text, paths=paths, label_position=label_position)
