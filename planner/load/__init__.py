"""Can the arms hold it: squeeze, contact forces, joint torques and payload of a grasp.

numpy, scipy (HiGHS) and pinocchio only; no casadi. The layers:

- :mod:`~planner.load.contact`: the contact model of a flat disk palm (rim points,
  inscribed friction pyramids, affine pressure) as linear maps;
- :mod:`~planner.load.torques`: ``tau = g(q) + sum_i J_i^T w_i`` with pinocchio, and the
  URDF effort limits;
- :mod:`~planner.load.statics`: the least squeeze and the largest payload as SOCPs;
- :mod:`~planner.load.analysis`: :class:`LoadAnalysis` of one posture (``plan.load``);
- :mod:`~planner.load.selection`: what the planner asks when a problem gives a mass.
"""

from .analysis import DeferredBounds, LoadAnalysis, LoadBounds, LoadStatus, analyze_load
from .contact import ContactModel, PalmContacts, palm_contacts
from .statics import ContactForces, hold, load_wrench, max_payload
from .torques import ArmStatics, arm_statics

__all__ = ["ArmStatics", "ContactForces", "ContactModel", "DeferredBounds", "LoadAnalysis", "LoadBounds", "LoadStatus",
           "PalmContacts", "analyze_load", "arm_statics", "hold", "load_wrench", "max_payload", "palm_contacts"]
