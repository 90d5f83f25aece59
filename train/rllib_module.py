"""RLlib's PPO module set up as SB3's PPO policy, with SB3's generalized state-dependent exploration (imports Ray).

``FabricPPOModule`` is RLlib's default PPO module with separate actor and critic MLPs (``vf_share_layers=False``)
and, from ``model_config`` (``rllib_algos.ppo_settings``):

- ``ortho_init``: SB3's orthogonal initialisation (gain sqrt(2) for hidden layers, 0.01 for the action means, 1 for
  the value; zero biases), so the untrained policy acts near a = 0 (the greedy fabric policy);
- ``log_std_init``: the initial log standard deviation;
- ``use_sde``: gSDE (Raffin et al., 2022; SB3's ``use_sde=True, full_std=True``): the exploration noise is
  ``latent @ W``, linear in the actor's last hidden features (detached), with W ~ N(0, exp(log_std)) of shape
  (features, actions) drawn per sub-env and redrawn every ``sde_resample_every`` steps, so a rollout explores
  with consistent offsets; the action distribution is the diagonal Gaussian of std
  sqrt(latent^2 @ exp(2 log_std) + 1e-6) around the mean, in which the learner scores the actions.
"""

from __future__ import annotations

import math

import torch
from ray.rllib.algorithms.ppo.torch.default_ppo_torch_rl_module import DefaultPPOTorchRLModule
from ray.rllib.core.columns import Columns
from ray.rllib.core.distribution.torch.torch_distribution import TorchDiagGaussian
from ray.rllib.core.models.base import ACTOR, CRITIC, ENCODER_OUT
from torch import nn

SDE_EPSILON = 1e-6  # SB3's StateDependentNoiseDistribution.epsilon


def _linears(module: nn.Module) -> list[nn.Linear]:
    return [m for m in module.modules() if isinstance(m, nn.Linear)]


class FabricPPOModule(DefaultPPOTorchRLModule):
    """See the module docstring."""

    def setup(self):
        super().setup()
        config = self.model_config
        if config["ortho_init"]:
            for layer in _linears(self.encoder):
                nn.init.orthogonal_(layer.weight, math.sqrt(2))
                nn.init.zeros_(layer.bias)
            for head, gain in ((self.pi.net, 0.01), (getattr(self, "vf", None), 1.0)):
                if head is not None:
                    nn.init.orthogonal_(_linears(head)[-1].weight, gain)
                    nn.init.zeros_(_linears(head)[-1].bias)
        self.use_sde = config["use_sde"]
        if self.use_sde:
            del self.pi.log_std  # the state-dependent std replaces the head's state-independent one
            width = config["fcnet_hiddens"][-1]
            actions = self.action_space.shape[0]
            self.sde_log_std = nn.Parameter(torch.full((width, actions), float(config["log_std_init"])))
            self.sde_resample_every = config["sde_resample_every"]
            self._sde_weights, self._sde_steps = None, 0
        else:
            with torch.no_grad():
                self.pi.log_std.fill_(config["log_std_init"])

    def _actor(self, batch: dict) -> tuple[torch.Tensor, dict]:
        encoded = self.encoder(batch)
        return encoded[ENCODER_OUT][ACTOR], encoded

    def _dist_inputs(self, latent: torch.Tensor) -> torch.Tensor:
        """(B, 2A): the means and log stds of the action distribution at the actor features ``latent``."""
        variance = (latent.detach() ** 2) @ torch.exp(2 * self.sde_log_std)
        return torch.cat([self.pi.net(latent), 0.5 * torch.log(variance + SDE_EPSILON)], -1)

    def _forward(self, batch, **kwargs):
        if not self.use_sde:
            return super()._forward(batch, **kwargs)
        return {Columns.ACTION_DIST_INPUTS: self._dist_inputs(self._actor(batch)[0])}

    def _forward_train(self, batch, **kwargs):
        if not self.use_sde:
            return super()._forward_train(batch, **kwargs)
        latent, encoded = self._actor(batch)
        return {Columns.ACTION_DIST_INPUTS: self._dist_inputs(latent), Columns.EMBEDDINGS: encoded[ENCODER_OUT][CRITIC]}

    def _forward_exploration(self, batch, **kwargs):
        if not self.use_sde:
            return super()._forward_exploration(batch, **kwargs)
        with torch.no_grad():
            latent = self._actor(batch)[0]
            inputs = self._dist_inputs(latent)
            batch_size = latent.shape[0]
            stale = self._sde_weights is None or self._sde_weights.shape[0] != batch_size
            if stale or self._sde_steps % self.sde_resample_every == 0:
                std = torch.exp(self.sde_log_std).expand(batch_size, *self.sde_log_std.shape)
                self._sde_weights = torch.normal(torch.zeros_like(std), std)
            self._sde_steps += 1
            noise = torch.bmm(latent[:, None, :], self._sde_weights)[:, 0]
            actions = inputs[:, : noise.shape[1]] + noise
            logp = TorchDiagGaussian.from_logits(inputs).logp(actions)
        return {Columns.ACTION_DIST_INPUTS: inputs, Columns.ACTIONS: actions, Columns.ACTION_LOGP: logp}
