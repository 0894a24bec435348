"""The preview worker's protocol on its stdin and stdout: length-prefixed pickles.

Each message is its pickle's length (8 bytes, big-endian) and the pickle. Both ends are
hairgen's own (the worker is a child this process started), so unpickling is trusted. The files
are unbuffered binary pipes (`Popen(bufsize=0)`, `os.fdopen(fd, "wb", buffering=0)`): a write
or read may move fewer bytes than asked, so both loop.
"""

from __future__ import annotations

import pickle
import struct

_LENGTH = struct.Struct(">Q")


def send(file, message) -> None:
    """Write one message; OSError (BrokenPipeError) where the other end has gone."""
    data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    _write_all(file, _LENGTH.pack(len(data)))
    _write_all(file, data)


def receive(file):
    """Read one message; EOFError where the pipe ends, also in the middle of one."""
    (size,) = _LENGTH.unpack(_read_exactly(file, _LENGTH.size))
    return pickle.loads(_read_exactly(file, size))


def _write_all(file, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[file.write(view):]


def _read_exactly(file, size: int) -> bytearray:
    data = bytearray(size)
    view = memoryview(data)
    done = 0
    while done < size:
        got = file.readinto(view[done:])
        if not got:
            raise EOFError(f"the pipe ended {done} of {size} bytes into a message")
        done += got
    return data
