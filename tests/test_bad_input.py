"""Bad input raises a ValueError / TypeError that names the argument and the expected shape or range;
singular metrics and diverged states raise the documented errors; nothing returns silent garbage."""

import pytest
import torch
from random_fabrics import D

import torchfabrics as tf
from torchfabrics.components import (
    BaseInertia,
    CircleBarrier,
    JointLimits,
    Polar,
    RepulsionGeometry,
    Spheres,
)
from torchfabrics.presets import point_mass_fabric

fabric = point_mass_fabric  # the Sec. 10.3 point-mass fabric (torchfabrics.presets)


def good(B: int = 3):
    q, qd = torch.full((B, 2), 2.0, dtype=D), torch.ones(B, 2, dtype=D)
    obstacles = Spheres(torch.zeros(B, 1, 2, dtype=D), torch.ones(B, 1, dtype=D))
    return q, qd, {"goal": torch.zeros(B, 2, dtype=D), "obstacles": obstacles}


@pytest.mark.parametrize(
    ("q", "qd", "error", "message"),
    [
        ([[2.0, 2.0]], torch.ones(1, 2, dtype=D), TypeError, r"q must be a torch.Tensor of shape \(B, n\)"),
        (torch.full((3, 2), 2, dtype=torch.int64), torch.ones(3, 2), TypeError, "q must be a floating-point tensor"),
        (torch.full((2,), 2.0, dtype=D), torch.ones(2, dtype=D), ValueError, r"q must have shape \(B, n\).*batch dim"),
        (torch.full((3, 2), 2.0, dtype=D), torch.ones(2, 2, dtype=D), ValueError, r"qd must have shape \(3, 2\)"),
        (torch.full((3, 2), 2.0, dtype=D), torch.ones(3, 3, dtype=D), ValueError, r"qd must have shape \(3, 2\)"),
        (torch.full((3, 2), 2.0, dtype=D), torch.ones(3, 2), TypeError, "qd must have dtype torch.float64"),
        (torch.full((3, 2), 2.0, dtype=D), torch.ones(3, 2, dtype=D, device="meta"), TypeError, "on cpu"),
        (torch.tensor([[2.0, float("nan")]], dtype=D), torch.ones(1, 2, dtype=D), ValueError, "q must be finite"),
        (
            torch.full((1, 2), 2.0, dtype=D),
            torch.tensor([[float("inf"), 0.0]], dtype=D),
            ValueError,
            "qd must be finite",
        ),
    ],
)
def test_bad_states_are_rejected_by_fabric_step_and_rollout(q, qd, error, message):
    B = q.shape[0] if isinstance(q, torch.Tensor) and q.ndim == 2 else 1
    _, _, inputs = good(B)
    f = fabric()
    with pytest.raises(error, match=message):
        f(q, qd, **inputs)
    with pytest.raises(error, match=message):
        tf.step(f, q, qd, 0.01, **inputs)
    with pytest.raises(error, match=message):
        tf.rollout(f, q, qd, 0.01, 3, **inputs)


def test_missing_and_unknown_inputs_name_them_and_list_the_valid_ones():
    q, qd, inputs = good()
    with pytest.raises(ValueError, match=r"missing input\(s\) \['goal'\]; valid inputs: \['goal', 'obstacles'\]"):
        fabric()(q, qd, obstacles=inputs["obstacles"])
    with pytest.raises(ValueError, match=r"unknown input\(s\) \['gaol'\]"):
        fabric()(q, qd, gaol=inputs["goal"], **inputs)
    message = r"unknown input\(s\) \['target'\] \(and missing \['goal'\]\); valid inputs: \['goal', 'obstacles'\]"
    with pytest.raises(ValueError, match=message):  # a misspelt input is named, not reported as a missing one
        fabric()(q, qd, target=inputs["goal"], obstacles=inputs["obstacles"])
    with pytest.raises(ValueError, match="Fabric.geometry: missing"):
        fabric().geometry(q, qd)


@pytest.mark.parametrize(
    ("goal", "error", "message"),
    [
        (torch.zeros(3, 3, dtype=D), ValueError, r"goal must have shape \(3, 2\)"),
        (torch.zeros(2, 2, dtype=D), ValueError, r"goal must have shape \(3, 2\)"),
        (torch.zeros(3, 2), TypeError, "goal must have dtype torch.float64"),
        (torch.full((3, 2), float("nan"), dtype=D), ValueError, "goal must be finite"),
        ([[0.0, 0.0]] * 3, TypeError, "goal must be a torch.Tensor"),
    ],
)
def test_bad_goal_is_rejected(goal, error, message):
    q, qd, inputs = good()
    with pytest.raises(error, match=message):
        fabric()(q, qd, goal=goal, obstacles=inputs["obstacles"])


def test_bad_obstacles_are_rejected():
    q, qd, inputs = good()
    with pytest.raises(TypeError, match=r"obstacles must be an obstacle set \(Spheres, Capsules, Boxes, Planes"):
        fabric()(q, qd, goal=inputs["goal"], obstacles=torch.zeros(3, 1, 2, dtype=D))
    with pytest.raises(ValueError, match=r"obstacles.centers must have shape \(3, K, 2\)"):
        fabric()(
            q, qd, goal=inputs["goal"], obstacles=Spheres(torch.zeros(2, 1, 2, dtype=D), torch.ones(2, 1, dtype=D))
        )
    with pytest.raises(ValueError, match="obstacles.radii must be > 0"):
        Spheres(torch.zeros(3, 1, 2, dtype=D), torch.zeros(3, 1, dtype=D))
    with pytest.raises(ValueError, match="inside an obstacle"):
        fabric()(torch.zeros(3, 2, dtype=D) + 0.5, qd, **inputs)


def test_integrator_arguments_are_checked():
    q, qd = torch.ones(2, 2, dtype=D), torch.ones(2, 2, dtype=D)
    accel = lambda q, qd: -q  # noqa: E731
    with pytest.raises(
        ValueError, match=r"unknown integrator method 'rk5'; valid: \['euler', 'rk4', 'semi_implicit'\]"
    ):
        tf.step(accel, q, qd, 0.1, "rk5")
    with pytest.raises(ValueError, match=r"unknown integrator method"):
        tf.rollout(accel, q, qd, 0.1, 2, "leapfrog")
    for dt in (0.0, -0.1, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="dt must be a finite number > 0"):
            tf.step(accel, q, qd, dt)
    for steps in (-1, 2.5, 3.0, "3"):
        with pytest.raises(ValueError, match="steps must be a non-negative integer"):
            tf.rollout(accel, q, qd, 0.1, steps)
    with pytest.raises(ValueError, match="checkpoint_every must be a non-negative integer"):
        tf.rollout(accel, q, qd, 0.1, 2, checkpoint_every=-2)


def test_singular_root_metric_raises_the_documented_error():
    """Barriers alone have no metric while moving away (eq. 135's switch): the root metric is singular, and the
    error says which batch entries and how to fix it (a base inertia leaf)."""
    limits_only = tf.Fabric([JointLimits([-1.0, -1.0], [1.0, 1.0])])
    q = torch.zeros(2, 2, dtype=D)
    qd = torch.tensor([[0.0, 0.0], [0.5, 0.5]], dtype=D)  # entry 0 at rest, entry 1 approaching two limits
    with pytest.raises(ValueError, match=r"singular root metric at batch entries \[0\].*BaseInertia"):
        limits_only(q, qd)
    assert torch.isfinite(tf.Fabric([BaseInertia(), JointLimits([-1.0, -1.0], [1.0, 1.0])])(q, qd)).all()


def test_diverged_states_raise_instead_of_returning_nan():
    blow_up = tf.Fabric([tf.Leaf(tf.Identity(), tf.Euclidean(), tf.geometry.Generator(lambda x, xd: -(xd * xd) * 1e3))])
    q, qd = torch.zeros(1, 2, dtype=D), torch.ones(1, 2, dtype=D)
    with pytest.raises(ValueError, match="non-finite root metric or forces|qd must be finite"):
        tf.rollout(blow_up.geometry, q, qd, 0.1, 50)


def test_bad_spec_shapes():
    with pytest.raises(ValueError, match=r"Spec needs M \(B, m, m\) and f \(B, m\)"):
        tf.spec.Spec(torch.eye(3).expand(2, 3, 3), torch.zeros(2, 2))
    with pytest.raises(ValueError, match=r"Spec needs M"):
        tf.spec.Spec(torch.eye(2).expand(2, 2, 2), torch.zeros(3, 2))


def test_bad_constructor_arguments():
    with pytest.raises(ValueError, match="leaves must hold at least one Leaf"):
        tf.Fabric([])
    with pytest.raises(TypeError, match=r"leaves\[1\] must be a Leaf; got Euclidean"):
        tf.Fabric([BaseInertia(), tf.Euclidean()])
    with pytest.raises(TypeError, match=r"forcing\[0\] must be a Forcing"):
        tf.Fabric([BaseInertia()], [BaseInertia()])
    with pytest.raises(ValueError, match="minimum must be a finite number > 0"):
        tf.Damping(minimum=0.0)
    with pytest.raises(ValueError, match="speed must be a finite number > 0"):
        tf.SpeedControl(speed=-1.0)
    with pytest.raises(ValueError, match=r"center must be a finite point of shape \(2,\)"):
        Polar(center=(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="radius must be a finite number > 0"):
        CircleBarrier((0.0, 0.0), 0.0)
    with pytest.raises(ValueError, match="lam must be a finite number > 0"):
        RepulsionGeometry((0.0, 0.0), 1.0, lam=-0.7)
    with pytest.raises(ValueError, match=r"q must have shape \(B, 2\)"):
        CircleBarrier((0.0, 0.0), 1.0)(torch.ones(4, 3, dtype=D))


@pytest.mark.parametrize("a4", [float("nan"), float("inf"), -1.0])
def test_barrier_offset_must_be_finite_and_non_negative(a4):
    with pytest.raises(ValueError, match="a4 must be a finite number >= 0"):
        JointLimits([-1.0, -1.0], [1.0, 1.0], a4=a4)


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("max_halvings", 2000, r"max_halvings must be an integer in \[1, 52\]"),
        ("max_proposals", 10**9, r"max_proposals must be an integer in \[1, 4096\]"),
        ("max_proposals", 0, "max_proposals must be an integer >= 1"),
        ("max_halvings", 4.0, "max_halvings must be an integer"),
    ],
)
def test_safety_work_bounds_are_capped(field, value, message):
    with pytest.raises((TypeError, ValueError), match=message):
        tf.integrate.Safety(**{field: value})
