"""Serial kinematic chains with a batched analytic kinematics path (positions, Jacobians, curvature).

A chain of n revolute or prismatic joints; fixed joints are folded into the joint origins. Joint j (0-based)
moves frame j + 1: T_{j+1} = T_j O_j M_j(q_j), with O_j the fixed origin and M_j the rotation about (or the
translation along) the joint's unit axis. Frame 0 is the base (the URDF root link).

Kinematics by twists. In world coordinates joint j has the unit twist (a_j, b_j): a_j = z_j, b_j = -z_j x o_j
(revolute) or a_j = 0, b_j = z_j (prismatic), with z_j its axis and o_j its origin. Frame k moves with the
spatial velocity (omega_k, nu_k) = sum_{j<k} qd_j (a_j, b_j), so a point y on it has velocity
yd = omega_k x y + nu_k: the Jacobian columns are a_j x y + b_j. With qdd = 0 each joint's twist xi_j turns with
its frame: xid_j = [V_{j+1}, xi_j] = (omega x w_j, omega x v_j + nu x w_j), and the point's acceleration is
Jdot qd = omegad_k x y + omega_k x yd + nud_k, with (omegad_k, nud_k) = sum_{j<k} xid_j. A handful of batched
ops per call, whatever the number of points.
"""

from __future__ import annotations

from collections.abc import Sequence
from types import SimpleNamespace
from typing import NamedTuple

import torch
from torch import Tensor

from ..checks import check_tensor
from ..jacobian import DenseJacobian, Linearization
from ..maps import Context, TaskMap
from ..spec import bmm


class _Constants:
    """Constant tensors kept in float64 and cast once per (dtype, device) of the inputs."""

    def __init__(self, **tensors: Tensor):
        self._master, self._cast = tensors, {}

    def like(self, x: Tensor) -> SimpleNamespace:
        key = (x.dtype, x.device)
        if key not in self._cast:
            cast = {k: v.to(x.device, x.dtype if v.is_floating_point() else v.dtype) for k, v in self._master.items()}
            self._cast[key] = SimpleNamespace(**cast)
        return self._cast[key]


def _cross(u: Tensor, v: Tensor, dim: int = 1) -> Tensor:
    """u x v over ``dim`` (default: dim 1 of batch-last (..., 3, B) tensors). ``torch.linalg.cross`` is one op
    (cheapest for small tensors) but ~4x slower than the component formula for large ones (measured: 1.6 vs
    0.4 ms at (17, 3, 4096)); compiled, the component formula fuses (and no branch depends on the batch size)."""
    if not torch.compiler.is_compiling() and max(u.numel(), v.numel()) < 6144:
        return torch.linalg.cross(u, v, dim=dim)
    u1, u2, u3 = u.unbind(dim)
    v1, v2, v3 = v.unbind(dim)
    return torch.stack([u2 * v3 - u3 * v2, u3 * v1 - u1 * v3, u1 * v2 - u2 * v1], dim)


def _skew(v: Tensor) -> Tensor:
    """(..., 3) -> (..., 3, 3) with skew(v) w = v x w."""
    zero = torch.zeros_like(v[..., 0])
    x, y, z = v.unbind(-1)
    return torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], -1).unflatten(-1, (3, 3))


# (6, 12): [a, b] -> the rows of the (3, 4) matrix [skew(a) | b], so that [skew(a) | b] [y; 1] = a x y + b
_TWIST_ROWS = torch.zeros(6, 12, dtype=torch.float64)
for _row, _col, _sign in [(2, 1, -1), (1, 2, 1), (2, 4, 1), (0, 6, -1), (1, 8, -1), (0, 9, 1)]:
    _TWIST_ROWS[_row, _col] = _sign
_TWIST_ROWS[3, 3] = _TWIST_ROWS[4, 7] = _TWIST_ROWS[5, 11] = 1


class KinematicChain:
    """A serial chain: joint ``origins`` (n, 4, 4), unit ``axes`` (n, 3) in the moved frames, ``revolute`` (n,)
    bool (else prismatic), limits ``lower``/``upper`` (n,), ``joint_names`` (n,) and ``links``: link name ->
    (frame index in 0..n, fixed (4, 4) transform from that frame to the link frame).

    Build one from a URDF with ``torchfabrics.robots.chain_from_urdf``.
    """

    def __init__(self, origins, axes, revolute, lower, upper, joint_names: Sequence[str], links: dict):
        origins = torch.as_tensor(origins, dtype=torch.float64)
        axes = torch.as_tensor(axes, dtype=torch.float64)
        revolute = torch.as_tensor(revolute, dtype=torch.bool)
        n = revolute.numel()
        if n == 0 or origins.shape != (n, 4, 4) or axes.shape != (n, 3) or len(joint_names) != n:
            raise ValueError(
                f"a chain needs n >= 1 movable joints with origins (n, 4, 4), axes (n, 3), revolute (n,) and n "
                f"joint_names; got {tuple(origins.shape)}, {tuple(axes.shape)}, {tuple(revolute.shape)}, "
                f"{len(joint_names)} names"
            )
        if not bool(torch.isfinite(origins).all()):
            raise ValueError("origins must be finite (4, 4) transforms")
        if not bool(torch.allclose(axes.norm(dim=-1), torch.ones(n, dtype=torch.float64))):
            raise ValueError("axes must be unit vectors")
        self.n, self.joint_names, self.links = n, tuple(joint_names), dict(links)
        self.lower = torch.as_tensor(lower, dtype=torch.float64).flatten()
        self.upper = torch.as_tensor(upper, dtype=torch.float64).flatten()
        if self.lower.shape != (n,) or self.upper.shape != (n,):
            shapes = f"{tuple(self.lower.shape)}, {tuple(self.upper.shape)}"
            raise ValueError(f"lower and upper must have shape ({n},); got {shapes}")
        if bool((self.lower.isnan() | self.upper.isnan()).any()) or not bool((self.lower <= self.upper).all()):
            limits = f"{self.lower.tolist()}, {self.upper.tolist()}"
            raise ValueError(f"lower and upper must not be NaN, with lower <= upper; got {limits}")
        rev = revolute[:, None, None].double()
        skew = _skew(axes) * rev  # (n, 3, 3), zero for prismatic joints
        basis = torch.zeros(n, 3, 4, 4, dtype=torch.float64)  # M_j = I + sin K + (1 - cos) K^2 + q P
        basis[:, 0, :3, :3], basis[:, 1, :3, :3] = skew, skew @ skew
        basis[:, 2, :3, 3] = axes * (1 - rev[:, 0])
        self._k = _Constants(
            origins=origins.view(n, 16, 1),
            basis=(origins[:, None] @ basis).view(n, 3, 16).mT,  # (n, 16, 3): O_j times each term of M_j
            axes=axes[:, None, :, None],  # (n, 1, 3, 1)
            revolute=revolute[:, None, None].double(),  # (n, 1, 1)
            eye=torch.eye(4, dtype=torch.float64)[..., None],  # (4, 4, 1)
            twist_rows=_TWIST_ROWS.mT,  # (12, 6)
        )

    @property
    def link_names(self) -> tuple[str, ...]:
        return tuple(self.links)

    def frames(self, q: Tensor) -> Tensor:
        """World transforms of the joint frames, (B, n + 1, 4, 4): frame 0 is the base, frame j + 1 follows joint j."""
        return self._frames(q).permute(3, 0, 1, 2)

    def _frames(self, q: Tensor) -> Tensor:
        """``frames`` batch-last, (n + 1, 4, 4, B): every small-matrix op runs on contiguous rows of B."""
        check_tensor(q, "q", ("B", self.n), finite=False)
        k, qt = self._k.like(q), q.mT  # (n, B)
        coef = torch.stack((qt.sin(), 1 - qt.cos(), qt), 1)  # (n, 3, B)
        local = torch.baddbmm(k.origins, k.basis, coef).view(self.n, 4, 4, q.shape[0])  # (n, 4, 4, B): O_j M_j(q_j)
        T = [k.eye.expand_as(local[0]), local[0]]
        for j in range(1, self.n):
            T.append((T[-1][:, :, None] * local[j]).sum(1))  # T_j @ local_j
        return torch.stack(T)

    def motion(self, q: Tensor, qd: Tensor) -> Motion:
        """Frames, Jacobian rows and frame velocities / accelerations (at qdd = 0) of the state (q, qd), (B, n)."""
        T = self._frames(q)  # (n + 1, 4, 4, B)
        check_tensor(qd, "qd", tuple(q.shape), like=q, finite=False)
        k, n, B = self._k.like(q), self.n, q.shape[0]
        z = (T[1:, :3, :3] * k.axes).sum(2)  # (n, 3, B) joint axes in world
        a = z * k.revolute  # unit twists (a, b), (n, 3, B) each
        b = z * (1 - k.revolute) - _cross(a, T[1:, :3, 3])
        ab = torch.cat([a, b], 1)  # (n, 6, B)
        rows = (k.twist_rows @ ab).view(n, 3, 4, B).permute(3, 1, 0, 2).reshape(B, 3 * n, 4)
        xi = ab.view(n, 2, 3, B) * qd.mT[:, None, None]  # (n, 2, 3, B) joint twists (w, v)
        V = xi.cumsum(0)  # spatial velocity (omega, nu) of frame j + 1
        om, nu, w = V[:, 0], V[:, 1], xi[:, 0]
        wd, vd = _cross(om, w), _cross(om, xi[:, 1])
        acc = torch.stack((wd, vd + _cross(nu, w)), 1).cumsum(0)  # (omegad, nud)
        state = torch.cat([V, acc], 1)  # (n, 4, 3, B): (omega, nu, omegad, nud) of frame j + 1
        state = torch.cat([torch.zeros_like(state[:1]), state])
        return Motion(T, rows, ab.permute(2, 1, 0).contiguous(), state)

    def link_transforms(self, q: Tensor, links: Sequence[str] | None = None) -> Tensor:
        """World transforms of ``links`` (default: all, in ``link_names`` order), (B, L, 4, 4)."""
        names = self.link_names if links is None else links
        frames, fixed = zip(*(self.locate(name) for name in names), strict=True)
        return self.frames(q)[:, list(frames)] @ torch.stack(fixed).to(q)

    def locate(self, link: str) -> tuple[int, Tensor]:
        """(frame index, fixed (4, 4) transform frame -> link) of a link name."""
        if link not in self.links:
            raise ValueError(f"unknown link name {link!r}; valid links: {list(self.links)}")
        return self.links[link]

    def points(self, links: Sequence[str], offsets) -> LinkPoints:
        """A task map to points at ``offsets`` (P, 3) (in each link's frame) on ``links`` (P names): x (B, 3P)."""
        return LinkPoints(self, links, offsets)


class LinkPoints(TaskMap):
    """Points rigidly attached to links of a ``KinematicChain``: x (B, 3P), point p = ``offsets[p]`` (in the
    frame of ``links[p]``), with analytic J (B, 3P, n) and Jdot qd (B, 3P) (see the module docstring)."""

    def __init__(self, chain: KinematicChain, links: Sequence[str], offsets):
        super().__init__()
        if isinstance(links, str):
            raise TypeError(f"links must be a sequence of link names, not a single string ({links!r})")
        offsets = torch.as_tensor(offsets, dtype=torch.float64)
        if offsets.ndim != 2 or offsets.shape != (len(links), 3) or not bool(torch.isfinite(offsets).all()):
            raise ValueError(f"offsets must be finite with shape ({len(links)}, 3), one per link; got {offsets.shape}")
        located = [chain.locate(name) for name in links]
        frames = torch.tensor([f for f, _ in located], dtype=torch.long)
        fixed = torch.stack([T for _, T in located]) if located else torch.zeros(0, 4, 4, dtype=torch.float64)
        local = (fixed[:, :3] @ torch.cat([offsets, torch.ones(len(links), 1)], -1)[..., None])[..., 0]
        self.chain, self.links, self.dim = chain, tuple(links), 3 * len(links)
        mask = torch.arange(chain.n) < frames[:, None]  # (P, n): joint j moves the point
        self._k = _Constants(
            frames=frames,
            local=torch.cat([local, torch.ones(len(links), 1)], -1)[:, None, :, None],  # (P, 1, 4, 1) homogeneous
            mask=mask.repeat(1, 3).double(),  # (P, 3n): entry (i, j) of each point's 3 x n Jacobian
            joint_mask=mask.double(),  # (P, n)
        )

    @property
    def frames(self) -> Tensor:
        """(P,) int64: each point's joint frame (0: the base, which no joint moves); points on one frame move
        together."""
        return self._k._master["frames"]

    def forward(self, q: Tensor) -> Tensor:
        """The points (B, 3P)."""
        return self._positions(self.chain._frames(q), self._k.like(q)).permute(2, 0, 1).flatten(1)

    def _positions(self, T: Tensor, k: SimpleNamespace) -> Tensor:
        return (T[:, :3].index_select(0, k.frames) * k.local).sum(2)  # (P, 3, B)

    def linearize(self, ctx: Context) -> Linearization:
        """x, the point velocities xd (from the frame velocities, no product with J), Jdot qd and the dense J,
        sharing the chain's ``motion`` with every other point map of the same chain in ``ctx``."""
        return self._linearization(self._motion(ctx), ctx.q)

    def _motion(self, ctx: Context) -> Motion:
        return ctx.shared(self.chain, lambda: self.chain.motion(ctx.q, ctx.qd), "motion")

    def projected(self, ctx: Context, y: Tensor, u: Tensor, index, minus=None) -> Tensor:
        """Rows u_r^T J_p (B, R, n) of the Jacobian of point p = ``index[r]`` along the direction u_r, without forming
        J: u^T (a_j x y + b_j) = [y x u; u] . [a_j; b_j]. ``y`` (3, B, R) are the points' positions and ``u``
        (3, B, R) the directions, component-major.

        ``index`` (and ``minus``) may be (B, R): per row. With ``minus`` the rows are u_r^T (J_p - J_m) for the point
        pairs (p, m); u_r must be parallel to y_p - y_m (a distance direction), so the joints that move both points
        cancel and y_p x u_r = y_m x u_r.
        """
        k, twists = self._k.like(ctx.q), self._motion(ctx).twists  # (B, 6, n)
        mask = k.joint_mask[index] if minus is None else k.joint_mask[index] - k.joint_mask[minus]  # (R, n)
        return bmm(torch.cat([_cross(y, u, 0), u]).permute(1, 2, 0), twists) * mask  # (B, R, 6) @ (B, 6, n)

    def _linearization(self, m: Motion, q: Tensor) -> Linearization:
        k, B, P, n = self._k.like(q), q.shape[0], len(self.links), self.chain.n
        y = self._positions(m.frames, k)  # (P, 3, B)
        yh = torch.cat([y, torch.ones_like(y[:, :1])], 1).permute(2, 0, 1).contiguous()  # (B, P, 4), for bmm
        J = bmm(yh, m.rows.mT).mul_(k.mask)  # (B, P, 3n): a_j x y + b_j for the joints that move the point
        om, nu, omd, nud = m.state.index_select(0, k.frames).unbind(1)  # (P, 3, B) each
        yd = _cross(om, y) + nu
        Jdqd = _cross(omd, y) + _cross(om, yd) + nud  # (P, 3, B)
        flat = lambda v: v.permute(2, 0, 1).reshape(B, 3 * P)  # noqa: E731  (P, 3, B) -> (B, 3P)
        return Linearization(flat(y), flat(yd), flat(Jdqd), DenseJacobian(J.view(B, 3 * P, n)))


class Motion(NamedTuple):
    """One state's chain kinematics, shared by the point maps of a chain (batch-last): ``frames``
    (n + 1, 4, 4, B), the Jacobian rows ``rows`` (B, 3n, 4) ([skew(a_j) | b_j] stacked so rows @ [y; 1] =
    a_j x y + b_j) and ``state`` (n + 1, 4, 3, B): (omega, nu, omegad, nud) of each frame (the base at rest)."""

    frames: Tensor
    rows: Tensor
    twists: Tensor  # (B, 6, n): the joints' unit twists [a_j; b_j] as columns
    state: Tensor
