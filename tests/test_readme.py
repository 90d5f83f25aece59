"""The README's 15-line fabric runs as printed: both starts end at their goals, never inside the disc."""

import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def test_readme_fabric_example_reaches_the_goals_outside_the_disc():
    block = re.search(r"## A fabric in 15 lines\n\n```python\n(.*?)```", README.read_text(), re.S).group(1)
    assert len(block.strip().splitlines()) <= 20
    scope: dict = {}
    exec(compile(block, str(README), "exec"), scope)
    qs, goal = scope["qs"], scope["goal"]
    assert qs.shape == (2, 201, 2)
    assert float((qs[:, -1] - goal).abs().max()) < 1e-3  # converged: measured 3e-4
    assert float((qs.norm(dim=-1) - 1).min()) > 0.2  # measured 0.248
