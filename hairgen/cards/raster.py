"""The card textures' compiled passes (`cards.textures`, whose docstring gives the formulas):
strand points projected into their texture's card space, the segments splatted into the
atlas's texels, and the front strand's values shaded into bytes; the first two with a plain
numpy twin (`cards.reference`) that the tests hold them to.

The q-th projected point is point q_point[q] of the strands; texture t's members are
tex_members[t]..tex_members[t + 1] and member j's points q_member[j]..q_member[j + 1].
"""

from __future__ import annotations

import math

import numpy as np

from hairgen import noise
from hairgen.bake.texset import color
from hairgen.bake.texset.color import srgb_byte, streak, texel_color
from hairgen.jit import Kernel, prange, threads
from hairgen.noise import noise_at

__all__ = ["STEP", "dilate", "lanes", "project", "shade", "splat"]

# the longest step (texels) a strand segment is walked in when splatted
STEP = 2.0


def _project_kernel(points, rows, tex_members, q_member, q_point, centre, across, normal,
                    half_width, along, qa, ql, qd, qhw, qt):
    """qa, ql, qd, qhw[q]: across, along (m from the root row), depth and the card's half
    width at the q-th point, on its texture's card rows rows[t, 0]..rows[t, 1]; qt[q] its arc
    length from its strand's root over the strand's length (each member a whole strand)."""
    for t in prange(rows.shape[0]):
        ra, rb = rows[t, 0], rows[t, 1]
        for j in range(tex_members[t], tex_members[t + 1]):
            run = 0.0
            for q in range(q_member[j], q_member[j + 1]):
                if q > q_member[j]:
                    a, b = q_point[q - 1], q_point[q]
                    run += math.sqrt((points[b, 0] - points[a, 0]) ** 2
                                     + (points[b, 1] - points[a, 1]) ** 2
                                     + (points[b, 2] - points[a, 2]) ** 2)
                qt[q] = run
            for q in range(q_member[j], q_member[j + 1]):
                qt[q] = qt[q] / run if run > 0.0 else 0.0
                p = q_point[q]
                best, bi, bf = np.inf, ra, 0.0
                for i in range(ra, max(rb - 1, ra + 1)):
                    k = min(i + 1, rb - 1)
                    e0, e1, e2 = (centre[k, 0] - centre[i, 0], centre[k, 1] - centre[i, 1],
                                  centre[k, 2] - centre[i, 2])
                    r0, r1, r2 = (points[p, 0] - centre[i, 0], points[p, 1] - centre[i, 1],
                                  points[p, 2] - centre[i, 2])
                    ee = e0 * e0 + e1 * e1 + e2 * e2
                    raw = (r0 * e0 + r1 * e1 + r2 * e2) / ee if ee > 0.0 else 0.0
                    f = min(max(raw, 0.0), 1.0)
                    d = (r0 - f * e0) ** 2 + (r1 - f * e1) ** 2 + (r2 - f * e2) ** 2
                    if d < best:
                        best, bi = d, i
                        # past the root or the tip row the centre line runs on straight
                        bf = raw if ((i == ra and raw < 0.0) or (k == rb - 1 and raw > 1.0)) \
                            else f
                k = min(bi + 1, rb - 1)
                r0 = points[p, 0] - (centre[bi, 0] + bf * (centre[k, 0] - centre[bi, 0]))
                r1 = points[p, 1] - (centre[bi, 1] + bf * (centre[k, 1] - centre[bi, 1]))
                r2 = points[p, 2] - (centre[bi, 2] + bf * (centre[k, 2] - centre[bi, 2]))
                a0 = across[bi, 0] + bf * (across[k, 0] - across[bi, 0])
                a1 = across[bi, 1] + bf * (across[k, 1] - across[bi, 1])
                a2 = across[bi, 2] + bf * (across[k, 2] - across[bi, 2])
                n0 = normal[bi, 0] + bf * (normal[k, 0] - normal[bi, 0])
                n1 = normal[bi, 1] + bf * (normal[k, 1] - normal[bi, 1])
                n2 = normal[bi, 2] + bf * (normal[k, 2] - normal[bi, 2])
                la = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
                ln = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
                qa[q] = (r0 * a0 + r1 * a1 + r2 * a2) / la
                qd[q] = (r0 * n0 + r1 * n1 + r2 * n2) / ln
                ql[q] = along[bi] + bf * (along[k] - along[bi]) - along[ra]
                qhw[q] = max(half_width[bi] + min(max(bf, 0.0), 1.0) * (half_width[k]
                                                                        - half_width[bi]),
                             1e-9)


def _splat_kernel(boxes, length, tex_members, q_member, qa, ql, qd, qhw, widths, step,
                  order, lane_start, sums, front, best_q, best_f):
    """sums[r, c] += each step's area share on texel (r, c); front, best_q, best_f: the
    greatest depth of a step on it, its segment's first q and the step's fraction along it;
    each lane l draws the textures order[lane_start[l]:lane_start[l + 1]]."""
    for lane in prange(lane_start.shape[0] - 1):
        for i in range(lane_start[lane], lane_start[lane + 1]):
            _splat_texture(order[i], boxes, length, tex_members, q_member, qa, ql, qd, qhw,
                           widths, step, sums, front, best_q, best_f)


def _splat_texture(t, boxes, length, tex_members, q_member, qa, ql, qd, qhw, widths, step,
                   sums, front, best_q, best_f):
    """Texture t's strands splatted on its box (`_splat_kernel`), drawn in buffers of the box's
    own (rows of the atlas's are pages apart, and each strand runs the box's length)."""
    x0, y0, x1, y1 = boxes[t, 0], boxes[t, 1], boxes[t, 2], boxes[t, 3]
    w, h = x1 - x0, y1 - y0
    box_sums = np.zeros((h, w), np.float32)
    box_front = np.full((h, w), -np.inf)
    box_q = np.full((h, w), -1, np.int32)
    box_f = np.zeros((h, w), np.float32)
    for j in range(tex_members[t], tex_members[t + 1]):
        for q in range(q_member[j], q_member[j + 1] - 1):
            xa = x0 + (0.5 + 0.5 * qa[q] / qhw[q]) * w
            xb = x0 + (0.5 + 0.5 * qa[q + 1] / qhw[q + 1]) * w
            ya = y1 - ql[q] / length[t] * h
            yb = y1 - ql[q + 1] / length[t] * h
            dx, dy = xb - xa, yb - ya
            span = math.sqrt(dx * dx + dy * dy)
            if span == 0.0:
                continue
            steps = max(1, int(math.ceil(span / step)))
            sx_a, sx_b = w / (2.0 * qhw[q]), w / (2.0 * qhw[q + 1])
            sy = h / length[t]
            for s in range(steps):
                f = (s + 0.5) / steps
                xm, ym = xa + f * dx, ya + f * dy
                sx = sx_a + f * (sx_b - sx_a)
                wid = (widths[q] + f * (widths[q + 1] - widths[q])) * (
                    abs(dy) * sx + abs(dx) * sy) / span
                bx = abs(dx) / steps + wid * abs(dy) / span
                by = abs(dy) / steps + wid * abs(dx) / span
                share = (span / steps) * wid / (bx * by)
                depth = qd[q] + f * (qd[q + 1] - qd[q])
                left, right, top, bottom = xm - 0.5 * bx, xm + 0.5 * bx, ym - 0.5 * by, \
                    ym + 0.5 * by
                for r in range(max(int(math.floor(top)), y0),
                               min(int(math.ceil(bottom)), y1)):
                    oy = min(r + 1.0, bottom) - max(float(r), top)
                    if oy <= 0.0:
                        continue
                    for c in range(max(int(math.floor(left)), x0),
                                   min(int(math.ceil(right)), x1)):
                        ox = min(c + 1.0, right) - max(float(c), left)
                        if ox <= 0.0:
                            continue
                        box_sums[r - y0, c - x0] += share * ox * oy
                        if depth > box_front[r - y0, c - x0]:
                            box_front[r - y0, c - x0] = depth
                            box_q[r - y0, c - x0], box_f[r - y0, c - x0] = q, f
    sums[y0:y1, x0:x1] = box_sums
    front[y0:y1, x0:x1] = box_front
    best_q[y0:y1, x0:x1] = box_q
    best_f[y0:y1, x0:x1] = box_f


def _shade_kernel(boxes, order, lane_start, best_q, best_f, front, lo, scale, q_point, q_strand,
                  qa, ql, qd, qt, s, colors, m, sx, sy, ids, value, offset_z, perm, gx, gy, gz,
                  half_over_bound, steps, guess, rgba, planes):
    """At each texel u of a texture's box with a strand (best_q[u] >= 0, flat ids of the
    (n, n) atlas): rgba[u, :3] its colour and planes[:, u] its root, id, depth and tangent (3),
    the box's rows top down; a texel whose front step (q, f and depth) is the texel's above or
    to its left, as most are, takes its values, which are the same. Lane l shades the boxes
    order[lane_start[l]:lane_start[l + 1]]."""
    n = int(math.sqrt(best_q.shape[0]) + 0.5)
    for lane in prange(lane_start.shape[0] - 1):
        for i in range(lane_start[lane], lane_start[lane + 1]):
            x0, y0, x1, y1 = (boxes[order[i], 0], boxes[order[i], 1], boxes[order[i], 2],
                              boxes[order[i], 3])
            for r in range(y0, y1):
                for c in range(x0, x1):
                    u = r * n + c
                    q = best_q[u]
                    if q < 0:
                        continue
                    v = -1
                    if r > y0 and best_q[u - n] == q and best_f[u - n] == best_f[u] \
                            and front[u - n] == front[u]:
                        v = u - n
                    elif c > x0 and best_q[u - 1] == q and best_f[u - 1] == best_f[u] \
                            and front[u - 1] == front[u]:
                        v = u - 1
                    if v >= 0:
                        for j in range(3):
                            rgba[u, j] = rgba[v, j]
                        for j in range(planes.shape[0]):
                            planes[j, u] = planes[j, v]
                    else:
                        _shade_texel(u, best_q, best_f, front, lo, scale, q_point, q_strand, qa,
                                     ql, qd, qt, s, colors, m, sx, sy, ids, value, offset_z,
                                     perm, gx, gy, gz, half_over_bound, steps, guess, rgba,
                                     planes)


def _shade_texel(t, best_q, best_f, front, lo, scale, q_point, q_strand, qa, ql, qd, qt,
                 s, colors, m, sx, sy, ids, value, offset_z, perm, gx, gy, gz,
                 half_over_bound, steps, guess, rgba, planes):
    """rgba[t, :3] the colour and planes[:, t] the root, id, depth and tangent (3) of texel t's
    front step."""
    q = best_q[t]
    f = best_f[t]
    p, k = q_point[q], q_strand[q]
    root = qt[q] + f * (qt[q + 1] - qt[q])
    xi = 0.0
    if value != 0.0:
        xi = streak(sx[k], sy[k], s[p] + f * (s[p + 1] - s[p]), offset_z, perm, gx, gy,
                    gz, half_over_bound)
    texel_color(root, xi, colors, k, m, value, steps, guess, rgba, t)
    planes[0, t] = np.uint8(math.floor(255.0 * root + 0.5))
    planes[1, t] = ids[k]
    planes[2, t] = np.uint8(math.floor((front[t] - lo) * scale + 0.5))
    t0, t1, t2 = qa[q + 1] - qa[q], ql[q + 1] - ql[q], qd[q + 1] - qd[q]
    norm = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    if norm > 0.0:
        t0, t1, t2 = t0 / norm, t1 / norm, t2 / norm
    planes[3, t] = np.uint8(math.floor(127.5 * (1.0 + t0) + 0.5))
    planes[4, t] = np.uint8(math.floor(127.5 * (1.0 + t1) + 0.5))
    planes[5, t] = np.uint8(math.floor(127.5 * (1.0 + t2) + 0.5))


def _dilate_kernel(boxes, pad, order, lane_start, inside, rgba, planes):
    """`_dilate_cell` of each texture, lane l those of order[lane_start[l]:lane_start[l + 1]]."""
    for lane in prange(lane_start.shape[0] - 1):
        for i in range(lane_start[lane], lane_start[lane + 1]):
            _dilate_cell(order[i], boxes, pad, inside, rgba, planes)


def _dilate_cell(t, boxes, pad, inside, rgba, planes):
    """Every texel of texture t's cell (its box and pad texels round it, within the atlas) that
    is not inside takes the values (rgba (n, n, 4) but its alpha, planes (k, n, n)) of the
    inside texel of the cell that a
    breadth-first search from all of them at once (8 neighbours, a fixed order) reaches it
    from: the chessboard-nearest, ties by scan order (as `bake.raster.fill_outside`)."""
    n = inside.shape[0]
    x0, y0 = max(boxes[t, 0] - pad, 0), max(boxes[t, 1] - pad, 0)
    x1, y1 = min(boxes[t, 2] + pad, n), min(boxes[t, 3] + pad, n)
    w = x1 - x0
    queue = np.empty((y1 - y0) * w, np.int64)
    reached = np.zeros((y1 - y0, w), np.bool_)
    tail = 0
    for r in range(y0, y1):
        for c in range(x0, x1):
            if inside[r, c]:
                reached[r - y0, c - x0] = True
                # a texel with every neighbour in the cell inside would reach none: not queued
                edge = False
                for rr in range(max(r - 1, y0), min(r + 2, y1)):
                    for cc in range(max(c - 1, x0), min(c + 2, x1)):
                        edge = edge or not inside[rr, cc]
                if edge:
                    queue[tail] = (r - y0) * w + (c - x0)
                    tail += 1
    head = 0
    while head < tail:
        u = queue[head]
        head += 1
        r, c = u // w, u % w
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rr, cc = r + dr, c + dc
                if 0 <= rr < y1 - y0 and 0 <= cc < w and not reached[rr, cc]:
                    reached[rr, cc] = True
                    for j in range(3):
                        rgba[y0 + rr, x0 + cc, j] = rgba[y0 + r, x0 + c, j]
                    for j in range(planes.shape[0]):
                        planes[j, y0 + rr, x0 + cc] = planes[j, y0 + r, x0 + c]
                    queue[tail] = rr * w + cc
                    tail += 1


_dilate = Kernel(_dilate_kernel, helpers=(_dilate_cell,), parallel=True, nogil=True)
_project = Kernel(_project_kernel, parallel=True, nogil=True)
_splat = Kernel(_splat_kernel, helpers=(_splat_texture,), parallel=True, nogil=True)
_shade = Kernel(_shade_kernel, helpers=(_shade_texel, streak, texel_color, srgb_byte, noise_at),
                inline=(streak, texel_color, srgb_byte, noise_at), parallel=True, nogil=True)


def lanes(work: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(order (T,), lane_start (L + 1,)) int64: the T jobs of `work` (T,) dealt to one lane per
    thread, greatest first to the least loaded lane (their boxes are disjoint, so the lanes
    give the same bytes however many there are), a lane's jobs in ascending order."""
    count = max(1, min(threads(), len(work)))
    load, lane = np.zeros(count), np.zeros(len(work), np.int64)
    for t in np.argsort(-np.asarray(work, float), kind="stable"):
        lane[t] = int(np.argmin(load))
        load[lane[t]] += work[t]
    order = np.argsort(lane, kind="stable").astype(np.int64)
    return order, np.concatenate([[0], np.cumsum(np.bincount(lane, minlength=count))]).astype(
        np.int64)


def project(points, rows, tex_members, q_member, q_point, stack):
    """(qa, ql, qd, qhw, qt) (Q,) float64: each q's across, along, depth and half width in its
    texture's card space (metres) and its arc-length fraction along its strand; stack: the
    levels' row arrays stacked by name."""
    out = [np.empty(len(q_point)) for _ in range(5)]
    _project(points, rows, tex_members, q_member, q_point, stack["centre"], stack["across"],
             stack["normal"], stack["half_width"], stack["along"], *out)
    return tuple(out)


def splat(boxes, length, tex_members, q_member, qa, ql, qd, qhw, widths, n: int):
    """(sums (n, n) float32, front (n, n) float64, best_q (n, n) int32 (−1: no strand),
    best_f (n, n) float32) of every texture's strands on its box (T, 4) [x0, y0, x1, y1]."""
    sums, front = np.zeros((n, n), np.float32), np.full((n, n), -np.inf)
    best_q, best_f = np.full((n, n), -1, np.int32), np.zeros((n, n), np.float32)
    boxes = np.ascontiguousarray(boxes, np.int64)
    # a texture's steps: its points, and its members' lengths in texels over the step
    points = q_member[tex_members[1:]] - q_member[tex_members[:-1]]
    work = points + np.diff(tex_members) * (boxes[:, 3] - boxes[:, 1]) / STEP
    _splat(boxes, np.ascontiguousarray(length, np.float64), tex_members, q_member, qa, ql, qd,
           qhw, widths, STEP, *lanes(work), sums, front, best_q, best_f)
    return sums, front, best_q, best_f


def dilate(boxes, pad: int, inside: np.ndarray, rgba: np.ndarray, planes: np.ndarray) -> None:
    """rgba (n, n, 4) (its RGB) and planes (k, n, n) uint8 dilated in place past the texels
    inside (n, n) over each texture's cell (`_dilate_kernel`)."""
    boxes = np.ascontiguousarray(boxes, np.int64)
    area = (boxes[:, 2] - boxes[:, 0] + 2 * pad) * (boxes[:, 3] - boxes[:, 1] + 2 * pad)
    _dilate(boxes, int(pad), *lanes(area), np.ascontiguousarray(inside), rgba, planes)


def shade(boxes, best_q, best_f, front, lo, hi, q_point, q_strand, qa, ql, qd, qt, palette):
    """(rgba (n², 4), planes (6, n²)) uint8: at the texels of boxes (T, 4) with a strand
    (best_q >= 0) RGB (sRGB, alpha left 0), and root, id, depth (lo → 0, hi → 255), tangent
    (3); zero elsewhere."""
    rgba, planes = np.zeros((best_q.size, 4), np.uint8), np.zeros((6, best_q.size), np.uint8)
    boxes = np.ascontiguousarray(boxes, np.int64)
    _shade(boxes, *lanes((boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])),
           best_q.reshape(-1), best_f.reshape(-1), front.reshape(-1), float(lo),
           255.0 / (hi - lo) if hi > lo else 0.0, q_point, q_strand, qa, ql, qd, qt,
           palette.s, palette.colors, palette.m, palette.sx, palette.sy, palette.ids,
           palette.value, palette.offset_z, noise.TABLE, noise.GX, noise.GY, noise.GZ,
           noise.HALF_OVER_BOUND, color.SRGB_STEPS, color.SRGB_GUESS, rgba, planes)
    return rgba, planes
