"""Every Python block of the README runs as printed, in order, in one namespace (as a reader pastes them); the
15-line fabric reaches its goals outside the disc and the layer block's gradient reaches the network."""

import re
from pathlib import Path

import torch

README = Path(__file__).resolve().parent.parent / "README.md"


def python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), re.S)


def test_every_readme_python_block_runs_and_does_what_it_says():
    blocks = python_blocks()
    fabric_block = re.search(r"## A fabric in 15 lines\n\n```python\n(.*?)```", README.read_text(), re.S).group(1)
    assert len(blocks) >= 3 and blocks[0] == fabric_block and len(fabric_block.strip().splitlines()) <= 20
    scope: dict = {}
    torch.manual_seed(0)
    for block in blocks:
        exec(compile(block, str(README), "exec"), scope)
    net, qs = scope["net"], scope["qs"]
    assert qs.shape == (2, 51, 2) and float((qs.norm(dim=-1) - 1).min()) > 0  # the layer's rollout stays outside
    assert net.weight.grad is not None and bool(torch.isfinite(net.weight.grad).all())
    assert float(net.weight.grad.abs().max()) > 0  # the loss reaches the network through 50 safe steps


def test_readme_fabric_example_reaches_the_goals_outside_the_disc():
    scope: dict = {}
    exec(compile(python_blocks()[0], str(README), "exec"), scope)
    qs, goal = scope["qs"], scope["goal"]
    assert qs.shape == (2, 201, 2)
    assert float((qs[:, -1] - goal).abs().max()) < 1e-3  # converged: measured 3e-4
    assert float((qs.norm(dim=-1) - 1).min()) > 0.2  # measured 0.248
