"""K small networks trained side by side, gradients written out (chapter 4, appendix).

The fast trainers (``oneshot.fast.gan.train``, ``oneshot.fast.bc.train``) run the
algorithm of the plain ones for K seeds at once.  These networks are so small
that an update's time goes to fixed costs per operation, not to arithmetic;
this module removes those costs in three ways.

- **K networks as one tensor.**  Seed k's weights are row k of one flat
  tensor of shape (K, P) (:class:`Stack`).  A layer is a view into it, weights
  (K, fan_in, fan_out), and all K networks apply it with one ``torch.bmm`` to
  inputs of shape (K, B, fan_in).  Nothing is shared between the rows: each
  starts from the weights of its own plain network, and Adam acts element by
  element, so one :func:`adam` over (K, P) is K independent Adams.
- **The backward pass by hand.**  A tanh MLP's gradient is a few products
  (:func:`backward`); written out, it needs no autograd tape, and a compiler
  sees one plain function of tensors in and tensors out.
- **One compiled update.**  ``oneshot.fast.compiled`` hands that function to
  inductor, torch's compiler, which fuses the element-wise work between the products.

Slice k runs the plain trainer's arithmetic on seed k's windows but does not
round like it: a batched product adds in another order, and a long run
amplifies the last bit, so the two are compared with tolerances
(``tests/test_gan.py``), never bit for bit.
"""

from dataclasses import dataclass
from itertools import pairwise
from typing import Literal, overload

import torch
from torch import nn

ADAM_BETAS = (0.9, 0.999)
ADAM_EPS = 1e-8
"""``torch.optim.Adam``'s defaults, which the plain trainers use."""


@dataclass(frozen=True)
class Stack:
    """The layout of K tanh MLPs of layer ``sizes`` in one (K, P) tensor.

    Row k holds, layer after layer, that layer's weight (fan_in x fan_out,
    row-major) and then its bias.
    """

    sizes: tuple[int, ...]

    @property
    def count(self) -> int:
        """P: the parameters of one network."""
        return sum(fan_in * fan_out + fan_out for fan_in, fan_out in pairwise(self.sizes))

    def layers(self, flat: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """Views into ``flat`` (K, P): per layer, weights (K, in, out) and bias (K, 1, out)."""
        views, start = [], 0
        for fan_in, fan_out in pairwise(self.sizes):
            weight = flat[:, start:start + fan_in * fan_out].view(-1, fan_in, fan_out)
            start += fan_in * fan_out
            views.append((weight, flat[:, start:start + fan_out].view(-1, 1, fan_out)))
            start += fan_out
        return views

    def stack(self, networks: list[nn.Sequential]) -> torch.Tensor:
        """The (K, P) tensor of K ``oneshot.nets.mlp`` networks of these sizes, copied."""
        rows = []
        for network in networks:
            linears = [m for m in network if isinstance(m, nn.Linear)]
            if [linears[0].in_features, *(m.out_features for m in linears)] != list(self.sizes):
                raise ValueError(f"a network is not of sizes {self.sizes}")
            rows.append(torch.cat([t for m in linears
                                   for t in (m.weight.detach().T.reshape(-1), m.bias.detach())]))
        return torch.stack(rows)

    def state_dicts(self, flat: torch.Tensor) -> list[dict[str, torch.Tensor]]:
        """Each row as the ``state_dict`` of its ``oneshot.nets.mlp``, copied."""
        layers = self.layers(flat.detach())
        return [{name: tensor for i, (weight, bias) in enumerate(layers)
                 for name, tensor in ((f"{2 * i}.weight", weight[k].T.contiguous()),
                                      (f"{2 * i}.bias", bias[k, 0].clone()))}
                for k in range(flat.shape[0])]


def tanh(x: torch.Tensor) -> torch.Tensor:
    """tanh(x) = 2 sigmoid(2x) - 1.

    The same function as ``torch.tanh`` to within 3e-7 (``tests/test_fast.py``),
    and cheaper both ways the update runs: eagerly, torch's sigmoid costs a
    seventh of its tanh on this book's machine; compiled, inductor's tanh is
    accurate to the last bit, which training does not need, and in a profile of
    the compiled update it was the largest element-wise cost.  For large
    ``abs(x)`` the sigmoid saturates to 0 or 1 and the formula to -1 or 1.
    """
    return 2 * torch.sigmoid(2 * x) - 1


def forward(layers: list[tuple[torch.Tensor, torch.Tensor]], x: torch.Tensor
            ) -> list[torch.Tensor]:
    """The K networks on x (K, B, fan_in): every layer's output, the last one raw.

    The list starts with ``x`` itself; :func:`backward` needs every entry.
    """
    outputs = [x]
    for i, (weight, bias) in enumerate(layers):
        x = torch.baddbmm(bias, x, weight)  # x W + b in one operation
        outputs.append(tanh(x) if i < len(layers) - 1 else x)
        x = outputs[-1]
    return outputs


Layers = list[tuple[torch.Tensor, torch.Tensor]]
"""The networks' (weight, bias) pairs, layer by layer, each stacked over the networks."""


# the weights' gradient is there exactly when it is asked for
@overload
def backward(
    layers: Layers, outputs: list[torch.Tensor], grad_output: torch.Tensor,
    weights: Literal[True] = True,
) -> tuple[torch.Tensor, torch.Tensor]: ...


@overload
def backward(
    layers: Layers, outputs: list[torch.Tensor], grad_output: torch.Tensor,
    weights: Literal[False],
) -> tuple[None, torch.Tensor]: ...


def backward(layers: Layers, outputs: list[torch.Tensor],
             grad_output: torch.Tensor, weights: bool = True
             ) -> tuple[torch.Tensor | None, torch.Tensor]:
    """Back-propagation through :func:`forward`, given d loss / d output.

    For layer l, z = h W + b and h' = tanh(z): dW = h^T dz, db = sum of
    dz over the batch, dh = dz W^T, and through tanh dz = dh' (1 - h'^2).
    Returns the weights' gradient as one (K, P) tensor laid out like the
    :class:`Stack` (or None when ``weights`` is false: G's step wants
    only d loss / d input of D), and d loss / d input.
    """
    grads = []
    grad = grad_output
    for i in range(len(layers) - 1, -1, -1):
        weight, _ = layers[i]
        if weights:
            weight_grad = torch.bmm(outputs[i].transpose(1, 2), grad)
            grads.append(torch.cat([weight_grad.flatten(1), grad.sum(1)],
                                   dim=1))
        grad = torch.bmm(grad, weight.transpose(1, 2))
        if i > 0:
            # grad (1 - h^2), fused
            grad = torch.ops.aten.tanh_backward(grad, outputs[i])
    return (torch.cat(grads[::-1], dim=1) if weights else None), grad


def adam_corrections(updates: int, learning_rate: float) -> torch.Tensor:
    """Adam's bias corrections for steps t = 1 .. ``updates``, one row per step (updates, 2).

    Row t - 1 holds the step size lr / (1 - beta1^t) and sqrt(1 - beta2^t),
    computed in float64 as ``torch.optim.Adam`` computes them in Python, then
    rounded to float32 as that optimizer's scalars are when they meet float32
    weights.  A table made once spares every update those scalar operations,
    and a compiled update sees a row of numbers rather than a new constant
    at every step.
    """
    beta1, beta2 = ADAM_BETAS
    t = torch.arange(1, updates + 1, dtype=torch.float64)
    return torch.stack([learning_rate / (1 - beta1 ** t), (1 - beta2 ** t).sqrt()], 1).float()


def adam(flat: torch.Tensor, grad: torch.Tensor, moments: torch.Tensor, correction: torch.Tensor
         ) -> tuple[torch.Tensor, torch.Tensor]:
    """One step of Adam (Kingma and Ba 2015), as ``torch.optim.Adam`` computes it.

    ``moments`` stacks the first and second moment estimates, (2, K, P);
    ``correction`` is this step's row of :func:`adam_corrections`.  Returns the
    new weights and moments.
    """
    beta1, beta2 = ADAM_BETAS
    first = torch.lerp(moments[0], grad, 1 - beta1)  # beta1 m + (1 - beta1) g, as torch's
    second = torch.addcmul(moments[1] * beta2, grad, grad, value=1 - beta2)
    step_size, root_correction = correction[0], correction[1]
    denominator = second.sqrt() / root_correction + ADAM_EPS
    return flat - step_size * first / denominator, torch.stack([first, second])
