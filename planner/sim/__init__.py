"""The physics check in MuJoCo (optional extra ``sim``: ``pip install 'palmgrasp[sim]'``).

- :mod:`~planner.sim.scene`: the MJCF scene (object, palms on sliders, sphere rings);
- :mod:`~planner.sim.run`: squeeze, load and disturbances, and the slip they cause;
- :mod:`~planner.sim.plan_sim`: a plan's scene and squeeze (from :mod:`planner.load`);
- :mod:`~planner.sim.pick_sim`: a pick's grasp, then its lift (the palms moved along it);
- :mod:`~planner.sim.worst_case`: the paper's worst-case object at the critical rim pair.

Importing this package without MuJoCo raises :class:`MissingExtraError` (one line naming
the extra), which ``palmgrasp simulate`` prints.
"""

from __future__ import annotations

from ..extras import MissingExtraError, require

require("mujoco", "the physics check (palmgrasp simulate, planner.sim)")

from .pick_sim import lift_motion, simulate_pick  # noqa: E402
from .plan_sim import grasp_scene, grasp_squeeze, plan_scene, plan_squeeze, simulate_plan  # noqa: E402
from .run import PalmMotion, PhaseResult, SimulationOptions, SimulationResult, disturbance_set, simulate  # noqa: E402
from .scene import SceneSpec, build_model, scene_xml  # noqa: E402
from .worst_case import critical_pair, worst_case_spec  # noqa: E402

__all__ = ["MissingExtraError", "PalmMotion", "PhaseResult", "SceneSpec", "SimulationOptions", "SimulationResult",
           "build_model", "critical_pair", "disturbance_set", "grasp_scene", "grasp_squeeze", "lift_motion",
           "plan_scene", "plan_squeeze", "scene_xml", "simulate", "simulate_pick", "simulate_plan",
           "worst_case_spec"]
