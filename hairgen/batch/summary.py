"""batch.json and batch.csv (SPEC §9): every variant's id, seed, varied values, status, error,
seconds, faces and file hashes, in the batch's order (the order of `variants.expand`), not the
order the builds ended in; batch.json also holds each variant's resolved config, ready to build
on its own (`hairgen build`)."""

from __future__ import annotations

import csv
import io
import json

from hairgen.version import __version__
from hairgen.batch.variants import format_value
from hairgen.config import resolved_dict

VERSION = 1  # of batch.json's layout


def counts(records: list[dict]) -> dict[str, int]:
    out = {"variants": len(records), "built": 0, "reused": 0, "failed": 0}
    for rec in records:
        out[rec["status"]] += 1
    return out


def batch_json(name: str, source: str, seed: int, keys: list[str], variants: list,
               records: list[dict]) -> bytes:
    """batch.json's bytes: the batch, then each variant's record with its resolved config."""
    doc = {"batch": VERSION, "hairgen": __version__, "name": name, "source": source,
           "seed": seed, "keys": keys, "counts": counts(records),
           "variants": [{**rec, "config": resolved_dict(v.config)}
                        for v, rec in zip(variants, records)]}
    return (json.dumps(doc, indent=2, sort_keys=True, allow_nan=False) + "\n").encode()


def file_kind(asset: str, filename: str) -> str:
    """What a file of an asset is, without the asset's name: 'glb', 'mtl', 'preview.png'."""
    if filename.startswith(asset):
        return filename[len(asset):].lstrip("._") or filename
    return filename


def batch_csv(keys: list[str], records: list[dict]) -> bytes:
    """batch.csv's bytes: one row per variant; a column per varied key and per kind of file."""
    kinds = sorted({file_kind(r["name"], f) for r in records for f in r["files"]})
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["id", "seed", "draw", *keys, "status", "error", "seconds", "faces",
                     *(f"sha256:{k}" for k in kinds)])
    for r in records:
        hashes = {file_kind(r["name"], f): e["sha256"] for f, e in r["files"].items()}
        writer.writerow([r["id"], r["seed"], "" if r["draw"] is None else r["draw"],
                         *(format_value(r["values"][k]) if k in r["values"] else ""
                           for k in keys),
                         r["status"], r["error"] or "",
                         "" if r["seconds"] is None else f"{r['seconds']:.3f}",
                         "" if r["faces"] is None else r["faces"],
                         *(hashes.get(k, "") for k in kinds)])
    return out.getvalue().encode()
