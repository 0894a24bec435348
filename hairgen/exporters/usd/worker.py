"""`CrateWorker`: pxr's Sdf in a child process of its own, imported while the geometry is built.

The child is the program `python -m hairgen.exporters.usd.child`, started and talked to as every
child of hairgen's is (`hairgen.processes`). A cold `hairgen build` hands it the USD asset's
crate layers, so that its own process never imports pxr; a process that builds many assets (a
batch worker, `hairgen serve`) writes them itself (`crate.usdc_files`), paying the import once.
"""

from __future__ import annotations

from hairgen.errors import ExportError
from hairgen.exporters.usd import transfer
from hairgen.exporters.usd.crate import usdc_files
from hairgen.processes import Child, module_argv


class CrateWorker:
    """A child process that imports pxr at once, then writes crate layers on request.

        worker = CrateWorker().start()      # first thing
        ...                                 # build the geometry
        files = worker.usdc_files(layouts)  # as crate.usdc_files, in the child

    Never fails a build for its own sake: where the child cannot start, dies or gives no answer
    within `timeout` seconds, the layers are written in this process instead (the same bytes);
    an ExportError of the layers themselves is raised as `crate.usdc_files` raises it.
    """

    def __init__(self, timeout: float = 120.0):
        self.timeout = timeout
        self._child: Child | None = None
        self._jobs = 0
        self.inline: str | None = None  # why the layers are written in this process

    def start(self) -> "CrateWorker":
        if self._child is None and self.inline is None:
            try:
                self._child = Child(module_argv("hairgen.exporters.usd.child"))
            except OSError as exc:
                self.inline = f"cannot start the USD worker: {exc}"
        return self

    @property
    def pid(self) -> int | None:
        """The child's process id (None: not running; the layers are written here)."""
        return None if self._child is None else self._child.pid

    def usdc_files(self, layouts: dict[str, list]) -> dict[str, bytes]:
        """`crate.usdc_files(layouts)`, written by the child where it is running."""
        if self._child is None:
            self.start()
        if self._child is not None:
            self._jobs += 1
            try:
                planned, arrays = transfer.plan(layouts)
                self._child.send(("crate", self._jobs, planned))
                for values in arrays:
                    self._child.send_bytes(transfer.raw(values))
                while True:
                    kind, payload, tag = self._child.receive(self.timeout)
                    # a files answer's bytes follow it, one raw message per file
                    files = {} if kind != "files" else {
                        name: self._child.receive_bytes(self.timeout) for name in payload}
                    if tag == self._jobs:
                        break
            except (OSError, EOFError, TimeoutError, ValueError) as exc:
                self.inline = f"the USD worker stopped: {type(exc).__name__}"
                self.close()
            else:
                if kind == "error":
                    raise ExportError(payload)
                return files
        return usdc_files(layouts)

    def close(self) -> None:
        """Stop the child at once (it holds nothing); safe to call twice."""
        child, self._child = self._child, None
        if child is not None:
            child.kill()
            child.close()

    def __enter__(self) -> "CrateWorker":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()
