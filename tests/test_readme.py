"""Every Python block of the README runs as printed, each on its own (its imports included: a reader may paste any one
of them), in a temporary folder (what they write stays there); the 15-line fabric reaches its goals outside the disc,
the "Your robot" block's arm reaches its target clear of the ball and trains without a collision or a warning, and the
layer block's gradient reaches the network."""

import re
import warnings
from pathlib import Path

import torch

README = Path(__file__).resolve().parent.parent / "README.md"


def python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), re.S)


def section_block(title: str) -> str:
    """The Python block under heading ``title`` (after at most one one-line paragraph)."""
    return re.search(rf"## {title}\n\n(?:[^\n]+\n\n)?```python\n(.*?)```", README.read_text(), re.S).group(1)


def test_every_readme_python_block_runs_and_does_what_it_says(tmp_path, monkeypatch):
    blocks = python_blocks()
    fabric_block, robot_block = section_block("A fabric in 15 lines"), section_block("Your robot")
    assert len(blocks) >= 4 and blocks[0] == fabric_block and len(fabric_block.strip().splitlines()) <= 20
    assert robot_block in blocks and len(robot_block.strip().splitlines()) <= 22
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    torch.manual_seed(0)
    for block in blocks:
        alone: dict = {}  # each block in a fresh namespace
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            exec(compile(block, str(README), "exec"), alone)
        if block == robot_block:  # the tiny training settings keep clear of SB3's mini-batch warning; no file left open
            messages = [str(w.message) for w in caught]
            assert not [m for m in messages if "mini-batch" in m or "unclosed file" in m], messages
        scope.update(alone)
    robot, path, target, ball = scope["robot"], scope["path"], scope["target"], scope["ball"]
    assert float((robot.end_effector()(path[0, -1:]) - target).norm()) < 1e-3  # measured 5e-6 m
    centers = robot.collision_points()(path[0]).view(path.shape[1], -1, 3)  # (T, S, 3)
    gaps = (centers - ball.centers[0]).norm(dim=-1) - robot.sphere_radii.float() - ball.radii[0]
    assert float(gaps.min()) > 0  # measured 0.017 m
    metrics = scope["summary"]["metrics"]
    assert metrics["collision"] == metrics["violation"] == 0 and (tmp_path / "your_robot.png").stat().st_size > 0
    panda, scene_q = scope["panda"], scope["scene_q"][0]  # the Scenes block: 101 states, every link sphere outside
    moves = panda.collision_points().frames > 0  # the base spheres stand on the table
    y = panda.collision_points()(scene_q).view(len(scene_q), -1, 3)[:, moves]  # (T, S', 3)
    r = panda.sphere_radii[moves]
    for still in (scope["table"], scope["boards"], scope["wall"]):
        assert float(still.signed_distance(y, r).min()) > 0  # batch-1 sets against every state
    t = torch.arange(len(scene_q), dtype=torch.float64) * scope["SAFE_DT"]
    ball = scope["thrown"]
    centers = ball.centers[0, 0] + t[:, None] * ball.velocities[0, 0]  # (T, 3)
    assert float(((y - centers[:, None]).norm(dim=-1) - r - ball.radii[0, 0]).min()) > 0
    net, qs = scope["net"], scope["qs"]
    assert qs.shape == (2, 51, 2) and float((qs.detach().norm(dim=-1) - 1).min()) > 0  # the rollout stays outside
    assert net.weight.grad is not None and bool(torch.isfinite(net.weight.grad).all())
    assert float(net.weight.grad.abs().max()) > 0  # the loss reaches the network through 50 safe steps


def test_readme_fabric_example_reaches_the_goals_outside_the_disc():
    scope: dict = {}
    exec(compile(python_blocks()[0], str(README), "exec"), scope)
    qs, goal = scope["qs"], scope["goal"]
    assert qs.shape == (2, 201, 2)
    assert float((qs[:, -1] - goal).abs().max()) < 1e-3  # converged: measured 3e-4
    assert float((qs.norm(dim=-1) - 1).min()) > 0.2  # measured 0.248
