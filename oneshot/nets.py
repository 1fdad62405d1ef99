"""The one network builder every method in the book shares."""

from itertools import pairwise

from torch import nn


def mlp(sizes: list[int], activation: type[nn.Module] = nn.Tanh) -> nn.Sequential:
    """A feed-forward network: Linear layers of the given sizes, ``activation`` between them.

    ``mlp([4, 32, 32, 2])`` has two hidden layers of 32 units, the paper's
    shape for both the generator and the discriminator.  The last layer has
    no activation; each method adds its own output transform.
    """
    layers: list[nn.Module] = []
    for i, (fan_in, fan_out) in enumerate(pairwise(sizes)):
        layers.append(nn.Linear(fan_in, fan_out))
        if i < len(sizes) - 2:
            layers.append(activation())
    return nn.Sequential(*layers)
