"""The networks in torch: forward pass and analytic Jacobian for Levenberg-Marquardt.

The layout of the weight vector is ``arch.Arch``'s; this module adds the torch side only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from twomass_estimators.neural.arch import Arch

__all__ = ["Net", "NetSpec"]


@dataclass(frozen=True)
class NetSpec(Arch):
    """An ``Arch`` that can also run in torch."""

    def _hidden(self, theta: torch.Tensor, X: torch.Tensor) -> tuple[torch.Tensor,
                                                                     torch.Tensor]:
        h, d = self.h, self.d
        W1 = theta[: h * d].reshape(h, d)
        b1 = theta[h * d: h * d + h]
        v = theta[h * d + h: h * d + 2 * h]
        H = torch.tanh(X @ W1.T + b1)
        y = H @ v + theta[h * d + 2 * h]
        if self.n_direct:
            y = y + X @ theta[h * d + 2 * h + 1:]
        return H, y

    def forward(self, theta: torch.Tensor, X: torch.Tensor) -> torch.Tensor:
        """Outputs y [N] for normalised inputs X [N, d]."""
        return self._hidden(theta, X)[1]

    def jacobian(self, theta: torch.Tensor, X: torch.Tensor) -> tuple[torch.Tensor,
                                                                      torch.Tensor]:
        """(y [N], transposed Jacobian dy/dtheta [size, N]); analytic, rows contiguous."""
        h, d = self.h, self.d
        H, y = self._hidden(theta, X)
        v = theta[h * d + h: h * d + 2 * h]
        Gt = ((1.0 - H * H) * v).T.contiguous()  # [h, N]: dy/da_j, a_j = net input of unit j
        Xt = X.T.contiguous()
        n = X.shape[0]
        J = torch.empty(self.size, n, dtype=X.dtype)
        if h:
            torch.mul(Gt[:, None, :], Xt[None, :, :], out=J[: h * d].view(h, d, n))
            J[h * d: h * d + h] = Gt
            J[h * d + h: h * d + 2 * h] = H.T
        J[h * d + 2 * h] = 1.0
        if self.n_direct:
            J[h * d + 2 * h + 1:] = Xt
        return y, J


class Net(torch.nn.Module):
    """A spec and its weights as a torch module, for use outside the trainer."""

    def __init__(self, spec: NetSpec, theta: np.ndarray, mask: np.ndarray | None = None) -> None:
        """Hold ``theta`` (zeroed where ``mask`` is 0) as one parameter vector."""
        super().__init__()
        self.spec = spec
        m = np.ones(spec.size) if mask is None else np.asarray(mask, dtype=float)
        self.mask: torch.Tensor
        self.register_buffer("mask", torch.tensor(m, dtype=torch.float64))
        self.theta = torch.nn.Parameter(torch.tensor(np.asarray(theta) * m,
                                                     dtype=torch.float64))

    def forward(self, X: torch.Tensor) -> torch.Tensor:
        """Normalised outputs for normalised inputs X [N, d]."""
        return self.spec.forward(self.theta * self.mask, X)
