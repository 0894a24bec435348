"""The exceptions hairgen raises. The library never prints or exits; cli.py turns these into
one stderr line and an exit status (2 for ConfigError, 1 for the rest); PreviewUnavailable is
never fatal: the build says it and goes on."""


class HairgenError(Exception):
    """Base of every error hairgen raises on purpose."""


class ConfigError(HairgenError):
    """The config (file, --set or --seed) is invalid. Exit status 2; nothing is written."""


class OutputFolderError(ConfigError):
    """The output folder (`--out`) cannot hold an asset: it or a parent of it is a file, or it
    is not writable. Raised before any work; exit status 2."""


class BuildError(HairgenError):
    """A stage failed while building. Exit status 1; no partial asset folder is left."""


class SchedulerUnreachable(BuildError):
    """No Dask scheduler answered at a batch's `scheduler` address. Exit status 1."""

    def __init__(self, address: str, seconds: float):
        self.address, self.seconds = address, seconds
        super().__init__(f"scheduler: {self.words()}")

    def words(self) -> str:
        return f"no Dask scheduler answered at {self.address} within {self.seconds:g} s"


class ExportError(BuildError):
    """Encoding or writing an output file failed."""


class PreviewUnavailable(HairgenError):
    """No OpenGL context can be made here, so there is no preview (SPEC §7).

    str(exc) is one line saying what is missing and what installs it; the build goes on, says
    that line and records it in the manifest.
    """

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason
