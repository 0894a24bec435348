"""preview.png (SPEC §7): the asset rendered offscreen with pyrender, EGL else OSMesa.

    gl.py        which offscreen OpenGL this process can have (errors.PreviewUnavailable where none)
    scene.py     the camera and lights as plain numpy values (no OpenGL)
    head.py      the mannequin head inside the shell (`preview.head`), plain numpy
    renderer.py  pyrender in this process: the image of one mesh
    png.py       the image as PNG bytes, the same bytes for the same pixels
    worker.py    PreviewWorker: the renderer in a child process, started at launch
    cardgl.py    the hair cards drawn alpha-tested with moderngl on EGL (pyrender cannot: SPEC §13)
    cards.py     the cards' measures over 13 orthographic views, and preview_cards.png
    child.py     the program that child runs (python -m hairgen.preview.child, a
                 `hairgen.processes` child)

The pipeline starts a `PreviewWorker` when the build starts, so that pyrender's import and the
GL context happen on the second core while the geometry is built, and submits the final mesh to
it as soon as it exists (with a baked colour map, LOD0 with its UVs and the map, after the bake).
"""

from hairgen.errors import PreviewUnavailable
from hairgen.preview.png import encode_png
from hairgen.preview.renderer import render
from hairgen.preview.worker import PreviewWorker

__all__ = ["PreviewUnavailable", "PreviewWorker", "encode_png", "render"]
