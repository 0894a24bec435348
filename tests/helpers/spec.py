"""SPEC §1-§3 written out a second time, from the SPEC's text and not from hairgen's modules,
for tests to hold hairgen's values against. Design frame (z up); u, v are (n,) arrays, results
(n, 3) float64 metres. Only RenderMan's noise() itself is hairgen's (its reference version,
`hairgen.noise.noise_reference`, which tests/test_noise.py checks on its own)."""

from __future__ import annotations

import numpy as np

from hairgen.noise import noise_reference

TAU = 2 * np.pi


def _stack(x, y, z, n):
    return np.stack([np.broadcast_to(np.asarray(c, float), (n,)) for c in (x, y, z)], axis=1)


def cap(u, v, R):
    """SPEC §1 cap: P, dPdu, dPdv, N at (u, v)."""
    u, v = np.asarray(u, float), np.asarray(v, float)
    n = len(u)
    s, c = np.sin(np.pi * v / 2), np.cos(np.pi * v / 2)
    P = R * _stack(s * np.cos(TAU * u), s * np.sin(TAU * u), c, n)
    dPdu = TAU * R * _stack(-s * np.sin(TAU * u), s * np.cos(TAU * u), 0.0, n)
    dPdv = (np.pi * R / 2) * _stack(c * np.cos(TAU * u), c * np.sin(TAU * u), -s, n)
    # Unit outward normal: away from the centre (at the pole, where dPdu vanishes, +z).
    N = P / R
    return P, dPdu, dPdv, N


def back(u, v, R, H):
    """SPEC §1 back (u in [0, 1/2], v = 0 at the joint): P, dPdu, dPdv, N."""
    u, v = np.asarray(u, float), np.asarray(v, float)
    n = len(u)
    P = _stack(R * np.cos(TAU * u), R * np.sin(TAU * u), -H * v, n)
    dPdu = TAU * R * _stack(-np.sin(TAU * u), np.cos(TAU * u), 0.0, n)
    dPdv = _stack(0.0, 0.0, -H, n)
    N = _stack(np.cos(TAU * u), np.sin(TAU * u), 0.0, n)
    return P, dPdu, dPdv, N


def noise_1f(points_over_r, noise_cfg, offsets):
    """SPEC §2: amp · Σ_o g(noise(freq·2^o·P/R + offset_o)) / 2^o, (n,)."""
    total = np.zeros(len(points_over_r))
    for o in range(noise_cfg.octaves):
        x = noise_reference(noise_cfg.freq * 2.0**o * points_over_r + offsets[o])
        if noise_cfg.turbulence:
            x = np.abs(2 * x - 1)
        elif noise_cfg.signed:
            x = 2 * x - 1
        total += x / 2.0**o
    return noise_cfg.amp * total


def displacement(part, u, v, disp, R, H, offsets):
    """SPEC §2: D = P_v - P = α·(dPdv [flow] + V_w + N·noise_1/f(P)) on part "cap" or "back",
    (n, 3); disp is the config's `displacement` section."""
    P, dPdu, dPdv, N = cap(u, v, R) if part == "cap" else back(u, v, R, H)
    along_n = sum((np.sin(TAU * v * t.freq) * t.amp for t in disp.waves), np.zeros(len(u)))
    along_n = along_n + sum((np.sin(TAU * u * t.freq) * t.amp for t in disp.locks), 0.0)
    sway = sum((np.sin(TAU * v * t.freq) * t.amp for t in disp.sway), np.zeros(len(u)))
    if disp.noise.amp != 0:
        along_n = along_n + noise_1f(P / R, disp.noise, offsets)
    d = along_n[:, None] * N + sway[:, None] * dPdu + (dPdv if disp.flow else 0.0)
    return disp.alpha * d


def ease(t):
    """The weld's C¹ weight (SPEC §3) at t = distance / blend in [0, 1]: 1 at the joint, 0 at
    the band's edge, zero slope at both (the cubic Hermite step, 1 - (3t² - 2t³))."""
    t = np.clip(t, 0.0, 1.0)
    return 1 - (3 * t**2 - 2 * t**3)
