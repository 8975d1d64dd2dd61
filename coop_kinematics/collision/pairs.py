"""Which pairs of bodies a cell checks (issue 20, part 1; docs/collision.md, "Pairs").

- every tool-robot body against every part-robot body;
- both robots' bodies against every obstacle;
- each robot against itself, for bodies on links that are not adjacent: frames i and j with
  |i - j| >= 2, where the tip frame n + 1 counts as frame n (the tool is fixed to link n);
- never a pair that no joint moves (both on a robot base, frame 0, or on the world);
- never a pair named in ``disabled_pairs`` (by body names or link names);
- the tool (tool robot, frame n + 1) against the workpiece (part robot, frame n + 1) only
  when a ``tool_workpiece_margin`` is given: reaching the surface is the task itself.

Bodies are named as in the scene: robot bodies carry their prefix (``tool/``, ``part/``).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from coop_kinematics.model.collision import CollisionBody

TOOL, PART, OBSTACLE = 0, 1, 2  # which side a body is on


@dataclass(frozen=True)
class SceneBody:
    """A body of the scene: the body, its side (TOOL, PART, OBSTACLE) and its robot's joint
    count n (0 for an obstacle)."""

    body: CollisionBody
    side: int
    n_joints: int

    @property
    def moves(self) -> bool:
        """True when a joint moves it (a robot frame >= 1)."""
        return self.side != OBSTACLE and self.body.frame >= 1

    @property
    def is_tip(self) -> bool:
        """True for the tool / workpiece: a body on its robot's tip frame n + 1."""
        return self.side != OBSTACLE and self.body.frame == self.n_joints + 1

    @property
    def rigid_link(self) -> int:
        """The link it is fixed to: its frame, with the tip n + 1 counted as link n."""
        return min(self.body.frame, self.n_joints)


def _disabled(a: CollisionBody, b: CollisionBody, disabled: set[frozenset[str]]) -> bool:
    return any(frozenset((x, y)) in disabled for x in (a.name, a.link) for y in (b.name, b.link))


def checked_pairs(bodies: Sequence[SceneBody], disabled_pairs: Iterable[frozenset[str]] = (),
                  tool_workpiece: bool = False) -> list[tuple[int, int]]:
    """Index pairs (i, j) into ``bodies`` that the scene checks, by the rules of the module
    docstring; in a fixed order (i < j, tool/part first). ``disabled_pairs``: sets of two
    names, each a body's or a link's name; a name that matches no body raises ValueError."""
    disabled = {frozenset(pair) for pair in disabled_pairs}
    known = {name for entry in bodies for name in (entry.body.name, entry.body.link)}
    for pair in disabled:
        if len(pair) != 2:
            raise ValueError(f"disabled pair {sorted(pair)} must name two different bodies")
        unknown = sorted(pair - known)
        if unknown:
            raise ValueError(f"disabled pair {sorted(pair)}: no body or link {unknown[0]!r}")
    pairs: list[tuple[int, int]] = []
    for i, a in enumerate(bodies):
        for j in range(i + 1, len(bodies)):
            b = bodies[j]
            if not (a.moves or b.moves):  # bases and obstacles: no joint changes it
                continue
            if a.side == b.side:  # a self pair (two obstacles never move)
                if abs(a.rigid_link - b.rigid_link) < 2:
                    continue
            elif a.is_tip and b.is_tip and not tool_workpiece:
                continue
            if _disabled(a.body, b.body, disabled):
                continue
            pairs.append((i, j))
    return pairs
