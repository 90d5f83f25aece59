"""What the rllib engine makes of a config's SB3-named hyperparameters and policy options (no Ray import here).

A config keeps SB3's names and SB3's defaults on both engines, so ``engine: rllib`` runs the same algorithm where
RLlib can: PPO with the same rollout size (``n_steps`` x ``num_envs``), minibatches, epochs, clipping, coefficients
and network (separate actor and critic MLPs, SB3's orthogonal initialisation, ``log_std_init``, gSDE with
``use_sde``: ``rllib_module.FabricPPOModule``). What RLlib computes differently is refused by name
(``UNSUPPORTED``). RLlib standardises advantages over the whole train batch (SB3: per minibatch) and uses its own
Adam settings; neither is configurable here.
"""

from __future__ import annotations

import inspect
from typing import Any

from stable_baselines3 import PPO
from stable_baselines3.common.policies import ActorCriticPolicy

from .algos import ACTIVATIONS

RLLIB_ALGORITHMS = ("ppo",)

# SB3 name -> RLlib PPOConfig.training() argument
PPO_TRAINING = {
    "learning_rate": "lr",
    "batch_size": "minibatch_size",
    "n_epochs": "num_epochs",
    "gamma": "gamma",
    "gae_lambda": "lambda_",
    "clip_range": "clip_param",
    "ent_coef": "entropy_coeff",
    "vf_coef": "vf_loss_coeff",
    "max_grad_norm": "grad_clip",
}
UNSUPPORTED = {  # SB3 hyperparameter -> (the value RLlib matches, why another is refused)
    "clip_range_vf": (None, "RLlib's PPO clips the value loss, not the change of the value prediction"),
    "target_kl": (None, "RLlib's PPO has no KL early stop"),
    "normalize_advantage": (True, "RLlib's PPO always standardises the advantages"),
}


def sb3_default(name: str) -> Any:
    """SB3's default of a PPO hyperparameter or policy option (``activation``: its name)."""
    if name == "activation":
        default = inspect.signature(ActorCriticPolicy.__init__).parameters["activation_fn"].default
        return next(key for key, module in ACTIVATIONS.items() if module is default)
    for function in (PPO.__init__, ActorCriticPolicy.__init__):
        parameter = inspect.signature(function).parameters.get(name)
        if parameter is not None:
            return parameter.default
    raise KeyError(name)


def check_rllib(algo: str, hyperparams: dict[str, Any], num_envs: int, num_env_runners: int) -> None:
    """Raise ValueError naming the key if the rllib engine cannot run these settings as SB3 would."""
    if algo not in RLLIB_ALGORITHMS:
        raise ValueError(f"algo must be one of {list(RLLIB_ALGORITHMS)} with engine 'rllib'; got {algo!r}")
    for name, (matched, why) in UNSUPPORTED.items():
        if name in hyperparams and hyperparams[name] != matched:
            raise ValueError(f"hyperparams.{name} must be {matched!r} (or absent) with engine 'rllib': {why}")
    if num_env_runners and num_envs % num_env_runners:
        raise ValueError(
            f"num_envs ({num_envs}) must be a multiple of rllib.num_env_runners ({num_env_runners}): each env runner "
            "steps num_envs / num_env_runners sub-envs"
        )


def ppo_settings(hyperparams: dict[str, Any], policy_kwargs: dict[str, Any]) -> tuple[dict, dict, int]:
    """(PPOConfig.training() arguments, FabricPPOModule model_config, n_steps) for a config's checked PPO settings,
    SB3's defaults filling what the config leaves out."""
    value = {name: sb3_default(name) for name in (*PPO_TRAINING, "n_steps", "use_sde", "sde_sample_freq")}
    value.update(hyperparams)
    training = {rllib: value[sb3] for sb3, rllib in PPO_TRAINING.items()}
    training.update(use_kl_loss=False, vf_clip_param=float("inf"), grad_clip_by="global_norm")
    options = {
        name: policy_kwargs.get(name, sb3_default(name)) for name in ("activation", "log_std_init", "ortho_init")
    }
    net_arch = policy_kwargs.get("net_arch", [64, 64])  # SB3's PPO default: pi and vf MLPs of [64, 64]
    model_config = {
        "fcnet_hiddens": list(net_arch),
        "fcnet_activation": options["activation"],
        "vf_share_layers": False,
        "free_log_std": True,
        "log_std_init": options["log_std_init"],
        "ortho_init": options["ortho_init"],
        "use_sde": value["use_sde"],
        # SB3 resamples the gSDE noise every sde_sample_freq steps, or (-1) at the start of each rollout
        "sde_resample_every": value["sde_sample_freq"] if value["sde_sample_freq"] > 0 else value["n_steps"],
    }
    return training, model_config, value["n_steps"]


RLLIB_EXTRA = "pip install 'torchfabrics[rllib]'"


def rllib_engine():
    """The ``torchfabrics.train.rllib`` module; ImportError naming the extra when Ray RLlib is not installed."""
    try:
        from . import rllib
    except ImportError as error:
        if (error.name or "").split(".")[0] != "ray":
            raise
        raise ImportError(f"engine 'rllib' needs Ray RLlib, the optional extra 'rllib': {RLLIB_EXTRA}") from error
    return rllib
