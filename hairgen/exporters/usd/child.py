"""The USD worker's program: `python -m hairgen.exporters.usd.child`.

`CrateWorker` starts it and talks to it over its `hairgen.processes` connection. It imports
pxr's Sdf at once, then answers each ("crate", tag, plan), followed by the plan's arrays
(`transfer`), with ("files", [file names], tag) followed by each file's bytes, or ("error",
message, tag) (`crate.usdc_files`'s ExportError), until None or the end of the connection (its
parent gone).
"""

from __future__ import annotations

from hairgen.processes import parent


def main() -> None:
    # nice: the import only has to be done by the time the geometry is
    conn = parent(nice=10, die_with_parent=True)
    import pxr.Sdf  # noqa: F401 -- the import this process exists to make ahead of the export

    from hairgen.errors import ExportError
    from hairgen.exporters.usd import transfer
    from hairgen.exporters.usd.crate import usdc_files

    while True:
        try:
            job = conn.recv()
        except (EOFError, ConnectionResetError):
            return
        if job is None:
            return
        _, tag, planned = job
        arrays = transfer.Arrays(planned, conn.recv_bytes)
        try:
            files = usdc_files(transfer.layouts(planned, arrays))
            conn.send(("files", list(files), tag))
            for data in files.values():
                conn.send_bytes(data)
        except ExportError as exc:
            arrays.drain()
            conn.send(("error", str(exc), tag))
        except (BrokenPipeError, ConnectionResetError, EOFError):
            return


if __name__ == "__main__":
    main()
