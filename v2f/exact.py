"""Arithmetic that gives the same bits on every CPU: libm's scalar functions elementwise, and a small network's
forward pass with its sums in a fixed order.

numpy's float64 `exp`, `log`, `log1p`, `arctan2` and array powers dispatch to SIMD kernels (AVX-512's among them)
whose last bits differ from one CPU feature set to the next, as do BLAS products (OpenBLAS picks a kernel per CPU)
and torch's CPU kernels. What feeds a command or a decision goes through these instead (docs/twin.md lists where).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np


def _elementwise(function: Callable[[float], float]) -> Callable[[np.ndarray], np.ndarray]:
    def apply(values) -> np.ndarray:
        array = np.asarray(values, float)
        flat = np.fromiter((function(v) for v in array.ravel().tolist()), float, array.size)
        return flat.reshape(array.shape)

    apply.__doc__ = f"math.{function.__name__} on every element (float64)."
    return apply


exp = _elementwise(math.exp)
log = _elementwise(math.log)
log1p = _elementwise(math.log1p)
cbrt = _elementwise(math.cbrt)
cos = _elementwise(math.cos)
sin = _elementwise(math.sin)


def row_dot(x: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """x @ weights for an (n, k) array and a k-vector, summed over k in a fixed order."""
    x, weights = np.asarray(x, float), np.asarray(weights, float)
    total = np.zeros(x.shape[:-1])
    for k in range(x.shape[-1]):
        total = total + x[..., k] * weights[k]
    return total


def weighted_gram(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """x.T @ y for (n, k) and (n, m) arrays, summed over the rows in order (no BLAS)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    return (x[:, :, None] * y[:, None, :]).sum(axis=0)


def solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with a @ x = b (a square, b a vector), by Gaussian elimination with partial pivoting in elementwise steps:
    LAPACK's answer to rounding, with the same bits on every CPU. Raises ValueError for a singular `a`."""
    m = np.column_stack([np.asarray(a, float), np.asarray(b, float)])
    n = len(m)
    for j in range(n):
        pivot = j + int(np.argmax(np.abs(m[j:, j])))
        if m[pivot, j] == 0.0:
            raise ValueError("exact.solve: singular matrix")
        if pivot != j:
            m[[j, pivot]] = m[[pivot, j]]
        below = m[j + 1 :, j] / m[j, j]
        m[j + 1 :] = m[j + 1 :] - below[:, None] * m[j]
    x = np.zeros(n)
    for j in range(n - 1, -1, -1):
        x[j] = (m[j, n] - math.fsum(m[j, j + 1 : n] * x[j + 1 :])) / m[j, j]
    return x


def mlp_forward(layers: Sequence[tuple[np.ndarray, np.ndarray]], x: np.ndarray) -> np.ndarray:
    """A linear-SiLU-...-linear network (torch's nn.Linear weights: (out, in), biases: (out,)) on rows `x` (n, in),
    in float64: each product summed over its inputs in order, SiLU through libm's exp."""
    h = np.asarray(x, float)
    for index, (weight, bias) in enumerate(layers):
        weight = np.asarray(weight, float)
        out = np.broadcast_to(np.asarray(bias, float), (*h.shape[:-1], weight.shape[0])).copy()
        for k in range(weight.shape[1]):
            out = out + h[..., k : k + 1] * weight[:, k]
        h = out if index == len(layers) - 1 else out / (1.0 + exp(-out))
    return h


def torch_layers(sequential) -> list[tuple[np.ndarray, np.ndarray]]:
    """The (weight, bias) pairs of a torch nn.Sequential of Linear and SiLU modules, as float64 arrays."""
    return [
        (m.weight.detach().double().numpy().copy(), m.bias.detach().double().numpy().copy())
        for m in sequential
        if hasattr(m, "weight")
    ]
