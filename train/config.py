"""Run configs: a typed schema, strict YAML loading and ``key.sub=value`` overrides.

A config file holds numbers, booleans and registry keys only (an env id, an algorithm, an engine, an activation name);
the env id may be given in its portable form (``torchfabrics.envs:torchfabrics/PlanarArm-v0``, ``portable_id``);
``base: NAME`` starts from another config in the same folder and deep-merges this file over it. An unknown
key raises ``ValueError`` and a wrong type ``TypeError``, both naming the key (``hyperparams.n_steps``).

    config = load_config("planar_arm_ppo", overrides=["seed=1", "hyperparams.learning_rate=1.0e-3"])
"""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import dataclass, field
from importlib.resources import files
from pathlib import Path
from typing import Any

import yaml

from torchfabrics.envs import ENVS  # also registers the env ids
from torchfabrics.envs.core import check_action_mode, make_config

from .algos import ACTIVATIONS, ALGORITHMS, HYPERPARAMS, POLICY_KWARGS
from .rllib_algos import check_rllib

# the shipped configs: package data of torchfabrics.configs (the repository's configs/; in a wheel, site-packages)
CONFIG_DIR = Path(files("torchfabrics.configs"))
EVAL_SEED = 2**40  # evaluation episodes' seeds start here: far from every training seed
TRAIN_SEED_STRIDE = 2**20  # run seed s trains on env seeds s * stride + i (no episode shared between seeds)
PORTABLE_PREFIX = "torchfabrics.envs:"  # envs.portable_id's form of an id
# env arguments a config may set besides the env's config fields; compile: the torch.compiled env step (the same
# episodes up to rounding, several times faster at 1-256 envs: README "Benchmarks")
ENV_OPTIONS = {"action_mode": str, "compile": bool}


@dataclass(frozen=True)
class EvalConfig:
    """Deterministic evaluations during and after training (episodes are seeded ``seed + i``)."""

    every: int = 100_000  # env steps between learning-curve points (0: only the start and the end)
    episodes: int = 200  # episodes per learning-curve point
    final_episodes: int = 1000  # episodes of the final evaluation
    seed: int = EVAL_SEED


ENGINES = ("sb3", "rllib")


@dataclass(frozen=True)
class RLlibConfig:
    """Options of the rllib engine (``train/rllib.py``); the sb3 engine ignores them."""

    num_env_runners: int = 0  # env runner processes sampling num_envs / num_env_runners sub-envs each (0: the driver)


@dataclass(frozen=True)
class RunConfig:
    """One training run: env, algorithm, budget and hyperparameters (see ``configs/*.yaml``)."""

    env: str  # a registered torchfabrics id, e.g. "torchfabrics/PlanarArm-v0"
    algo: str  # an ALGORITHMS key: "ppo" or "sac"
    total_steps: int  # environment steps (summed over the vector env's sub-envs)
    name: str = ""  # label of the run (default: the config file's name; Reach-v0's with its robot's: ``default_name``)
    num_envs: int = 16
    seed: int = 0
    env_kwargs: dict[str, Any] = field(default_factory=dict)  # env config overrides (and action_mode)
    hyperparams: dict[str, Any] = field(default_factory=dict)  # algorithm arguments (algos.HYPERPARAMS)
    policy_kwargs: dict[str, Any] = field(default_factory=dict)  # network options (algos.POLICY_KWARGS)
    eval: EvalConfig = field(default_factory=EvalConfig)
    checkpoint_every: int = 0  # env steps between checkpoints (0: none)
    threads: int = 1  # torch threads
    engine: str = "sb3"  # an ENGINES key: stable-baselines3 in this process, or Ray RLlib (env runner processes)
    rllib: RLlibConfig = field(default_factory=RLlibConfig)

    def to_dict(self) -> dict[str, Any]:
        """Plain YAML-ready data (tuples as lists) that ``from_dict`` turns back into an equal config."""
        return _plain(dataclasses.asdict(self))


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def check_value(value: Any, kind: Any, key: str) -> Any:
    """``value`` as ``kind`` (int, float, bool, str, a tuple of alternatives, list[T], tuple[T, ...] or
    tuple[T, T]); a float accepts an int, a tuple a YAML list. Raises TypeError naming ``key``."""
    if isinstance(kind, tuple):  # alternatives, e.g. (float, str)
        for alternative in kind:
            try:
                return check_value(value, alternative, key)
            except TypeError:
                pass
        names = " or ".join(getattr(k, "__name__", str(k)) for k in kind)
        raise TypeError(f"{key} must be {names}; got {value!r} ({type(value).__name__})")
    origin, args = typing.get_origin(kind), typing.get_args(kind)
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise TypeError(f"{key} must be a list; got {value!r} ({type(value).__name__})")
        fixed = origin is tuple and not (len(args) == 2 and args[1] is Ellipsis)
        if fixed and len(value) != len(args):
            raise TypeError(f"{key} must be a list of {len(args)} values; got {len(value)}")
        items = [check_value(v, args[i] if fixed else args[0], f"{key}[{i}]") for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    is_bool = isinstance(value, bool)
    if kind is float and isinstance(value, (int, float)) and not is_bool:
        return float(value)
    if kind is int and isinstance(value, int) and not is_bool:
        return value
    if kind in (bool, str) and isinstance(value, kind):
        return value
    hint = ""
    if kind is float and isinstance(value, str):
        hint = " (YAML reads 3e-4 as a string: write 3.0e-4)"
    raise TypeError(f"{key} must be {kind.__name__}; got {value!r} ({type(value).__name__}){hint}")


def _check_keys(data: Any, valid: typing.Iterable[str], where: str) -> dict:
    if not isinstance(data, dict):
        raise TypeError(f"{where or 'the config'} must be a mapping; got {type(data).__name__}")
    unknown = sorted(set(data) - set(valid))
    if unknown:
        name = f"{where}.{unknown[0]}" if where else unknown[0]
        raise ValueError(f"unknown config key {name!r}; valid keys{' of ' + where if where else ''}: {sorted(valid)}")
    return data


def _check_mapping(data: Any, types: dict[str, Any], where: str) -> dict[str, Any]:
    return {k: check_value(v, types[k], f"{where}.{k}") for k, v in _check_keys(data, types, where).items()}


def _section(data: dict[str, Any], key: str) -> Any:
    """``data[key]``; an absent or empty (None) section is ``{}``."""
    value = data.get(key)
    return {} if value is None else value


def _check_positive(value: int, key: str, allow_zero: bool = False) -> None:
    if value < 0 or (value == 0 and not allow_zero):
        raise ValueError(f"{key} must be {'>= 0' if allow_zero else '>= 1'}; got {value}")


INF = math.inf
# the ranges of the numeric hyperparameters and policy options, as (low, high, low_open, high_open); every float
# must also be finite. SB3 accepts most out-of-range values silently (gamma 2 diverges, n_steps 0 never learns).
RANGES: dict[str, tuple[float, float, bool, bool]] = {
    "learning_rate": (0, INF, True, True),
    "n_steps": (1, INF, False, True),
    "batch_size": (1, INF, False, True),
    "n_epochs": (1, INF, False, True),
    "gamma": (0, 1, True, False),
    "gae_lambda": (0, 1, False, False),
    "clip_range": (0, INF, True, True),
    "clip_range_vf": (0, INF, True, True),
    "ent_coef": (0, INF, False, True),
    "vf_coef": (0, INF, False, True),
    "max_grad_norm": (0, INF, True, True),
    "sde_sample_freq": (-1, INF, False, True),  # -1: only at the start of each rollout
    "target_kl": (0, INF, True, True),
    "buffer_size": (1, INF, False, True),
    "learning_starts": (0, INF, False, True),
    "tau": (0, 1, True, False),
    "train_freq": (1, INF, False, True),
    "gradient_steps": (-1, INF, False, True),  # -1: as many as env steps; 0 is refused below
    "target_update_interval": (1, INF, False, True),
    "target_entropy": (-INF, INF, True, True),
    "log_std_init": (-INF, INF, True, True),
    "n_critics": (1, INF, False, True),
}


def check_range(value: Any, key: str, name: str | None = None) -> None:
    """A number within ``RANGES[name]`` (default: the last part of ``key``) and finite; raises ValueError naming
    ``key`` and the range. Strings (``"auto"``) are checked by ``check_keyword``."""
    if isinstance(value, str):
        return check_keyword(value, key)
    low, high, low_open, high_open = RANGES[key.rsplit(".", 1)[-1] if name is None else name]
    below = value <= low if low_open else value < low
    above = value >= high if high_open else value > high
    if not math.isfinite(value) or below or above:
        interval = f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
        raise ValueError(f"{key} must be a finite number in {interval}; got {value!r}")
    if key.endswith("gradient_steps") and value == 0:
        raise ValueError(f"{key} must be >= 1 or -1 (as many as env steps); got 0: the agent would never learn")


def check_keyword(value: str, key: str) -> None:
    """SAC's ``ent_coef`` ("auto" or "auto_<initial value > 0>") and ``target_entropy`` ("auto")."""
    name = key.rsplit(".", 1)[-1]
    if name == "ent_coef" and value.startswith("auto_"):
        try:
            initial = float(value[5:])
        except ValueError:
            initial = math.nan
        if math.isfinite(initial) and initial > 0:
            return
    if value != "auto":
        hint = " or 'auto_<initial value > 0>'" if name == "ent_coef" else ""
        raise ValueError(f"{key} must be a number or 'auto'{hint}; got {value!r}")


def _check_ranges(values: dict[str, Any], where: str) -> None:
    for name, value in values.items():
        key = f"{where}.{name}"
        if name == "net_arch":
            for i, width in enumerate(value):
                if width < 1:
                    raise ValueError(f"{key}[{i}] must be a layer width >= 1; got {width}")
        elif name == "activation":
            if value not in ACTIVATIONS:
                raise ValueError(f"{key} must be one of {sorted(ACTIVATIONS)}; got {value!r}")
        elif name in RANGES:
            check_range(value, key)


def check_env_kwargs(env_id: str, data: Any) -> dict[str, Any]:
    """``env_kwargs`` for ``env_id``, checked by name, type and the env config's own range checks."""
    if env_id not in ENVS:
        raise ValueError(f"env must be one of {sorted(ENVS)}; got {env_id!r}")
    config_class = ENVS[env_id][3]
    hints = typing.get_type_hints(config_class)
    types = {**{f.name: hints[f.name] for f in dataclasses.fields(config_class)}, **ENV_OPTIONS}
    kwargs = _check_mapping(data, types, "env_kwargs")
    if "action_mode" in kwargs:  # a renamed mode is stored under its new name (with the warning)
        kwargs["action_mode"] = check_action_mode(kwargs["action_mode"], "env_kwargs.action_mode")
    try:
        make_config(config_class, {k: v for k, v in kwargs.items() if k not in ENV_OPTIONS})
    except ValueError as error:
        raise ValueError(f"env_kwargs: {error}") from None
    except TypeError as error:
        raise TypeError(f"env_kwargs: {error}") from None
    return kwargs


def from_dict(data: dict[str, Any]) -> RunConfig:
    """A checked ``RunConfig`` from plain data (a loaded YAML mapping)."""
    fields = {f.name: f for f in dataclasses.fields(RunConfig)}
    hints = typing.get_type_hints(RunConfig)
    _check_keys(data, fields, "")
    missing = [name for name, f in fields.items() if f.default is f.default_factory is dataclasses.MISSING]
    missing = [name for name in missing if name not in data]
    if missing:
        raise ValueError(f"missing config key(s) {missing}")
    values: dict[str, Any] = {}
    for key in ("env", "algo", "name", "total_steps", "num_envs", "seed", "checkpoint_every", "threads", "engine"):
        if key in data:
            values[key] = check_value(data[key], hints[key], key)
    values["env"] = values["env"].removeprefix(PORTABLE_PREFIX)  # the portable id names the same env
    if values.get("engine", "sb3") not in ENGINES:
        raise ValueError(f"engine must be one of {list(ENGINES)}; got {values['engine']!r}")
    if values["algo"] not in ALGORITHMS:
        raise ValueError(f"algo must be one of {sorted(ALGORITHMS)}; got {values['algo']!r}")
    algo = values["algo"]
    values["env_kwargs"] = check_env_kwargs(values["env"], _section(data, "env_kwargs"))
    values["hyperparams"] = _check_mapping(_section(data, "hyperparams"), HYPERPARAMS[algo], "hyperparams")
    values["policy_kwargs"] = _check_mapping(_section(data, "policy_kwargs"), POLICY_KWARGS[algo], "policy_kwargs")
    _check_ranges(values["hyperparams"], "hyperparams")
    _check_ranges(values["policy_kwargs"], "policy_kwargs")
    eval_hints = typing.get_type_hints(EvalConfig)
    values["eval"] = EvalConfig(**_check_mapping(_section(data, "eval"), eval_hints, "eval"))
    rllib_hints = typing.get_type_hints(RLlibConfig)
    values["rllib"] = RLlibConfig(**_check_mapping(_section(data, "rllib"), rllib_hints, "rllib"))
    for key in ("total_steps", "num_envs", "threads"):
        _check_positive(values.get(key, 1), key)
    _check_positive(values.get("checkpoint_every", 0), "checkpoint_every", allow_zero=True)
    _check_positive(values["eval"].every, "eval.every", allow_zero=True)
    _check_positive(values["eval"].episodes, "eval.episodes")
    _check_positive(values["eval"].final_episodes, "eval.final_episodes")
    _check_positive(values["rllib"].num_env_runners, "rllib.num_env_runners", allow_zero=True)
    if values.get("engine") == "rllib":
        check_rllib(algo, values["hyperparams"], values.get("num_envs", 16), values["rllib"].num_env_runners)
    _check_seeds(values)
    return RunConfig(**values)


SEED_LIMIT = 2**63  # env seeds are ints in [0, 2**63) (torchfabrics.envs.base.check_seed)


def _check_seeds(values: dict[str, Any]) -> None:
    """The run seed s trains on env seeds s * TRAIN_SEED_STRIDE + i and evaluation episode i is seeded
    eval.seed + i: all must be valid env seeds."""
    seed, num_envs = values.get("seed", 0), values.get("num_envs", 16)
    top = (SEED_LIMIT - num_envs) // TRAIN_SEED_STRIDE
    if not 0 <= seed <= top:
        raise ValueError(f"seed must be in [0, {top}] (env seeds seed * 2**20 + i must be < 2**63); got {seed}")
    episodes = max(values["eval"].episodes, values["eval"].final_episodes)
    eval_seed = values["eval"].seed
    if not 0 <= eval_seed <= SEED_LIMIT - episodes:
        raise ValueError(f"eval.seed must be in [0, 2**63 - {episodes}] (episode i: eval.seed + i); got {eval_seed}")


def config_path(name: str | Path) -> Path:
    """A config file: an existing path, or ``CONFIG_DIR / (name + ".yaml")``; raises ValueError listing the names."""
    path = Path(name)
    if path.is_file():
        return path
    path = CONFIG_DIR / f"{name}.yaml"
    if path.is_file():
        return path
    names = sorted(p.stem for p in CONFIG_DIR.glob("*.yaml"))
    raise ValueError(f"config {str(name)!r} is neither a file nor one of {names} (in {CONFIG_DIR})")


def _read(path: Path, seen: tuple[Path, ...] = ()) -> dict[str, Any]:
    """The raw mapping of ``path`` with its ``base`` chain merged in."""
    if path.resolve() in seen:
        raise ValueError(f"config base cycle: {' -> '.join(str(p) for p in (*seen, path))}")
    data = yaml.safe_load(path.read_text()) or {}
    if not isinstance(data, dict):
        raise TypeError(f"{path} must hold a mapping; got {type(data).__name__}")
    base = data.pop("base", None)
    if base is None:
        return data
    base = check_value(base, str, f"base (in {path})")
    return merge(_read(path.parent / f"{base}.yaml", (*seen, path.resolve())), data)


def merge(base: dict[str, Any], update: dict[str, Any]) -> dict[str, Any]:
    """``update`` deep-merged over ``base`` (mappings merge key by key; other values replace)."""
    out = dict(base)
    for key, value in update.items():
        out[key] = merge(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def parse_override(text: str) -> dict[str, Any]:
    """``"hyperparams.n_steps=32"`` -> ``{"hyperparams": {"n_steps": 32}}`` (the value is read as YAML)."""
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise ValueError(f"an override must look like key=value or key.sub=value; got {text!r}")
    out: dict[str, Any] = {key.split(".")[-1]: yaml.safe_load(value)}
    for part in reversed(key.split(".")[:-1]):
        out = {part: out}
    return out


def load_config(name: str | Path, overrides: typing.Sequence[str] = ()) -> RunConfig:
    """The checked config ``name`` (a path or a name in ``configs/``) with ``overrides`` (``key.sub=value``)."""
    path = config_path(name)
    data = _read(path)
    for text in overrides:
        data = merge(data, parse_override(text))
    data.setdefault("name", default_name(path.stem, data))
    return from_dict(data)


def default_name(stem: str, data: dict) -> str:
    """A run's name: its config file's, and for Reach-v0 (any robot) the robot's after it: ``reach_ppo-ur5_like``."""
    if str(data.get("env", "")).removeprefix(PORTABLE_PREFIX) != "torchfabrics/Reach-v0":
        return stem
    from torchfabrics.envs.reach import ReachConfig  # the env's default robot (imported on use)

    kwargs = data.get("env_kwargs")
    urdf = kwargs.get("urdf", ReachConfig.urdf) if isinstance(kwargs, dict) else ReachConfig.urdf
    return f"{stem}-{Path(urdf).stem}" if isinstance(urdf, str) and urdf else stem


def save_config(config: RunConfig, path: Path) -> None:
    """Write ``config`` as YAML (``load_config(path)`` reads back an equal config)."""
    path.write_text(yaml.safe_dump(config.to_dict(), sort_keys=False))
