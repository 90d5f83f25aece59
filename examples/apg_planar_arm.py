"""Analytic policy gradient on PlanarArm-v0: a policy network sets the fabric's forcing potential (the attractor's
target) and is trained end to end by backprop through the differentiable env rollout.

The env's own functional core (``torchfabrics.envs.PlanarArmTask``: its fabric, dynamics, reward and
observations) is the simulator; its ``step`` is differentiable in the action, so the loss -sum(reward) over a
window of W env steps (W x 4 fabric substeps) backpropagates through the fabric into the policy (truncated
backprop through time: the state is detached between windows, one optimizer step per window). The policy's
action is the env's action: target = goal + 2 m * tanh(net(obs)), clipped to the workspace. Its last layer
starts at zero, so training starts from the greedy policy (target = goal).

    python examples/apg_planar_arm.py --out outputs/apg                        # ~15 min on 2 cores
    python examples/apg_planar_arm.py --iterations 2 --batch 16 --episodes 50  # a smoke run

prints the training curve and the final evaluation (deterministic, the 1000 seeded episodes of the training
pipeline's final evaluation: episode i is the first episode of an env seeded 2**40 + i) of the APG policy and
of the greedy policy, and writes ``apg_curve.png``, ``apg_summary.json`` and ``apg_policy.pt``. Compare with
the PPO agent of ``python -m torchfabrics.train results`` (``outputs/results/planar_arm_ppo/seed*/summary.json``).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
from torch import Tensor, nn

from torchfabrics.envs import PlanarArmTask
from torchfabrics.envs.episodes import first_episodes
from torchfabrics.envs.rng import episode_key

EVAL_SEED = 2**40  # the training pipeline's evaluation seeds (torchfabrics.train.config.EVAL_SEED)
VALID_SEED = 2**41  # validation episodes for the learning curve (disjoint from training and evaluation)
TRAIN_SEED = 7 * 2**20  # training episodes' env seeds start here (no overlap with PPO seeds 0-2 or evaluation)


class Policy(nn.Module):
    """obs (B, 36) -> action (B, 2) in (-1, 1): an MLP with a tanh output, zero-initialised last layer (greedy)."""

    def __init__(self, obs_dim: int, action_dim: int, hidden: int = 128):
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(obs_dim, hidden), nn.Tanh(), nn.Linear(hidden, hidden), nn.Tanh(), nn.Linear(hidden, action_dim)
        )
        nn.init.zeros_(self.net[-1].weight)
        nn.init.zeros_(self.net[-1].bias)

    def forward(self, obs: Tensor) -> Tensor:
        return torch.tanh(self.net(obs))


@dataclass(frozen=True)
class Evaluation:
    """Shares of episodes; time in s over successful episodes."""

    episodes: int
    success: float
    collision: float
    violation: float
    time_to_goal: float
    ep_return: float


@torch.no_grad()
def evaluate(task: PlanarArmTask, policy, episodes: int = 1000, seed: int = EVAL_SEED, batch: int = 500) -> Evaluation:
    """Deterministic first episodes of envs seeded ``seed + i`` (the same episodes as ``torchfabrics.train.evaluate``);
    ``policy(obs) -> action`` or None for the greedy policy."""

    def act(state, obs: Tensor) -> Tensor:
        return torch.zeros(obs.shape[0], task.action_dim) if policy is None else policy(obs)

    e = first_episodes(task, seed, episodes, act, batch)
    step_time = task.config.dt * task.config.substeps
    return Evaluation(
        episodes=episodes,
        success=float(e.success.float().mean()),
        collision=float(e.collision.float().mean()),
        violation=float(e.violation.float().mean()),
        time_to_goal=float((e.steps[e.success] * step_time).mean()) if bool(e.success.any()) else float("nan"),
        ep_return=float(e.returns.mean()),
    )


def hold_rate(task: PlanarArmTask, distance: Tensor, width: float = 0.02) -> Tensor:
    """A differentiable stand-in for the success bonus (B,): bonus / hold_steps per step spent within the success
    radius, smoothed over ``width`` m (the env pays the bonus once, after hold_steps steps inside)."""
    c = task.config
    return c.success_bonus / c.hold_steps * torch.sigmoid((c.success_radius - distance) / width)


def train(
    task: PlanarArmTask,
    policy: Policy,
    iterations: int,
    batch: int,
    window: int,
    lr: float,
    clip: float,
    validate_every: int = 2,
    validation: int = 100,
    log=print,
) -> list[dict]:
    """``iterations`` batches of ``batch`` fresh episodes (150 env steps each), one Adam step per ``window`` steps;
    every ``validate_every`` iterations the success rate on ``validation`` fixed episodes (not counted as samples)."""
    opt = torch.optim.Adam(policy.parameters(), lr=lr)
    horizon, curve, env_steps, train_s = task.config.max_episode_steps, [], 0, 0.0
    for it in range(iterations + 1):
        if it % validate_every == 0 or it == iterations:
            valid = evaluate(task, policy, validation, VALID_SEED)
            curve.append(
                {
                    "iteration": it,
                    "env_steps": env_steps,
                    "train_s": round(train_s, 1),
                    "valid_success": valid.success,
                    "valid_return": valid.ep_return,
                }
            )
            log(curve[-1])
        if it == iterations:
            break
        start = time.perf_counter()
        keys = episode_key(TRAIN_SEED + it * batch + torch.arange(batch), torch.zeros(batch, dtype=torch.int64))
        state, obs = task.reset(keys)
        active = torch.ones(batch, dtype=torch.bool)  # episodes end at success or violation, as in the env
        for _ in range(0, horizon, window):
            loss = 0.0
            for _ in range(window):
                state, obs, reward, terminated, info = task.step(state, policy(obs))
                loss = loss - (torch.where(active, reward + hold_rate(task, info["distance"]), 0.0)).mean()
                active = active & ~terminated
            opt.zero_grad()
            (loss / window).backward()
            nn.utils.clip_grad_norm_(policy.parameters(), clip)
            opt.step()
            state = type(state)(state.q.detach(), state.qd.detach(), state.scene, state.hold)  # truncate
            obs = obs.detach()
        env_steps += batch * horizon
        train_s += time.perf_counter() - start
    return curve


def plot(curve: list[dict], path: Path, greedy: float, final: float, ppo: float | None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax.plot([r["env_steps"] for r in curve], [r["valid_success"] for r in curve], "o-", label="APG (validation)")
    ax.axhline(greedy, color="gray", ls="--", label=f"greedy {greedy:.2f}")
    ax.axhline(final, color="C0", ls=":", label=f"APG final {final:.2f}")
    if ppo is not None:
        ax.axhline(ppo, color="C1", ls="-.", label=f"PPO (1.5 M steps) {ppo:.2f}")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("success rate")
    ax.set_ylim(0, 1)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title("PlanarArm-v0: analytic policy gradient")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def ppo_runs(results: Path) -> list[dict]:
    """The PPO runs' summaries (``python -m torchfabrics.train results``): ``<results>/seed*/summary.json``."""
    return [json.loads(p.read_text()) for p in sorted(results.glob("seed*/summary.json"))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("outputs/apg"))
    parser.add_argument("--iterations", type=int, default=30)
    parser.add_argument("--batch", type=int, default=128, help="episodes per iteration")
    parser.add_argument("--window", type=int, default=25, help="env steps per truncated-backprop window")
    parser.add_argument("--lr", type=float, default=1e-2)
    parser.add_argument("--clip", type=float, default=1.0, help="gradient norm clip")
    parser.add_argument("--validate-every", type=int, default=3, help="iterations between validations")
    parser.add_argument("--episodes", type=int, default=1000, help="evaluation episodes")
    parser.add_argument("--seed", type=int, default=0, help="policy initialisation seed")
    parser.add_argument("--ppo", type=Path, default=Path("outputs/results/planar_arm_ppo"), help="PPO run folder")
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    args.out.mkdir(parents=True, exist_ok=True)
    task = PlanarArmTask("target")
    policy = Policy(task.obs_dim, task.action_dim)
    start = time.perf_counter()
    curve = train(task, policy, args.iterations, args.batch, args.window, args.lr, args.clip, args.validate_every)
    wall_s = time.perf_counter() - start
    final, greedy = evaluate(task, policy, args.episodes), evaluate(task, None, args.episodes)
    ppo = ppo_runs(args.ppo)
    summary = {
        "config": {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()},
        "train_s": curve[-1]["train_s"],
        "wall_s": round(wall_s, 1),
        "env_steps": curve[-1]["env_steps"],
        "apg": asdict(final),
        "greedy": asdict(greedy),
        "curve": curve,
    }
    (args.out / "apg_summary.json").write_text(json.dumps(summary, indent=1))
    torch.save(policy.state_dict(), args.out / "apg_policy.pt")
    ppo_success = sum(r["metrics"]["success"] for r in ppo) / len(ppo) if ppo else None
    plot(curve, args.out / "apg_curve.png", greedy.success, final.success, ppo_success)
    print(f"\n{args.episodes} evaluation episodes (seeds 2**40 + i); wall-clock on this machine")
    print("| policy | env steps | wall-clock (s) | success | collision | violation | time to goal (s) | return |")
    print("|---|---|---|---|---|---|---|---|")
    rows = [("APG", asdict(final), summary["env_steps"], summary["train_s"]), ("greedy", asdict(greedy), 0, 0.0)]
    rows += [(f"PPO seed {r['seed']}", r["metrics"], r["steps"], r["wall_s"]) for r in ppo]
    for name, m, steps, wall in rows:
        print(
            f"| {name} | {steps:,} | {wall:.0f} | {m['success']:.3f} | {m['collision']:.3f} | {m['violation']:.3f} | "
            f"{m['time_to_goal']:.2f} | {m['ep_return']:.2f} |"
        )


if __name__ == "__main__":
    main()
