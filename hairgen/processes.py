"""Child processes: the one way hairgen starts a program beside a build and talks to it.

A child is a program of its own (`python -P -m hairgen.<module>`, this process's Python), not a
multiprocessing child: 'spawn' re-imports the caller's main module (a script without a
`__main__` guard would run again in the child; code read from stdin cannot be re-imported at
all), a daemonic pool worker may not start multiprocessing children, and a fresh program
inherits none of this process's threads (numba's pool) or GL state.

- `child_env()`: the one environment builder, so every child imports the hairgen and the
  libraries this process runs (a worktree, an editable or a plain install, a host application's
  own paths).
- `Child`: starts the program; `close` (and leaving its `with` block, however it is left:
  an exception, KeyboardInterrupt) kills and reaps it. Its `conn` is a
  `multiprocessing.connection.Connection` over a socket pair on the child's stdin: messages are
  pickles, trusted, since both ends are hairgen's own; `receive` waits for one within a timeout.
  The child's stdout and stderr go to a file, whose last line says why it failed.
- `parent()`: the child's side: its start-up (Ctrl-C left to the parent, niceness, death with
  the parent) and its Connection.
- `may_fork()`: the rule of a forked helper process (no other thread running), said out loud.

It imports nothing of hairgen, so that a child or a front end may start with it cheaply.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import tempfile
from multiprocessing.connection import Connection

ROOT = os.path.dirname(os.path.dirname(os.path.realpath(__file__)))  # holds this hairgen
_LOG_TAIL = 4096  # bytes of a child's log read for its last line


def child_env(extra: dict[str, str] | None = None) -> dict[str, str]:
    """This process's environment, `extra` set on top, and PYTHONPATH: the folder holding this
    hairgen first, then this process's sys.path (absolute; the working directory's '' left
    out, as `-P` leaves it out)."""
    paths = [ROOT] + [os.path.abspath(p) for p in sys.path if isinstance(p, str) and p]
    return {**os.environ, **(extra or {}), "PYTHONPATH": os.pathsep.join(dict.fromkeys(paths))}


def module_argv(module: str, *args) -> list[str]:
    """The command line of `python -m module args...` with this Python; -P keeps the working
    directory off the child's sys.path (a stray numpy.py there must not shadow numpy)."""
    return [sys.executable, "-P", "-m", module, *map(str, args)]


class Child:
    """A program running beside this process, killed and reaped by `close` or on leaving `with`.

        with Child(module_argv("hairgen.uv.atlas_worker", folder)) as child:
            child.send(job)
            answer = child.receive(timeout)   # TimeoutError, or EOFError where it ended

    argv: its command line (`module_argv`); env: variables set on top of `child_env()`'s;
    connect: a Connection to it on its stdin (`conn`; else its stdin is /dev/null); log: a
    binary file its stdout and stderr go to (default: a temporary file of its own, read by
    `last_line`); own_group: a process group (and session) of its own, so that Ctrl-C at the
    terminal does not reach it and `kill` ends what it started too. Raises OSError where no
    process can be started.
    """

    def __init__(self, argv: list[str], *, env: dict[str, str] | None = None,
                 connect: bool = True, log=None, own_group: bool = False):
        self.own_group = own_group
        self._killed = False
        self._owner = os.getpid()  # a forked copy of this object is not the child's owner
        self._log = tempfile.TemporaryFile(prefix="hairgen-child-") if log is None else log
        self._own_log = log is None
        ours, theirs = socket.socketpair() if connect else (None, None)
        try:
            self.process = subprocess.Popen(
                argv, stdin=subprocess.DEVNULL if theirs is None else theirs.fileno(),
                stdout=self._log, stderr=self._log, env=child_env(env), close_fds=True,
                start_new_session=own_group)
        except BaseException:
            if ours is not None:
                ours.close()
            self._close_log()
            raise
        finally:
            if theirs is not None:
                theirs.close()
        self.conn = None if ours is None else Connection(ours.detach())

    @property
    def pid(self) -> int:
        return self.process.pid

    @property
    def owned(self) -> bool:
        """Whether this process started the child. A forked copy of a Child (`hairgen serve`
        lends its preview worker to its builds' children) may talk to it but leaves its end
        to the owner: `kill` and `close` do nothing there."""
        return os.getpid() == self._owner

    def alive(self) -> bool:
        return self.process.poll() is None

    def send(self, message) -> None:
        """Send one message; OSError (BrokenPipeError) where the child has gone."""
        self.conn.send(message)

    def send_bytes(self, buffer) -> None:
        """Send one message of raw bytes straight from `buffer` (bytes, or a 1-D buffer of
        bytes such as a numpy array's `view(np.uint8)`: no pickled copy of it is made);
        OSError where the child has gone."""
        self.conn.send_bytes(buffer)

    def receive(self, timeout: float | None = None):
        """The child's next message, waiting at most `timeout` seconds (None: for ever) for it
        to begin; TimeoutError where none came, EOFError where the child closed its end."""
        if not self.conn.poll(timeout):
            raise TimeoutError(f"no message within {timeout:g} s")
        return self.conn.recv()

    def receive_bytes(self, timeout: float | None = None) -> bytes:
        """The child's next message of raw bytes (its `send_bytes`), as `receive` waits."""
        if not self.conn.poll(timeout):
            raise TimeoutError(f"no message within {timeout:g} s")
        return self.conn.recv_bytes()

    def wait(self, timeout: float | None = None) -> int | None:
        """Its exit status once it has ended, waiting at most `timeout` seconds; None where it
        is still running. A negative status: killed by that signal."""
        try:
            return self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            return None

    def ending(self, timeout: float = 1.0) -> str:
        """How it ended, in words ("exited with status 3", "was killed by SIGSEGV"), waiting at
        most `timeout` seconds; "stopped answering" where it is still running."""
        code = self.wait(timeout)
        if code is None:
            return "stopped answering"
        if code < 0:
            return f"was killed by {signal_name(-code)}"
        return f"exited with status {code}"

    def last_line(self) -> str:
        """The last non-empty line the child wrote to its stdout or stderr ('' where none)."""
        try:
            self._log.flush()
            self._log.seek(max(0, os.fstat(self._log.fileno()).st_size - _LOG_TAIL))
            lines = self._log.read().decode("utf-8", "replace").strip().splitlines()
        except (OSError, ValueError):
            return ""
        return lines[-1].strip() if lines else ""

    def signal(self, sig: int) -> None:
        """Send `sig` to the child (to its group, where it has one of its own)."""
        try:
            if self.own_group:
                os.killpg(self.process.pid, sig)
            else:
                self.process.send_signal(sig)  # (nothing, once it has been reaped)
        except (ProcessLookupError, PermissionError):
            pass

    def kill(self) -> None:
        """Kill it (SIGKILL) and shut the connection, without waiting: a thread of this process
        blocked sending to it or receiving from it returns at once with an error."""
        if self._killed or not self.owned:
            return
        self._killed = True  # once: a second poll would reap a child `close` should not
        self.signal(signal.SIGKILL)
        if self.conn is not None and not self.conn.closed:
            try:
                with socket.socket(fileno=os.dup(self.conn.fileno())) as peer:
                    peer.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass

    def close(self, reap: bool = True) -> None:
        """Kill the child and reap it; safe to call twice. reap False: killed but not waited
        for, only for a process that exits next (its end hands the child to init, which reaps
        it), since a killed child's exit (unmapping its memory) still takes a few hundredths of
        a second."""
        if not self.owned:
            return
        self.kill()
        if reap:
            self.process.wait()
        if self.conn is not None:
            self.conn.close()
        self._close_log()

    def _close_log(self) -> None:
        if self._own_log and not self._log.closed:
            self._log.close()

    def __enter__(self) -> "Child":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def signal_name(number: int) -> str:
    """The name of signal `number` ("SIGSEGV"), or "unknown"."""
    try:
        return signal.Signals(number).name
    except ValueError:
        return "unknown"


def parent(*, nice: int = 0, die_with_parent: bool = False) -> Connection:
    """In a `Child`'s program: its start-up, then its Connection to the parent (and stdin
    /dev/null from here on).

    Ctrl-C is the parent's to handle (the child ignores SIGINT and is killed by the parent).
    nice: yield this much of the CPU to the parent's own work. die_with_parent (Linux): be
    killed when the parent ends, however it ends (even by SIGKILL), so that no child outlives
    it and writes where a rerun is writing; a child whose parent has already ended exits.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if die_with_parent:
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL, 0, 0, 0)  # PDEATHSIG
        except (OSError, AttributeError):
            pass
        if os.getppid() == 1:  # the parent ended before the request was made
            raise SystemExit(0)
    if nice:
        try:
            os.nice(nice)
        except OSError:
            pass
    conn = Connection(os.dup(0))
    null = os.open(os.devnull, os.O_RDONLY)
    os.dup2(null, 0)
    os.close(null)
    return conn


def may_fork(what: str) -> bool:
    """Whether this process may fork a helper process for `what`: fork exists, it is not a
    daemonic multiprocessing worker (which may not have children), and no other Python thread
    runs (a fork copies the locks other threads hold, not the threads). Where another thread
    runs, a RuntimeWarning names it and the work is done here instead, on one core."""
    import multiprocessing
    import threading

    if "fork" not in multiprocessing.get_all_start_methods() \
            or multiprocessing.current_process().daemon:
        return False
    others = [t.name for t in threading.enumerate() if t is not threading.current_thread()]
    if others:
        import warnings

        warnings.warn(f"{what} runs on one core, not forked: other threads are running "
                      f"({', '.join(others)})", RuntimeWarning, stacklevel=3)
        return False
    return True
