"""The fabric layer: gradients through an acceleration and a 10-step rollout equal finite differences
(gradcheck, float64) w.r.t. the state, the potential's parameters (target, gain) and the fabric's learnable
constants, with velocity-switched barrier metrics and the energization/speed-control terms active; gradients
on the full Panda fabric equal central differences; checkpointing and truncation; torch.func; bad input."""

import pytest
import torch
from random_fabrics import D, load_example
from torch.func import functional_call, grad, jacrev

import torchfabrics as tf
from torchfabrics import presets
from torchfabrics.components import BaseInertia, GoalOffset, Spheres, attractor
from torchfabrics.parameters import make_learnable
from torchfabrics.robots import load_panda

# gradcheck tolerance: |analytic - numeric| <= ATOL + RTOL |numeric| per entry. Central differences with
# eps = 1e-6 have truncation error ~eps^2 |f'''| ~ 1e-12 and round-off ~1e-16 |f| / eps ~ 1e-10 for |f| ~ 1;
# the barrier terms near the boundary reach |f| ~ 1e2, hence 1e-7 absolute.
ATOL, RTOL = 1e-7, 1e-6


def point_mass_fabric() -> tf.Fabric:
    """Base inertia, 2n limit barriers, sphere barriers (velocity-switched metrics, eq. 135), an attractor with a
    per-call ``gain`` input, switched damping and speed control; every constant learnable."""
    fabric = presets.point_mass_fabric(gain_input="gain")
    make_learnable(fabric)
    return fabric.double()


def scene():
    """Two states near a limit and an obstacle, some barriers approached (switch on), others left (off)."""
    q = torch.tensor([[3.3, -0.4], [0.9, 1.6]], dtype=D)
    qd = torch.tensor([[1.1, 0.7], [-0.8, -1.3]], dtype=D)
    obstacles = Spheres(torch.tensor([[[2.2, 0.3]], [[0.0, 0.5]]], dtype=D), torch.tensor([[0.5], [0.6]], dtype=D))
    return q, qd, torch.tensor([[-2.5, -3.0], [-1.0, 2.5]], dtype=D), torch.tensor([1.3, 0.7], dtype=D), obstacles


def barrier_velocities(fabric: tf.Fabric, q, qd, obstacles) -> torch.Tensor:
    """The distance-space velocities (B, m) of the limit and obstacle barriers at (q, qd)."""
    xds = []
    for leaf in (fabric.leaves[1], fabric.leaves[2]):
        xds.append(tf.linearize(leaf.map, q, qd, obstacles=obstacles).xd)
    return torch.cat(xds, -1)


def as_function(layer: tf.FabricLayer, obstacles: Spheres):
    """(q, qd, goal, gain, *raw constants) -> the layer's output, for gradcheck."""
    names = [name for name, _ in layer.named_parameters()]

    def fn(q, qd, goal, gain, *raw):
        inputs = {"goal": goal, "gain": gain, "obstacles": obstacles}
        return functional_call(layer, dict(zip(names, raw, strict=True)), (q, qd), inputs, tie_weights=False)

    return fn, [p.detach().clone().requires_grad_() for p in layer.parameters()]


@torch.no_grad()
def check_away_from_switches(fabric, qs, qds, obstacles):
    """The velocity switch (xd < 0) and the damping bound relu(alpha_ex - alpha_Le) are discontinuous or kinked:
    gradcheck's 1e-6 perturbations must not cross them, so every switched velocity stays >= 1e-3 away from 0 and
    alpha_ex - alpha_Le >= 1e-4 away from 0 along the trajectory; both switch states must occur."""
    q, qd = qs.reshape(-1, 2), qds.reshape(-1, 2)
    obs = Spheres(
        obstacles.centers.repeat_interleave(qs.shape[1], 0), obstacles.radii.repeat_interleave(qs.shape[1], 0)
    )
    xd = barrier_velocities(fabric, q, qd, obs)
    assert float(xd.abs().min()) > 1e-3
    assert bool((xd < 0).any()) and bool((xd > 0).any())
    goal, gain = scene()[2:4]
    _, info = fabric(
        q,
        qd,
        return_info=True,
        goal=goal.repeat_interleave(qs.shape[1], 0),
        gain=gain.repeat_interleave(qs.shape[1], 0),
        obstacles=obs,
    )
    assert float((info.alpha_ex - info.alpha_le).abs().min()) > 1e-4
    assert float(qd.norm(dim=-1).min()) > 0.1  # the energization projector divides by qd^T M qd


def test_gradcheck_acceleration():
    fabric = point_mass_fabric()
    q, qd, goal, gain, obstacles = scene()
    check_away_from_switches(fabric, q[:, None], qd[:, None], obstacles)
    fn, raw = as_function(tf.FabricLayer(fabric), obstacles)
    inputs = [t.clone().requires_grad_() for t in (q, qd, goal, gain)] + raw
    assert torch.autograd.gradcheck(fn, inputs, eps=1e-6, atol=ATOL, rtol=RTOL)


def test_gradcheck_ten_step_rollout():
    fabric = point_mass_fabric()
    q, qd, goal, gain, obstacles = scene()
    layer = tf.FabricLayer(fabric, steps=10, dt=0.02, method="semi_implicit")
    with torch.no_grad():
        qs, qds = layer(q, qd, goal=goal, gain=gain, obstacles=obstacles)
    check_away_from_switches(fabric, qs, qds, obstacles)
    fn, raw = as_function(layer, obstacles)
    inputs = [t.clone().requires_grad_() for t in (q, qd, goal, gain)] + raw
    assert torch.autograd.gradcheck(fn, inputs, eps=1e-6, atol=ATOL, rtol=RTOL)


def test_gradcheck_rk4_step():
    """One RK4 step (four fabric evaluations) through the layer."""
    fabric = point_mass_fabric()
    q, qd, goal, gain, obstacles = scene()
    fn, raw = as_function(tf.FabricLayer(fabric, steps=1, dt=0.02, method="rk4"), obstacles)
    inputs = [t.clone().requires_grad_() for t in (q, qd, goal, gain)] + raw
    assert torch.autograd.gradcheck(fn, inputs, eps=1e-6, atol=ATOL, rtol=RTOL)


def test_panda_gradients_match_central_differences():
    """Directional derivatives of a 5-step rollout loss on the full Panda fabric (limits, posture, attractor,
    obstacles, self-collision, damping, speed control; every constant learnable) w.r.t. the start state, the
    goal and the constants, against central differences (h = 1e-5). Bound: relative error 1e-6 (truncation
    ~h^2 |L'''| / |L'| ~ 1e-10, round-off ~1e-16 |L| / (h |L'|) ~ 1e-10; 1e-6 leaves room for stiff barriers)."""
    panda_reach = load_example("panda_reach")
    robot = load_panda()
    fabric = presets.panda_fabric(robot).double()
    make_learnable(fabric)
    obstacles = torch.tensor(panda_reach.OBSTACLES, dtype=D)
    spheres = Spheres(obstacles[None, :, :3].expand(2, -1, -1), obstacles[None, :, 3].expand(2, -1))
    g = torch.Generator().manual_seed(3)
    q0 = robot.ready + 0.2 * torch.randn(2, robot.n, generator=g, dtype=D)
    qd0 = 0.5 * torch.randn(2, robot.n, generator=g, dtype=D)
    goal = torch.tensor([[0.45, 0.35, 0.35], [0.5, -0.35, 0.3]], dtype=D)
    weights = torch.randn(2, 6, robot.n, generator=g, dtype=D)
    layer = tf.FabricLayer(fabric, steps=5, dt=0.01, method="semi_implicit")
    params = list(fabric.parameters())

    def loss() -> torch.Tensor:
        qs, qds = layer(q0, qd0, goal=goal, obstacles=spheres)
        return (weights * (qs + 0.1 * qds)).sum()

    leaves = [q0, qd0, goal, *params]
    for t in leaves[:3]:
        t.requires_grad_()
    grads = torch.autograd.grad(loss(), leaves)
    h = 1e-5
    for trial in range(3):
        direction = [torch.randn(t.shape, generator=g, dtype=D) for t in leaves]
        analytic = sum((gr * v).sum() for gr, v in zip(grads, direction, strict=True))
        values = []
        with torch.no_grad():
            for sign in (1.0, -1.0):
                for t, v in zip(leaves, direction, strict=True):
                    t.add_(sign * h * v)
                values.append(loss())
                for t, v in zip(leaves, direction, strict=True):
                    t.sub_(sign * h * v)
        numeric = (values[0] - values[1]) / (2 * h)
        assert float((analytic - numeric).abs() / numeric.abs()) < 1e-6, trial


def test_checkpointing_gives_the_same_gradients():
    fabric = point_mass_fabric()
    q, qd, goal, gain, obstacles = scene()
    goal.requires_grad_()
    results = []
    for every in (0, 3):
        layer = tf.FabricLayer(fabric, steps=10, dt=0.02, checkpoint_every=every)
        qs, qds = layer(q, qd, goal=goal, gain=gain, obstacles=obstacles)
        results.append(torch.autograd.grad(qs[:, -1].sum() + qds.sum(), [goal, *fabric.parameters()]))
    for a, b in zip(*results, strict=True):
        assert float((a - b).abs().max()) < 1e-12  # the same operations, recomputed


def test_truncated_backprop_cuts_the_state_path_only():
    """truncate_every=4: the forward pass is unchanged; the last state's gradient w.r.t. the start state is 0,
    and w.r.t. the goal it equals that of the last block rolled out alone from its (detached) start."""
    fabric = point_mass_fabric()
    q, qd, goal, gain, obstacles = scene()
    q, goal = q.clone().requires_grad_(), goal.clone().requires_grad_()
    inputs = {"gain": gain, "obstacles": obstacles}
    full = tf.FabricLayer(fabric, steps=10, dt=0.02)(q, qd, goal=goal, **inputs)
    cut = tf.FabricLayer(fabric, steps=10, dt=0.02, truncate_every=4)(q, qd, goal=goal, **inputs)
    assert float((full[0] - cut[0]).abs().max()) == 0.0 and float((full[1] - cut[1]).abs().max()) == 0.0
    dq, dgoal = torch.autograd.grad(cut[0][:, -1].sum(), [q, goal], allow_unused=True)
    assert dq is None or float(dq.abs().max()) == 0.0
    start = (cut[0][:, 8].detach(), cut[1][:, 8].detach())
    last = tf.FabricLayer(fabric, steps=2, dt=0.02)(*start, goal=goal, **inputs)
    (expected,) = torch.autograd.grad(last[0][:, -1].sum(), [goal])
    assert float((dgoal - expected).abs().max()) < 1e-12


def test_torch_func_grad_and_jacrev_equal_autograd():
    """torch.func.grad over the constants (via functional_call) and jacrev w.r.t. the goal equal backward.
    (vmap over parameter sets is not supported: the fabric validates states and metrics with data-dependent
    checks, see torchfabrics/layer.py.)"""
    fabric = point_mass_fabric()
    q, qd, goal, gain, obstacles = scene()
    layer = tf.FabricLayer(fabric, steps=3, dt=0.02)
    params = {name: p.detach() for name, p in layer.named_parameters()}

    def loss(p):
        inputs = {"goal": goal, "gain": gain, "obstacles": obstacles}
        return functional_call(layer, p, (q, qd), inputs, tie_weights=False)[0].sum()

    by_func = grad(loss)(params)
    # tie_weights=False: a module shared by two terms (the attractor's weight) is one object, so every use sees the
    # new value; with the default True, torch 2.13 restores such parametrized tensors as plain tensors
    assert all(isinstance(p, torch.nn.Parameter) for p in layer.parameters())
    by_autograd = torch.autograd.grad(
        layer(q, qd, goal=goal, gain=gain, obstacles=obstacles)[0].sum(), list(layer.parameters())
    )
    for name, expected in zip(params, by_autograd, strict=True):
        assert float((by_func[name] - expected).abs()) < 1e-12, name
    jac = jacrev(lambda g_: layer(q, qd, goal=g_, gain=gain, obstacles=obstacles)[0][:, -1])(goal)  # (2, 2, 2, 2)
    reference = torch.autograd.functional.jacobian(
        lambda g_: layer(q, qd, goal=g_, gain=gain, obstacles=obstacles)[0][:, -1], goal
    )
    assert float((jac - reference).abs().max()) < 1e-12


def test_gain_scales_the_potential():
    """gain g multiplies d_q psi: with speed control and damping off, qdd = -h - g M^-1 d_q psi."""
    goal_map = GoalOffset()
    leaf, force = attractor(goal_map)
    fabric = tf.Fabric([BaseInertia(), leaf], [tf.Forcing(force.map, force.potential, gain_input="gain")]).double()
    q, qd, goal = torch.randn(3, 2, dtype=D), torch.randn(3, 2, dtype=D), torch.zeros(3, 2, dtype=D)
    g = torch.tensor([0.0, 1.0, 2.5], dtype=D)
    _, info = fabric(q, qd, return_info=True, goal=goal, gain=g)
    _, plain = fabric(q, qd, return_info=True, goal=goal, gain=torch.ones(3, dtype=D))
    assert float((info.force - g[:, None] * plain.force).abs().max()) < 1e-12
    assert float((info.potential - g * plain.potential).abs().max()) < 1e-12


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"steps": -1}, "steps"),
        ({"steps": 2.5}, "steps"),
        ({"steps": 3}, "dt"),
        ({"steps": 3, "dt": 0.0}, "dt"),
        ({"method": "leapfrog"}, "method"),
        ({"checkpoint_every": -2}, "checkpoint_every"),
        ({"truncate_every": True}, "truncate_every"),
    ],
)
def test_bad_configuration_raises(kwargs, message):
    with pytest.raises(ValueError, match=message):
        tf.FabricLayer(point_mass_fabric(), **kwargs)


def test_bad_input_raises():
    layer = tf.FabricLayer(point_mass_fabric(), steps=2, dt=0.02)
    q, qd, goal, gain, obstacles = scene()
    with pytest.raises(TypeError, match="Fabric"):
        tf.FabricLayer(torch.nn.Linear(2, 2))
    with pytest.raises(ValueError, match="missing input"):
        layer(q, qd, goal=goal, obstacles=obstacles)
    with pytest.raises(ValueError, match="gain"):
        layer(q, qd, goal=goal, gain=-gain, obstacles=obstacles)
    with pytest.raises(ValueError, match="gain must have shape"):
        layer(q, qd, goal=goal, gain=torch.cat([gain, gain]), obstacles=obstacles)  # batch 1 broadcasts, 4 rows do not
    with pytest.raises(ValueError, match="qd must have shape"):
        layer(q, qd[:, :1], goal=goal, gain=gain, obstacles=obstacles)
    assert layer.inputs == ("gain", "goal", "obstacles")


def test_fitting_demonstrations_reduces_the_trajectory_error():
    """examples/fit_demonstrations.py in a CI-sized run (6 demonstrations of 0.8 s, 12 Adam steps): the learner's
    trajectory RMSE to the demonstrations drops at least 2x on the training and on held-out starts (the full
    run: 150 steps on 16 demonstrations of 3 s, see the report), and every learned constant stays in its range."""
    fit_demonstrations = load_example("fit_demonstrations")
    result = fit_demonstrations.fit(iterations=12, steps=80, count=6)
    r = result.rmse
    assert r["train_after"] < r["train_before"] / 2
    assert r["held_out_after"] < r["held_out_before"] / 2
    for name in result.names:
        start = result.start[name]
        factor = fit_demonstrations.FACTOR
        assert start / factor <= result.learned[name] <= start * factor, name
