"""K networks of one shape trained side by side, one batched product per layer (chapter 4).

The book trains every setting from several seeds.  One after the other, five
seeds cost five times one; but these networks are so small that an update's
time goes to fixed costs per operation, not to arithmetic, so K networks
evaluated together cost little more than one.  :class:`BatchedMLP` holds K
copies of ``oneshot.nets.mlp`` as stacked tensors, weights of shape
(K, fan_in, fan_out), and applies all of them with one ``torch.baddbmm`` per
layer to inputs of shape (K, B, fan_in).

Nothing is shared between the K slices.  Each starts from the weights of its
own plain network, made under its own seed; autograd differentiates the
batched products; and one ``torch.optim.Adam`` over the stacked tensors is K
independent Adams, because Adam acts element by element.  So slice k runs the
algorithm of the plain one-seed trainer on seed k's windows.  It does not
round like it: a batched product adds in another order than a lone one, and a
long training run amplifies the last bit, so the two are compared with
tolerances (``tests/test_gan.py``), never bit for bit.
"""

import torch
from torch import nn


class BatchedMLP(nn.Module):
    """K tanh MLPs of one shape: input (K, B, fan_in) -> output (K, B, fan_out)."""

    def __init__(self, networks: list[nn.Sequential]):
        super().__init__()
        layers = [[m for m in network if isinstance(m, nn.Linear)] for network in networks]
        self.weights = nn.ParameterList(
            nn.Parameter(torch.stack([linears[i].weight.detach().T for linears in layers]))
            for i in range(len(layers[0])))
        self.biases = nn.ParameterList(
            nn.Parameter(torch.stack([linears[i].bias.detach()[None] for linears in layers]))
            for i in range(len(layers[0])))

    def forward(self, x: torch.Tensor, frozen: bool = False) -> torch.Tensor:
        """The K outputs.  ``frozen``: gradients reach ``x`` but not the weights.

        G's step differentiates D's output with respect to G's actions only;
        D's weights, detached, then take no gradient that would be thrown away.
        """
        last = len(self.weights) - 1
        for i, (weight, bias) in enumerate(zip(self.weights, self.biases, strict=True)):
            if frozen:
                weight, bias = weight.detach(), bias.detach()
            x = torch.baddbmm(bias, x, weight)
            if i < last:
                x = torch.tanh(x)
        return x

    def state_dicts(self) -> list[dict[str, torch.Tensor]]:
        """Each network as the ``state_dict`` of its ``oneshot.nets.mlp``, copied."""
        count = self.weights[0].shape[0]
        return [{name: tensor
                 for i, (weight, bias) in enumerate(zip(self.weights, self.biases, strict=True))
                 for name, tensor in ((f"{2 * i}.weight", weight[k].detach().T.contiguous()),
                                      (f"{2 * i}.bias", bias[k, 0].detach().clone()))}
                for k in range(count)]
