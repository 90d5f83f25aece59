"""The paper's theorems on random fabrics (float64): energization commutes with pullback (Thm. 6.1,
Sec. 10.2), Euler-Lagrange commutes with pullback, energized fabrics conserve their energy and keep the
geometry's paths, forced damped fabrics converge (Prop. 4.18, Thm. 4.29) with He + psi non-increasing,
and the speed-control bound of Prop. 8.1 is exactly where energy stops growing."""

import torch
from random_fabrics import (
    D,
    SineMap,
    SineMetric,
    SoftDistance,
    jacobians,
    load_example,
    potential_geometry,
    quadratic_generator,
    randers,
    random_metric,
)
from torch.func import jvp

import torchfabrics as tf
from torchfabrics.components import BaseInertia, GoalOffset, attractor
from torchfabrics.energy import lagrangian_terms
from torchfabrics.spec import mv


def states(B, n, seed, scale=1.0):
    g = torch.Generator().manual_seed(seed)
    return scale * (2 * torch.rand(B, n, generator=g, dtype=D) - 1), torch.randn(B, n, generator=g, dtype=D)


def leaf_energized_accel(leaf: tf.Leaf, q, qd):
    """Energize the leaf's geometry with its own energy in the leaf (eq. 42), then pull back: qdd (B, n)."""
    x, J, Jdqd = jacobians(leaf.map, q, qd)
    xd = mv(J, qd)
    Me, fe, _ = leaf.energy(x, xd)
    energized = tf.spec.Spec(Me, mv(Me, leaf.geometry(x, xd))).energize(tf.spec.Spec(Me, fe), xd)
    return energized.pull(J, Jdqd).accel()


def test_energization_commutes_with_pullback_in_polar_coordinates():
    """Sec. 10.2 / Fig. 2: eq. 122 energized in the polar leaf then pulled back == pulled back then energized
    at the root, at every state of 0.5 s of paths (to 1e-9) and along the paths themselves."""
    result = load_example("fig2_energization_commutes").compute(duration=0.5)
    assert result["accel_error"] < 1e-9
    assert result["path_error"] < 1e-9


def test_energization_commutes_with_pullback_for_random_full_rank_maps():
    """Thm. 6.1 for random square maps x = A q + c sin(W q + b) (full rank at the sampled states), random
    degree-2 generators and random Riemannian and Finsler (Randers) energies: leaf == root to 1e-9."""
    g = torch.Generator().manual_seed(0)
    q, qd = states(24, 3, seed=1)
    for energy in (tf.Riemannian(random_metric(3, g)), randers(3, g)):
        leaf = tf.Leaf(SineMap(3, 3, g, bend=0.3), energy, quadratic_generator(3, g))
        _, J, _ = jacobians(leaf.map, q, qd)
        assert float(torch.linalg.svdvals(J).min()) > 1e-2  # full rank, so the theorem applies
        root = tf.Fabric([leaf])(q, qd)
        assert float((root - leaf_energized_accel(leaf, q, qd)).abs().max()) < 1e-9 * float(root.abs().max())


def test_euler_lagrange_commutes_with_pullback():
    """Pulling a Lagrangian back (L(phi(q), J qd)) and applying Euler-Lagrange == applying it in the leaf and
    pulling the equations back (eq. 4): M, f and H agree to 1e-10, for a non-square map (2 -> 3) and a
    Finsler and a non-quadratic energy."""
    g = torch.Generator().manual_seed(2)
    phi = SineMap(2, 3, g)
    q, qd = states(10, 2, seed=3)
    x, J, Jdqd = jacobians(phi, q, qd)
    xd = mv(J, qd)
    quartic = tf.Lagrangian(lambda x, v: 0.5 * (1 + x[..., 0] ** 2) * (v * v).sum(-1) + 0.05 * ((x * v).sum(-1)) ** 4)
    for energy in (randers(3, g), quartic):

        def root_lagrangian(q_, v_, L=energy.lagrangian):
            y, yd = jvp(phi.forward, (q_,), (v_,))
            return L(y, yd)

        M, f, H = lagrangian_terms(root_lagrangian, q, qd)
        Me, fe, He = energy(x, xd)
        pulled = tf.spec.Spec(Me, fe).pull(J, Jdqd)
        scale = float(pulled.M.abs().max() + pulled.f.abs().max())
        assert float((M - pulled.M).abs().max()) < 1e-10 * scale
        assert float((f - pulled.f).abs().max()) < 1e-10 * scale
        assert float((H - He).abs().max()) < 1e-10 * float(He.abs().max())


def random_fabric(seed: int, forced: bool, bend: float = 0.3) -> tf.Fabric:
    """n = 3: base inertia; a random Riemannian leaf with a random quadratic generator on a random 3 -> 3 map;
    a random Riemannian leaf with a random potential geometry on a random 3 -> 2 map; if ``forced``, the
    finite potential psi = 10 (sqrt(1 + |q - goal|^2) - 1) (|d psi| < 10, minimum at the goal) and damping 1.
    (Analytic random energies, checked against autograd in test_energy, keep the rollouts fast.)"""
    g = torch.Generator().manual_seed(seed)
    leaves = [
        BaseInertia(0.5),
        tf.Leaf(SineMap(3, 3, g, bend=0.3), SineMetric(3, g, floor=0.2), quadratic_generator(3, g, scale=bend)),
        tf.Leaf(SineMap(3, 2, g, bend=0.3), SineMetric(2, g, floor=0.2), potential_geometry(2, g)),
    ]
    if not forced:
        return tf.Fabric(leaves)
    return tf.Fabric(leaves, [tf.Forcing(GoalOffset(), SoftDistance(10.0))], damping=tf.Damping(minimum=1.0, gain=0.0))


def energy_along(fabric, qs, qds, **inputs):
    """(He, psi) at every state of a rollout, (B, T + 1) each."""
    B, T, n = qs.shape
    flat = {k: v.repeat_interleave(T, 0) for k, v in inputs.items()}
    _, info = fabric(qs.reshape(-1, n), qds.reshape(-1, n), return_info=True, **flat)
    return info.energy.reshape(B, T), info.potential.reshape(B, T)


def test_unforced_energized_fabric_conserves_its_energy():
    """xdd = -h + alpha_Le qd conserves He (Thm. 6.1): over 2 s of RK4 the relative drift is < 1e-6 at
    dt = 0.02 (measured 5e-8) and shrinks like dt^4 (halving dt: >= 10x smaller; measured 15x, RK4's 16x)."""
    fabric = random_fabric(4, forced=False)
    q0, qd0 = states(8, 3, seed=5)
    drift = []
    for dt in (0.02, 0.01):
        qs, qds = tf.rollout(fabric, q0, qd0, dt, round(2.0 / dt))
        He, _ = energy_along(fabric, qs, qds)
        drift.append(float(((He - He[:, :1]).abs() / He[:, :1]).max()))
    assert drift[0] < 1e-6
    assert drift[1] < drift[0] / 10


def test_energized_fabric_keeps_the_geometry_paths():
    """Energization only adds acceleration along qd, so the energized fabric traces the unenergized geometry's
    paths (at another speed): compared by arc length over 1.5 units, they agree to 1e-6 (RK4, dt = 0.01)."""
    fig1 = load_example("fig1_path_consistency")
    fabric = random_fabric(6, forced=False, bend=0.15)  # a stronger random generator blows up within 2 s
    q0, qd0 = states(6, 3, seed=7)
    qd0 = qd0 / torch.sqrt((qd0 * qd0).sum(-1, keepdim=True))  # unit speed: ~1.5 units in 150 steps
    geometry = [t.numpy() for t in fig1.trace_path(fabric.geometry, q0, qd0, 0.01, 200)]
    energized = [t.numpy() for t in fig1.trace_path(fabric, q0, qd0, 0.01, 200)]
    assert min(geometry[2][:, -1].min(), energized[2][:, -1].min()) > 1.0  # both paths are long enough
    assert fig1.path_deviation(geometry, energized, 1.5, 400) < 1e-6


def test_forced_damped_random_fabrics_converge_to_the_minimum():
    """Prop. 4.18 / Thm. 4.29: from 16 random starts the forced, damped fabric comes to rest at the potential's
    minimum (|d psi| < 1e-3 and |qd| < 1e-3 after 25 s; measured ~1e-4), and He + psi never increases by more
    than 1e-9 per step (RK4's local error at dt = 0.02; the true rate is -beta qd^T M qd <= 0)."""
    fabric = random_fabric(8, forced=True)
    q0, qd0 = states(16, 3, seed=9, scale=2.0)
    goal = torch.tensor([[0.3, -0.2, 0.1]], dtype=D).expand(16, 3)
    qs, qds = tf.rollout(fabric, q0, qd0, 0.02, 1250, goal=goal)
    He, psi = energy_along(fabric, qs, qds, goal=goal)
    total = He + psi
    assert float((total[:, 1:] - total[:, :-1]).max()) < 1e-9
    assert float((total[:, -1] - total[:, 0]).max()) < -0.1  # it really dissipates
    _, info = fabric(qs[:, -1], qds[:, -1], return_info=True, goal=goal)
    assert float(info.force.abs().max()) < 1e-3
    assert float(qds[:, -1].abs().max()) < 1e-3


def point_mass(speed: tf.SpeedControl | None, damping: str | None) -> tuple[tf.Fabric, dict]:
    """Sec. 10.3.2: base inertia and the attractor toward (-2.5, -3.75); ``damping="switched"`` adds eq. 118's
    damping switched on near the goal (Sec. 10.3.1 constants)."""
    goal_map = GoalOffset()
    leaf, force = attractor(goal_map)
    damping = tf.Damping(map=goal_map) if damping == "switched" else None
    fabric = tf.Fabric([BaseInertia(), leaf], [force], damping=damping, speed=speed)
    return fabric, {"goal": torch.tensor([[-2.5, -3.75]], dtype=D).expand(14, 2)}


def fourteen_particles():
    angles = torch.arange(14, dtype=D) * (2 * torch.pi / 14)
    return torch.tensor([2.0, 3.0], dtype=D).expand(14, 2).clone(), 1.5 * torch.stack([angles.cos(), angles.sin()], -1)


def test_speed_control_with_eta_zero_keeps_the_execution_energy():
    """eta = 0 (shift = 50): xdd = accel_forced + alpha_ex qd keeps Lex = 1/2 |qd|^2 constant (eq. 106-109):
    relative change < 1e-9 over 2 s of RK4 (dt = 0.01)."""
    fabric, inputs = point_mass(tf.SpeedControl(speed=2.0, shift=50.0), None)

    def execution(q, qd, **inputs):
        _, info = fabric(q, qd, return_info=True, **inputs)
        assert float(info.eta.max()) < 1e-20
        return info.accel_forced + info.alpha_ex.unsqueeze(-1) * qd

    q0, qd0 = fourteen_particles()
    _, qds = tf.rollout(execution, q0, qd0, 0.01, 200, **inputs)
    lex = 0.5 * (qds * qds).sum(-1)
    assert float(((lex - lex[:, :1]).abs() / lex[:, :1]).max()) < 1e-9


def test_speed_control_bound_separates_convergence_from_energy_growth():
    """Prop. 8.1 with speed control: the fabric (beta = max(0, alpha_ex - alpha_Le) + damping) reaches the goal
    (within 1e-3, at rest to 1e-3, after 16 s) with He + psi non-increasing per step (to 1e-9); the same
    system with beta = (alpha_ex - alpha_Le) - 0.5, below the bound, gains energy at every step: He + psi
    grows at the rate +0.5 qd^T M qd, so the bound is where energy stops growing."""
    fabric, inputs = point_mass(tf.SpeedControl(speed=2.0), "switched")
    q0, qd0 = fourteen_particles()
    qs, qds = tf.rollout(fabric, q0, qd0, 0.01, 1600, **inputs)
    He, psi = energy_along(fabric, qs, qds, **inputs)
    total = He + psi
    assert float((total[:, 1:] - total[:, :-1]).max()) < 1e-9
    assert float((qs[:, -1] - inputs["goal"]).abs().max()) < 1e-3 and float(qds[:, -1].abs().max()) < 1e-3

    def unsafe(q, qd, **inputs):
        _, info = fabric(q, qd, return_info=True, **inputs)
        beta = info.alpha_ex - info.alpha_le - 0.5
        return info.accel_forced + (info.alpha_ex - beta).unsqueeze(-1) * qd

    qs, qds = tf.rollout(unsafe, q0, qd0, 0.01, 100, **inputs)
    He, psi = energy_along(fabric, qs, qds, **inputs)
    growth = (He + psi)[:, 1:] - (He + psi)[:, :-1]
    assert float(growth.min()) > 0
