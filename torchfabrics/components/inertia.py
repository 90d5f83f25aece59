"""Base inertia (Sec. 10.3.2, eq. 128): a flat geometry with metric scale * I everywhere, so the root
metric stays positive definite when other priorities vanish."""

from __future__ import annotations

from ..checks import check_instance, check_positive
from ..energy import Euclidean
from ..fabric import Leaf
from ..maps import Identity, TaskMap


class BaseInertia(Leaf):
    """Le = scale/2 |qd|^2 on ``map`` (default: the configuration space itself); paper: scale = 1."""

    def __init__(self, scale: float = 1.0, map: TaskMap | None = None):
        check_instance(map, "map", TaskMap, optional=True)
        super().__init__(Identity() if map is None else map, Euclidean(check_positive(scale, "scale")))
