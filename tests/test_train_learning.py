"""PPO learns on the point-mass env within a small budget (brax-style training test; CI runs it).

Setup ``configs/point_mass_traps_ppo.yaml``: every episode is a (smaller) U-shaped trap, so the greedy policy
"target = goal" (which the untrained PPO policy starts next to: its mean action is ~0) presses into the cup
for the whole episode. 300 k env steps raise the deterministic mean return on the 200 fixed evaluation
episodes from -32.6 (greedy) to -27.0 (seed 0) and -22.5 (seed 1; three nearby hyperparameter variants:
-27.2 to -26.1): the agent stops pressing into the cup (its mean smallest clearance grows from 0.04 m to
0.35-0.47 m) and starts to get around it. The test asks for +2.5 over the greedy return (under half the
smallest measured gain, 5.4) and that the fabric kept every episode interior. About 50 s of CPU.
"""

import pytest

from torchfabrics.train import GREEDY, evaluate, load_config, train

MARGIN = 2.5  # return gain over greedy (measured 5.4-10.1 at this budget; see the docstring)


@pytest.mark.learning
def test_ppo_learns_to_leave_the_point_mass_traps(tmp_path):
    config = load_config("point_mass_traps_ppo")
    summary = train(config, tmp_path, progress_bar=False)
    greedy = evaluate(GREEDY, config.env, config.env_kwargs, config.eval.final_episodes, config.eval.seed)
    learned = summary["metrics"]
    print(f"return: greedy {greedy.ep_return:.2f}, PPO {learned['ep_return']:.2f} ({summary['cpu_s']:.0f} s CPU)")
    assert greedy.success < 0.02  # the setup is a trap for "target = goal"
    assert learned["ep_return"] > greedy.ep_return + MARGIN
    assert learned["collision"] == 0 and learned["violation"] == 0
