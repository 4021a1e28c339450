"""Assertions shared by the surrogate's test modules."""

import numpy as np
import torch
from numpy.testing import assert_allclose


def assert_first_layer_is_the_design(net, xt, z, f) -> None:
    """The design rows ``z`` (training) are the explicit features ``f``; the folded first
    layer (prediction) is ``f`` times the first layer's weights; the network on the raw
    inputs ``xt`` and on the design rows gives the same outputs."""
    assert_allclose(z.numpy(), f, atol=2e-5)
    w, b = net.hidden[0].weight[0], net.hidden[0].bias[0, 0]
    with torch.no_grad():
        ref = torch.from_numpy(np.asarray(f)).float() @ w + b
        assert_allclose(net._first_layer(xt)[0].numpy(), ref.numpy(), atol=1e-4)
        a, d = net(xt), net(z, design=True)
    for key in a:
        assert_allclose(a[key].numpy(), d[key].numpy(), rtol=1e-5, atol=1e-5)
