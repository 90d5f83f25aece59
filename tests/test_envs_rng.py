"""The counter-based RNG: splitmix64 bit-exact against a pure-Python reference; uniforms in [0, 1)."""

import torch

from torchfabrics.envs.rng import episode_key, mix, to_unit, uniform

MASK = 2**64 - 1


def splitmix64(x: int) -> int:
    """Reference splitmix64 output for the state x (Steele et al., 2014)."""
    z = (x + 0x9E3779B97F4A7C15) & MASK
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
    return z ^ (z >> 31)


def test_mix_is_splitmix64():
    xs = [0, 1, 2, 12345, 2**62 + 7, 2**63 - 1, -1, -(2**63)]
    got = mix(torch.tensor(xs, dtype=torch.int64)).tolist()
    assert [g & MASK for g in got] == [splitmix64(x & MASK) for x in xs]


def test_uniform_range_and_independence():
    keys = episode_key(torch.arange(4096), torch.zeros(4096, dtype=torch.int64))
    u = uniform(keys, 16, torch.float32)
    assert u.shape == (4096, 16) and bool((u >= 0).all()) and bool((u < 1).all())
    # 65536 draws: mean 1/2 +- 4 standard errors (1/sqrt(12 * 65536) = 0.0011)
    assert abs(u.double().mean().item() - 0.5) < 0.0045
    c = torch.corrcoef(u.double().T)  # columns (draw counters) uncorrelated: |r| < 4 / sqrt(4096)
    assert (c - torch.eye(16, dtype=torch.float64)).abs().max() < 4 / 64
    assert not torch.equal(uniform(keys[:1], 4, torch.float64), uniform(keys[1:2], 4, torch.float64))


def test_the_largest_draw_stays_below_one():
    top = torch.tensor([2**53 - 1, 0], dtype=torch.int64)  # the largest and smallest 53-bit draws
    for dtype in (torch.float32, torch.float64):
        u = to_unit(top, dtype)
        assert float(u[0]) < 1.0 and float(u[1]) == 0.0
        assert 1.0 - float(u[0]) <= torch.finfo(dtype).eps  # and as close to 1 as the dtype allows
