"""``torchfabrics.compile`` and ``export``: the eager fabric's results (float32 and float64, batch 1 and a dynamic
batch, with info), the eager errors when an edge check fails, and an exported package loaded in a fresh process."""

import subprocess
import sys

import pytest
import torch

import torchfabrics as tf
from torchfabrics.compiled import export
from torchfabrics.components import Spheres
from torchfabrics.presets import PandaFabric, panda_fabric, planar_arm_fabric, point_mass_fabric
from torchfabrics.robots import PlanarArm, load_panda

pytestmark = pytest.mark.slow  # each graph compiles in 5-60 s


def point_mass_case(B: int, dtype):
    g = torch.Generator().manual_seed(B)
    q = (torch.rand(B, 2, generator=g, dtype=torch.float64) * 2 + 1).to(dtype)
    qd = torch.randn(B, 2, generator=g, dtype=torch.float64).to(dtype)
    centers = torch.tensor([[[-1.0, 0.0], [0.0, -1.5]]], dtype=dtype).expand(B, 2, 2)
    return (
        q,
        qd,
        {
            "goal": torch.full((B, 2), -2.5, dtype=dtype),
            "obstacles": Spheres(centers, 0.3 * torch.ones(B, 2, dtype=dtype)),
        },
    )


def planar_case(B: int, dtype):
    g = torch.Generator().manual_seed(B)
    q = (torch.tensor([0.9, -0.6, 0.5]) + 0.2 * torch.randn(B, 3, generator=g)).to(dtype)
    qd = (0.5 * torch.randn(B, 3, generator=g)).to(dtype)
    centers = torch.tensor([[[3.5, 2.5], [-2.5, 2.5]]], dtype=dtype).expand(B, 2, 2)
    return (
        q,
        qd,
        {
            "goal": torch.tensor([[1.0, 1.8]], dtype=dtype),
            "obstacles": Spheres(centers, 0.2 * torch.ones(B, 2, dtype=dtype)),
        },
    )


def close(a, b, dtype):
    tol = 1e-4 if dtype == torch.float32 else 1e-10
    assert float((a - b).abs().max()) <= tol * (1 + float(b.abs().max()))


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_compiled_point_mass_equals_eager_at_every_batch_size_with_two_graphs(dtype):
    fabric = point_mass_fabric().to(dtype)
    compiled = tf.compile(fabric)
    q, qd, inputs = point_mass_case(1, dtype)
    seconds = compiled.warmup(q, qd, **inputs)
    assert compiled.compiles == 1 and compiled.compile_seconds == [seconds] and seconds > 0  # batch 1 compiled now
    assert compiled.warmup(q, qd, **inputs) == 0.0  # and only once
    assert compiled.compile_seconds == [seconds]  # so the first B = 1 call in the loop below compiles nothing
    for B in (1, 1, 5, 64, 7, 1, 0):
        q, qd, inputs = point_mass_case(B, dtype)
        want = fabric(q, qd, **inputs)
        got = compiled(q, qd, **inputs)
        assert got.shape == want.shape == (B, 2)
        if B:
            close(got, want, dtype)
    assert compiled.compiles == 2  # batch 1 and one dynamic graph for every B >= 2 (B = 0: eager, as eager)
    assert compiled.fallbacks == 0  # every call after a graph's first took the compiled path
    assert len(compiled.compile_seconds) == 2 and min(compiled.compile_seconds) > 0


def test_compiled_planar_arm_returns_the_eager_info():
    fabric = planar_arm_fabric(PlanarArm(lengths=(1.0, 1.0, 0.8), lower=[-2.8] * 3, upper=[2.8] * 3)).double()
    compiled = tf.compile(fabric)
    for B in (1, 4, 9):
        q, qd, inputs = planar_case(B, torch.float64)
        qdd, info = compiled(q, qd, return_info=True, **inputs)
        want, want_info = fabric(q, qd, return_info=True, **inputs)
        close(qdd, want, torch.float64)
        for name in ("M", "h", "energy", "potential", "alpha_ex", "beta", "barriers"):
            close(getattr(info, name), getattr(want_info, name), torch.float64)
    assert compiled.fallbacks == 0


def test_a_failed_edge_check_raises_the_eager_error():
    fabric = point_mass_fabric(gain_input="gain").double()
    compiled = tf.compile(fabric)
    q, qd, inputs = point_mass_case(3, torch.float64)
    gain = torch.ones(3, dtype=torch.float64)
    compiled(q, qd, gain=gain, **inputs)
    close(compiled(q, qd, gain=gain, **inputs), fabric(q, qd, gain=gain, **inputs), torch.float64)
    assert compiled.fallbacks == 0
    outside = q.clone()
    outside[1, 0] = 4.5  # beyond the limit 4
    with pytest.raises(ValueError, match="outside the limits"):
        compiled(outside, qd, gain=gain, **inputs)
    inside = q.clone()
    inside[2] = torch.tensor([-1.0, 0.1])  # in the first circle
    with pytest.raises(ValueError, match="inside an obstacle"):
        compiled(inside, qd, gain=gain, **inputs)
    with pytest.raises(ValueError, match="gain"):
        compiled(q, qd, gain=-gain, **inputs)
    with pytest.raises(ValueError, match="qd must be finite"):
        compiled(q, qd * float("nan"), gain=gain, **inputs)
    with pytest.raises(ValueError, match="missing input"):
        compiled(q, qd, **inputs)
    assert compiled.fallbacks == 4  # the four value errors, each raised by the eager call (names: before the graph)


def test_exported_panda_loads_in_a_fresh_process_and_equals_eager(tmp_path, capsys):
    """The Panda's reaching fabric (limits, obstacles, attractor, posture, damping, speed; its self-collision pairs,
    which ``test_compiled_panda_equals_eager_in_float64`` compiles, left out to keep the C++ build short) exported as
    a package: a fresh process loads it, checks its arguments (each error message), runs B = 5, 1 and 0 from the
    dynamic batch and equals the eager fabric."""
    robot = load_panda()
    fabric = panda_fabric(robot, PandaFabric(), self_collision=False).float()
    g = torch.Generator().manual_seed(0)
    q = (robot.ready + 0.2 * (2 * torch.rand(3, 7, generator=g, dtype=torch.float64) - 1)).float()
    qd = (0.4 * torch.randn(3, 7, generator=g, dtype=torch.float64)).float()
    centers = torch.tensor([[[0.6, 0.35, 0.3], [0.1, -0.5, 0.6]]]).expand(3, 2, 3)
    inputs = {
        "goal": torch.tensor([[0.45, 0.2, 0.4]]).expand(3, 3),
        "obstacles": Spheres(centers, torch.full((3, 2), 0.08)),
    }
    path = export(fabric, tmp_path / "panda.pt2", q, qd, **inputs)
    stages = [line.split(": ", 1)[1] for line in capsys.readouterr().err.splitlines() if line.startswith("export ")]
    assert [s.split(" (at ")[0] for s in stages] == [
        "1/2 tracing the fabric (torch.export)",
        "2/2 compiling the package (AOTInductor, C++)",
        "done",
    ]  # the progress lines, each with its time
    data = tmp_path / "data.pt"
    torch.save({"q": q, "qd": qd, "centers": centers.contiguous(), "goal": inputs["goal"].contiguous()}, data)
    script = (  # the checked loader: each bad call's error message, B = 1 and B = 0 from the dynamic package
        "import torch, sys\n"
        "from torchfabrics.compiled import load_exported\n"
        "run = load_exported(sys.argv[1]); d = torch.load(sys.argv[2])\n"
        "B = 5; q = torch.cat([d['q'], d['q'][:2]]); qd = torch.cat([d['qd'], d['qd'][:2]])\n"
        "c = torch.cat([d['centers'], d['centers'][:2]]); goal = torch.cat([d['goal'], d['goal'][:2]])\n"
        "args = [q, qd, goal, c, torch.full((B, 2), 0.08), torch.ones(B, 2, dtype=torch.bool)]\n"
        "qdd, ok = run(*args)\n"
        "bad = {'f64': [q.double(), *args[1:]], 'float mask': [*args[:5], args[5].float()],\n"
        "       'width': [q[:, :6], *args[1:]], 'missing': args[:5]}\n"
        "errors = {}\n"
        "for k, v in bad.items():\n"
        "    try:\n"
        "        run(*v)\n"
        "    except (TypeError, ValueError) as e:\n"
        "        errors[k] = str(e)\n"
        "one, ok_one = run(*(t[:1] for t in args)); none, ok_none = run(*(t[:0] for t in args))\n"
        "torch.save({'qdd': qdd, 'ok': ok, 'errors': errors, 'one': one, 'ok_one': ok_one, 'none': none,\n"
        "            'ok_none': ok_none, 'names': run.names}, sys.argv[3])\n"
    )
    out = tmp_path / "out.pt"
    done = subprocess.run(
        [sys.executable, "-c", script, str(path), str(data), str(out)], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr[-2000:]
    got = torch.load(out)
    assert bool(got["ok"].all())
    assert got["names"] == ["q", "qd", "goal", "obstacles.centers", "obstacles.radii", "obstacles.mask"]
    assert got["errors"] == {
        "f64": "q must have dtype torch.float32 (the exported one); got torch.float64",
        "float mask": "obstacles.mask must have dtype torch.bool (the exported one); got torch.float32",
        "width": "q must have shape (5, 7); got (5, 6)",
        "missing": f"the package takes 6 tensors ({', '.join(got['names'])}); got 5",
    }
    close(got["one"], got["qdd"][:1], torch.float32)
    assert bool(got["ok_one"].all()) and got["none"].shape == (0, 7) and got["ok_none"].shape == (0,)
    want = fabric(
        torch.cat([q, q[:2]]),
        torch.cat([qd, qd[:2]]),
        goal=inputs["goal"][:1],
        obstacles=Spheres(centers[:1], torch.full((1, 2), 0.08)),
    )
    close(got["qdd"], want, torch.float32)


@pytest.mark.parametrize(
    "G", [[[-1.5, 0.0], [0.0, -1.5]], [[1.0, 0.8], [0.0, 1.0]]], ids=["indefinite", "not symmetric"]
)
def test_a_root_metric_cholesky_cannot_factorize_takes_the_eager_path(G):
    """Compiled fabrics factorize the root metric by Cholesky, which needs it symmetric positive definite; an
    invertible indefinite or non-symmetric one (which eager LU solves) fails the edge check and gives the eager
    result (a Riemannian energy returns its metric G as given, symmetric or not)."""
    G = torch.tensor(G, dtype=torch.float64)
    other = tf.Riemannian(lambda x: G.to(x.dtype).expand(x.shape[0], 2, 2))
    fabric = tf.Fabric([tf.Leaf(tf.Identity(), tf.Euclidean(0.5)), tf.Leaf(tf.Identity(), other)]).double()
    compiled = tf.compile(fabric)
    q, qd = torch.randn(3, 2, dtype=torch.float64), torch.randn(3, 2, dtype=torch.float64)
    compiled(q, qd)  # the first call of a kind runs eagerly, then compiles
    close(compiled(q, qd), fabric(q, qd), torch.float64)
    assert compiled.fallbacks == 1


def test_compiled_panda_equals_eager_in_float64():
    """The reaching preset on the Panda (limits, 32 spheres against per-call obstacles, self-collision, TCP attractor,
    posture, damping, speed control): one dynamic graph for every B >= 2, no eager fallback."""
    robot = load_panda()
    fabric = panda_fabric(robot, PandaFabric()).double()
    compiled = tf.compile(fabric)
    g = torch.Generator().manual_seed(1)
    for B in (3, 3, 6):
        q = robot.ready + 0.2 * (2 * torch.rand(B, 7, generator=g, dtype=torch.float64) - 1)
        qd = 0.4 * torch.randn(B, 7, generator=g, dtype=torch.float64)
        centers = torch.tensor([[[0.6, 0.35, 0.3], [0.1, -0.5, 0.6]]], dtype=torch.float64).expand(B, 2, 3)
        inputs = {
            "goal": torch.tensor([[0.45, 0.2, 0.4]], dtype=torch.float64),
            "obstacles": Spheres(centers, torch.full((B, 2), 0.08, dtype=torch.float64)),
        }
        close(compiled(q, qd, **inputs), fabric(q, qd, **inputs), torch.float64)
    assert (compiled.compiles, compiled.fallbacks) == (1, 0)


def test_a_compiled_capacity_evaluates_the_nearest_slots_and_equals_eager():
    """A point among 12 circles (more than ``SCREEN`` slots: screened) with an activation distance of 0.5 and a compiled
    ``capacity`` of 2: the compiled fabric evaluates each state's 2 nearest slots and equals the eager fabric (which
    takes every slot within the distance) to 1e-10 in every row, the rows with 3 circles within it included (they
    report NaN in the graph, and the call takes the eager path: one fallback)."""
    from torchfabrics.components import BaseInertia, GoalOffset, ObstacleAvoidance, attractor
    from torchfabrics.components.obstacles import SCREEN

    leaf, force = attractor(GoalOffset())
    fabric = tf.Fabric([BaseInertia(), ObstacleAvoidance(dim=2, activation=0.5, capacity=2), leaf], [force],
                       tf.Damping(map=GoalOffset()), tf.SpeedControl()).double()
    D, K = torch.float64, 12
    assert K > SCREEN
    ring = torch.stack([torch.cos(torch.arange(K) * 2 * torch.pi / K), torch.sin(torch.arange(K) * 2 * torch.pi / K)],
                       -1).to(D)
    q = torch.tensor([[0.0, 0.0], [1.2, 0.0], [2.8, 0.1], [0.4, 0.6], [-2.5, 0.0]], dtype=D)
    qd = 0.3 * torch.randn(5, 2, generator=torch.Generator().manual_seed(0), dtype=D)
    B = q.shape[0]
    circles = Spheres((3.0 * ring)[None].expand(B, K, 2), torch.full((B, K), 0.2, dtype=D))
    inputs = {"goal": torch.zeros(B, 2, dtype=D), "obstacles": circles}
    near = (circles.signed_distance(q[:, None]).view(B, K) < 0.5).sum(-1)
    assert int(near.max()) <= 2 and int(near.min()) == 0  # the states below the capacity first
    compiled = tf.compile(fabric)
    for _ in range(2):  # the first call is eager, the second compiles
        got = compiled(q, qd, **inputs)
    close(got, fabric(q, qd, **inputs), D)
    assert compiled.fallbacks == 0
    three = 0.5 * ring[::4]  # three circles 0.3 from the origin, the other nine of the ring far
    crowded = Spheres(torch.cat([three, 3.0 * ring[:K - 3]])[None].expand(B, K, 2), circles.radii)
    origin = torch.zeros(B, 2, dtype=D)
    assert int((crowded.signed_distance(origin[:, None]).view(B, K) < 0.5).sum(-1).min()) == 3
    more = {"goal": inputs["goal"] + 1.0, "obstacles": crowded}
    close(compiled(origin, qd, **more), fabric(origin, qd, **more), D)
    assert compiled.fallbacks == 1
