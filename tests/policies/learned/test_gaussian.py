"""The actor-critic's written-out Gaussian log-density and entropy against torch's `Normal`."""

from __future__ import annotations

import torch
from hypothesis import given
from hypothesis import strategies as st

from policies.learned.gaussian import gaussian_entropy, gaussian_log_prob


@given(
    rows=st.integers(1, 64),
    size=st.integers(1, 6),
    seed=st.integers(0, 2**31 - 1),
    spread=st.floats(0.01, 3.0),
)
def test_gaussian_log_prob_and_its_gradients_equal_torch_normal(rows, size, seed, spread) -> None:
    generator = torch.Generator().manual_seed(seed)
    mean = torch.randn(rows, size, generator=generator).requires_grad_()
    log_std = (spread * torch.randn(size, generator=generator)).requires_grad_()
    value = mean.detach() + 3 * torch.randn(rows, size, generator=generator)
    normal = torch.distributions.Normal(mean, log_std.exp().expand_as(mean))
    expected = normal.log_prob(value).sum(-1)
    got = gaussian_log_prob(mean, log_std, value)
    assert got.shape == (rows,)
    assert torch.allclose(got, expected, rtol=1e-6, atol=1e-5)
    grads = torch.autograd.grad(expected.sum(), [mean, log_std])
    for a, b in zip(torch.autograd.grad(got.sum(), [mean, log_std]), grads, strict=True):
        assert torch.allclose(a, b, rtol=1e-5, atol=1e-5)
    entropy = gaussian_entropy(log_std)
    assert entropy.shape == ()
    assert torch.allclose(entropy, normal.entropy().sum(-1), atol=1e-5)
    per_row = gaussian_log_prob(mean, log_std.expand(rows, size), value)
    assert torch.allclose(per_row, got, atol=1e-6)
