"""Wild but valid configs (SPEC §8, §9's exit statuses): random configs within the schema and
the shipped configs with one key set to an extreme value of its type, each run as
`hairgen build`, which must answer exit 0 (a disk, SPEC §3) or exit 2 (refused before any
work), never exit 1.

tests/test_budget.py runs a few dozen of them in CI; the long runs are this module's command:

    python -m tests.wild random 500      # 500 random configs (derandomized): counts, slowest
    python -m tests.wild mutations       # every shipped config, every key, extreme values
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import re
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import yaml
from hypothesis import strategies as st

from tests.helpers import ROOT

SHIPPED = sorted((ROOT / "configs").glob("*.yaml"))
SMALL = {"segments": 32, "cap_rings": 8, "back_rings": 12}
SMALL_MAPS = 64  # texels along a side of a baked map, where a config bakes them

TINY = 5e-324  # the smallest float64 above 0
HUGE = 1.7976931348623157e308
EXTREME_FLOATS = (0.0, TINY, -TINY, 1e-300, 1e-9, 1e30, -1e30, float(2**64), -float(2**64),
                  HUGE, -HUGE)
EXTREME_INTS = (0, 1, -1, 2**31, 2**53 + 1, 2**63 - 1, 2**64)


# --- random configs within the schema ------------------------------------------------------


def _magnitude(lo_exp: float, hi_exp: float, signed: bool = True):
    """Log-uniform magnitudes 10^lo .. 10^hi, with either sign if `signed`."""
    mag = st.floats(lo_exp, hi_exp).map(lambda e: 10.0 ** e)
    return st.tuples(mag, st.booleans()).map(lambda t: -t[0] if t[1] else t[0]) if signed else mag


def _number(reasonable: tuple[float, float], wild, extremes: tuple):
    """A reasonable look's number, or a wild magnitude or an extreme of float64."""
    return st.one_of(st.floats(*reasonable), wild, st.sampled_from(extremes))


def _positive(reasonable: tuple[float, float], top: float):
    """A number > 0 and <= top (the schema's range)."""
    return _number(reasonable, _magnitude(-6, math.log10(top), signed=False),
                   (TINY, 1e-300, 1e-9, top))


def _any_number(reasonable: tuple[float, float]):
    return _number(reasonable, _magnitude(-6, 6), EXTREME_FLOATS)


# The numeric keys: (reasonable range, the strategy of any value the schema takes). A config
# draws every key from its reasonable range (head-shaped caps, the shipped looks' magnitudes)
# but a few, drawn from anywhere in the schema.
KEYS = {
    "shape.radius": ((0.06, 0.15), _positive((0.06, 0.15), 100.0)),
    "shape.height": ((0.1, 0.6), _positive((0.1, 0.6), 1000.0)),
    "shape.cap.width": ((0.85, 0.95), _positive((0.85, 0.95), 10.0)),
    "shape.cap.depth": ((1.05, 1.2), _positive((1.05, 1.2), 10.0)),
    "shape.cap.height": ((1.0, 1.15), _positive((1.0, 1.15), 10.0)),
    "shape.back.tip_scale": ((0.7, 1.5), _positive((0.7, 1.5), 10.0)),
    "displacement.alpha": ((0.005, 0.04), _any_number((-0.01, 0.05))),
    "displacement.waves.freq": ((0.5, 12.0), _any_number((0.5, 12.0))),
    "displacement.waves.amp": ((-0.6, 0.6), _any_number((-0.6, 0.6))),
    "displacement.locks.freq": ((1, 64), st.one_of(
        st.integers(1, 64), st.integers(-2**53, 2**53),
        st.sampled_from((0, 2**64, 10**30)))),
    "displacement.locks.amp": ((-0.2, 0.2), _any_number((-0.2, 0.2))),
    "displacement.sway.freq": ((0.25, 6.0), _any_number((0.25, 6.0))),
    "displacement.sway.amp": ((-2.0, 2.0), _any_number((-2.0, 2.0))),
    "displacement.noise.amp": ((0.0, 0.4), _any_number((0.0, 0.4))),
    "displacement.noise.freq": ((0.5, 8.0), _positive((0.5, 8.0), 1e4)),
    "seam.blend": ((0.05, 0.3), st.one_of(st.floats(0.0, 0.5), st.sampled_from((0.0, TINY)))),
}


@st.composite
def configs(draw, wild_keys: int = 2) -> dict:
    """A config within the schema at a small sampling: every number from a reasonable look's
    range but up to `wild_keys` keys, drawn from wild magnitudes and float64's extremes; the
    options (flow, noise modes, methods, formats...) from all their values."""
    wild = draw(st.sets(st.sampled_from(sorted(KEYS)), max_size=wild_keys))

    def num(key):
        reasonable, anything = KEYS[key]
        if key in wild:
            return draw(anything)
        if key == "displacement.locks.freq":
            return float(draw(st.integers(*reasonable)))
        return draw(st.floats(*reasonable))

    def terms(name, most):
        n = draw(st.integers(0, most))
        return [{"freq": float(num(f"displacement.{name}.freq")),
                 "amp": num(f"displacement.{name}.amp")} for _ in range(n)]

    sampling = {"segments": draw(st.integers(4, 32)) * 2, "cap_rings": draw(st.integers(2, 16)),
                "back_rings": draw(st.integers(1, 24))}
    decimate = {"method": draw(st.sampled_from(["fast-simplification", "pymeshlab", "none"]))}
    if draw(st.booleans()):
        decimate["target_faces"] = draw(st.integers(100, 3000))
    else:
        decimate["ratio"] = draw(st.one_of(st.floats(0.05, 1.0), st.sampled_from((TINY, 1.0))))
    # (xatlas packs on a bitmap of the resolution: at 16384 texels it takes a minute even on a
    # small mesh, so the random runs leave that to flow)
    uv = {"method": draw(st.sampled_from(["flow", "flow", "flow", "xatlas", "none"]))}
    uv["resolution"] = draw(st.sampled_from((64, 65, 512, 2048) + (
        (16384,) if uv["method"] != "xatlas" else ())))
    uv["padding"] = draw(st.sampled_from((0, 4, 31, 32, 64)))
    return {
        "name": "wild",
        "seed": draw(st.integers(0, 2**53 - 1)),
        "shape": {"radius": num("shape.radius"), "height": num("shape.height"),
                  "cap": {k: num(f"shape.cap.{k}") for k in ("width", "depth", "height")},
                  "back": {"tip_scale": num("shape.back.tip_scale")}},
        "sampling": sampling,
        "displacement": {
            "alpha": num("displacement.alpha"),
            "flow": draw(st.booleans()),
            "waves": terms("waves", 2), "locks": terms("locks", 3), "sway": terms("sway", 2),
            "noise": {"amp": num("displacement.noise.amp"),
                      "freq": num("displacement.noise.freq"),
                      "octaves": draw(st.integers(1, 16)),
                      "signed": draw(st.booleans()), "turbulence": draw(st.booleans())},
        },
        "seam": {"blend": num("seam.blend")},
        "decimate": decimate,
        "uv": uv,
        "material": {"color": draw(st.lists(st.sampled_from((0.0, 0.3, 1.0)), min_size=3,
                                            max_size=3)),
                     "roughness": draw(st.sampled_from((TINY, 1e-300, 1e-9, 0.1, 1.0))),
                     "specular": draw(st.sampled_from((0.0, 0.5, 1.0))),
                     "diffuse": draw(st.sampled_from((0.0, 0.5, 1.0))),
                     "ambient": draw(st.sampled_from((0.0, 1.0)))},
        "export": {"formats": draw(st.sampled_from((["obj", "glb", "usd"], ["glb"], []))),
                   "usd_format": draw(st.sampled_from(("usda", "usdc", "usdz")))},
        "preview": {"enabled": False},
    }


# --- one build through the command line ----------------------------------------------------


@dataclass
class Answer:
    code: int
    stderr: str
    seconds: float
    fallback: str | None  # what decimation fell back on (the manifest's decimate report)


def run_build(config: dict, folder: Path) -> Answer:
    """`hairgen build` of `config` (written to folder/wild.yaml) into folder/out, in this
    process, without preview: its exit status, stderr and time; on exit 2 nothing may be
    written, on exit 0 the asset folder is complete."""
    from hairgen import cli

    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "wild.yaml"
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    out = folder / "out"
    err = io.StringIO()
    start = time.perf_counter()
    with contextlib.redirect_stderr(err):
        code = cli.main(["build", str(path), "--out", str(out), "--no-preview", "--quiet"])
    seconds = time.perf_counter() - start
    fallback = None
    if code == 2:
        assert not out.exists() or not any(out.iterdir()), "exit 2 left files behind"
    elif code == 0:
        manifest = json.loads((out / str(config.get("name", "wavy-hair")) /
                               "manifest.json").read_text())
        fallback = manifest["decimate"].get("fallback")
    return Answer(code, err.getvalue().strip(), seconds, fallback)


def leaves(node, prefix: tuple = ()):
    """(key path, value) of every leaf of a config's data, list items by index (a list of
    terms is a leaf too), variants left out."""
    if isinstance(node, dict):
        for k, v in node.items():
            if k != "variants":
                yield from leaves(v, prefix + (k,))
    elif isinstance(node, list) and node and isinstance(node[0], dict):
        for i, v in enumerate(node):
            yield from leaves(v, prefix + (i,))
        yield prefix, node
    else:
        yield prefix, node


def mutations(path: Path):
    """(key path, value) pairs: every leaf key of the config at `path` (list items by index)
    set to the extreme values of its type."""
    for key, value in leaves(yaml.safe_load(path.read_text())):
        if isinstance(value, bool):
            extremes = (not value,)
        elif isinstance(value, int):
            extremes = EXTREME_INTS
        elif isinstance(value, float):
            extremes = EXTREME_FLOATS
        elif isinstance(value, list):
            extremes = ([],) if not value or isinstance(value[0], dict) else (
                [[]] + [[HUGE] * len(value), [-1.0] * len(value)] if isinstance(value[0], float)
                else [[]])
        elif isinstance(value, str):
            extremes = ("", "x" * 65, "fast-simplification", "pymeshlab", "xatlas", "none",
                        "usdz", "usdc", "front")
        else:  # null
            extremes = (100, 2**63, 1.0, TINY)
        for x in extremes:
            yield key, x


def mutated(path: Path, key: tuple, value) -> dict:
    data = yaml.safe_load(path.read_text())
    data.pop("variants", None)
    data["preview"]["enabled"] = False
    if key[:1] != ("sampling",):
        data["sampling"] = dict(SMALL)
    if key[:1] != ("bake",) and data.get("bake", {}).get("maps"):
        data["bake"]["resolution"] = SMALL_MAPS  # small maps too, for small sampling
    node = data
    for part in key[:-1]:
        node = node[part]
    node[key[-1]] = value
    return data


# --- the long runs -------------------------------------------------------------------------


def _random_run(count: int) -> int:
    from hypothesis import HealthCheck, Phase, given, settings

    answers: list[tuple[dict, Answer]] = []

    @settings(max_examples=count, derandomize=True, database=None, deadline=None,
              phases=[Phase.generate], suppress_health_check=list(HealthCheck))
    @given(configs())
    def one(config):
        with tempfile.TemporaryDirectory() as tmp:
            answers.append((config, run_build(config, Path(tmp))))

    start = time.perf_counter()
    one()
    wall = time.perf_counter() - start
    return _summary(answers, wall)


def _mutation_run() -> int:
    answers = []
    start = time.perf_counter()
    for path in SHIPPED:
        for key, value in mutations(path):
            config = mutated(path, key, value)
            with tempfile.TemporaryDirectory() as tmp:
                answer = run_build(config, Path(tmp))
            answers.append(({"config": path.name, "key": key, "value": value}, answer))
    return _summary(answers, time.perf_counter() - start)


def _summary(answers, wall: float) -> int:
    from collections import Counter

    codes = [a.code for _, a in answers]
    failed = [(c, a) for c, a in answers if a.code not in (0, 2)]
    fell_back = [(c, a) for c, a in answers if a.fallback]
    print(f"{len(answers)} configs in {wall:.0f} s: {codes.count(2)} refused (exit 2), "
          f"{codes.count(0)} built (exit 0), {len(fell_back)} of them by a decimation "
          f"fallback, {len(failed)} failed (exit 1)")
    named = Counter(re.sub(r"\[\d+\]", "[i]", m.group(1)) for _, a in answers if a.code == 2
                    and (m := re.search(r": ([\w.\[\]]+)(?: \(line \d+\))?: expected",
                                        a.stderr)))
    print("refusals by key: " + ", ".join(f"{k} {n}" for k, n in named.most_common()))
    for c, a in failed:
        print(f"  exit {a.code}: {a.stderr}\n    {json.dumps(c, default=str)}")
    for c, a in fell_back:
        print(f"  fallback {a.fallback}: {a.seconds:.2f} s")
    print("slowest:")
    for c, a in sorted(answers, key=lambda ca: -ca[1].seconds)[:5]:
        brief = {k: c[k] for k in ("sampling", "decimate", "uv") if k in c} or c
        print(f"  {a.seconds:.2f} s, exit {a.code}: {json.dumps(brief, default=str)}")
    return 1 if failed else 0


if __name__ == "__main__":
    what = sys.argv[1] if len(sys.argv) > 1 else "random"
    sys.exit(_random_run(int(sys.argv[2]) if len(sys.argv) > 2 else 500) if what == "random"
             else _mutation_run())
