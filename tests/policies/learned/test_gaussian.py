"""The actor-critic's written-out Gaussian log-density and entropy against torch's `Normal`."""

from __future__ import annotations

import torch
from hypothesis import given
from hypothesis import strategies as st

from policies.learned.gaussian import gaussian_log_prob, gaussian_terms


@given(
    rows=st.integers(1, 64),
    size=st.integers(1, 6),
    seed=st.integers(0, 2**31 - 1),
    spread=st.floats(0.01, 3.0),
)
def test_gaussian_log_prob_entropy_and_gradients_are_torch_normals_bits(
    rows, size, seed, spread
) -> None:
    generator = torch.Generator().manual_seed(seed)
    mean = torch.randn(rows, size, generator=generator).requires_grad_()
    log_std = (spread * torch.randn(size, generator=generator)).requires_grad_()
    value = mean.detach() + 3 * torch.randn(rows, size, generator=generator)
    normal = torch.distributions.Normal(mean, log_std.exp().expand_as(mean))
    expected = normal.log_prob(value).sum(-1) + normal.entropy().sum(-1)
    log_prob, entropy = gaussian_terms(mean, log_std, value)
    assert torch.equal(log_prob, gaussian_log_prob(mean, log_std, value))
    got = log_prob + entropy
    assert got.shape == (rows,)
    assert torch.equal(got, expected)
    grads = torch.autograd.grad(expected.sum(), [mean, log_std])
    for a, b in zip(torch.autograd.grad(got.sum(), [mean, log_std]), grads, strict=True):
        assert torch.equal(a, b)
