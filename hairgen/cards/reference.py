"""Plain numpy twins of `cards.raster`'s compiled passes, which the tests hold them to: the
same formulas (`cards.textures`' docstring), every segment or step of a texture at once."""

from __future__ import annotations

import numpy as np

from hairgen.cards.raster import STEP

__all__ = ["project_reference", "splat_reference"]


def project_reference(points, rows, tex_members, q_member, q_point, stack):
    """numpy twin of `project`, every segment of a card at once."""
    centre, across, normal = stack["centre"], stack["across"], stack["normal"]
    half_width, along = stack["half_width"], stack["along"]
    out = [np.empty(len(q_point)) for _ in range(5)]
    step = np.zeros(len(q_point))
    step[1:] = np.linalg.norm(np.diff(points[q_point], axis=0), axis=1)
    starts = q_member[:-1][np.diff(q_member) > 0]
    step[starts] = 0.0
    run = np.cumsum(step)
    runs = np.diff(q_member)
    run -= np.repeat(run[q_member[:-1]] if len(q_point) else run[:0], runs)
    total = np.repeat(run[q_member[1:] - 1] if len(q_point) else run[:0], runs)
    out[4][:] = np.where(total > 0.0, run / np.where(total > 0.0, total, 1.0), 0.0)
    for t, (ra, rb) in enumerate(rows):
        q = np.arange(q_member[tex_members[t]], q_member[tex_members[t + 1]])
        if not len(q):
            continue
        i = np.arange(ra, max(rb - 1, ra + 1))
        k = np.minimum(i + 1, rb - 1)
        e = centre[k] - centre[i]  # (s, 3)
        r = points[q_point[q]][:, None, :] - centre[i][None]  # (m, s, 3)
        ee = (e * e).sum(axis=1)
        raw = np.where(ee > 0.0, (r * e).sum(axis=2) / np.where(ee > 0.0, ee, 1.0), 0.0)
        f = np.clip(raw, 0.0, 1.0)
        d = ((r - f[:, :, None] * e) ** 2).sum(axis=2)
        at = np.argmin(d, axis=1)
        bi, bk = i[at], k[at]
        fr, fc = raw[np.arange(len(q)), at], f[np.arange(len(q)), at]
        ends = ((bi == ra) & (fr < 0.0)) | ((bk == rb - 1) & (fr > 1.0))
        bf = np.where(ends, fr, fc)[:, None]
        rel = points[q_point[q]] - (centre[bi] + bf * (centre[bk] - centre[bi]))
        a = across[bi] + bf * (across[bk] - across[bi])
        nn = normal[bi] + bf * (normal[bk] - normal[bi])
        out[0][q] = (rel * a).sum(axis=1) / np.linalg.norm(a, axis=1)
        out[2][q] = (rel * nn).sum(axis=1) / np.linalg.norm(nn, axis=1)
        bf = bf[:, 0]
        out[1][q] = along[bi] + bf * (along[bk] - along[bi]) - along[ra]
        out[3][q] = np.maximum(half_width[bi] + np.clip(bf, 0.0, 1.0) * (half_width[bk]
                                                                         - half_width[bi]),
                               1e-9)
    return tuple(out)


def splat_reference(boxes, length, tex_members, q_member, qa, ql, qd, qhw, widths, n: int):
    """numpy twin of `splat`: every step's box on every texel it may overlap at once, the
    front taken by the greatest depth, ties to the first in the kernel's order."""
    sums, front = np.zeros(n * n, np.float32), np.full(n * n, -np.inf)
    best_q, best_f = np.full(n * n, -1, np.int32), np.zeros(n * n, np.float32)
    order_base = 0
    for t, (x0, y0, x1, y1) in enumerate(np.asarray(boxes, np.int64)):
        w, h = x1 - x0, y1 - y0
        first = [np.arange(q_member[j], q_member[j + 1] - 1)
                 for j in range(tex_members[t], tex_members[t + 1])]
        q = np.concatenate(first) if first else np.zeros(0, np.int64)
        xa = x0 + (0.5 + 0.5 * qa[q] / qhw[q]) * w
        xb = x0 + (0.5 + 0.5 * qa[q + 1] / qhw[q + 1]) * w
        ya, yb = y1 - ql[q] / length[t] * h, y1 - ql[q + 1] / length[t] * h
        dx, dy = xb - xa, yb - ya
        span = np.sqrt(dx * dx + dy * dy)
        keep = span > 0.0
        q, xa, ya, dx, dy, span = q[keep], xa[keep], ya[keep], dx[keep], dy[keep], span[keep]
        steps = np.maximum(1, np.ceil(span / STEP)).astype(np.int64)
        seg = np.repeat(np.arange(len(q)), steps)
        s = np.arange(len(seg)) - np.repeat(np.cumsum(steps) - steps, steps)
        f = (s + 0.5) / steps[seg]
        qs, dxs, dys, sp, st = q[seg], dx[seg], dy[seg], span[seg], steps[seg]
        xm, ym = xa[seg] + f * dxs, ya[seg] + f * dys
        sx_a, sx_b = w / (2.0 * qhw[qs]), w / (2.0 * qhw[qs + 1])
        sx, sy = sx_a + f * (sx_b - sx_a), h / length[t]
        wid = (widths[qs] + f * (widths[qs + 1] - widths[qs])) * (
            np.abs(dys) * sx + np.abs(dxs) * sy) / sp
        bx = np.abs(dxs) / st + wid * np.abs(dys) / sp
        by = np.abs(dys) / st + wid * np.abs(dxs) / sp
        share = (sp / st) * wid / (bx * by)
        depth = qd[qs] + f * (qd[qs + 1] - qd[qs])
        left, right, top, bottom = xm - 0.5 * bx, xm + 0.5 * bx, ym - 0.5 * by, ym + 0.5 * by
        r0, c0 = np.floor(top).astype(np.int64), np.floor(left).astype(np.int64)
        tall = int(np.max(np.ceil(bottom) - r0, initial=1))
        wide = int(np.max(np.ceil(right) - c0, initial=1))
        hits = []
        for dr in range(tall):
            for dc in range(wide):
                r, c = r0 + dr, c0 + dc
                oy = np.minimum(r + 1.0, bottom) - np.maximum(r, top)
                ox = np.minimum(c + 1.0, right) - np.maximum(c, left)
                ok = (r >= y0) & (r < y1) & (c >= x0) & (c < x1) & (oy > 0.0) & (ox > 0.0)
                i = np.flatnonzero(ok)
                hits.append((r[i] * n + c[i], share[i] * ox[i] * oy[i], depth[i], qs[i], f[i],
                             order_base + i * tall * wide + dr * wide + dc))
        texel, value, dep, qq, ff, order = (np.concatenate(x) for x in zip(*hits))
        order_base += len(seg) * tall * wide
        np.add.at(sums, texel, value)
        pick = np.lexsort((order, -dep, texel))
        texel, dep, qq, ff = texel[pick], dep[pick], qq[pick], ff[pick]
        head = np.ones(len(texel), bool)
        head[1:] = texel[1:] != texel[:-1]
        front[texel[head]], best_q[texel[head]], best_f[texel[head]] = dep[head], qq[head], \
            ff[head]
    return (sums.reshape(n, n), front.reshape(n, n), best_q.reshape(n, n),
            best_f.reshape(n, n))
