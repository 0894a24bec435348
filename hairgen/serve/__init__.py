"""`hairgen serve`: a warm process that `hairgen build` hands its builds to.

A cold `hairgen build` process spends about a second before and around the geometry: importing
numpy, pydantic and numba, loading the compiled kernels from numba's disk cache, first touches of
memory. A pipeline that runs the command line many times pays that every time. The server pays it
once: it imports every stage and runs a small build to load every kernel, then waits on a Unix
socket. For each build it forks a child, which has all of that in memory already, and the child
runs the command exactly as the command line would (the `command` the server was given:
`cli.main`), with the client's working directory, its standard output and error forwarded to the
client, and its exit status returned. The files are the bytes a cold build writes: the same code
runs on the same config.

- One request's failure never kills the server: a bad config, a failing build, even a crash
  ends only that request's child. The server itself stays single-threaded, so that it may fork
  (and each child may fork decimation's helper) safely.
- The socket is for this user on this machine only: it lives in a directory of this user's with
  mode 0700 (`default_socket()`), and a client checks the directory's owner and mode before it
  connects.
- A client uses a server only if it runs the same hairgen (the same files of the same version:
  `fingerprint()`); otherwise, or where there is no server, `hairgen build` builds in its own
  process as before. HAIRGEN_SERVE=0 makes it always build in its own process.
- Ctrl-C on the client interrupts its build in the server (SIGINT to the child): exit 130, no
  partial folder, as in a process of its own.
- The server keeps one preview worker and lends it to one build at a time (`lending`); the PNG
  is the same either way: the same renderer renders the same mesh.

Messages on the socket are JSON, framed by `multiprocessing.connection`: the client's request
{fingerprint, argv, cwd, tty}; the server's answers {accepted, pid} or {refused}, then
{out | err: text}..., {exit: code}.

    client.py   `delegate` (the client's side), the socket's place, the fingerprint
    server.py   `run`: the fork server
    lending.py  the server's preview worker, lent to one build at a time
"""

from hairgen.serve.client import SERVE_ENV, SOCKET_ENV, default_socket, delegate, fingerprint

__all__ = ["SERVE_ENV", "SOCKET_ENV", "default_socket", "delegate", "fingerprint"]
