"""The networks in torch, for training: eq. 11's forward pass and its analytic Jacobian.

The layout of the weight vector (parts, shapes, where CF's direct weights sit) is
``arch.Arch``'s, read through ``Arch.slices``; pruned connections are the zeros that
``lm`` keeps out of every step. This is the only torch evaluation of eq. 11; the numpy
one is ``arch.forward``, and a test checks the two agree on random weights and masks.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from twomass_estimators.neural.arch import Arch

__all__ = ["NetSpec"]


@dataclass(frozen=True)
class NetSpec(Arch):
    """An ``Arch`` that can also run in torch."""

    def _hidden(self, theta: torch.Tensor, X: torch.Tensor) -> tuple[torch.Tensor,
                                                                     torch.Tensor]:
        """(hidden outputs H [N, h], outputs y [N]) for normalised inputs X [N, d]."""
        s = self.slices
        W1 = theta[s["W1"]].reshape(self.h, self.d)
        # Eq. 11: y = v tanh(W1 x + b1) + b2 (+ Wd x for CF and linear).
        H = torch.tanh(X @ W1.T + theta[s["b1"]])
        y = H @ theta[s["v"]] + theta[s["b2"]]
        if self.n_direct:
            y = y + X @ theta[s["Wd"]]
        return H, y

    def forward(self, theta: torch.Tensor, X: torch.Tensor) -> torch.Tensor:
        """Outputs y [N] for normalised inputs X [N, d]."""
        return self._hidden(theta, X)[1]

    def jacobian(self, theta: torch.Tensor, X: torch.Tensor) -> tuple[torch.Tensor,
                                                                      torch.Tensor]:
        """(y [N], transposed Jacobian dy/dtheta [size, N]); analytic, rows contiguous."""
        s = self.slices
        h, d = self.h, self.d
        H, y = self._hidden(theta, X)
        Gt = ((1.0 - H * H) * theta[s["v"]]).T.contiguous()  # [h, N]: dy/da_j, a = W1 x + b1
        Xt = X.T.contiguous()
        n = X.shape[0]
        J = torch.empty(self.size, n, dtype=X.dtype)
        if h:
            torch.mul(Gt[:, None, :], Xt[None, :, :], out=J[s["W1"]].view(h, d, n))
            J[s["b1"]] = Gt
            J[s["v"]] = H.T
        J[s["b2"]] = 1.0
        if self.n_direct:
            J[s["Wd"]] = Xt
        return y, J
