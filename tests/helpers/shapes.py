"""SPEC §1's shapes the surface tests share: the paper's, two widened ones (an elliptic cap over a
flared back, and a narrowed one), and those whose rim coordinate must invert."""

from __future__ import annotations

from hairgen.config import Shape

FLARED = Shape.model_validate({"radius": 0.1, "height": 0.3, "cap": {
    "width": 0.9, "depth": 1.15, "height": 1.1}, "back": {"tip_scale": 1.4}})
NARROWED = Shape.model_validate({"radius": 0.12, "height": 0.25, "cap": {
    "width": 1.2, "depth": 0.8, "height": 0.7}, "back": {"tip_scale": 0.6}})
SHAPES = {"paper": Shape(), "flared": FLARED, "narrowed": NARROWED}

# the other code paths of the arcs: a round rim over a tall cap and a flared back; an elliptic
# cap over a straight back
INVERTED = {**SHAPES,
            "round-tall": Shape.model_validate({"radius": 0.1, "height": 0.3, "cap": {
                "height": 1.25}, "back": {"tip_scale": 1.3}}),
            "elliptic-straight": Shape.model_validate({"radius": 0.1, "height": 0.3, "cap": {
                "width": 1.15, "depth": 0.9}})}
