"""Rprop over one flat gradient buffer: torch's update, bit for bit, at a fraction of the calls.

Rprop (Riedmiller & Braun, "A direct adaptive method for faster backpropagation learning:
the RPROP algorithm", ICNN 1993), in the variant ``torch.optim.Rprop`` implements (no weight
backtracking: where the gradient changed sign the step size shrinks and the gradient is
zeroed for this step and the next comparison).  LCNFQ's fit takes some thousand Rprop steps
per training run on four small weight tensors, so the optimiser's per-step Python overhead
(four passes of about ten ops, three boolean-mask assignments each) and the one-off import
that constructing the first ``torch.optim`` optimiser triggers are a sizeable share of the
training time.  :class:`FlatRprop` keeps the gradients of all parameters in *one* buffer
(each ``param.grad`` is a view of it, so autograd accumulates straight into it) and updates
step sizes and memory in one pass of elementwise ops over that buffer.

Written by hand for that reason, and it performs exactly the elementwise operations of
torch's single-tensor (CPU default) Rprop step in the same order, so the floats are the same
(``tests/test_rprop.py`` checks it against ``torch.optim.Rprop`` bit for bit): the sign of
``grad * prev``; the factor ``etaplus``/``etaminus``/1 where that sign is >0/<0/0 (a NaN
sign stays NaN, as in torch); ``step_size * factor`` clamped to the step-size range; the
gradient zeroed where the factor is ``etaminus``; ``param -= sign(grad) * step_size``;
``prev = grad``.  Only dense, real, same-dtype, same-device parameters are supported.
"""

from __future__ import annotations

from collections.abc import Iterable

import torch

__all__ = ["FlatRprop"]


class FlatRprop:
    """Rprop with torch's defaults (etas 0.5, 1.2; step sizes 1e-6 .. 50) on a flat buffer.

    Use it as an optimiser: :meth:`zero_grad`, ``loss.backward()``, :meth:`step`.  It
    replaces each parameter's ``.grad`` with a view of its own buffer; keep it that way (do
    not set the grads to None between steps).
    """

    def __init__(
        self,
        params: Iterable[torch.nn.Parameter],
        lr: float = 0.01,
        etas: tuple[float, float] = (0.5, 1.2),
        step_sizes: tuple[float, float] = (1e-6, 50.0),
    ) -> None:
        self.params = [p for p in params if p.requires_grad]
        if not self.params:
            raise ValueError("FlatRprop needs at least one parameter")
        first = self.params[0]
        for p in self.params:
            if p.dtype != first.dtype or p.device != first.device:
                raise ValueError("FlatRprop needs parameters of one dtype on one device")
            if p.is_sparse or p.is_complex():
                raise ValueError("FlatRprop supports dense real parameters only")
        if not 0.0 < etas[0] < 1.0 < etas[1]:
            raise ValueError("Rprop needs 0 < etaminus < 1 < etaplus")
        self.etaminus, self.etaplus = float(etas[0]), float(etas[1])
        self.step_min, self.step_max = float(step_sizes[0]), float(step_sizes[1])
        sizes = [p.numel() for p in self.params]
        total = sum(sizes)
        dt, dev = first.dtype, first.device
        self.grad = torch.zeros(total, dtype=dt, device=dev)
        self.prev = torch.zeros(total, dtype=dt, device=dev)
        self.step_size = torch.full((total,), float(lr), dtype=dt, device=dev)
        self._grad_views: list[torch.Tensor] = []
        off = 0
        for p, n in zip(self.params, sizes, strict=True):
            view = self.grad[off : off + n].view_as(p)
            if p.grad is not None:
                view.copy_(p.grad)
            p.grad = view
            self._grad_views.append(view)
            off += n
        self.steps = 0

    def zero_grad(self) -> None:
        """Zero the gradient buffer (in place: the params' grads stay its views)."""
        self._rebind()
        self.grad.zero_()

    def _rebind(self) -> None:
        # Should anything have replaced a param's .grad, take its values back into the buffer.
        for p, view in zip(self.params, self._grad_views, strict=True):
            if p.grad is not view:
                if p.grad is None:
                    view.zero_()
                else:
                    view.copy_(p.grad)
                p.grad = view

    @torch.no_grad()
    def step(self) -> None:
        """One Rprop step on every parameter (the update of the module docstring)."""
        self._rebind()
        self.steps += 1
        sign = self.grad.mul(self.prev).sign()
        factor = torch.where(sign.gt(0), self.etaplus, sign)
        factor = torch.where(factor.lt(0), self.etaminus, factor)
        factor = torch.where(factor.eq(0), 1.0, factor)
        self.step_size.mul_(factor).clamp_(self.step_min, self.step_max)
        grad = torch.where(factor.eq(self.etaminus), 0.0, self.grad)
        update = grad.sign().mul_(self.step_size)
        off = 0
        for p in self.params:
            n = p.numel()
            p.sub_(update[off : off + n].view_as(p))
            off += n
        self.prev.copy_(grad)
