"""Goal reaching: the goal offset task spaces (a position; a frame's axes, for an orientation goal), the
acceleration-based attractor potential and its priority metric (Sec. 9.3, eq. 123-125), and the attractor geometry
(eq. 153-156)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from ..checks import check_positive, check_tensor
from ..energy import Isotropic
from ..fabric import Forcing, Leaf
from ..geometry import PotentialGeometry
from ..jacobian import ConstantJacobian, IdentityJacobian, Linearization
from ..maps import Context, TaskMap
from ..ops import norm, sq_norm, tanh_switch
from ..potential import Potential
from ..tree import rebuild

_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(64)  # Gauss-Legendre on [-1, 1]


@dataclass(frozen=True)
class Goal:
    """A goal that moves (trajectory following): ``position`` (B, d) and optional ``velocity`` and ``acceleration``
    (B, d), so that goal(t) = position + velocity t + acceleration t^2 / 2. Pass it where a goal tensor goes
    (``GoalOffset``'s input): the attractor then acts on the relative offset (a dynamic fabric, ``torchfabrics.fabric``)
    and converges to the moving goal (Spahn et al., Lemma IV.11)."""

    position: Tensor
    velocity: Tensor | None = None
    acceleration: Tensor | None = None

    def __post_init__(self) -> None:
        p = check_tensor(self.position, "goal.position", ("B", "d"))
        for name in ("velocity", "acceleration"):
            if getattr(self, name) is not None:
                check_tensor(getattr(self, name), f"goal.{name}", tuple(p.shape), like=p)

    @property
    def moving(self) -> bool:
        return self.velocity is not None or self.acceleration is not None

    def at(self, dt) -> Goal:
        """The goal ``dt`` later (s; a float or a (B,) tensor, one time per row)."""
        if not self.moving:
            return self
        t = torch.as_tensor(dt, dtype=self.position.dtype, device=self.position.device)
        t = t.view(-1, 1) if t.ndim else t
        v = torch.zeros_like(self.position) if self.velocity is None else self.velocity
        a = self.acceleration
        position = self.position + v * t + (0.0 if a is None else 0.5 * a * t * t)
        return rebuild(self, position=position, velocity=v if a is None else v + a * t)


class GoalOffset(TaskMap):
    """x = y - goal (eq. 123) with y (B, d) the task-space point and the input ``goal``: a tensor (B, d) or a moving
    ``Goal`` (then xd = yd - goal velocity and Jdot qd = -goal acceleration: relative coordinates).

    For an end-effector goal compose with a forward-kinematics map: ``GoalOffset() @ ee_map``.
    ``name`` renames the input (two goals in one fabric need two names).
    """

    def __init__(self, name: str = "goal"):
        super().__init__()
        if not isinstance(name, str) or not name.isidentifier():
            raise TypeError(f"name must be an input name (a Python identifier); got {name!r}")
        self.inputs = (name,)

    def _goal(self, y: Tensor, inputs: dict) -> Tensor | Goal:
        name, goal = self.inputs[0], inputs[self.inputs[0]]
        if isinstance(goal, Goal):
            check_tensor(goal.position, f"{name}.position", tuple(y.shape), like=y)
            return goal
        return check_tensor(goal, name, tuple(y.shape), like=y)

    def forward(self, y: Tensor, **inputs) -> Tensor:
        """x = y - goal (B, d)."""
        goal = self._goal(y, inputs)
        return y - (goal.position if isinstance(goal, Goal) else goal)

    def linearize(self, ctx: Context) -> Linearization:
        """J = I: the goal offset adds no tree edge."""
        goal = self._goal(ctx.q, ctx.inputs_of(self))
        if not isinstance(goal, Goal):
            x = ctx.q - goal
            return Linearization(x, ctx.qd, torch.zeros_like(x), IdentityJacobian(x))
        x = ctx.q - goal.position
        xd = ctx.qd if goal.velocity is None else ctx.qd - goal.velocity
        curv = torch.zeros_like(x) if goal.acceleration is None else -goal.acceleration
        return Linearization(x, xd, curv, IdentityJacobian(x))


class AxesOffset(TaskMap):
    """An orientation goal offset: x = [y_1 - y_0 - l R e_1, y_2 - y_0 - l R e_2] (B, 6) for y = (y_0, y_1, y_2)
    (B, 9), a frame's origin and its points ``length`` l along its x and y axes, and the input ``orientation`` R
    (B, 3, 3), the goal rotation (columns: the goal's axes). x = 0 exactly when the frame's axes are R's; for a
    rotation error of angle t, |x| is about l t. Compose with the three points' map (``Robot.points``)."""

    inputs = ("orientation",)

    def __init__(self, length: float):
        super().__init__()
        self.length = check_positive(length, "length")
        eye = torch.eye(3, dtype=torch.float64)
        S = torch.cat([torch.cat([-eye, eye, 0 * eye], 1), torch.cat([-eye, 0 * eye, eye], 1)])  # (6, 9)
        self.register_buffer("S", S)
        self.register_buffer("outer", (S[:, :, None] * S[:, None, :]).flatten(1))  # (6, 81)

    def forward(self, y: Tensor, orientation: Tensor) -> Tensor:
        """x (B, 6)."""
        check_tensor(y, "y", ("B", 9), finite=False)
        R = check_tensor(orientation, "orientation", (y.shape[0], 3, 3), like=y)
        return y @ self.S.to(y).T - self.length * torch.cat([R[:, :, 0], R[:, :, 1]], -1)

    def linearize(self, ctx: Context) -> Linearization:
        """The constant J = S (6, 9): no curvature."""
        x = self(ctx.q, **ctx.inputs_of(self))
        S = self.S.to(ctx.q)
        J = ConstantJacobian(S, self.outer.to(ctx.q), ctx.q.shape[0])
        return Linearization(x, ctx.qd @ S.T, torch.zeros_like(x), J)


class RBFWeight(Potential):
    """w(x) = (m_hi - m_lo) exp(-(a_m |x|)^2) + m_lo (eq. 125) + m_goal exp(-(|x| / r_goal)^2), analytic gradient.

    The last term (default m_goal = 0: eq. 125 exactly) weighs only the last few ``r_goal`` before the goal more:
    where an arm's short lever arms make the approach creep (``presets.goal_weight``), without changing the weight
    along the way."""

    learnable = ("m_hi", "m_lo")  # attractor priority metric (eq. 125); see torchfabrics.parameters

    def __init__(self, m_hi: float = 2.0, m_lo: float = 0.3, a_m: float = 0.75, m_goal: float = 0.0,
                 r_goal: float = 0.05):  # fmt: skip
        super().__init__()
        self.m_hi, self.m_lo = check_positive(m_hi, "m_hi"), check_positive(m_lo, "m_lo", allow_zero=True)
        self.a_m = check_positive(a_m, "a_m")
        self.m_goal, self.r_goal = check_positive(m_goal, "m_goal", allow_zero=True), check_positive(r_goal, "r_goal")

    def radial(self, s: Tensor) -> Tensor:
        """w as a function of the radius s = |x|."""
        w = (self.m_hi - self.m_lo) * torch.exp(-((self.a_m * s) ** 2)) + self.m_lo
        return w if self.m_goal == 0 else w + self.m_goal * torch.exp(-((s / self.r_goal) ** 2))

    def forward(self, x: Tensor) -> Tensor:
        w = (self.m_hi - self.m_lo) * torch.exp(-(self.a_m**2) * sq_norm(x)) + self.m_lo
        return w if self.m_goal == 0 else w + self.m_goal * torch.exp(-sq_norm(x) / self.r_goal**2)

    def gradient(self, x: Tensor) -> Tensor:
        e = (self.m_hi - self.m_lo) * torch.exp(-(self.a_m**2) * sq_norm(x, keepdim=True))
        g = -2 * self.a_m**2 * e * x
        if self.m_goal == 0:
            return g
        return g - 2 / self.r_goal**2 * self.m_goal * torch.exp(-sq_norm(x, keepdim=True) / self.r_goal**2) * x


class SwitchWeight(Potential):
    """w(x) = m_lo + (m_hi - m_lo) * 0.5 (tanh(-rate (|x| - radius)) + 1) (eq. 155-156)."""

    learnable = ("m_hi", "m_lo")  # attractor-geometry priority metric (eq. 155); see torchfabrics.parameters

    def __init__(self, m_hi: float = 1.0, m_lo: float = 0.0, rate: float = 25.0, radius: float = 5.0):
        super().__init__()
        self.m_hi, self.m_lo = check_positive(m_hi, "m_hi"), check_positive(m_lo, "m_lo", allow_zero=True)
        self.rate, self.radius = check_positive(rate, "rate"), check_positive(radius, "radius")

    def forward(self, x: Tensor) -> Tensor:
        return self.m_lo + (self.m_hi - self.m_lo) * tanh_switch(norm(x), self.rate, self.radius)

    def gradient(self, x: Tensor) -> Tensor:
        s = norm(x, keepdim=True)  # (B, 1)
        t = torch.tanh(-self.rate * (s - self.radius))
        unit = x / torch.where(s > 0, s, torch.ones_like(s))
        return -0.5 * self.rate * (self.m_hi - self.m_lo) * (1 - t * t) * unit


class AttractorPotential(Potential):
    """The acceleration-based attractor (Sec. 9.3): d psi = w(|x|) d psi_1(x) (eq. 113-114), with

    psi_1 = k (|x| + log(1 + exp(-2 a |x|)) / a)  (eq. 124), so d psi_1 = k tanh(a |x|) x / |x|,
    and the priority weight w of eq. 125 (``RBFWeight``).

    Radial, so psi(x) = int_0^|x| w(s) k tanh(a s) ds is a true potential (eq. 115-117); its value is
    computed by 64-point Gauss-Legendre quadrature (on [0, 6 r_goal] and beyond separately with a goal term).
    |d psi| <= k (max(m_hi, m_lo) + m_goal): a finite potential (Def. 4.3). Paper Sec. 10.3.1: k = 5, a = 10,
    m_hi = 2, m_lo = 0.3, a_m = 0.75 (and m_goal = 0).
    """

    learnable = ("k",)  # attractor gain (eq. 124); see torchfabrics.parameters

    def __init__(self, k: float = 5.0, a: float = 10.0, m_hi: float = 2.0, m_lo: float = 0.3, a_m: float = 0.75,
                 m_goal: float = 0.0, r_goal: float = 0.05):  # fmt: skip
        super().__init__()
        self.k, self.a = check_positive(k, "k"), check_positive(a, "a")
        self.weight = RBFWeight(m_hi, m_lo, a_m, m_goal, r_goal)

    def _radial(self, s: Tensor) -> Tensor:
        """d psi / d|x| at radius s."""
        return self.weight.radial(s) * self.k * torch.tanh(self.a * s)

    def forward(self, x: Tensor) -> Tensor:
        s = norm(x)  # (B,)
        if self.weight.m_goal == 0:
            return self._integral(torch.zeros_like(s), s)
        knot = torch.clamp_max(s, 6 * self.weight.r_goal)  # the goal term on its own piece (beyond: < 3e-16 of it)
        return self._integral(torch.zeros_like(s), knot) + self._integral(knot, s)

    def _integral(self, lo: Tensor, hi: Tensor) -> Tensor:
        """int_lo^hi d psi / d|x| ds (B,) by 64-point Gauss-Legendre."""
        nodes = torch.as_tensor(_NODES, dtype=lo.dtype, device=lo.device)
        weights = torch.as_tensor(_WEIGHTS, dtype=lo.dtype, device=lo.device)
        t = lo[:, None] + 0.5 * (hi - lo)[:, None] * (nodes + 1)  # (B, 64) nodes on [lo, hi]
        return 0.5 * (hi - lo) * (self._radial(t) * weights).sum(-1)

    def gradient(self, x: Tensor) -> Tensor:
        s = norm(x, keepdim=True)
        unit = x / torch.where(s > 0, s, torch.ones_like(s))
        return self._radial(s) * unit


def attractor(
    map: TaskMap,
    k: float = 5.0,
    a: float = 10.0,
    m_hi: float = 2.0,
    m_lo: float = 0.3,
    a_m: float = 0.75,
    m_goal: float = 0.0,
    r_goal: float = 0.05,
) -> tuple[Leaf, Forcing]:
    """The attractor's metric leaf (Le = 1/2 w |xd|^2) and its forcing term on ``map``, sharing it (w:
    ``RBFWeight``).

    Add the leaf to the fabric's leaves and the forcing to its forcing: Sec. 9.3 adds the attractor's
    energy to the system energy. Defaults: paper Sec. 10.3.1.
    """
    potential = AttractorPotential(k, a, m_hi, m_lo, a_m, m_goal, r_goal)
    return Leaf(map, Isotropic(potential.weight)), Forcing(map, potential)


class AttractorGeometry(Leaf):
    """The attractor geometry (eq. 153-156): h2 = gain |xd|^2 d psi_1(x) on the goal offset ``map``,
    priority Le = 1/2 w(x) |xd|^2 with the switched weight of eq. 155-156 (``SwitchWeight``).

    Paper Sec. 10.3.6: gain = 7, m_hi = 1, m_lo = 0, rate = 25, radius = 5, psi_1 with k = 1, a = 1.
    """

    def __init__(
        self,
        map: TaskMap,
        gain: float = 7.0,
        m_hi: float = 1.0,
        m_lo: float = 0.0,
        rate: float = 25.0,
        radius: float = 5.0,
        k: float = 1.0,
        a: float = 1.0,
    ):
        psi1 = AttractorPotential(k=k, a=a, m_hi=1.0, m_lo=1.0)  # w = 1: the plain psi_1 of eq. 124
        energy = Isotropic(SwitchWeight(m_hi, m_lo, rate, radius))
        super().__init__(map, energy, PotentialGeometry(psi1, check_positive(gain, "gain")))
