"""The fabric: batched == per-sample, the root geometry is the metric-weighted average of the leaves'
(Prop. 6.2), FabricInfo's pieces recompose the output and respect the damping bound, and gradients
through a fabric step equal finite differences (gradcheck)."""

import pytest
import torch
from random_fabrics import D, SineMap, SineMetric, jacobians, potential_geometry, quadratic_generator

import torchfabrics as tf
from torchfabrics.components import Spheres
from torchfabrics.jacobian import assemble
from torchfabrics.maps import Context
from torchfabrics.presets import point_mass_fabric

TIGHT = 1e-12  # float64, same formulas evaluated on different batch layouts


def scene(B: int, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    q = 3.0 * torch.rand(B, 2, generator=g, dtype=D) - 1.5 + torch.tensor([2.0, 2.0], dtype=D)
    qd = torch.randn(B, 2, generator=g, dtype=D)
    centers = torch.tensor([[-1.0, 0.0], [0.0, -1.5], [-2.0, -2.0]], dtype=D).expand(B, 3, 2).clone()
    inputs = {
        "goal": torch.tensor([[-2.5, -3.75]], dtype=D).expand(B, 2),
        "obstacles": Spheres(centers, 0.3 * torch.ones(B, 3, dtype=D)),
    }
    return q, qd, inputs


def test_fabric_lists_its_inputs():
    assert point_mass_fabric().inputs == ("goal", "obstacles")


def test_batched_equals_per_sample_loop():
    fabric = point_mass_fabric()
    q, qd, inputs = scene(9)
    qdd, info = fabric(q, qd, return_info=True, **inputs)
    for b in range(9):
        one = {
            "goal": inputs["goal"][b : b + 1],
            "obstacles": Spheres(inputs["obstacles"].centers[b : b + 1], inputs["obstacles"].radii[b : b + 1]),
        }
        qdd_b, info_b = fabric(q[b : b + 1], qd[b : b + 1], return_info=True, **one)
        assert float((qdd_b[0] - qdd[b]).abs().max()) < TIGHT
        for name in ("M", "h", "force", "energy", "potential", "alpha_le", "alpha_ex", "beta", "eta"):
            assert float((getattr(info_b, name)[0] - getattr(info, name)[b]).abs().max()) < TIGHT, name


def test_root_geometry_is_the_metric_weighted_average():
    """Prop. 6.2: leaves on the configuration space itself combine as h = (sum M_i)^-1 sum M_i h_i."""
    g = torch.Generator().manual_seed(1)
    energies = [SineMetric(2, g), SineMetric(2, g)]
    geometries = [quadratic_generator(2, g), potential_geometry(2, g)]
    fabric = tf.Fabric([tf.Leaf(tf.Identity(), e, h) for e, h in zip(energies, geometries, strict=True)])
    q, qd = torch.randn(7, 2, generator=g, dtype=D), torch.randn(7, 2, generator=g, dtype=D)
    Ms = [e(q, qd)[0] for e in energies]
    weighted = sum(M @ h(q, qd).unsqueeze(-1) for M, h in zip(Ms, geometries, strict=True)).squeeze(-1)
    expected = -torch.linalg.solve(sum(Ms), weighted)
    assert float((fabric.geometry(q, qd) - expected).abs().max()) < TIGHT


def test_info_recomposes_the_output_and_respects_the_damping_bound():
    """qdd = accel_forced + (alpha_ex - beta) qd; accel_forced = -h - M^-1 d_q psi; beta >= max(0, alpha_ex -
    alpha_Le) + 0.01 (eq. 118's B_underbar); He = sum of the leaves' Hamiltonians."""
    fabric = point_mass_fabric()
    q, qd, inputs = scene(16, seed=2)
    qdd, info = fabric(q, qd, return_info=True, **inputs)
    assert float((info.accel_forced + (info.alpha_ex - info.beta).unsqueeze(-1) * qd - qdd).abs().max()) < TIGHT
    force_accel = torch.linalg.solve(info.M, info.force.unsqueeze(-1)).squeeze(-1)
    assert float((info.accel_forced + info.h + force_accel).abs().max()) < 1e-10
    assert bool((info.beta - torch.relu(info.alpha_ex - info.alpha_le) >= 0.01 - TIGHT).all())
    ctx = Context(q, qd, inputs)
    He = sum(leaf.terms(ctx).energy for leaf in fabric.leaves)
    assert float((info.energy - He).abs().max()) < TIGHT
    assert float((info.potential - fabric.forcing[0].potential(q - inputs["goal"])).abs().max()) < 1e-10


def test_no_grad_and_grad_modes_agree():
    fabric = point_mass_fabric()
    q, qd, inputs = scene(5, seed=3)
    with torch.no_grad():
        a = fabric(q, qd, **inputs)
    assert torch.equal(a, fabric(q, qd, **inputs))


def test_leaf_terms_pulled_back_equal_the_dense_pullback():
    g = torch.Generator().manual_seed(4)
    leaf = tf.Leaf(SineMap(3, 4, g), SineMetric(4, g), quadratic_generator(4, g))
    q, qd = torch.randn(6, 3, generator=g, dtype=D), torch.randn(6, 3, generator=g, dtype=D)
    terms = leaf.terms(Context(q, qd, {}))
    M, F = assemble([(terms.J, terms.metric, torch.stack([terms.f_h, terms.f_e], -1))], 3)
    fh, fe = F[..., 0], F[..., 1]
    x, J, Jdqd = jacobians(leaf.map, q, qd)
    xd = (J @ qd.unsqueeze(-1)).squeeze(-1)
    Me, f, _ = leaf.energy(x, xd)
    assert float((M - J.mT @ Me @ J).abs().max()) < TIGHT
    assert float((fh - (J.mT @ (Me @ (leaf.geometry(x, xd) + Jdqd).unsqueeze(-1))).squeeze(-1)).abs().max()) < TIGHT
    assert (
        float((fe - (J.mT @ (f + (Me @ Jdqd.unsqueeze(-1)).squeeze(-1)).unsqueeze(-1)).squeeze(-1)).abs().max()) < TIGHT
    )


def test_gradcheck_through_one_fabric_step():
    """d(q', qd')/d(q, qd, goal) of one RK4 step of the full point-mass fabric equals central finite differences
    (torch.autograd.gradcheck, float64, its default tolerances)."""
    fabric = point_mass_fabric()
    q, qd, inputs = scene(2, seed=5)
    obstacles = inputs["obstacles"]
    goal = inputs["goal"].clone().requires_grad_(True)

    def one_step(q, qd, goal):
        return tf.step(fabric, q, qd, 0.01, "rk4", goal=goal, obstacles=obstacles)

    assert torch.autograd.gradcheck(one_step, (q.requires_grad_(True), qd.requires_grad_(True), goal))


@pytest.mark.slow
def test_fourteen_particles_reach_the_goal_around_an_obstacle():
    """The Sec. 10.3.1 setup with limits and an obstacle: all 14 particles end within 1e-6
    of the goal after 16 s (measured ~4e-9)."""
    fabric = point_mass_fabric()
    angles = torch.arange(14, dtype=D) * (2 * torch.pi / 14)
    q, qd = torch.tensor([2.0, 3.0], dtype=D).expand(14, 2).clone(), 1.5 * torch.stack([angles.cos(), angles.sin()], -1)
    obstacles = Spheres(torch.zeros(14, 1, 2, dtype=D), torch.ones(14, 1, dtype=D))
    goal = torch.tensor([[-2.5, -3.75]], dtype=D).expand(14, 2)
    qs, _ = tf.rollout(fabric, q, qd, dt=0.01, steps=1600, goal=goal, obstacles=obstacles)
    assert float((qs[:, -1] - goal).abs().max()) < 1e-6
    assert float((torch.sqrt((qs * qs).sum(-1)) - 1).min()) > 0  # never inside the obstacle


def test_batch_one_inputs_broadcast_to_the_batch():
    """A (1, 2) goal and batch-1 obstacles for a batch of 8 equal the expanded inputs, in the fabric and a rollout;
    any other batch size is refused with the argument's name."""
    fabric = point_mass_fabric()
    q, qd, inputs = scene(8, seed=5)
    obstacles = inputs["obstacles"]
    one = {"goal": inputs["goal"][:1], "obstacles": Spheres(obstacles.centers[:1], obstacles.radii[:1])}
    assert torch.equal(fabric(q, qd, **one), fabric(q, qd, **inputs))
    rollouts = [tf.rollout(fabric, q, qd, 0.05, 5, **given) for given in (one, inputs)]
    for a, b in zip(*rollouts, strict=True):
        assert torch.equal(a, b)
    with pytest.raises(ValueError, match="goal must have shape"):
        fabric(q, qd, goal=inputs["goal"][:2], obstacles=inputs["obstacles"])


def test_several_threads_on_a_small_batch_warn_once(monkeypatch):
    """The thread trap: one warning per process naming the remedy; none with one thread (the tests' setting)."""
    import warnings

    import torchfabrics.fabric as fabric_module

    fabric = point_mass_fabric()
    q, qd, inputs = scene(4)
    monkeypatch.setitem(fabric_module._THREADS, "check", True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fabric(q, qd, **inputs)  # one thread: nothing to say
        monkeypatch.setitem(fabric_module._THREADS, "check", True)
        monkeypatch.setattr(torch, "get_num_threads", lambda: 2)
        fabric(q, qd, **inputs)
        fabric(q, qd, **inputs)
    messages = [str(w.message) for w in caught]
    assert len(messages) == 1 and "torch.set_num_threads(1)" in messages[0]
