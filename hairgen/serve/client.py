"""The client's side of `hairgen serve` (a `hairgen build` handing its build over), and what both
sides share: the socket's place, its privacy check, the fingerprint and the messages."""

from __future__ import annotations

import json
import os
import signal
import socket
import stat
import sys
from pathlib import Path

from hairgen.version import __version__

SOCKET_ENV = "HAIRGEN_SOCKET"  # the socket's path, to override the default
SERVE_ENV = "HAIRGEN_SERVE"  # "0": never hand a build to a server
COMMANDS = ("build",)  # the commands a client hands over


def default_socket() -> Path:
    """The socket's path: $HAIRGEN_SOCKET, else hairgen-<uid>/serve.sock in $XDG_RUNTIME_DIR
    (or the temporary directory)."""
    if os.environ.get(SOCKET_ENV):
        return Path(os.environ[SOCKET_ENV])
    import tempfile

    base = os.environ.get("XDG_RUNTIME_DIR") or tempfile.gettempdir()
    return Path(base) / f"hairgen-{os.getuid()}" / "serve.sock"


def fingerprint() -> str:
    """What makes two processes run the same hairgen: its version, where its files are, their
    sizes and modification times, and the Python running them."""
    import hashlib

    root = Path(__file__).resolve().parents[1]  # the hairgen package
    parts = [__version__, sys.executable, str(root)]
    for folder, dirs, files in sorted(os.walk(root)):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for name in sorted(files):
            if name.endswith(".py"):
                st = os.stat(os.path.join(folder, name))
                parts.append(f"{folder}/{name}:{st.st_size}:{st.st_mtime_ns}")
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()


def private(folder: Path) -> bool:
    """Whether `folder` is this user's and no one else's (owner, mode 0700)."""
    try:
        st = folder.stat()
    except OSError:
        return False
    return st.st_uid == os.getuid() and stat.S_IMODE(st.st_mode) & 0o077 == 0


def connection(sock: socket.socket):
    """A connected socket as a `multiprocessing.connection.Connection` (the socket detached)."""
    from multiprocessing.connection import Connection

    return Connection(sock.detach())


def send(conn, message: dict) -> None:
    """Send one message (JSON: the peer is another process of this user, not our own child)."""
    conn.send_bytes(json.dumps(message).encode())


def receive(conn) -> dict | None:
    """The next message, or None where the other end closed."""
    try:
        return json.loads(conn.recv_bytes())
    except EOFError:
        return None


def delegate(argv: list[str]) -> int | None:
    """Run `hairgen <argv>` in a running server; its exit status, or None where no server took
    it (none running, another hairgen, or it went away before accepting): the caller then runs it
    itself."""
    if os.environ.get(SERVE_ENV, "1") == "0" or not argv or argv[0] not in COMMANDS:
        return None
    path = default_socket()
    if not private(path.parent):
        return None
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        sock.connect(str(path))
    except OSError:
        sock.close()
        return None
    conn = connection(sock)
    try:
        send(conn, {"fingerprint": fingerprint(), "argv": list(argv), "cwd": os.getcwd(),
                    "tty": {"stdout": sys.stdout.isatty(), "stderr": sys.stderr.isatty()}})
        answer = receive(conn)
    except OSError:
        conn.close()
        return None
    if not answer or not answer.get("accepted"):
        conn.close()
        return None
    try:
        return _follow(conn, answer["pid"])
    finally:
        conn.close()


def _follow(conn, child: int) -> int:
    """Copy the served build's output here until its exit status; Ctrl-C goes to the build."""
    while True:
        message = None
        try:
            conn.poll(None)
            # Ctrl-C is held while a message is read, so that it cannot cut one in two.
            held = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
            try:
                message = receive(conn)
            finally:
                signal.pthread_sigmask(signal.SIG_SETMASK, held)
        except KeyboardInterrupt:
            os.kill(child, signal.SIGINT)  # the build's own Ctrl-C: it cleans up, exits 130
            if message is None:
                continue
        except OSError:
            pass
        if message is None:
            print("hairgen: the build server's process ended without an exit status",
                  file=sys.stderr)
            return 1
        if "exit" in message:
            return int(message["exit"])
        stream = sys.stdout if "out" in message else sys.stderr
        stream.write(message.get("out", message.get("err", "")))
        stream.flush()
