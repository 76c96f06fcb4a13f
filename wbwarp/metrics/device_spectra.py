"""Spectral costs on the Warp device: the batch's cut profiles never leave it.

The host path (:class:`~wbwarp.metrics.objectives.MultiTargetObjective` with pyFFTW)
stays the reference. Here the same costs are computed where the simulation runs:

1. the cut row of every member is written, as float64, into a zero-padded
   ``(M_pad, N_pad)`` device buffer (:meth:`wbwarp.simulation.Simulation.cut_profiles_into`);
2. the spectrum bins a cost needs are a **direct DFT as one batched matrix product**,
   ``F (2 K_pad, M_pad) = W (2 K_pad, N_pad) @ Z^T``, with ``W`` the rows
   ``cos(2 pi k_j x / N)`` then ``sin(2 pi k_j x / N)`` of the K bins used (all
   ``nx // 2 + 1`` for ``direct``/``weighted``, the band's bins for ``band``/``logpsd``),
   computed once on the host in float64 from ``k x mod N`` (exact integer reduction)
   and kept on the device; the product runs as Warp tile matmuls (cuBLASDx on CUDA, the
   scalar tile path on the CPU, so CI runs this very code);
3. one thread per member sums the cost over the K bins in a fixed order
   (deterministic, no atomics) and adds ``weight * cost`` of each target lap in target
   order, as the host does.

Why not ``wp.tile_fft``: on the CPU it handles non-power-of-two sizes only up to 4096
points (nx = 4450 raises), so CI could not run the device code path; on CUDA it needs a
cuFFTDx build for 4450 = 2 x 5^2 x 89 in float64 and the whole row in one block's
registers. The DFT costs O(K N) per member instead of O(N log N), but it runs on the
tensor cores at matrix-product rates and, for the band objectives, only the band's bins
are computed. ``benchmarks/NOTES.md`` has the measurements.

Centring: the host removes each row's mean before the FFT, which changes bin 0 only
(to rounding noise, ~1e-13 of the profile's scale). Here bin 0 of the centred profile is
taken as exactly 0 (the row is not re-centred), and bins k >= 1 use the uncentred
profile, whose DFT differs from the centred one's by the mean times rounding. The costs
agree with pyFFTW's to about 1e-12 relative in float64 (tested at 1e-9).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import warp as wp

from .objectives import MultiTargetObjective

#: Tile of the DFT product: TILE_K spectrum rows x TILE_M members, TILE_N points per step.
TILE_K = 64
TILE_M = 64
TILE_N = 32

def _round_up(n: int, tile: int) -> int:
    return -(-n // tile) * tile


def padded_shape(members: int, nx: int) -> tuple[int, int]:
    """Shape ``(M_pad, N_pad)`` of the float64 profile buffer the DFT reads."""
    return _round_up(members, TILE_M), _round_up(nx, TILE_N)


def twiddles(bins: np.ndarray, nx: int) -> np.ndarray:
    """``W (2 K_pad, N_pad)``: cos rows then sin rows of ``exp(-2 pi i k x / nx)`` for ``bins``.

    Zero beyond ``len(bins)`` rows and ``nx`` columns; phases reduced exactly as
    ``(k * x) mod nx`` in integers before the float64 cosine and sine. The rows of bin 0
    are zero too: the costs compare the spectrum of the mean-removed profile, whose
    bin 0 is 0.
    """
    k_pad = _round_up(len(bins), TILE_K)
    n_pad = _round_up(nx, TILE_N)
    phase = (np.asarray(bins, dtype=np.int64)[:, None] * np.arange(nx, dtype=np.int64)[None, :]) % nx
    angle = 2.0 * np.pi * phase / nx
    w = np.zeros((2 * k_pad, n_pad))
    w[: len(bins), :nx] = np.cos(angle)
    w[k_pad : k_pad + len(bins), :nx] = np.sin(angle)
    dc = np.flatnonzero(np.asarray(bins) == 0)
    w[dc] = 0.0
    w[k_pad + dc] = 0.0
    return w


@functools.cache
def _dft_kernel() -> wp.Kernel:
    @wp.kernel(module="unique")
    def dft_product(w: wp.array2d(dtype=wp.float64), z: wp.array2d(dtype=wp.float64), steps: int,
                    f: wp.array2d(dtype=wp.float64)):
        """One (TILE_K x TILE_M) block of F = W @ Z^T, summed over ``steps`` chunks of TILE_N points."""
        bk, bm = wp.tid()
        acc = wp.tile_zeros(shape=(TILE_K, TILE_M), dtype=wp.float64)
        for t in range(steps):
            wt = wp.tile_load(w, shape=(TILE_K, TILE_N), offset=(bk * TILE_K, t * TILE_N))
            zt = wp.tile_load(z, shape=(TILE_M, TILE_N), offset=(bm * TILE_M, t * TILE_N))
            wp.tile_matmul(wt, wp.tile_transpose(zt), acc)
        wp.tile_store(f, acc, offset=(bk * TILE_K, bm * TILE_M))

    return dft_product


@wp.kernel(module="unique")
def _bin_costs(f: wp.array2d(dtype=wp.float64), k_pad: int, n_bins: int, reference: wp.array(dtype=wp.float64),
               bin_weight: wp.array(dtype=wp.float64), dx_m: wp.float64, log_floor: wp.float64, use_log: int,
               target_weight: wp.float64, first: int, cost: wp.array(dtype=wp.float64)):
    """cost[m] (+)= target_weight * sum_j bin_weight[j] * (reference[j] - g(|F_j,m| dx_m))^2, j in order.

    ``g`` is the identity, or ``log10(s^2 + log_floor)`` when ``use_log`` (``reference``
    then holds the measured log power).
    """
    m = wp.tid()
    acc = wp.float64(0.0)
    for j in range(n_bins):
        re = f[j, m]
        im = f[k_pad + j, m]
        s = wp.sqrt(re * re + im * im) * dx_m
        if use_log != 0:
            s = wp.log10(s * s + log_floor)
        d = s - reference[j]
        acc = acc + bin_weight[j] * (d * d)
    part = target_weight * acc
    if first != 0:
        cost[m] = part
    else:
        cost[m] = cost[m] + part


@dataclass
class _DeviceTerm:
    """One target lap's cost on the device: its bins' twiddles and weights."""

    lap: int
    weight: float
    n_bins: int
    k_pad: int
    w: wp.array
    reference: wp.array
    bin_weight: wp.array
    log_floor: float
    use_log: bool


class DeviceCosts:
    """The costs of a :class:`MultiTargetObjective`, computed on a Warp device.

    ``profiles`` maps each target lap to the float64 ``(M_pad, N_pad)`` buffer of cut
    profiles (:func:`padded_shape`); :meth:`costs` returns the M costs as a host array
    (the only data that crosses to the host).
    """

    def __init__(self, objective: MultiTargetObjective, nx: int, device: str) -> None:
        self.objective = objective
        self.nx = int(nx)
        self.device = device
        self.dx_m = objective.dx_mm / 1000.0
        self._terms: list[_DeviceTerm] = []
        for t in objective.spectral_terms():
            w = twiddles(t.bins, self.nx)
            log_floor = t.log_floor if t.log_floor is not None else 0.0
            reference = t.reference if t.log_floor is None else np.log10(t.reference ** 2 + log_floor)
            self._terms.append(_DeviceTerm(
                t.lap, t.weight, len(t.bins), w.shape[0] // 2,
                wp.array(w, dtype=wp.float64, device=device),
                wp.array(np.ascontiguousarray(reference, dtype=np.float64), dtype=wp.float64, device=device),
                wp.array(np.ascontiguousarray(t.bin_weights, dtype=np.float64), dtype=wp.float64, device=device),
                float(log_floor), t.log_floor is not None))
        self._spectra: dict[tuple[int, int], wp.array] = {}
        self._cost: dict[int, tuple[wp.array, wp.array | None]] = {}

    @property
    def laps(self) -> tuple[int, ...]:
        return self.objective.laps

    def profile_buffer(self, members: int) -> wp.array:
        """A zeroed float64 buffer for the cut profiles of ``members`` members."""
        return wp.zeros(padded_shape(members, self.nx), dtype=wp.float64, device=self.device)

    def _buffers(self, k_pad: int, m_pad: int) -> wp.array:
        key = (k_pad, m_pad)
        if key not in self._spectra:
            self._spectra[key] = wp.empty((2 * k_pad, m_pad), dtype=wp.float64, device=self.device)
        return self._spectra[key]

    def _cost_buffers(self, m_pad: int) -> tuple[wp.array, wp.array | None]:
        if m_pad not in self._cost:
            dev = wp.zeros(m_pad, dtype=wp.float64, device=self.device)
            host = wp.zeros(m_pad, dtype=wp.float64, device="cpu", pinned=True) if wp.get_device(self.device).is_cuda else None
            self._cost[m_pad] = (dev, host)
        return self._cost[m_pad]

    def queue_costs(self, profiles: dict[int, wp.array]) -> wp.array:
        """Queue the cost launches; returns the device cost buffer (M_pad,)."""
        kernel = _dft_kernel()
        m_pad, n_pad = next(iter(profiles.values())).shape
        cost, _ = self._cost_buffers(m_pad)
        for i, term in enumerate(self._terms):
            z = profiles[term.lap]
            f = self._buffers(term.k_pad, m_pad)
            wp.launch_tiled(kernel, dim=(2 * term.k_pad // TILE_K, m_pad // TILE_M),
                            inputs=[term.w, z, n_pad // TILE_N, f], block_dim=64, device=self.device)
            wp.launch(_bin_costs, dim=m_pad,
                      inputs=[f, term.k_pad, term.n_bins, term.reference, term.bin_weight, self.dx_m, term.log_floor,
                              int(term.use_log), term.weight, int(i == 0), cost], device=self.device)
        return cost

    def costs(self, profiles: dict[int, wp.array], members: int) -> np.ndarray:
        """The costs (members,) of the profiles at every target lap, copied to the host."""
        cost = self.queue_costs(profiles)
        _, host = self._cost_buffers(cost.shape[0])
        if host is None:
            return cost.numpy()[:members].copy()
        wp.copy(host, cost)
        wp.synchronize_device(self.device)
        return host.numpy()[:members].copy()
