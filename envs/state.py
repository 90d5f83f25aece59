"""What changes in a fabric task: the ``State`` of B environments (robot state, ``Scene``, hold counter), and
row-wise selection and replacement on such trees of tensors (``torchfabrics.tree``)."""

from __future__ import annotations

from dataclasses import dataclass

from torch import Tensor

from torchfabrics import tree
from torchfabrics.components import Obstacles, Spheres


@dataclass(frozen=True)
class Scene:
    """One episode's goal and obstacles: a tuple of obstacle sets (``torchfabrics.components``: ``Spheres``,
    ``Capsules``, ``Boxes``, ``Planes``, ``Points``), one per slot group of the task's ``layout``
    (``envs.scene.Slots``), in its order, each padded to the group's fixed slot count and masked. Moving sets
    (velocities) are stored at the scene's time: a step returns the scene one step later, so steps stay pure."""

    goal: Tensor  # (B, d) end-effector goal
    obstacles: tuple[Obstacles, ...]  # one set per slot group, (B, K_g, ...) each

    @property
    def spheres(self) -> Spheres:
        """The scene's first ``Spheres`` set (today's envs: all their obstacles)."""
        for s in self.obstacles:
            if isinstance(s, Spheres):
                return s
        raise ValueError("this scene has no Spheres set; use scene.obstacles")

    # the first Spheres set's fields, as the scenes had them when obstacles were spheres only
    @property
    def centers(self) -> Tensor:
        """(B, K, d): ``spheres.centers``."""
        return self.spheres.centers

    @property
    def radii(self) -> Tensor:
        """(B, K): ``spheres.radii``."""
        return self.spheres.radii

    @property
    def mask(self) -> Tensor:
        """(B, K) bool: ``spheres.active``."""
        return self.spheres.active


@dataclass(frozen=True)
class State:
    """The state of B environments: robot state, scene and the success hold counter."""

    q: Tensor  # (B, n)
    qd: Tensor  # (B, n)
    scene: Scene
    hold: Tensor  # (B,) int64: consecutive steps with the end effector within the success radius


def tree_put(state, index: Tensor, new):
    """A copy of ``state`` (a tree of tensors: ``State``, ``Scene``, obstacle sets) with rows ``index`` replaced by
    ``new``'s (``torchfabrics.tree.put``)."""
    return tree.put(state, index, new)


def tree_take(state, index: Tensor):
    """Rows ``index`` of a tree of tensors, e.g. a State or Scene (``torchfabrics.tree.take``)."""
    return tree.take(state, index)


def tree_cat(trees: list):
    """Row-wise concatenation of trees of tensors of one structure (``torchfabrics.tree.cat``)."""
    return tree.cat(trees)
