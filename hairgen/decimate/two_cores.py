"""Decimation on two cores: both libraries are single-threaded, so from `FROM_FACES` faces on
the mesh is cut in two parts decimated at once, one in a forked helper process, and the strip
where they meet is decimated by a last pass over the joined mesh. The helper then stays open
for the deviation report, which it samples while the stage carries (part, u, v) over.
"""

from __future__ import annotations

import numpy as np

from hairgen import heap
from hairgen.decimate.crown import crown_estimate, thin_crown
from hairgen.decimate.meshes import Decimated, Full, extent, prepare, sampled_area2
from hairgen.errors import BuildError
from hairgen.mesh import CAP
from hairgen.processes import may_fork

# From this many faces the library runs on two parts at once, one in a forked process; each
# part gets this much of its share of the faces, so that the last pass has the cut's full-
# resolution strip to decimate (two faces per cut edge a side, about 2 % at 1M -> 50k).
FROM_FACES = 300_000
_PART_SHARE = 1.03
# The crown's part also thins and stitches the crown before its library run, so it gives this
# fraction of all faces to the other part and both finish together.
_CROWN_PART_HANDICAP = 0.015


def decimate_in_parts(full: Full, budget: int, target: int, run,
                      parallel: bool = True) -> tuple[Decimated, Helper, int]:
    """`run` (a method) on two parts of the mesh at once, then on the strip where they meet.

    The libraries are single-threaded and hold global state, so the second core takes one part
    in a forked process. The shell is cut across the strands into a part with the crown,
    thinned there (for `budget`, see thin_crown), and the rest, so that both have about as
    many faces; another mesh at the median of its faces' centroids along the longest side of
    its bounding box. Each part keeps its whole border, the cut too, as the libraries keep
    every border; its target is its share of `target` by area, a little more, so that a last
    pass over the joined mesh brings it to `target`, decimating the strip along the cut -- now
    interior, and the cheapest collapses left. The same result
    with parallel False (one part after the other): no process can be forked from a daemonic
    pool worker. Returns the decimated mesh, the helper (still open, for the deviation report;
    the caller closes it) and the number of crown vertices dropped.
    """
    X = full.X
    a, b, c = full.cols
    if full.part is not None:
        # Along the strands, root to tip (v on the cap, 1 + v on the back), the part with the
        # crown taking what its thinning will remove on top of half the faces, less its
        # handicap.
        along = np.where(full.part == CAP, full.v, 1.0 + full.v)
        key = along[a] + along[b] + along[c]
        split = (len(key) + crown_estimate(full)) // 2 - round(_CROWN_PART_HANDICAP * len(key))
        first = key <= np.partition(key, split)[split]
    else:
        axis = int(np.argmax(extent(X)))
        centre = X[a, axis] + X[b, axis] + X[c, axis]
        first = centre > np.median(centre)
    shares = [sampled_area2(full.X, full.F, first), sampled_area2(full.X, full.F, ~first)]
    targets = [max(1, round(_PART_SHARE * target * s / sum(shares))) for s in shares]
    helper = Helper(_decimate_part, (run, full, first, budget, targets[0]), full, parallel)
    try:
        results = [None, _decimate_part(run, full, ~first, None, targets[1])]
        results[0] = helper.result()
    except BaseException:
        helper.close()
        raise

    # Join: the cut's vertices are in both parts, unmoved.
    index = np.full(len(X), -1, np.int64)
    points, orig = [], []
    count = 0
    for r, _, _ in results:
        fresh = index[r.orig] < 0
        index[r.orig[fresh]] = count + np.arange(int(fresh.sum()))
        count += int(fresh.sum())
        points.append(r.points[fresh])
        orig.append(r.orig[fresh])
    points, orig = np.concatenate(points), np.concatenate(orig)
    owner = np.full(len(X), -1, np.int64)
    for r, keep, _ in results:
        if not np.array_equal(points[index[r.orig]], r.points):
            raise BuildError("decimate: the two halves of the hair, decimated on two cores, "
                             "disagree where they meet (the library moved the cut)")
        owner[keep] = index[r.orig][r.owner]
    dropped, stand_in = results[0][2]
    owner[dropped] = owner[stand_in]
    faces = np.concatenate([index[r.orig][r.faces] for r, _, _ in results])
    joined = Decimated(points, faces, orig, owner, sum(r.undone for r, _, _ in results))
    if target < len(faces):
        try:
            again = run(joined.prepared(full.normals, full.part is not None), target)
        except BaseException:
            helper.close()
            raise
        joined = joined.then(again)
    return joined, helper, len(dropped)


def _decimate_part(run, full: Full, rows: np.ndarray, crown_budget: int | None,
                   target: int):
    """`run` on the full mesh's faces selected by `rows`, first thinning the crown there if
    crown_budget is given (and the crown lies wholly in the part). Returns (the decimated part,
    with orig in full-mesh ids and owner over the part's vertices; the part's vertices, full-mesh
    ids; (crown vertices dropped, the kept ones standing in for them))."""
    crown = None if crown_budget is None else thin_crown(full, crown_budget)
    if crown is not None and np.any(crown.touch & ~rows):
        crown = None
    part = prepare(full, crown, rows, whole=False)
    dropped = np.zeros(0, np.int64) if crown is None else np.flatnonzero(crown.drop)
    stand_in = dropped if crown is None else crown.stand_in[dropped]
    result = run(part, target) if target < len(part.faces) else Decimated.identity(part)
    return result, part.keep, (dropped, stand_in)


class Helper:
    """The second core: a forked process that runs a first task given at its start, then the
    tasks sent to it, one at a time -- or, where no process should be forked, the same calls
    made here when their result is asked for. Tasks are plain functions; the later ones get
    `context` (shared by the fork, not sent) as first argument. Results are the same either
    way, so outputs do not depend on where a build ran.

    Forked where `processes.may_fork` allows it: fork exists, this process is not a daemonic
    pool worker (which may not have children), and no other Python thread runs (a fork keeps
    the locks other threads hold but not the threads, e.g. in a threaded Dask worker) -- where
    one does, a warning names it. numba's threads, made fork-safe by hairgen.jit, and the
    libraries are imported before the fork.
    """

    def __init__(self, fn, args, context, parallel: bool = True):
        self.context = context
        self.pending = (fn, args)
        self.child = None
        self.busy = False  # a task sent whose result has not been read
        self.ahead_of = 0  # results of `ahead` tasks to drop before the next one's
        if parallel and may_fork("decimation's second core"):
            import multiprocessing

            ctx = multiprocessing.get_context("fork")
            self.conn, theirs = ctx.Pipe()
            self.child = ctx.Process(target=_helper_main, args=(theirs, fn, args, context),
                                     name="hairgen-decimate", daemon=True)
            self.child.start()
            theirs.close()
            self.busy = True

    def submit(self, fn, *args):
        """Start fn(context, *args) (after the task before it has been collected; `ahead`
        tasks need not be)."""
        if self.child is None:
            self.pending = (fn, (self.context,) + args)
        else:
            self.conn.send((fn, args))
            self.busy = True

    def ahead(self, fn, *args):
        """Start fn(context, *args) for what it leaves in the helper's context (a cache a later
        task reads), on the helper's core while this one goes on; its result, and its error,
        are dropped. Where nothing was forked, nothing is done: the later task makes the cache
        itself."""
        if self.child is not None:
            self.conn.send((fn, args))
            self.busy = True
            self.ahead_of += 1

    def result(self):
        """The last task's result; its error raised as a BuildError."""
        if self.child is None:
            fn, args = self.pending
            ok, value = _outcome(fn, args)
            if not ok:
                raise BuildError(value)
            return value
        try:
            for _ in range(self.ahead_of):  # in the order sent
                self.conn.recv()
            self.ahead_of = 0
            ok, value = self.conn.recv()
            self.busy = False
        except EOFError:
            self.child.join()
            raise BuildError("decimate: the helper process died (exit code "
                             f"{self.child.exitcode})") from None
        if not ok:
            raise BuildError(value)
        return value

    def close(self):
        """Stop the helper. An idle one is told to end and not waited for: its exit (unmapping
        a copy of this process's memory) takes a few hundredths of a second the build need not
        spend, and multiprocessing reaps it when the next helper starts. One still at a task
        (the stage failed here meanwhile) is terminated."""
        if self.child is None:
            return
        if self.busy:
            self.child.terminate()
        else:
            try:
                self.conn.send(None)
            except OSError:
                pass
        self.conn.close()
        if self.busy:
            self.child.join()


def _outcome(fn, args) -> tuple[bool, object]:
    """(True, fn(*args)) or (False, the message of the error it raised)."""
    try:
        return True, fn(*args)
    except Exception as exc:  # noqa: BLE001 -- the caller raises it as a BuildError
        return False, (str(exc) if isinstance(exc, BuildError)
                       else f"decimate: {type(exc).__name__}: {exc}")


def _helper_main(conn, fn, args, context):
    """Body of the helper process: the first task, then tasks from the pipe until None."""
    try:
        task = (fn, args)
        while task is not None:
            conn.send(_outcome(*task))
            # what the task freed (a library run's working memory) goes back to the system
            # while this process waits, idle, beside the build's next peaks
            heap.trim()
            task = conn.recv()
            if task is not None:
                task = (task[0], (context,) + tuple(task[1]))
    except (EOFError, OSError, KeyboardInterrupt):
        pass
    finally:
        conn.close()
