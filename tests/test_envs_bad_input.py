"""Bad actions, configs and options get a documented behaviour: NaN/inf and wrong shapes raise, out-of-box
values are clipped and flagged, unknown or invalid settings raise naming the argument."""

import gymnasium as gym
import numpy as np
import pytest
import torch

import torchfabrics.envs as tfe

IDS = sorted(tfe.ENVS)


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_actions_raise_and_leave_the_state_untouched(env_id, bad):
    env = gym.make(env_id)
    env.reset(seed=0)
    before = env.unwrapped.state.q.clone()
    A = env.action_space.shape[0]
    with pytest.raises(ValueError, match="finite"):
        env.step(np.r_[np.zeros(A - 1), bad])
    assert torch.equal(env.unwrapped.state.q, before)
    vec = gym.make_vec(env_id, num_envs=3)
    vec.reset(seed=0)
    actions = np.zeros((3, A))
    actions[1, 0] = bad
    with pytest.raises(ValueError, match=r"NaN or inf at batch entries \[1\]"):
        vec.step(actions)


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("shape", [lambda A: (A + 1,), lambda A: (1, A), lambda A: ()], ids=["long", "2-D", "scalar"])
def test_wrong_action_shapes_raise(env_id, shape):
    env = gym.make(env_id)
    env.reset(seed=0)
    A = env.action_space.shape[0]
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(shape(A)))
    vec = gym.make_vec(env_id, num_envs=2)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=rf"action must have shape \(2, {A}\)"):
        vec.step(np.zeros((3, A)))


@pytest.mark.parametrize("env_id", IDS)
def test_out_of_box_actions_are_clipped_and_flagged(env_id):
    a, b = gym.make(env_id), gym.make(env_id)
    a.reset(seed=1)
    b.reset(seed=1)
    A = a.action_space.shape[0]
    obs_a, *_, info_a = a.step(np.resize([2.5, -7.0], A))
    obs_b, *_, info_b = b.step(np.resize([1.0, -1.0], A))
    np.testing.assert_array_equal(obs_a, obs_b)  # exactly the clipped action
    assert info_a["action_clipped"] and not info_b["action_clipped"]


@pytest.mark.parametrize("env_id", IDS)
def test_bad_settings_raise_naming_the_argument(env_id):
    with pytest.raises(TypeError, match=r"unknown config argument\(s\) \['substep'\]; valid: .*'substeps'"):
        gym.make(env_id, substep=3)
    with pytest.raises(ValueError, match="substeps must be a positive integer"):
        gym.make(env_id, substeps=0)
    with pytest.raises(ValueError, match="method must be one of"):
        gym.make(env_id, method="leapfrog")
    with pytest.raises(ValueError, match="action_mode must be one of"):
        gym.make(env_id, action_mode="torque")
    with pytest.raises(TypeError, match="dtype"):
        gym.make(env_id, dtype=torch.float16)
    with pytest.raises(ValueError, match="render_mode"):
        type(gym.make(env_id).unwrapped)(render_mode="ansi")
    with pytest.raises(RuntimeError, match="reset"):
        gym.make(env_id).unwrapped.step(np.zeros(2))


@pytest.mark.parametrize("env_id", IDS)
def test_bad_reset_options_raise(env_id):
    env = gym.make(env_id)
    d = env.unwrapped.task.dim  # points: 2-D, or 3-D (Panda) by repeating the 2-D values
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(seed=0, options={"gaol": np.resize([0.0, 1.0], d)})
    with pytest.raises(ValueError, match="inside the workspace"):
        env.reset(seed=0, options={"goal": np.resize([50.0, 1.0], d)})
    with pytest.raises(ValueError, match="given together"):
        env.reset(seed=0, options={"centers": np.resize([0.0, 1.0], (1, d))})
    with pytest.raises(ValueError, match=r"options\['radii'\] must be > 0"):
        env.reset(seed=0, options={"centers": np.resize([0.0, 1.0], (1, d)), "radii": [-0.2]})
    env.reset(seed=5)
    ee = env.unwrapped.task.end_effector(env.unwrapped.state.q)[0]
    inside = r"start state outside the limits or inside an obstacle.*; entry 0: the body is 0\.2\d* m inside spheres\[0"
    with pytest.raises(ValueError, match=inside):  # which obstacle and how deep (0.2 m plus a body radius)
        env.reset(seed=5, options={"centers": [ee.tolist()], "radii": [0.2]})
    q = env.unwrapped.state.q[0].clone()
    q[0] = env.unwrapped.task.upper[0] + 0.1  # joint 0 has finite limits in every env
    with pytest.raises(ValueError, match=r"entry 0: joint 0 is [-\d.]+, outside its limits \["):
        env.reset(seed=5, options={"q": q.tolist()})
    goal = env.unwrapped.state.scene.goal[0]
    gap = float((goal - ee).norm())
    assert gap > 0.05  # a ball of radius gap / 2 on the goal leaves the start free
    with pytest.raises(ValueError, match=r"the goal lies inside an obstacle at batch entries \[0\]"):
        env.reset(seed=5, options={"centers": [goal.tolist()], "radii": [gap / 2]})


@pytest.mark.parametrize("env_id", IDS)
def test_huge_and_non_real_actions(env_id):
    """1e39 is beyond the box (clipped and flagged, as 2.5), not 'NaN or inf' once cast to float32; complex and
    boolean actions raise naming their dtype (a complex action would otherwise lose its imaginary part silently)."""
    a, b = gym.make(env_id), gym.make(env_id)
    a.reset(seed=2)
    b.reset(seed=2)
    A = a.action_space.shape[0]
    obs_a, *_, info_a = a.step(np.full(A, 1e39))
    obs_b, *_, info_b = b.step(np.ones(A))
    np.testing.assert_array_equal(obs_a, obs_b)
    assert info_a["action_clipped"] and not info_b["action_clipped"]
    for bad in (np.zeros(A, dtype=complex), np.zeros(A, dtype=bool)):
        with pytest.raises(TypeError, match=f"action must hold real numbers; got dtype {bad.dtype}"):
            a.step(bad)
    vec = gym.make_vec(env_id, num_envs=2)
    vec.reset(seed=0)
    with pytest.raises(TypeError, match="action must hold real numbers"):
        vec.step(np.zeros((2, A), dtype=complex))
