"""Render a GLB with three.js (GLTFLoader, its glTF materials) in headless Chromium, driven by
Playwright: how a web viewer shows hairgen's glTF, KHR_materials_anisotropy included (SPEC
§10). Test-only.

three.js comes from npm, pinned, installed by .ci/setup under .ci/node (or the node_modules
named by $HAIRGEN_THREE_DIR); its files and the asset are served to the page by Playwright's
request routing from a made-up origin, so nothing reaches the network (and ES modules, which
Chromium refuses from file://, load).

    python -m tests.threejs ASSET.glb OUT.png     # one render, to look at
"""

from __future__ import annotations

import json
import mimetypes
import os
import shutil
import sys
from pathlib import Path

from tests.helpers import ROOT

REPO = ROOT
THREE_VERSION = "0.187.0"
INSTALL = f"npm install --prefix .ci/node three@{THREE_VERSION}"
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
# Headless, as root in a container, WebGL on SwiftShader, nothing reaching out to the network.
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
         "--enable-unsafe-swiftshader", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]
ORIGIN = "http://hairgen.test"

# The asset seen from behind (the back hangs toward −Y at −Z, SPEC §6), lit by one directional
# light from above the camera, on black: the highlight on the back of the cap.
_PAGE = """<!doctype html>
<html><head><script type="importmap">
{"imports": {"three": "%(origin)s/three/build/three.module.js",
             "three/addons/": "%(origin)s/three/examples/jsm/"}}
</script></head>
<body style="margin:0;background:#000">
<script type="module">
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
const view = %(view)s;
const renderer = new THREE.WebGLRenderer({antialias: true, preserveDrawingBuffer: true});
renderer.setPixelRatio(1);
renderer.setSize(view.width, view.height);
document.body.appendChild(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0x000000);
const light = new THREE.DirectionalLight(0xffffff, view.light_intensity);
light.position.set(...view.light);
scene.add(light);
scene.add(new THREE.AmbientLight(0xffffff, view.ambient));
const camera = new THREE.PerspectiveCamera(view.fov, view.width / view.height, 0.01, 10);
camera.position.set(...view.eye);
camera.lookAt(...view.target);
new GLTFLoader().load('%(origin)s/asset.glb', (gltf) => {
  scene.add(gltf.scene);
  let material = null;
  gltf.scene.traverse((o) => { if (o.isMesh) material = o.material; });
  window.material = {type: material.type, anisotropy: material.anisotropy ?? null,
                     anisotropyRotation: material.anisotropyRotation ?? null,
                     tangents: 'tangent' in gltf.scene.children[0].geometry.attributes,
                     map: material.map ? material.map.colorSpace : null,
                     aoMap: material.aoMap ? material.aoMap.colorSpace : null,
                     normalMap: material.normalMap ? material.normalMap.colorSpace : null,
                     alphaTest: material.alphaTest, transparent: material.transparent,
                     doubleSided: material.side === THREE.DoubleSide,
                     uv1: 'uv1' in gltf.scene.children[0].geometry.attributes};
  renderer.render(scene, camera);
  window.done = true;
}, undefined, (error) => { window.failed = String(error); });
</script></body></html>
"""

VIEW = {"width": 384, "height": 384, "fov": 24.0, "eye": [0.0, 0.05, -1.3],
        "target": [0.0, -0.1, 0.0], "light": [0.0, 0.5, -1.0], "light_intensity": 6.0,
        "ambient": 0.05}


class ThreeMissing(RuntimeError):
    """three.js is not installed where the tests look for it."""


def three_package() -> Path:
    """The `three` package directory."""
    env = os.environ.get("HAIRGEN_THREE_DIR")
    base = Path(env) if env else REPO / ".ci" / "node" / "node_modules"
    for candidate in (base / "three", base):
        if (candidate / "build" / "three.module.js").is_file():
            return candidate
    raise ThreeMissing(f"three.js is not installed ({base} has no three package): run "
                       f"`{INSTALL}` in {REPO} or set HAIRGEN_THREE_DIR to a node_modules "
                       f"that has it")


def render(browser, glb: bytes, view: dict | None = None) -> tuple[bytes, dict]:
    """(PNG bytes of the canvas, what GLTFLoader made of the material: type, anisotropy,
    anisotropyRotation, tangents; map, aoMap, normalMap: the texture's colour space, None
    without one; alphaTest, transparent, doubleSided (side DoubleSide); uv1: the geometry has
    a second UV set) of `glb` rendered in a new page of the Playwright `browser`."""
    three = three_package()
    view = {**VIEW, **(view or {})}
    page = browser.new_page(viewport={"width": view["width"], "height": view["height"]})

    def serve(route):
        path = route.request.url[len(ORIGIN):].split("?")[0]
        if path == "/asset.glb":
            return route.fulfill(body=glb, content_type="model/gltf-binary")
        if path == "/index.html":
            return route.fulfill(body=_PAGE % {"origin": ORIGIN, "view": json.dumps(view)},
                                 content_type="text/html")
        if path.startswith("/three/"):
            file = (three / path[len("/three/"):]).resolve()
            if three.resolve() in file.parents and file.is_file():
                kind = mimetypes.guess_type(file.name)[0] or "application/octet-stream"
                if file.suffix == ".js":
                    kind = "text/javascript"
                return route.fulfill(body=file.read_bytes(), content_type=kind)
        return route.abort()

    try:
        page.route(f"{ORIGIN}/**", serve)
        page.goto(f"{ORIGIN}/index.html")
        page.wait_for_function("window.done === true || window.failed !== undefined",
                               timeout=60_000)
        failed = page.evaluate("window.failed")
        if failed:
            raise RuntimeError(f"three.js could not load the asset: {failed}")
        material = page.evaluate("window.material")
        png = page.locator("canvas").screenshot()
    finally:
        page.close()
    return png, material


def main(argv: list[str]) -> int:
    from playwright.sync_api import sync_playwright

    glb, out = Path(argv[0]), Path(argv[1])
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        try:
            png, material = render(browser, glb.read_bytes())
        finally:
            browser.close()
    out.write_bytes(png)
    print(json.dumps(material))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
