"""The welded wavy mesh and its flow UVs, shared by the flow and xatlas tests."""

from __future__ import annotations

import pytest

from hairgen import uv
from tests.helpers.charts import build


@pytest.fixture(scope="module")
def wavy():
    cfg, mesh = build()
    out, report = uv.unwrap(mesh, cfg.uv, cfg.shape)
    return cfg, mesh, out, report
