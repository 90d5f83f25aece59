"""``FabricPPOModule``: SB3's initialisation (the untrained policy acts near the greedy a = 0) and the gSDE port
(noise held for ``sde_resample_every`` steps, distributed as the Gaussian the learner scores the actions in)."""

import numpy as np
import pytest
import torch

pytest.importorskip("ray.rllib")

from gymnasium import spaces  # noqa: E402
from ray.rllib.core.columns import Columns  # noqa: E402
from ray.rllib.core.distribution.torch.torch_distribution import TorchDiagGaussian  # noqa: E402
from ray.rllib.core.rl_module.rl_module import RLModuleSpec  # noqa: E402

from torchfabrics.train.rllib_algos import ppo_settings  # noqa: E402
from torchfabrics.train.rllib_module import FabricPPOModule  # noqa: E402

OBS, ACTIONS = spaces.Box(-1, 1, (12,), np.float32), spaces.Box(-1, 1, (2,), np.float32)


def module(use_sde: bool, log_std_init: float = -1.0, every: int = 4) -> FabricPPOModule:
    hyperparams = {"use_sde": use_sde, "n_steps": every}
    _, model_config, _ = ppo_settings(hyperparams, {"net_arch": [32, 32], "log_std_init": log_std_init})
    torch.manual_seed(0)
    spec = RLModuleSpec(
        module_class=FabricPPOModule, observation_space=OBS, action_space=ACTIONS, model_config=model_config
    )
    return spec.build()


def observations(n: int) -> dict:
    return {Columns.OBS: torch.rand(n, 12, generator=torch.Generator().manual_seed(1)) * 2 - 1}


@pytest.mark.parametrize("use_sde", [False, True])
def test_the_untrained_policy_acts_near_the_greedy_action(use_sde):
    out = module(use_sde, log_std_init=-3.0).forward_inference(observations(256))[Columns.ACTION_DIST_INPUTS]
    mean, log_std = out[:, :2], out[:, 2:]
    assert mean.abs().max() < 0.05  # orthogonal init with gain 0.01 on the action means (SB3's ortho_init)
    if not use_sde:
        assert torch.allclose(log_std, torch.full_like(log_std, -3.0))  # log_std_init


def test_gsde_noise_is_held_for_a_rollout_then_redrawn():
    m, batch = module(True, every=4), observations(8)
    actions = [m.forward_exploration(batch)[Columns.ACTIONS] for _ in range(6)]
    assert all(torch.equal(actions[0], a) for a in actions[1:4])  # the same W for 4 steps: the same offsets
    assert not torch.allclose(actions[3], actions[4])  # redrawn at step 4
    assert torch.equal(actions[4], actions[5])
    mean = m.forward_inference(batch)[Columns.ACTION_DIST_INPUTS][:, :2]
    assert not torch.allclose(actions[0], mean)  # exploring: off the mean; inference: the mean


def test_gsde_actions_are_distributed_as_the_scored_gaussian():
    m = module(True, log_std_init=-0.5)
    batch = {Columns.OBS: observations(1)[Columns.OBS].expand(20_000, 12)}  # one state, 20,000 independent draws
    out = m.forward_exploration(batch)
    inputs, actions = out[Columns.ACTION_DIST_INPUTS], out[Columns.ACTIONS]
    mean, std = inputs[0, :2], inputs[0, 2:].exp()
    assert torch.allclose(actions.mean(0), mean, atol=4 * float(std.max()) / 20_000**0.5)
    assert torch.allclose(actions.std(0), std, rtol=0.03)  # the state-dependent std the learner scores with
    expected = TorchDiagGaussian.from_logits(inputs).logp(actions)
    assert torch.allclose(out[Columns.ACTION_LOGP], expected)
