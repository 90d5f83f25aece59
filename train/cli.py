"""Command line: ``torchfabrics`` (console script) or ``python -m torchfabrics.train``.

python -m torchfabrics.train train planar_arm_ppo --seed 1 --set hyperparams.learning_rate=1.0e-3
python -m torchfabrics.train train planar_arm_ppo --engine rllib --num-env-runners 2 --ray-address auto
python -m torchfabrics.train evaluate outputs/runs/planar_arm_ppo/seed1 --episodes 1000 --greedy
python -m torchfabrics.train compare outputs/runs/*/seed* --out outputs/compare
python -m torchfabrics.train demo                       # the default config end to end (make demo)
python -m torchfabrics.train results --seeds 3          # the reported comparison (resumable)
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

import torch

from .compare import greedy_metrics, group_runs, load_run, plot_curves, table
from .config import ENGINES, load_config
from .evaluation import GREEDY, evaluate, write_csv
from .results import default_configs, report, run_all
from .rllib_algos import rllib_engine
from .training import load_agent, model_path, train

DEFAULT_CONFIG = "planar_arm_ppo"


def _overrides(args: argparse.Namespace) -> list[str]:
    """The run options as config overrides; joins the Ray cluster of ``--ray-address`` first."""
    if args.ray_address:
        rllib_engine().connect(args.ray_address)
    flags = {
        "seed": getattr(args, "seed", None),
        "total_steps": args.total_steps,
        "num_envs": args.num_envs,
        "engine": args.engine,
        "rllib.num_env_runners": args.num_env_runners,
    }
    return [*args.set, *(f"{k}={v}" for k, v in flags.items() if v is not None)]


def _add_run_options(p: argparse.ArgumentParser, seed: bool = True) -> None:
    if seed:
        p.add_argument("--seed", type=int, help="override the config's seed")
    p.add_argument("--total-steps", type=int, help="override total_steps (env steps)")
    p.add_argument("--num-envs", type=int, help="override num_envs")
    p.add_argument("--engine", choices=ENGINES, help="override engine: sb3 (this process) or rllib (Ray RLlib)")
    p.add_argument("--num-env-runners", type=int, help="override rllib.num_env_runners (env runner processes)")
    p.add_argument(
        "--ray-address",
        help="rllib: join this Ray cluster ('auto': the one this node is in; default: RAY_ADDRESS, "
        "else a local instance)",
    )
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a field (eval.every=0)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def cmd_train(args: argparse.Namespace) -> None:
    config = load_config(args.config, _overrides(args))
    run_dir = Path(args.out or f"outputs/runs/{config.name}/seed{config.seed}")
    train(config, run_dir, progress_bar=not args.no_progress, overwrite=args.overwrite)
    print(table({config.name: [load_run(run_dir)]}))
    print(f"\nrun directory: {run_dir}")


def cmd_evaluate(args: argparse.Namespace) -> None:
    run_dir = Path(args.run)
    config = load_config(run_dir / "config.yaml")
    episodes, seed = args.episodes or config.eval.final_episodes, config.eval.seed if args.seed is None else args.seed
    agent = load_agent(config, model_path(config, run_dir))
    rows = {config.name: evaluate(agent, config.env, config.env_kwargs, episodes, seed)}
    if args.greedy:
        kwargs = {k: v for k, v in config.env_kwargs.items() if k != "action_mode"}
        rows[GREEDY] = evaluate(GREEDY, config.env, kwargs, episodes, seed)
    print(table({label: [m] for label, m in rows.items()}))
    csv = Path(args.csv or run_dir / f"evaluate_{episodes}_{seed}.csv")
    write_csv(csv, [{"name": label, "episodes_seed": seed, **m.row()} for label, m in rows.items()])
    print(f"\nCSV: {csv}")


def cmd_compare(args: argparse.Namespace) -> None:
    runs = [load_run(Path(p)) for p in args.runs]
    groups, greedy = group_runs(runs), greedy_metrics(runs)
    markdown = table({**groups, **{label: [m] for label, m in greedy.items()}})
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "comparison.md").write_text(markdown + "\n")
    plot_curves(groups, greedy, out / "curves.png")
    print(markdown)
    print(f"\ntable: {out / 'comparison.md'}  curves: {out / 'curves.png'}")


def cmd_demo(args: argparse.Namespace) -> None:
    start = time.perf_counter()
    config = load_config(args.config, _overrides(args))
    out = Path(args.out)
    run_dir = out / config.name / f"seed{config.seed}"
    train(config, run_dir, progress_bar=not args.no_progress)
    run = load_run(run_dir)
    greedy = greedy_metrics([run])
    markdown = table({config.name: [run], **{label: [m] for label, m in greedy.items()}})
    (out / "demo.md").write_text(markdown + "\n")
    plot_curves({config.name: [run]}, greedy, out / "curve.png")
    print(f"\nrun: {run_dir}  learning curve: {out / 'curve.png'}  ({(time.perf_counter() - start) / 60:.1f} min)")
    print(f"\n{config.env}, {config.eval.final_episodes} evaluation episodes (deterministic policy):\n")
    print(markdown)


def cmd_results(args: argparse.Namespace) -> None:
    out = Path(args.out)
    configs = args.configs or default_configs()
    runs = run_all(configs, range(args.seeds), out, _overrides(args), progress_bar=not args.no_progress)
    print(report(runs, out))
    print(f"tables: {out / 'results.md'}  curves: {out / 'curves.png'}")


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="torchfabrics", description="Train and evaluate SB3 or RLlib agents on torchfabrics envs."
    )
    p.add_argument("--threads", type=int, default=1, help="torch threads outside training (a run uses its config's)")
    sub = p.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train", help="train an agent from a config (resumes an interrupted run)")
    t.add_argument("config", help="a config name in configs/ (e.g. planar_arm_ppo) or a YAML path")
    t.add_argument("--out", help="run directory (default outputs/runs/<config>/seed<seed>)")
    t.add_argument("--overwrite", action="store_true", help="delete the run directory's files first")
    _add_run_options(t)
    t.set_defaults(func=cmd_train)
    e = sub.add_parser("evaluate", help="evaluate a saved agent on seeded episodes")
    e.add_argument("run", help="a run directory (with config.yaml and model.zip)")
    e.add_argument("--episodes", type=int, help="episodes (default: the config's eval.final_episodes)")
    e.add_argument("--seed", type=int, help="first episode seed (default: the config's eval.seed)")
    e.add_argument("--greedy", action="store_true", help="also evaluate the greedy policy on the same episodes")
    e.add_argument("--csv", help="CSV path (default: in the run directory)")
    e.set_defaults(func=cmd_evaluate)
    c = sub.add_parser("compare", help="compare finished runs (+ greedy) and plot their learning curves")
    c.add_argument("runs", nargs="+", help="run directories; runs of one config are grouped over seeds")
    c.add_argument("--out", default="outputs/compare")
    c.set_defaults(func=cmd_compare)
    d = sub.add_parser("demo", help="train the default config, print the table, write the curve")
    d.add_argument("--config", default=DEFAULT_CONFIG)
    d.add_argument("--out", default="outputs/demo")
    _add_run_options(d)
    d.set_defaults(func=cmd_demo)
    r = sub.add_parser("results", help="the full comparison over seeds (resumable)")
    r.add_argument("--seeds", type=int, default=3, help="seeds 0 .. N-1")
    r.add_argument("--configs", nargs="+", help="config names (default: PlanarArm and Panda, every action space)")
    r.add_argument("--out", default="outputs/results")
    _add_run_options(r, seed=False)
    r.set_defaults(func=cmd_results)
    return p


def main(argv: list[str] | None = None) -> None:
    """Entry point of the ``torchfabrics`` console script."""
    args = parser().parse_args(argv)
    torch.set_num_threads(args.threads)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s", datefmt="%H:%M:%S", stream=sys.stderr)
    args.func(args)
