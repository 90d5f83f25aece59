"""The SB3 algorithms a config may name, with the typed hyperparameters and policy options it may set."""

from __future__ import annotations

from typing import Any

from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecEnv
from torch import nn

Number = (int, float)  # a float field accepts an int (YAML writes 1 for 1.0)
Ints = list[int]

ALGORITHMS: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "sac": SAC}

# name -> type: float means any number, (float, str) a number or a keyword such as "auto", list[int] a list of ints
HYPERPARAMS: dict[str, dict[str, Any]] = {
    "ppo": {
        "learning_rate": float,
        "n_steps": int,
        "batch_size": int,
        "n_epochs": int,
        "gamma": float,
        "gae_lambda": float,
        "clip_range": float,
        "clip_range_vf": float,
        "normalize_advantage": bool,
        "ent_coef": float,
        "vf_coef": float,
        "max_grad_norm": float,
        "use_sde": bool,
        "sde_sample_freq": int,
        "target_kl": float,
    },
    "sac": {
        "learning_rate": float,
        "buffer_size": int,
        "learning_starts": int,
        "batch_size": int,
        "tau": float,
        "gamma": float,
        "train_freq": int,
        "gradient_steps": int,
        "ent_coef": (float, str),
        "target_update_interval": int,
        "target_entropy": (float, str),
        "use_sde": bool,
        "sde_sample_freq": int,
        "use_sde_at_warmup": bool,
    },
}

ACTIVATIONS: dict[str, type[nn.Module]] = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU}

POLICY_KWARGS: dict[str, dict[str, Any]] = {
    "ppo": {"net_arch": Ints, "activation": str, "log_std_init": float, "ortho_init": bool},
    "sac": {"net_arch": Ints, "activation": str, "log_std_init": float, "n_critics": int},
}


def policy_kwargs(algo: str, options: dict[str, Any]) -> dict[str, Any]:
    """SB3 ``policy_kwargs`` from a config's checked ``policy_kwargs`` (``activation`` is an ``ACTIVATIONS`` key)."""
    kwargs = dict(options)
    if "activation" in kwargs:
        kwargs["activation_fn"] = ACTIVATIONS[kwargs.pop("activation")]
    return kwargs


def make_model(
    algo: str,
    env: VecEnv,
    hyperparams: dict[str, Any],
    options: dict[str, Any],
    seed: int,
    tensorboard_log: str | None = None,
) -> BaseAlgorithm:
    """A fresh ``ALGORITHMS[algo]`` MLP agent on ``env`` (CPU: the networks are small)."""
    return ALGORITHMS[algo](
        "MlpPolicy",
        env,
        policy_kwargs=policy_kwargs(algo, options),
        seed=seed,
        device="cpu",
        tensorboard_log=tensorboard_log,
        **hyperparams,
    )
