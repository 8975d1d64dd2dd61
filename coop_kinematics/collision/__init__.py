"""Distance queries of a cell of two robots and their velocity-damper rows (ROS-free).

- :mod:`.scene`: :class:`CollisionScene` (built once: every coal object), ``damper_rows``
  (eq. D2), ``distances``, ``body_poses``; :class:`DamperRows`;
- :mod:`.pairs`: which pairs are checked (tool vs part, robots vs obstacles, self pairs of
  links that are not adjacent, disabled pairs);
- :mod:`.jacobian`: the point Jacobian of a witness point (eq. D1) and the loop that builds
  the damper rows from it (eq. D2);
- :mod:`.geometry`: the model's shapes as coal geometries, bounding spheres and capsules, and
  the loops that place the shapes and run the broadphase.

The shapes themselves are data in :mod:`coop_kinematics.model.collision`; docs/collision.md
gives the model, the files it is read from and the equations.
"""

from coop_kinematics.collision.scene import CollisionQueryError, CollisionScene, DamperRows

__all__ = ["CollisionQueryError", "CollisionScene", "DamperRows"]
