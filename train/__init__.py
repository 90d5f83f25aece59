"""Training and evaluation of SB3 (or, with ``engine: rllib``, Ray RLlib) agents on the torchfabrics environments
(``python -m torchfabrics.train``).

from torchfabrics.train import load_config, train, evaluate
config = load_config("planar_arm_ppo", ["total_steps=200000"])
summary = train(config, "outputs/runs/mine")            # resumable; returns the final metrics
"""

from .compare import Run, load_run, plot_curves, steps_to, table
from .config import RunConfig, load_config
from .evaluation import GREEDY, Metrics, evaluate
from .training import load_agent, train

__all__ = [
    "GREEDY",
    "Metrics",
    "Run",
    "RunConfig",
    "evaluate",
    "load_agent",
    "load_config",
    "load_run",
    "plot_curves",
    "steps_to",
    "table",
    "train",
]
