"""torchfabrics.presets: each recipe builds from its dataclass of constants, the envs' fabrics are the presets
built from their configs, and a bad constant raises naming its field."""

import pytest
import torch

from torchfabrics.components import Spheres
from torchfabrics.envs import PandaReachTask, PlanarArmTask, PointMassTask
from torchfabrics.envs.config import preset_config
from torchfabrics.presets import (
    PandaFabric,
    PlanarArmFabric,
    PointMassFabric,
    panda_fabric,
    planar_arm_fabric,
    point_mass_fabric,
)
from torchfabrics.robots import PlanarArm, load_panda

D = torch.float64


def test_point_mass_preset_is_the_sec_10_3_fabric():
    fabric = point_mass_fabric().double()
    assert fabric.inputs == ("goal", "obstacles")
    assert len(fabric.leaves) == 4 and len(fabric.forcing) == 1 and fabric.speed.speed == 2.0
    q, qd = torch.tensor([[1.0, 2.0]], dtype=D), torch.tensor([[0.5, -0.5]], dtype=D)
    obstacles = Spheres(torch.zeros(1, 1, 2, dtype=D), torch.full((1, 1), 0.5, dtype=D))
    assert torch.isfinite(fabric(q, qd, goal=torch.zeros(1, 2, dtype=D), obstacles=obstacles)).all()
    # rest barriers on limits and obstacles, no speed control, a per-call gain on the attractor
    variant = point_mass_fabric(PointMassFabric(rest_barrier=0.4, speed=None), gain_input="gain")
    assert len(variant.forcing) == 3 and variant.speed is None and variant.inputs == ("gain", "goal", "obstacles")


@pytest.mark.parametrize("task_class", [PointMassTask, PlanarArmTask, PandaReachTask])
def test_the_envs_fabrics_are_the_presets(task_class):
    """Same terms, same constants: an env's fabric and its preset built from the env's config agree on a step."""
    task = task_class(dtype=D)
    state, _ = task.reset(torch.arange(4))
    inputs = task.command(state.scene, torch.zeros(4, task.action_dim, dtype=D)).inputs
    preset = {
        PointMassTask: lambda: point_mass_fabric(preset_config(PointMassFabric, task.config)),
        PlanarArmTask: lambda: planar_arm_fabric(task.body.arm, preset_config(PlanarArmFabric, task.config)),
        PandaReachTask: lambda: panda_fabric(task.robot, preset_config(PandaFabric, task.config)),
    }[task_class]().double()
    qd = torch.full_like(state.q, 0.3)
    torch.testing.assert_close(preset(state.q, qd, **inputs), task.fabric(state.q, qd, **inputs), rtol=0, atol=0)


def test_the_panda_preset_can_leave_out_its_sphere_groups():
    robot = load_panda()
    assert panda_fabric(robot, obstacles=False).inputs == ("goal",)
    assert len(panda_fabric(robot, self_collision=False).leaves) == len(panda_fabric(robot).leaves) - 1


def test_bad_constants_raise_naming_the_field():
    for build, message in [
        (lambda: PointMassFabric(limit=0.0), "limit"),
        (lambda: PointMassFabric(speed=-1.0), "speed"),
        (lambda: PlanarArmFabric(points_per_link=0), "points_per_link"),
        (lambda: PandaFabric(barrier_lam=float("nan")), "barrier_lam"),
        (lambda: planar_arm_fabric(PlanarArm((1.0, 1.0))), "ready"),
    ]:
        with pytest.raises(ValueError, match=message):
            build()
