"""The FCGC geometry: numpy only, no optimizer, no robot model, no viewer.

- :mod:`planner.geometry.margin`: the signed point margin in a friction cone, the exact
  closure margin of two palms and the friction they require (ERRATA, "exact geometry");
- :mod:`planner.geometry.paper2d` / :mod:`planner.geometry.paper3d`: the paper's 2-D
  (section 5.1.5) and 3-D (section 5.2.3) algorithms, as corrected;
- :mod:`planner.geometry.cones`: a palm's friction cone as a finite solid (apex, axis,
  half-angle, a length that passes the other palm), what the viewer draws.

This layer imports neither casadi, pinocchio, coal nor meshcat (``tests/test_geometry.py``
proves it), so it can be used, and tested, on its own.
"""
