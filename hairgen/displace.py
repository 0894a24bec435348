"""The paper's displacement (§3), SPEC §2:

    V_w = Σ_i N·sin(2πv·a_i)·b_i + Σ_j N·sin(2πu·c_j)·d_j + Σ_k dPdu·sin(2πv·e_k)·f_k
    P_v = P + α·(dPdv + V_w + N·noise_1/f(P))

Everything here returns the displacement D = P_v − P, so that the weld can blend displacements
rather than points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hairgen import noise, shell
from hairgen.surfaces import Frame, Grid


@dataclass(frozen=True)
class Field:
    """Displacements (metres) of a Grid's samples: cap (C, S, 3), back (B + 1, S/2 + 1, 3),
    crown (S, 3) the cap's limit at v = 0."""

    cap: np.ndarray
    back: np.ndarray
    crown: np.ndarray


def displacement(frame: Frame, u, v, cfg, radius: float, offsets: np.ndarray) -> np.ndarray:
    """D = α·(dPdv [if cfg.flow] + V_w + N·noise_1/f(P)), shape of frame.P (`shell.displaced`).

    u, v broadcast against frame.P[..., 0]; cfg is `config.Displacement`; offsets (octaves, 3)
    are the noise's per-octave lattice offsets. The noise is evaluated on the undisplaced point
    in units of R (SPEC §2), so a scaled config keeps its look.
    """
    # The sine sums are separable (waves and sway depend on v only, locks on u only): evaluate
    # them on u and v as given and let broadcasting spread them over the grid.
    u, v = np.asarray(u, float), np.asarray(v, float)
    shape = frame.P.shape[:-1]
    along = np.broadcast_to(shell.sines(shell.terms(cfg.waves), v)
                            + shell.sines(shell.terms(cfg.locks), u), shape)
    sway = shell.sines(shell.terms(cfg.sway), v)
    f = tuple(frame.P[..., k] for k in range(3)) + tuple(frame.dPdu[..., k] for k in range(3)) \
        + tuple(frame.dPdv[..., k] for k in range(3)) + tuple(frame.N[..., k] for k in range(3))
    d = shell.displaced(f, along, sway, _noise_term(frame.P, cfg.noise, radius, offsets),
                        cfg.alpha, cfg.flow, bool(cfg.sway))
    out = np.empty(shape + (3,))
    for k in range(3):
        out[..., k] = d[k]
    return out


def _noise_term(points: np.ndarray, cfg, radius: float, offsets: np.ndarray):
    if cfg.amp == 0.0:
        return 0.0
    flat = points.reshape(-1, 3) / radius
    value = noise.fractal(flat, cfg.amp, cfg.freq, cfg.octaves, cfg.signed, cfg.turbulence,
                          offsets)
    return value.reshape(points.shape[:-1])


def displace(grid: Grid, cfg, rng: np.random.Generator) -> Field:
    """Displace every sample of the grid (`config.Displacement`; rng seeds the noise offsets)."""
    offsets = noise.octave_offsets(rng, cfg.noise.octaves)
    r = grid.radius
    return Field(
        cap=displacement(grid.cap, grid.cap_u[None, :], grid.cap_v[:, None], cfg, r, offsets),
        back=displacement(grid.back, grid.back_u[None, :], grid.back_v[:, None], cfg, r, offsets),
        crown=displacement(grid.crown, grid.cap_u, 0.0, cfg, r, offsets),
    )
