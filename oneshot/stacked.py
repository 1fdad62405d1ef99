"""K independent networks trained as one batched computation (chapter 4).

The reproduction trains every model from several seeds.  Run one after the
other, five seeds cost five times one; but these networks are so small that a
training step is dominated by fixed per-operation overhead, not arithmetic.
:class:`StackedMLP` therefore holds K networks of the same shape as stacked
weight tensors, shape (K, fan_in, fan_out), and evaluates all of them with one
batched matrix multiply per layer; the whole forward pass is one autograd node
whose backward is written out (:class:`StackedForward`).  Nothing is shared
between the K slices: each has its own initialisation (from its own seed), its
own data and its own Adam moments (Adam is element-wise), so slice k follows
exactly the trajectory of a run of seed k on its own.

Exactly means bit for bit, which takes two precautions, both found by
testing.  On some machines (MKL builds, CPUs) a batched product rounds a lone
slice (one seed, or the odd one out of an odd stack) differently from slices
that come in pairs; :func:`stack_seeds` probes for that once per shape and,
where it happens, keeps the stack even by repeating the last seed (the copy
is discarded).  And vectorised element-wise
kernels finish a tensor with scalar code, so the trainers pad every seed's
batch to a multiple of 16 samples (``oneshot.gan.WindowBatches``).
"""

import functools
import math
from itertools import pairwise

import torch
from torch import nn


def tanh(x: torch.Tensor) -> torch.Tensor:
    """tanh(x) computed as 2 sigmoid(2x) - 1.

    On this machine's torch build, ``torch.tanh`` of a float32 tensor runs
    about 2.5x slower than sigmoid plus two in-place arithmetic kernels
    (139 us against 54 us for 800 x 32 values, one thread), and an update
    evaluates six hidden layers.
    """
    return torch.sigmoid(x * 2).mul_(2).sub_(1)


class StackedForward(torch.autograd.Function):
    """The K networks' forward pass as one autograd node, with its backward written out.

    Chapter 4, "What a run costs".  Left to autograd, every layer's product
    and activation is a node of its own, and at these sizes fixed costs per
    node and kernel dominate: a GAN update on 16 pairs takes more than half
    as long as one on 400.  The backward is the textbook one: for
    layer i, with input a_i, weight W_i and the gradient g arriving at its
    output,

        dL/dW_i = a_i^T g,   dL/db_i = sum of g over the batch,
        dL/da_i = g W_i^T,   and through tanh,  g <- dL/da_i * (1 - a_i^2).

    Each line calls the kernel autograd would call for that step, on the same
    operands, so the gradients are the same bit for bit.
    """

    @staticmethod
    def forward(ctx, x: torch.Tensor, *parameters: torch.Tensor) -> torch.Tensor:
        weights, biases = parameters[0::2], parameters[1::2]
        layer_inputs = []
        for i, (weight, bias) in enumerate(zip(weights, biases, strict=True)):
            layer_inputs.append(x)
            x = torch.baddbmm(bias, x, weight)
            if i < len(weights) - 1:
                x = tanh(x)
        ctx.save_for_backward(*layer_inputs, *weights)
        return x

    @staticmethod
    def backward(ctx, grad: torch.Tensor) -> tuple[torch.Tensor | None, ...]:
        saved = ctx.saved_tensors
        layers = len(saved) // 2
        layer_inputs, weights = saved[:layers], saved[layers:]
        wants_input, wants_parameters = ctx.needs_input_grad[0], any(ctx.needs_input_grad[1:])
        parameter_grads: list[torch.Tensor | None] = [None] * (2 * layers)
        for i in reversed(range(layers)):
            if wants_parameters:
                parameter_grads[2 * i] = layer_inputs[i].transpose(1, 2).bmm(grad)
                parameter_grads[2 * i + 1] = grad.sum([1], keepdim=True)
            if i == 0 and not wants_input:
                break
            grad = grad.bmm(weights[i].transpose(1, 2))
            if i > 0:
                grad = torch.ops.aten.tanh_backward(grad, layer_inputs[i])
        return (grad if wants_input else None), *parameter_grads


def stack_seeds(seeds: list[int], shapes: list[tuple[tuple[int, ...], int]]) -> list[int]:
    """The seeds to stack: ``seeds``, plus a copy of the last one if needed.

    The copy is needed when the stack is odd and this machine's batched
    products round a lone network differently from one in a pair, for any
    of ``shapes`` (layer sizes, padded batch) the training will meet.
    """
    odd = len(seeds) % 2 == 1
    if odd and not all(lone_network_is_exact(sizes, batch) for sizes, batch in shapes):
        return [*seeds, seeds[-1]]
    return list(seeds)


@functools.cache
def lone_network_is_exact(sizes: tuple[int, ...], batch: int) -> bool:
    """Whether a network alone gets the same forward pass and gradients as in a pair.

    A probe with random weights and inputs of the given shapes, run once per
    shape on this machine: some BLAS builds take another code path for a
    batch of one matrix product.
    """
    first = torch.Generator().manual_seed(1)
    pair = StackedMLP(list(sizes), [torch.Generator().manual_seed(0), first])
    lone = StackedMLP(list(sizes), [torch.Generator().manual_seed(0)])
    inputs = torch.randn(2, batch, sizes[0], generator=first)
    weights = torch.randn(2, batch, sizes[-1], generator=first)
    results = []
    for network, x in ((pair, inputs.clone()), (lone, inputs[:1].clone())):
        x.requires_grad_(True)
        out = network(x)
        (out * weights[: len(x)]).sum().backward()
        results.append([out[0], x.grad[0], *(p.grad[0] for p in network.parameters())])
    return all(torch.equal(a, b) for a, b in zip(*results, strict=True))


def _linear_init(fan_in: int, fan_out: int, generator: torch.Generator):
    """torch.nn.Linear's default initialisation, drawn from ``generator``."""
    bound = 1.0 / math.sqrt(fan_in)
    weight = (torch.rand(fan_out, fan_in, generator=generator) * 2 - 1) * bound
    bias = (torch.rand(fan_out, generator=generator) * 2 - 1) * bound
    return weight, bias


class StackedMLP(nn.Module):
    """K tanh MLPs of layer sizes ``sizes``; input (K, B, sizes[0]) -> (K, B, sizes[-1])."""

    def __init__(self, sizes: list[int], generators: list[torch.Generator]):
        super().__init__()
        self.sizes = list(sizes)
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for fan_in, fan_out in pairwise(sizes):
            pairs = [_linear_init(fan_in, fan_out, g) for g in generators]
            self.weights.append(nn.Parameter(torch.stack([w.T for w, _ in pairs])))
            self.biases.append(nn.Parameter(torch.stack([b[None, :] for _, b in pairs])))

    @property
    def count(self) -> int:
        """K, the number of stacked networks."""
        return self.weights[0].shape[0]

    def forward(self, x: torch.Tensor, frozen: bool = False) -> torch.Tensor:
        """The K outputs.  ``frozen``: gradients flow back to ``x`` but not into the weights."""
        parameters = [p for pair in zip(self.weights, self.biases, strict=True) for p in pair]
        if frozen:
            parameters = [p.detach() for p in parameters]
        return StackedForward.apply(x, *parameters)

    def export(self, k: int) -> dict[str, torch.Tensor]:
        """Network k as the ``state_dict`` of ``oneshot.nets.mlp(sizes)``."""
        state = {}
        for i, (weight, bias) in enumerate(zip(self.weights, self.biases, strict=True)):
            state[f"{2 * i}.weight"] = weight[k].detach().T.contiguous()
            state[f"{2 * i}.bias"] = bias[k, 0].detach().clone()
        return state


class StackedAdam:
    """Adam over every parameter of a :class:`StackedMLP`, held in one flat buffer.

    The arithmetic is ``torch.optim.Adam(foreach=True)``'s, operation for
    operation, so the trajectory is the same bit for bit; but each step is a
    handful of kernels over one buffer instead of a handful per parameter
    tensor, and at these sizes a kernel's fixed cost is most of its time
    (Adam was a fifth of a training step's profile).  The parameters and
    their gradients become views into the two flat buffers.
    """

    def __init__(self, network: StackedMLP, lr: float, betas: tuple[float, float] = (0.9, 0.999),
                 eps: float = 1e-8):
        parameters = list(network.parameters())
        total = sum(p.numel() for p in parameters)
        self.values, self.grads = torch.zeros(total), torch.zeros(total)
        offset = 0
        for parameter in parameters:
            size = parameter.numel()
            self.values[offset: offset + size].copy_(parameter.detach().reshape(-1))
            parameter.data = self.values[offset: offset + size].view_as(parameter)
            parameter.grad = self.grads[offset: offset + size].view_as(parameter)
            offset += size
        self.lr, (self.beta1, self.beta2), self.eps = lr, betas, eps
        self.exp_avg, self.exp_avg_sq = torch.zeros(total), torch.zeros(total)
        self.steps = 0

    def zero_grad(self) -> None:
        """Gradients to zero; autograd then accumulates into the flat buffer in place."""
        self.grads.zero_()

    @torch.no_grad()
    def step(self) -> None:
        self.steps += 1
        self.exp_avg.lerp_(self.grads, 1 - self.beta1)
        self.exp_avg_sq.mul_(self.beta2).addcmul_(self.grads, self.grads, value=1 - self.beta2)
        step_size = (self.lr / (1 - self.beta1 ** self.steps)) * -1
        denominator = self.exp_avg_sq.sqrt()
        denominator.div_((1 - self.beta2 ** self.steps) ** 0.5).add_(self.eps)
        self.values.addcdiv_(self.exp_avg, denominator, value=step_size)
