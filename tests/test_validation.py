"""Every option is validated (issue 10, parts 4-5): bad constructor arguments and env config fields raise a
ValueError / TypeError naming the argument; half-precision states, empty batches, empty obstacle sets,
near-singular root metrics, bad seeds and raising resets get a documented behaviour instead of a torch crash,
silent garbage or a half-updated env. (Per-call states, inputs and actions: tests/test_bad_input.py and
tests/test_envs_bad_input.py.)"""

import math

import gymnasium as gym
import numpy as np
import pytest
import torch

import torchfabrics as tf
import torchfabrics.envs as tfe
from torchfabrics.checks import unchecked
from torchfabrics.components import (
    AttractorGeometry,
    AttractorPotential,
    BaseInertia,
    CircleBarrier,
    FloorLifting,
    FloorWeight,
    GoalOffset,
    HorizontalGate,
    JointLimits,
    LiftGeometry,
    PlaneDistance,
    Polar,
    QuadraticPotential,
    RBFWeight,
    RedundancyResolution,
    RepulsionGeometry,
    SelfCollision,
    SelfCollisionDistance,
    SphereDistance,
    SphereObstacles,
    Spheres,
    SwitchWeight,
    VortexGeometry,
    VortexSwitch,
    VortexWeight,
    Vortices,
    attractor,
)
from torchfabrics.envs.core import make_config
from torchfabrics.envs.panda_reach import PandaReachConfig
from torchfabrics.envs.planar_arm import PlanarArmConfig
from torchfabrics.envs.point_mass import PointMassConfig
from torchfabrics.robots import KinematicChain, PlanarArm, PlanarPoints, Robot
from torchfabrics.spec import NEAR_SINGULAR, condition_estimate

D = torch.float64
NAN, INF = math.nan, math.inf
ARM = PlanarArm()


def chain(**changes):
    args = {
        "origins": torch.eye(4, dtype=D).expand(2, 4, 4),
        "axes": [[0.0, 0.0, 1.0]] * 2,
        "revolute": [True, True],
        "lower": [-1.0, -1.0],
        "upper": [1.0, 1.0],
        "joint_names": ["a", "b"],
        "links": {"base": (0, torch.eye(4, dtype=D)), "tip": (2, torch.eye(4, dtype=D))},
    }
    return KinematicChain(**{**args, **changes})


def nan_origins():
    origins = torch.eye(4, dtype=D).repeat(2, 1, 1)
    origins[1, 0, 3] = NAN
    return origins


# (constructor call, error type, the argument the message must name)
CONSTRUCTORS = {
    "Damping radius nan": (lambda: tf.Damping(radius=NAN), ValueError, "radius"),
    "Damping radius < 0": (lambda: tf.Damping(radius=-1.0), ValueError, "radius"),
    "Damping rate nan": (lambda: tf.Damping(rate=NAN), ValueError, "rate"),
    "Damping rate 0": (lambda: tf.Damping(rate=0.0), ValueError, "rate"),
    "Damping gain inf": (lambda: tf.Damping(gain=INF), ValueError, "gain"),
    "Damping minimum str": (lambda: tf.Damping(minimum="1"), TypeError, "minimum"),
    "Damping minimum bool": (lambda: tf.Damping(minimum=True), TypeError, "minimum"),
    "Damping map": (lambda: tf.Damping(map=3), TypeError, "map"),
    "SpeedControl shift nan": (lambda: tf.SpeedControl(shift=NAN), ValueError, "shift"),
    "SpeedControl shift inf": (lambda: tf.SpeedControl(shift=-INF), ValueError, "shift"),
    "SpeedControl shift str": (lambda: tf.SpeedControl(shift="0"), TypeError, "shift"),
    "SpeedControl rate < 0": (lambda: tf.SpeedControl(rate=-2.0), ValueError, "rate"),
    "SpeedControl speed nan": (lambda: tf.SpeedControl(speed=NAN), ValueError, "speed"),
    "Fabric leaves not a list": (lambda: tf.Fabric(BaseInertia()), TypeError, "leaves"),
    "Fabric forcing not a list": (lambda: tf.Fabric([BaseInertia()], attractor(GoalOffset())[1]), TypeError, "forcing"),
    "Fabric damping": (lambda: tf.Fabric([BaseInertia()], damping=tf.SpeedControl()), TypeError, "damping"),
    "Fabric speed": (lambda: tf.Fabric([BaseInertia()], speed=tf.Damping()), TypeError, "speed"),
    "Leaf map": (lambda: tf.Leaf(tf.Euclidean(), tf.Euclidean()), TypeError, "map"),
    "Leaf energy": (lambda: tf.Leaf(tf.Identity(), tf.geometry.Flat()), TypeError, "energy"),
    "Leaf geometry": (lambda: tf.Leaf(tf.Identity(), tf.Euclidean(), tf.Euclidean()), TypeError, "geometry"),
    "Forcing potential": (lambda: tf.Forcing(tf.Identity(), tf.Euclidean()), TypeError, "potential"),
    "Forcing gain_input": (
        lambda: tf.Forcing(tf.Identity(), QuadraticPotential(), gain_input=2),
        TypeError,
        "gain_input",
    ),
    "Euclidean scale nan": (lambda: tf.Euclidean(NAN), ValueError, "scale"),
    "Euclidean scale 0": (lambda: tf.Euclidean(0.0), ValueError, "scale"),
    "Euclidean scale -1": (lambda: tf.Euclidean(-1.0), ValueError, "scale"),
    "Isotropic weight": (lambda: tf.energy.Isotropic(3.0), TypeError, "weight"),
    "Lagrangian fn": (lambda: tf.Lagrangian(None), TypeError, "fn"),
    "Lagrangian elementwise": (lambda: tf.Lagrangian(lambda x, v: v, elementwise=1), TypeError, "elementwise"),
    "Finsler structure": (lambda: tf.energy.Finsler(1.0), TypeError, "structure"),
    "Riemannian metric": (lambda: tf.Riemannian(None), TypeError, "metric"),
    "Riemannian switch": (lambda: tf.Riemannian(lambda x: x, switch=1), TypeError, "switch"),
    "DiagonalRiemannian metric": (lambda: tf.energy.DiagonalRiemannian("g"), TypeError, "metric"),
    "PotentialGeometry gain nan": (lambda: tf.PotentialGeometry(QuadraticPotential(), NAN), ValueError, "gain"),
    "PotentialGeometry potential": (lambda: tf.PotentialGeometry(tf.Euclidean()), TypeError, "potential"),
    "Generator fn": (lambda: tf.geometry.Generator(2.0), TypeError, "fn"),
    "LagrangianGeometry energy": (lambda: tf.geometry.LagrangianGeometry(tf.geometry.Flat()), TypeError, "energy"),
    "FunctionPotential fn": (lambda: tf.FunctionPotential("x"), TypeError, "fn"),
    "FabricLayer dt nan": (lambda: tf.FabricLayer(tf.Fabric([BaseInertia()]), 2, NAN), ValueError, "dt"),
    "FabricLayer method list": (
        lambda: tf.FabricLayer(tf.Fabric([BaseInertia()]), method=["rk4"]),
        ValueError,
        "method",
    ),
    "GoalOffset name empty": (lambda: GoalOffset(""), TypeError, "name"),
    "GoalOffset name int": (lambda: GoalOffset(3), TypeError, "name"),
    "AttractorPotential k nan": (lambda: AttractorPotential(k=NAN), ValueError, "k"),
    "AttractorPotential a inf": (lambda: AttractorPotential(a=INF), ValueError, "a"),
    "RBFWeight a_m nan": (lambda: RBFWeight(a_m=NAN), ValueError, "a_m"),
    "RBFWeight m_lo < 0": (lambda: RBFWeight(m_lo=-0.1), ValueError, "m_lo"),
    "SwitchWeight radius nan": (lambda: SwitchWeight(radius=NAN), ValueError, "radius"),
    "AttractorGeometry gain nan": (lambda: AttractorGeometry(GoalOffset(), gain=NAN), ValueError, "gain"),
    "attractor m_hi 0": (lambda: attractor(GoalOffset(), m_hi=0.0), ValueError, "m_hi"),
    "BaseInertia scale nan": (lambda: BaseInertia(NAN), ValueError, "scale"),
    "BaseInertia map": (lambda: BaseInertia(map="q"), TypeError, "map"),
    "JointLimits lower str": (lambda: JointLimits(["a", "b"], [1.0, 1.0]), TypeError, "lower"),
    "JointLimits upper nan": (lambda: JointLimits([0.0, 0.0], [1.0, NAN]), ValueError, "finite"),
    "PlaneDistance offset nan": (lambda: PlaneDistance(offset=NAN), ValueError, "offset"),
    "PlaneDistance dim float": (lambda: PlaneDistance(dim=2.5), TypeError, "dim"),
    "PlaneDistance dim 0": (lambda: PlaneDistance(dim=0), ValueError, "dim"),
    "PlaneDistance normal nan": (lambda: PlaneDistance(normal=[NAN, 1.0]), ValueError, "normal"),
    "PlaneDistance normal str": (lambda: PlaneDistance(normal="up"), TypeError, "normal"),
    "PlaneDistance strict": (lambda: PlaneDistance(strict=1), TypeError, "strict"),
    "PlaneDistance points": (lambda: PlaneDistance(points=ARM), TypeError, "points"),
    "FloorWeight offset inf": (lambda: FloorWeight(offset=INF), ValueError, "offset"),
    "FloorWeight sigma 0": (lambda: FloorWeight(sigma=0.0), ValueError, "sigma"),
    "LiftGeometry gain nan": (lambda: LiftGeometry(gain=NAN), ValueError, "gain"),
    "FloorLifting lam nan": (lambda: FloorLifting(tf.Identity(), lam=NAN), ValueError, "lam"),
    "HorizontalGate sigma nan": (lambda: HorizontalGate(sigma=NAN), ValueError, "sigma"),
    "CircleBarrier center nan": (lambda: CircleBarrier([NAN, 0.0], 1.0), ValueError, "center"),
    "CircleBarrier center str": (lambda: CircleBarrier("origin", 1.0), TypeError, "center"),
    "CircleBarrier k inf": (lambda: CircleBarrier([0.0, 0.0], 1.0, k=INF), ValueError, "k"),
    "RepulsionGeometry lam nan": (lambda: RepulsionGeometry([0.0, 0.0], 1.0, lam=NAN), ValueError, "lam"),
    "SphereDistance dim 0": (lambda: SphereDistance(dim=0), ValueError, "dim"),
    "SphereDistance dim str": (lambda: SphereDistance(dim="2"), TypeError, "dim"),
    "SphereDistance radii nan": (lambda: SphereDistance(radii=[0.1, NAN]), ValueError, "radii"),
    "SphereObstacles points": (lambda: SphereObstacles(points=ARM), TypeError, "points"),
    "SelfCollision radii inf": (
        lambda: SelfCollisionDistance(ARM.link_points(1), [0.1, INF, 0.1], [[0, 2]], dim=2),
        ValueError,
        "radii",
    ),
    "SelfCollision pairs float": (
        lambda: SelfCollisionDistance(ARM.link_points(1), [0.1] * 3, [[0.5, 2.0]], dim=2),
        TypeError,
        "pairs",
    ),
    "SelfCollision dim float": (
        lambda: SelfCollisionDistance(ARM.link_points(1), [0.1] * 3, [[0, 2]], dim=2.0),
        TypeError,
        "dim",
    ),
    "SelfCollision points": (lambda: SelfCollision(ARM, [0.1] * 3, [[0, 2]]), TypeError, "points"),
    "QuadraticPotential center nan": (lambda: QuadraticPotential([0.0, NAN]), ValueError, "center"),
    "RedundancyResolution lam nan": (lambda: RedundancyResolution([0.0, 0.0], lam=NAN), ValueError, "lam"),
    "RedundancyResolution map": (lambda: RedundancyResolution([0.0, 0.0], map="q"), TypeError, "map"),
    "VortexSwitch centers nan": (lambda: VortexSwitch([[NAN, 0.0]]), ValueError, "centers"),
    "VortexSwitch radius nan": (lambda: VortexSwitch([[0.0, 0.0]], radius=NAN), ValueError, "radius"),
    "VortexWeight mass 0": (lambda: VortexWeight(VortexSwitch([[0.0, 0.0]]), mass=0.0), ValueError, "mass"),
    "VortexWeight switch": (lambda: VortexWeight("s"), TypeError, "switch"),
    "VortexGeometry switch": (lambda: VortexGeometry(None, [1.0], [2.0]), TypeError, "switch"),
    "Vortices map": (lambda: Vortices([[0.0, 0.0]], [1.0], [2.0], map=2), TypeError, "map"),
    "Vortices.random count float": (lambda: Vortices.random(2.5), TypeError, "count"),
    "Vortices.random low nan": (lambda: Vortices.random(2, low=(NAN, 0.0)), ValueError, "low"),
    "Vortices.random magnitude len": (lambda: Vortices.random(2, magnitude=(1.0, 2.0, 3.0)), ValueError, "magnitude"),
    "Vortices.random magnitude inf": (lambda: Vortices.random(2, magnitude=(1.0, INF)), ValueError, "magnitude"),
    "Polar center inf": (lambda: Polar((INF, 0.0)), ValueError, "center"),
    "Polar center str": (lambda: Polar("xy"), TypeError, "center"),
    "PlanarArm lengths inf": (lambda: PlanarArm([1.0, INF]), ValueError, "lengths"),
    "PlanarArm lengths str": (lambda: PlanarArm("long"), TypeError, "lengths"),
    "PlanarArm base 3-D": (lambda: PlanarArm(base=(0.0, 0.0, 0.0)), ValueError, "base"),
    "PlanarArm base nan": (lambda: PlanarArm(base=(0.0, NAN)), ValueError, "base"),
    "PlanarArm lower nan": (lambda: PlanarArm(lower=[NAN, -1.0, -1.0]), ValueError, "lower"),
    "PlanarArm per_link 0": (lambda: ARM.link_points(0), ValueError, "per_link"),
    "PlanarPoints links float": (lambda: PlanarPoints([1.0, 1.0], [0.5], [0.2]), ValueError, "links"),
    "PlanarPoints offsets nan": (lambda: PlanarPoints([1.0, 1.0], [1], [NAN]), ValueError, "offsets"),
    "KinematicChain origins nan": (lambda: chain(origins=nan_origins()), ValueError, "origins"),
    "KinematicChain lower shape": (lambda: chain(lower=[0.0]), ValueError, "lower"),
    "KinematicChain lower nan": (lambda: chain(lower=[NAN, 0.0]), ValueError, "lower"),
    "Robot end_link": (lambda: Robot(chain(), 3), TypeError, "end_link"),
    "Robot spheres": (lambda: Robot(chain(), "tip", spheres={"a": 1}), TypeError, "spheres"),
}


@pytest.mark.parametrize("case", sorted(CONSTRUCTORS))
def test_bad_constructor_arguments_name_the_argument(case):
    build, error, argument = CONSTRUCTORS[case]
    with pytest.raises(error) as caught:
        build()
    assert argument in str(caught.value)
    assert type(caught.value) is error or issubclass(type(caught.value), error)


def test_learnable_constants_still_work_after_the_checks():
    """The checked constants stay floats that ``torchfabrics.parameters`` can make learnable, and a learnable
    constant (a 0-d tensor) passes the scalar checks."""
    from torchfabrics.parameters import make_learnable

    goal = GoalOffset()
    leaf, force = attractor(goal)
    fabric = tf.Fabric([BaseInertia(), leaf], [force], tf.Damping(map=goal, rate=0.5, radius=1.5), tf.SpeedControl())
    assert "damping.minimum" in make_learnable(fabric)
    assert tf.Damping(minimum=fabric.damping.minimum.detach()).minimum == pytest.approx(0.01)
    q, qd = torch.ones(3, 2, dtype=D), torch.ones(3, 2, dtype=D)
    assert torch.isfinite(fabric.to(D)(q, qd, goal=torch.zeros(3, 2, dtype=D))).all()


# fabrics for the per-call cases ---------------------------------------------------------------------------
def planar_fabric(inertia: bool = True) -> tuple[tf.Fabric, int, int]:
    """A 3-link arm fabric with obstacles on its link points, a floor and an end-effector attractor."""
    points, goal = ARM.link_points(2), GoalOffset() @ ARM.end_effector()
    leaf, force = attractor(goal)
    leaves = [JointLimits(ARM.lower, ARM.upper), SphereObstacles(points, dim=2), leaf]
    leaves += [BaseInertia()] if inertia else []
    return tf.Fabric(leaves, [force], tf.Damping(map=goal), tf.SpeedControl()), 3, 2


def planar_inputs(B: int, K: int = 1, dtype=D):
    obstacles = Spheres(torch.full((B, K, 2), 5.0, dtype=dtype), torch.ones(B, K, dtype=dtype))
    return {"goal": torch.full((B, 2), 1.0, dtype=dtype), "obstacles": obstacles}


def planar_state(B: int, dtype=D):
    q = torch.tensor([[0.3, 0.4, 0.5]], dtype=dtype).expand(B, 3).clone()
    return q, 0.1 * torch.ones(B, 3, dtype=dtype)


@pytest.mark.parametrize("dtype", [torch.float16, torch.bfloat16])
def test_half_precision_states_get_a_clear_type_error(dtype):
    fabric, _, _ = planar_fabric()
    q, qd = planar_state(2, dtype)
    for call in (
        lambda: fabric(q, qd, **planar_inputs(2)),
        lambda: tf.step(fabric, q, qd, 0.01, **planar_inputs(2)),
        lambda: tf.FabricLayer(fabric)(q, qd, **planar_inputs(2)),
    ):
        with pytest.raises(TypeError, match=r"^q must have dtype torch.float32 or torch.float64; got " + str(dtype)):
            call()
    q64, qd64 = planar_state(2)
    with pytest.raises(TypeError, match=r"qd must have dtype torch.float32 or torch.float64"):
        fabric(q64, qd64.to(dtype), **planar_inputs(2))
    with pytest.raises(TypeError, match=r"obstacles.centers must have dtype torch.float32 or torch.float64"):
        Spheres(torch.zeros(2, 1, 2, dtype=dtype), torch.ones(2, 1, dtype=dtype))


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_an_empty_batch_returns_empty_results(dtype):
    fabric, n, d = planar_fabric()
    fabric = fabric.to(dtype)
    q, qd = planar_state(0, dtype)
    inputs = planar_inputs(0, dtype=dtype)
    qdd, info = fabric(q, qd, return_info=True, **inputs)
    assert qdd.shape == (0, n) and qdd.dtype == dtype
    assert info.M.shape == (0, n, n) and info.h.shape == (0, n) and info.energy.shape == (0,)
    assert info.beta.shape == (0,) and info.eta.shape == (0,)
    assert fabric.geometry(q, qd, **inputs).shape == (0, n)
    qs, qds = tf.rollout(fabric, q, qd, 0.01, 3, **inputs)
    assert qs.shape == qds.shape == (0, 4, n)
    assert tf.FabricLayer(fabric, steps=2, dt=0.01)(q, qd, **inputs)[0].shape == (0, 3, n)


def test_an_empty_batch_through_chain_kinematics_and_self_collision():
    task = tfe.PandaReachVectorEnv(num_envs=1, dtype=D).task
    q, qd = task.ready[None].expand(0, 7), torch.zeros(0, 7, dtype=D)
    obstacles = Spheres(torch.zeros(0, 2, 3, dtype=D), torch.ones(0, 2, dtype=D))
    qdd = task.fabric(q, qd, goal=torch.zeros(0, 3, dtype=D), obstacles=obstacles)
    assert qdd.shape == (0, 7)


def test_an_empty_vector_env_is_refused_at_construction():
    with pytest.raises(ValueError, match="num_envs must be a positive integer"):
        tfe.PointMassVectorEnv(num_envs=0)
    for bad in (True, 2.0, "4"):
        with pytest.raises(TypeError, match="num_envs must be a positive integer"):
            tfe.PointMassVectorEnv(num_envs=bad)


def test_no_obstacles_contribute_nothing():
    """K = 0 spheres (centers (B, 0, d)) work and equal a fully masked obstacle set, for points on a robot and
    for the configuration itself; C = 0 self-collision pairs add nothing to a fabric."""
    fabric, _, _ = planar_fabric()
    q, qd = planar_state(4)
    none = fabric(q, qd, **planar_inputs(4, K=0))
    masked = planar_inputs(4, K=2)
    masked["obstacles"] = Spheres(masked["obstacles"].centers, masked["obstacles"].radii, torch.zeros(4, 2).bool())
    assert torch.isfinite(none).all() and torch.allclose(none, fabric(q, qd, **masked), rtol=1e-12, atol=1e-12)
    point = tf.Fabric([BaseInertia(), SphereObstacles(dim=2)])
    empty = Spheres(torch.zeros(4, 0, 2, dtype=D), torch.zeros(4, 0, dtype=D))
    assert torch.equal(point(q[:, :2], qd[:, :2], obstacles=empty), tf.Fabric([BaseInertia()])(q[:, :2], qd[:, :2]))
    assert SphereDistance(dim=2)(q[:, :2], empty).shape == (4, 0)
    pairs = SelfCollision(ARM.link_points(1), [0.1] * 3, [], dim=2)
    assert torch.equal(tf.Fabric([BaseInertia(), pairs])(q, qd), tf.Fabric([BaseInertia()])(q, qd))


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_a_near_singular_root_metric_raises_with_the_base_inertia_hint(dtype):
    """An end-effector attractor alone on a 3-link arm: the root metric J^T w J has rank 2 (condition ~1e16 in
    float64, where the solve returns accelerations of 1e17 for some states). Checked by condition, not only
    by an exactly singular factorization."""
    g = torch.Generator().manual_seed(0)
    q = (2 * torch.rand(64, 3, generator=g, dtype=D) - 1).to(dtype)
    qd = torch.randn(64, 3, generator=g, dtype=D).to(dtype)
    inputs = {"goal": torch.zeros(64, 2, dtype=dtype)}
    goal = GoalOffset() @ ARM.end_effector()
    leaf, force = attractor(goal)
    bare = tf.Fabric([leaf], [force], tf.Damping(map=goal)).to(dtype)
    with pytest.raises(ValueError, match=r"near-singular root metric at batch entries \[0, 1, 2.*BaseInertia"):
        bare(q, qd, **inputs)
    with pytest.raises(ValueError, match="near-singular root metric"):
        bare.geometry(q, qd, **inputs)
    with unchecked():  # value checks off (the compiled env step): no check, no cost
        assert bare(q, qd, **inputs).shape == (64, 3)
    fixed = tf.Fabric([BaseInertia(), leaf], [force], tf.Damping(map=goal)).to(dtype)
    assert torch.isfinite(fixed(q, qd, **inputs)).all()
    M = fixed(q, qd, return_info=True, **inputs)[1].M.double()
    assert bool((condition_estimate(M) < 1e-3 * NEAR_SINGULAR / torch.finfo(dtype).eps).all())


def test_the_condition_estimate_is_a_lower_bound_and_the_probe_columns_change_nothing():
    g = torch.Generator().manual_seed(1)
    A = torch.randn(256, 5, 5, generator=g, dtype=D)
    M = A @ A.mT + 1e-3 * torch.eye(5, dtype=D) * torch.rand(256, 1, 1, generator=g, dtype=D)
    s = M.diagonal(dim1=-2, dim2=-1).rsqrt()
    exact = torch.linalg.cond(M * s[:, :, None] * s[:, None, :])  # of the Jacobi-scaled metric
    estimate = condition_estimate(M)
    assert bool((estimate <= exact * (1 + 1e-9)).all())  # a lower bound (tight only near singularity, below)
    rhs = torch.randn(256, 5, 2, generator=g, dtype=D, requires_grad=True)
    checked = tf.spec.solve(M, rhs)
    with unchecked():
        plain = tf.spec.solve(M, rhs)
    assert torch.equal(checked, plain)  # the probe columns share the solve without touching the others
    (grad_checked,) = torch.autograd.grad(checked.square().sum(), rhs)
    (grad_plain,) = torch.autograd.grad(plain.square().sum(), rhs)
    assert torch.allclose(grad_checked, grad_plain, rtol=1e-12, atol=0)
    singular = M.clone()
    singular[:, :, -1] = singular[:, :, 0]
    singular[:, -1, :] = singular[:, 0, :]
    assert bool((condition_estimate(singular) > NEAR_SINGULAR / torch.finfo(D).eps).all())


# env configs ----------------------------------------------------------------------------------------------
CONFIGS = {"PointMass": PointMassConfig, "PlanarArm": PlanarArmConfig, "PandaReach": PandaReachConfig}
COMMON = [  # TaskConfig fields, for every robot
    ("dt", NAN, ValueError),
    ("dt", "0.05", TypeError),
    ("substeps", 2.0, TypeError),
    ("substeps", True, TypeError),
    ("hold_steps", 0, ValueError),
    ("max_episode_steps", -1, ValueError),
    ("method", 3, ValueError),
    ("target_scale", INF, ValueError),
    ("speed_scale", 0.0, ValueError),
    ("success_radius", NAN, ValueError),
    ("success_bonus", -1.0, ValueError),
    ("collision_penalty", NAN, ValueError),
    ("trap_fraction", "0.5", TypeError),
    ("trap_fraction", NAN, ValueError),
    ("trap_fraction", 1.5, ValueError),
]
ROBOT = {
    "PointMass": [
        ("limit", 0.4, ValueError),
        ("workspace", 2.0, ValueError),  # smaller than limit: observations would be clipped
        ("speed", True, TypeError),
        ("attractor_gain", 0.0, ValueError),
        ("attractor_far_weight", -0.3, ValueError),
        ("damping_minimum", NAN, ValueError),
        ("damping_rate", 0.0, ValueError),
        ("damping_radius", NAN, ValueError),
        ("trap_distance", (2.0, 1.5), ValueError),
        ("trap_distance", (0.0, 1.5), ValueError),
        ("trap_distance", (1.5,), ValueError),
        ("trap_distance", 1.5, TypeError),
        ("cup_radius", -0.9, ValueError),
        ("circle_radius", INF, ValueError),
        ("extra_radius", (0.25, NAN), ValueError),
        ("free_margin", -0.1, ValueError),
        ("gap", NAN, ValueError),
        ("aim_noise", -0.1, ValueError),
        ("barrier_gain", 0.0, ValueError),
        ("barrier_lam", INF, ValueError),
        ("rest_barrier", -0.002, ValueError),
    ],
    "PlanarArm": [
        ("lengths", (), ValueError),
        ("lengths", (1.2, -1.0, 0.8), ValueError),
        ("lengths", "1.2", TypeError),
        ("lower", (0.0, -2.6), ValueError),
        ("lower", (3.5, -2.6, -2.6), ValueError),  # lower[0] > upper[0]
        ("upper", (math.pi, NAN, 2.6), ValueError),
        ("ready", (1.5708, -3.0, -1.0), ValueError),  # outside the limits
        ("ready", (1.5708, -1.0), ValueError),
        ("base_height", NAN, ValueError),
        ("posture_weight", 0.0, ValueError),
        ("points_per_link", 0, ValueError),
        ("points_per_link", 2.0, TypeError),
        ("damping_radius", -1.0, ValueError),
        ("wall_radius", 0.0, ValueError),
        ("wall_spacing", NAN, ValueError),
        ("wall_x", (1.1, 0.9), ValueError),
        ("goal_behind", (-0.1, 0.85), ValueError),
        ("goal_height", (NAN, 0.5), ValueError),
        ("extra_radius", (0.0, 0.3), ValueError),
        ("rest_barrier", INF, ValueError),
    ],
    "PandaReach": [
        ("workspace_lo", (-0.6, -1.0), ValueError),
        ("workspace_hi", (1.0, NAN, 1.2), ValueError),
        ("start", (0.0,) * 6, ValueError),
        ("start", (0.0, NAN, 0.0, -2.1, 0.0, 2.0, 0.785), ValueError),
        ("base_inertia", NAN, ValueError),
        ("damping_rate", 0.0, ValueError),
        ("damping_radius", NAN, ValueError),
        ("wall_yaw", -0.3, ValueError),
        ("trap_yaw", (0.95, 0.75), ValueError),
        ("extra_radius", (0.0, 0.12), ValueError),
        ("start_noise", INF, ValueError),
    ],
}
CONFIG_CASES = [(robot, *case) for robot in CONFIGS for case in COMMON + ROBOT[robot]]


@pytest.mark.parametrize(
    ("robot", "field", "value", "error"),
    CONFIG_CASES,
    ids=[f"{r}-{f}-{v!r}" for r, f, v, _ in CONFIG_CASES],
)
def test_bad_config_fields_raise_naming_the_field(robot, field, value, error):
    with pytest.raises(error) as caught:
        make_config(CONFIGS[robot], {field: value})
    assert type(caught.value) is error
    assert field in str(caught.value)


@pytest.mark.parametrize("robot", sorted(CONFIGS))
def test_default_configs_and_list_valued_tuples_are_accepted(robot):
    make_config(CONFIGS[robot], {})
    make_config(CONFIGS[robot], {"extra_radius": [0.1, 0.2], "trap_fraction": 1})


# env seeds and state consistency --------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("seed", "error"),
    [(2**63, ValueError), (-1, ValueError), (1.5, TypeError), (True, TypeError), ("3", TypeError)],
)
def test_bad_seeds_raise_before_anything_changes(seed, error):
    env = gym.make("torchfabrics/PointMass-v0").unwrapped
    env.reset(seed=4)
    env.reset()  # episode 1
    before = (env._seed, env._episode, env._state.q.clone())
    with pytest.raises(error, match=r"seed must be an int in \[0, 2\*\*63\)"):
        env.reset(seed=seed)
    assert (env._seed, env._episode) == before[:2] and torch.equal(env._state.q, before[2])
    env.reset(seed=2**63 - 1)  # the largest valid seed
    assert env._seed == 2**63 - 1


def test_a_raising_reset_leaves_the_env_as_it_was():
    env = gym.make("torchfabrics/PointMass-v0").unwrapped
    env.reset(seed=4)
    before = (env._seed, env._episode, env._state.q.clone())
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(seed=9, options={"gaol": [0.0, 0.0]})
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"gaol": [0.0, 0.0]})  # would have been episode 1
    assert (env._seed, env._episode) == before[:2] and torch.equal(env._state.q, before[2])
    env.reset()
    assert (env._seed, env._episode) == (4, 1)


def test_vector_env_seeds_are_validated_before_anything_changes():
    vec = tfe.PointMassVectorEnv(num_envs=3)
    vec.reset(seed=10)
    before = (vec._seeds.clone(), vec._episodes.clone(), vec._state.q.clone())
    cases = [
        (2**63 - 2, ValueError, r"seed must be an int in \[0, 2\*\*63 - 2 \(num_envs = 3"),  # s + 2 overflows
        (-5, ValueError, r"seed must be an int"),
        ([1, 2**63, 3], ValueError, r"seed\[1\] must be an int in \[0, 2\*\*63\)"),
        ([1, 2.0, 3], TypeError, r"seed\[1\] must be an int"),
        ([1, 2], ValueError, "list of 3 ints; got 2 seeds"),
        ("abc", TypeError, "seed must be None, an int or a list of 3 ints"),
    ]
    for seed, error, message in cases:
        with pytest.raises(error, match=message):
            vec.reset(seed=seed)
        assert torch.equal(vec._seeds, before[0]) and torch.equal(vec._episodes, before[1])
        assert torch.equal(vec._state.q, before[2])
    vec.reset(seed=2**63 - 3)
    assert int(vec._seeds[-1]) == 2**63 - 1


def test_a_raising_autoreset_leaves_the_vector_env_as_it_was(monkeypatch):
    vec = tfe.PointMassVectorEnv(num_envs=3, max_episode_steps=2)
    vec.reset(seed=1)
    vec.step(np.zeros((3, 2)))  # step 1 of 2
    before = (vec._steps.clone(), vec._episodes.clone(), vec._state.q.clone())

    def failing_reset(keys, options=None):
        raise ValueError("start state outside the limits (injected)")

    monkeypatch.setattr(vec.task, "reset", failing_reset)
    with pytest.raises(ValueError, match="injected"):
        vec.step(np.zeros((3, 2)))  # truncates every sub-env: the autoreset raises
    assert torch.equal(vec._steps, before[0]) and torch.equal(vec._episodes, before[1])
    assert torch.equal(vec._state.q, before[2])
    monkeypatch.undo()
    *_, truncated, info = vec.step(np.zeros((3, 2)))
    assert truncated.all() and info["_final_obs"].all()
    assert vec._steps.tolist() == [0, 0, 0] and vec._episodes.tolist() == [1, 1, 1]


def test_unchecked_is_scoped_to_the_calling_thread():
    import threading

    from torchfabrics.checks import data_checks

    seen = []
    with unchecked():
        worker = threading.Thread(target=lambda: seen.append(data_checks()))
        worker.start()
        worker.join()
        seen.append(data_checks())
    seen.append(data_checks())
    assert seen == [True, False, True]  # another thread keeps its checks on; the region ends with them on


def test_every_public_forward_has_its_own_docstring():
    """``help(X.forward)`` shows what X computes (with shapes), never torch's generic "Should be overridden"."""
    import inspect

    import torchfabrics.components as components
    import torchfabrics.parameters as parameters
    import torchfabrics.robots as robots

    generic = inspect.getdoc(torch.nn.Module.forward)
    modules = [tf, components, parameters, robots, tf.energy, tf.geometry, tf.maps]
    classes = {c for m in modules for c in vars(m).values() if isinstance(c, type) and issubclass(c, torch.nn.Module)}
    callable_ = [c for c in classes if c.forward is not torch.nn.Module.forward]  # Leaf, Forcing: terms(), no forward
    missing = sorted(c.__name__ for c in callable_ if inspect.getdoc(c.forward) in (None, generic))
    assert len(callable_) > 40 and missing == []
