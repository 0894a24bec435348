"""hairgen's version, for the asset files' generator fields and the manifests.

It lives in the shared layer so that a stage can name it without importing the top package, whose
public API reaches the pipeline and the batch.
"""

__version__ = "0.2.0"
