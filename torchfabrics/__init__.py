"""torchfabrics: batched, differentiable geometric fabrics (Ratliff, Van Wyk et al., 2020) in PyTorch."""

from .energy import DiagonalRiemannian, Energy, Euclidean, Finsler, Isotropic, Lagrangian, Riemannian
from .fabric import Damping, Fabric, FabricInfo, Forcing, Leaf, SpeedControl
from .geometry import Flat, Generator, Geometry, LagrangianGeometry, PotentialGeometry
from .integrate import INTEGRATORS, Safety, StepReport, rollout, step
from .layer import FabricLayer
from .maps import Compose, Function, Identity, TaskMap, autograd_jacobians, check_map, linearize
from .potential import FunctionPotential, Potential
from .spec import Spec, energy_alpha

__version__ = "0.1.0"

__all__ = [
    "INTEGRATORS",
    "Compose",
    "Damping",
    "DiagonalRiemannian",
    "Energy",
    "Euclidean",
    "Fabric",
    "FabricInfo",
    "FabricLayer",
    "Finsler",
    "Flat",
    "Forcing",
    "Function",
    "FunctionPotential",
    "Generator",
    "Geometry",
    "Identity",
    "Isotropic",
    "Lagrangian",
    "LagrangianGeometry",
    "Leaf",
    "Potential",
    "PotentialGeometry",
    "Riemannian",
    "Safety",
    "Spec",
    "SpeedControl",
    "StepReport",
    "TaskMap",
    "autograd_jacobians",
    "check_map",
    "energy_alpha",
    "linearize",
    "rollout",
    "step",
]
