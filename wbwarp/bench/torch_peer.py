"""The same lap in PyTorch (roll + scatter_add), timed on the same device (issue 12's peer).

cellbedform scheme, nearest landing, clamp: creep with ``torch.roll`` neighbours, then
every cell's grain added at ``x + round(L)`` with ``scatter_add_``. Checked against the
numpy reference on a small case before timing. Skipped with a note when torch (or, for
a CUDA device, torch's CUDA) is missing.
"""

from __future__ import annotations

import time

import numpy as np

from .. import reference
from ..params import ModelOptions, ModelParams


def _step(torch, h, L0: float, b: float, D: float, Q: float):
    """One lap of (M, ny, nx) heights ``h`` in torch."""
    m, ny, nx = h.shape
    xp, xm = torch.roll(h, -1, 2), torch.roll(h, 1, 2)
    nn = xp + xm + torch.roll(h, -1, 1) + torch.roll(h, 1, 1)
    nnn = torch.roll(xp, -1, 1) + torch.roll(xp, 1, 1) + torch.roll(xm, -1, 1) + torch.roll(xm, 1, 1)
    u = h + D * (-h + nn / 6.0 + nnn / 12.0)
    jump = torch.clamp(L0 + b * u, min=0.0)
    x = torch.arange(nx, device=h.device, dtype=h.dtype)
    dest = torch.remainder(torch.round(x + jump), nx).to(torch.int64)
    rows = torch.arange(m * ny, device=h.device, dtype=torch.int64).view(m, ny, 1) * nx
    out = (u - Q).reshape(-1)
    out.scatter_add_(0, (rows + dest).reshape(-1), torch.full_like(out, Q))
    return out.view(m, ny, nx)


def time_torch_step(shape: tuple[int, int, int], dtype: str, device: str, seconds: float = 0.5) -> dict:
    """Site-updates per second of the torch lap on ``shape``, or a note why it was skipped."""
    try:
        import torch
    except ImportError:
        return {"skipped": "torch is not installed"}
    tdev = "cuda:" + device.split(":")[1] if device.startswith("cuda") else "cpu"
    if tdev != "cpu" and not torch.cuda.is_available():
        return {"skipped": "torch has no CUDA here"}
    L0, b, D, Q = 350.0, 50.0, 1.2, 0.2
    rng = np.random.default_rng(0)
    small = rng.normal(0, 0.5, size=(2, 3, 64))
    params = ModelParams.broadcast(2, L0=30.0, b=5.0, D=D, Q=Q)
    check = _step(torch, torch.tensor(small, device=tdev, dtype=torch.float64), 30.0, 5.0, D, Q).cpu().numpy()
    error = float(np.abs(check - reference.step(small, params, ModelOptions())).max())
    tdtype = torch.float32 if dtype == "float32" else torch.float64
    h = torch.tensor(rng.normal(0, 0.5, size=shape), device=tdev, dtype=tdtype)

    def sync() -> None:
        if tdev != "cpu":
            torch.cuda.synchronize()

    for _ in range(3):
        h = _step(torch, h, L0, b, D, Q)
    sync()
    steps, elapsed = 0, 0.0
    t0 = time.perf_counter()
    while elapsed < seconds:
        for _ in range(5):
            h = _step(torch, h, L0, b, D, Q)
        steps += 5
        sync()
        elapsed = time.perf_counter() - t0
    return {"shape": list(shape), "dtype": dtype, "torch": torch.__version__, "steps": steps, "seconds": elapsed,
            "site_updates_per_s": int(np.prod(shape)) * steps / elapsed, "max_error_vs_reference_mm": error}
