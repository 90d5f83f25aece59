"""torchfabrics: batched, differentiable geometric fabrics (Ratliff, Van Wyk et al., 2020) in PyTorch.

The top level holds what a fabric is built and run with; the rest lives in its module: ``torchfabrics.maps``
(``Compose``, ``Context``, ``autograd_jacobians``), ``energy`` (``Finsler``, ``DiagonalRiemannian``,
``Isotropic``), ``geometry`` (``Flat``, ``Generator``, ``LagrangianGeometry``), ``spec`` (``Spec``,
``energy_alpha``), ``fabric`` (``FabricInfo``), ``compiled`` (``export``, ``load_exported``), ``integrate``
(``INTEGRATORS``, ``Safety``, ``StepReport``), ``jacobian``, ``checks``, ``parameters``, ``components``, ``robots``
and ``presets``.
"""

from .compiled import compile
from .energy import Energy, Euclidean, Lagrangian, Riemannian
from .fabric import Damping, Fabric, Forcing, Leaf, SpeedControl, Weighted
from .geometry import Geometry, PotentialGeometry
from .integrate import rollout, step
from .layer import FabricLayer
from .maps import Function, Identity, TaskMap, check_map, linearize
from .potential import FunctionPotential, Potential

__version__ = "0.1.0"

__all__ = [
    "Damping",
    "Energy",
    "Euclidean",
    "Fabric",
    "FabricLayer",
    "Forcing",
    "Function",
    "FunctionPotential",
    "Geometry",
    "Identity",
    "Lagrangian",
    "Leaf",
    "Potential",
    "PotentialGeometry",
    "Riemannian",
    "SpeedControl",
    "TaskMap",
    "Weighted",
    "check_map",
    "compile",
    "linearize",
    "rollout",
    "step",
]
