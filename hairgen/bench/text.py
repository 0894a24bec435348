"""The bench's reports as plain-text tables (the CLI prints them; `--json` prints the data)."""

from __future__ import annotations

from pathlib import Path

from hairgen.bench.targets import REFERENCE_CORES, STAGES

def _si(x: float | None, unit: str) -> str:
    if x is None:
        return "-"
    for scale, prefix in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if abs(x) >= scale:
            return f"{x / scale:.2f} {prefix}{unit}"
    return f"{x:.0f} {unit}"


def _mib(n: float | None) -> str:
    return "-" if n is None else f"{n / 2**20:.0f} MiB"


def ok_word(t: dict) -> str:
    """A measure against its target: "ok", "over target" (a limit), "under target" (a rate),
    "missed" (a build that should finish), "-" (not measured)."""
    if t["ok"] is None:
        return "-"
    if t["ok"]:
        return "ok"
    if t["unit"] == "exit status":
        return "missed"
    return "over target" if t["at_most"] else "under target"


def targets_heading(cores: int | None = None) -> str:
    """What the targets are: the project's, set on its reference machine, so a miss on another
    machine (or a loaded one) is a comparison, not an error."""
    here = f"; this one has {cores}" if cores else ""
    return (f"targets (the project's, on its reference machine with {REFERENCE_CORES} cores"
            f"{here}; a miss here is not an error):")


def _measured(t: dict) -> str:
    m = t["measured"]
    if m is None:
        return "-"
    if t["unit"] == "bytes":
        return _mib(m)
    if t["unit"] == "vertices/s":
        return _si(m, "vert/s")
    if t["unit"] == "s":
        return f"{m:.3f} s"
    if t["unit"] == "":
        return f"{m:.3f}"
    if t["unit"] == "x":
        return f"{m:.2f}x"
    return f"exit {m}"


def _target(t: dict) -> str:
    op = "==" if t["unit"] == "exit status" else "<=" if t["at_most"] else ">="
    limit = {"bytes": lambda v: f"{v / 1e9:g} GB", "vertices/s": lambda v: _si(v, "vert/s"),
             "s": lambda v: f"{v:g} s", "exit status": lambda v: f"exit {v}",
             "x": lambda v: f"{v:g}x"}.get(
                 t["unit"], lambda v: f"{v:g}")(t["target"])
    return f"{op} {limit}"


def format_text(report: dict) -> str:
    """The report as a plain-text table: stages (median s, throughput, target, ok), the processes,
    the targets and the growth over the scales."""
    m, c = report["machine"], report["config"]
    lines = [
        f"hairgen bench: {c['name']} ({c['path']})",
        f"machine: {m['cpu_count']} CPUs ({m['cpu_model']}), {_gib(m['memory_bytes'])}, "
        f"Python {m['python']}, numpy {m['numpy']}, numba {m['numba']}, load average "
        f"{_loadstr(m['load_average'])} before, {_loadstr(m.get('load_average_after'))} after",
        f"sampled: {c['vertices']} vertices, {c['faces']} faces (segments "
        f"{c['sampling']['segments']}, cap_rings {c['sampling']['cap_rings']}, back_rings "
        f"{c['sampling']['back_rings']}); final mesh {c['final_faces']} faces; decimate "
        f"{c['decimate']}, uv {c['uv']}, formats {', '.join(c['formats'])}, preview {c['preview']}",
    ]
    if c["overrides"]:
        lines.append("overrides: " + " ".join(f"--set {s}" for s in c["overrides"]))
    lines += ["", f"in-process, median of {report['repeat']} after a warm-up:",
              f"  {'stage':<16} {'median s':>9} {'throughput':>22}  {'target':<12} "
              "against the project's target"]
    targets = {t["name"]: t for t in report["targets"]}
    target_of = {"sample+displace": "sample + displace"}
    after = STAGES.index("displace") + 1
    for name in (*STAGES[:after], "sample+displace", *STAGES[after:]):
        s = report["stages"][name]
        if not s["present"]:
            lines.append(f"  {name:<16} {'absent':>9}")
            continue
        t = targets.get(target_of.get(name, name))
        rate = f"{_si(s['per_second'], '')}{_basis_unit(s['basis'])}"
        beside = f"  (beside {', '.join(s['overlapped'])})" if s.get("overlapped") else ""
        lines.append(f"  {name:<16} {s['seconds']:9.4f} {rate:>22}  "
                     f"{_target(t) if t else '':<12} {ok_word(t) if t else ''}".rstrip() + beside)
    cpu = report.get("in_process_cpu_seconds")
    cores = report["machine"].get("cpus_usable") or report["machine"].get("cpu_count") or 1
    busy = (f"  ({cpu:.3f} s CPU: {cpu / report['in_process_seconds']:.2f} of {cores} cores busy)"
            if cpu else "")
    lines.append(f"  {'build (total)':<16} {report['in_process_seconds']:9.4f}{busy}")
    other = report.get("against")
    if other:
        lines.append(f"  against {other['name']} ({Path(other['path']).name}): "
                     f"{other['in_process_seconds']:.4f} s in-process, built between these: "
                     f"{other['ratio']:.2f}x")
    b = report["bake"]
    if "skipped" in b:
        lines.append(f"  bake             skipped: {b['skipped']}")
    else:
        sizes = b["resolution"] if isinstance(b["resolution"], list) else None
        texels = (" + ".join(f"{n}²" for n in sizes) if sizes
                  else f"{b['levels']} x {b['resolution']}²")
        lines.append(f"  bake ({', '.join(b['maps'])}, {texels}): "
                     f"{b['seconds']:.4f} s, {b['seconds_per_megatexel']:.3f} s per megatexel; "
                     f"that build {b['build_seconds']:.3f} s")
    e = report["end_to_end"]
    lines += ["", "processes, median of {}:".format(report["repeat"]),
              f"  hairgen build     {e['seconds']:7.3f} s wall, {e['cpu_seconds']:.3f} s CPU, "
              f"peak RSS {_mib(e['peak_rss_bytes'])} (largest process), "
              f"{_mib(e['tree_rss_bytes'])} (process tree)",
              f"  hairgen --help    {report['help']['seconds']:7.3f} s wall"]
    if report.get("served"):
        v = report["served"]
        lines.append(f"  served build      {v['seconds']:7.3f} s wall, {v['client_cpu_seconds']:.3f} "
                     f"s CPU of the client (`hairgen serve` running, ready after "
                     f"{v['server_ready_seconds']:.1f} s{'' if v['served'] else '; NOT served'})")
    if report.get("cold_process"):
        lines += ["", *_cold_lines(report["cold_process"])]
    if report.get("configs"):
        lines += ["", *_config_lines(report["configs"])]
    if report["scales"]:
        lines += ["", "scales (a build process, then an in-process build, each; decimation target "
                  "fixed):",
                  f"  {'k':>6} {'vertices':>10} {'faces':>10} {'wall s':>8} {'build s':>8} "
                  f"{'in-proc s':>9} {'peak RSS':>10} {'tree RSS':>10} {'tree HWM':>10} "
                  f"{'estimate':>10}  in-process stages s"]
        for r in report["scales"]:
            head = (f"  {r['factor']:6g} {r['vertices']:10d} {r['faces']:10d} {r['seconds']:8.2f}")
            if r["returncode"] != 0:
                lines.append(f"{head} {'-':>8} {'-':>9} {_mib(r['peak_rss_bytes']):>10} "
                             f"{_mib(r['tree_rss_bytes']):>10} {_mib(r.get('tree_hwm_bytes')):>10} "
                             f"{_mib(r.get('estimated_peak_bytes')):>10}  "
                             f"FAILED (exit {r['returncode']}): "
                             f"{r.get('error', '')[-200:]}")
                continue
            inproc = r.get("in_process_seconds")
            stages = " ".join(f"{n} {v:.3f}" for n, v in r.get("in_process_stages", {}).items())
            lines.append(f"{head} {r['build_seconds']:8.2f} "
                         f"{'-' if inproc is None else f'{inproc:.2f}':>9} "
                         f"{_mib(r['peak_rss_bytes']):>10} {_mib(r['tree_rss_bytes']):>10} "
                         f"{_mib(r.get('tree_hwm_bytes')):>10} "
                         f"{_mib(r.get('estimated_peak_bytes')):>10}  "
                         f"{stages or r.get('error', '')}")
        growth = dict(report["growth"])
        if growth:
            per_vertex = growth.pop("bytes_per_vertex")
            lines.append("  growth exponent p (value ~ vertices^p, least squares over the scales):")
            lines += [f"    {k:<40} {_exp(v)}" for k, v in growth.items()]
            lines.append(f"  marginal memory: {per_vertex:.0f} bytes per vertex")
    lines += ["", targets_heading(cores)]
    for t in report["targets"]:
        note = f"  ({t['note']})" if t["note"] else ""
        lines.append(f"  {ok_word(t):<12} {t['name']:<44} {_measured(t):>16}  "
                     f"{_target(t)}{note}")
    return "\n".join(lines) + "\n"


def _cold_lines(c: dict) -> list[str]:
    """The cold process by part against the in-process build (bench/cold.py)."""
    lines = ["cold build process by part (medians; a kernel's load counts once, under kernels):",
             f"  {'part':<30} {'cold s':>8} {'in-process s':>13} {'extra s':>8}"]
    for r in c["parts"]:
        inproc = "-" if r["in_process_seconds"] is None else f"{r['in_process_seconds']:.4f}"
        lines.append(f"  {r['label']:<30} {r['cold_seconds']:8.4f} {inproc:>13} "
                     f"{r['extra_seconds']:8.4f}")
    lines.append(f"  {'total':<30} {c['cold_seconds']:8.4f} {c['in_process_seconds']:13.4f} "
                 f"{c['extra_seconds']:8.4f}")
    lines.append(f"  preview worker on the critical path: {c['preview_critical_seconds']:.4f} s "
                 "(its start in the build + the longer wait for its PNG)")
    kernels = c.get("kernels") or []
    if kernels:
        top = ", ".join(f"{k['kernel']} {k['seconds']:.3f}" for k in kernels[:4])
        lines.append(f"  kernel loads: {len(kernels)}, slowest {top}")
    return lines


def _config_lines(rows: list[dict]) -> list[str]:
    """A cold build process of every config in the folder (bench/cold.py)."""
    lines = ["cold build process of every config (median wall):",
             f"  {'config':<24} {'wall s':>8} {'CPU s':>8} {'peak RSS':>10} {'tree RSS':>10}"]
    for r in rows:
        name = Path(r["path"]).name
        if "skipped" in r:
            lines.append(f"  {name:<24} skipped: {r['skipped']}"[:200])
            continue
        failed = "" if r["returncode"] == 0 else f"  FAILED (exit {r['returncode']})"
        lines.append(f"  {name:<24} {r['seconds']:8.3f} {r['cpu_seconds']:8.3f} "
                     f"{_mib(r['peak_rss_bytes']):>10} {_mib(r['tree_rss_bytes']):>10}{failed}")
    return lines


def _basis_unit(basis: str) -> str:
    return {"vertices": "vert/s", "input faces": "faces in/s", "faces": "faces/s",
            "strand points": "points/s"}[basis]


def _exp(p):
    return "-" if p is None else f"{p:.3f}"


def _gib(n):
    return "? GiB" if n is None else f"{n / 2**30:.1f} GiB"


def _loadstr(load):
    return "-" if not load else " ".join(f"{x:.2f}" for x in load)


def format_batch_text(report: dict) -> str:
    lines = [f"hairgen bench --batch {report['count']}: {report['config']}",
             f"  {'run':<18} {'variants':>8} {'wall s':>8} {'per minute':>11} "
             f"{'median build s':>15}"]
    for label, r in report["runs"].items():
        lines.append(f"  {label:<18} {r['variants']:8d} {r['seconds']:8.2f} {r['per_minute']:11.2f}"
                     f" {r['build_seconds']:15.3f}")
    lines.append(targets_heading())
    for t in report["targets"]:
        lines.append(f"  {ok_word(t):<12} {t['name']:<36} {t['measured']:10.2f} variants/min"
                     f"  >= {t['target']:g}")
    return "\n".join(lines) + "\n"


def format_strands_text(report: dict) -> str:
    abc = "" if report["abc"] else " (no Alembic bindings: abc not written)"
    lines = [f"hairgen bench --strands: {report['config']}{abc}",
             f"  {'count':>8} {'points':>6} {'grow s':>8} {'usd s':>8} {'abc s':>8} "
             f"{'total s':>8} {'peak MB':>8}"]
    for r in report["sizes"]:
        lines.append(f"  {r['count']:8d} {r['points']:6d} {r['grow_s']:8.3f} {r['usd_s']:8.3f} "
                     f"{r['abc_s']:8.3f} {r['seconds']:8.3f} {r['peak_mb']:8.1f}")
    lines.append(targets_heading())
    for t in report["targets"]:
        measured = "-" if t["measured"] is None else f"{t['measured']:g} {t['unit']}"
        lines.append(f"  {ok_word(t):<12} {t['name']:<36} {measured:>12}  <= {t['target']:g}")
    return "\n".join(lines) + "\n"


def format_cards_text(report: dict) -> str:
    """`hairgen bench --cards`' report as plain text: each part's median, the measures per
    level, the memory, the target."""
    s = report["seconds"]
    lines = [f"hairgen bench --cards: {report['config']}: {report['strands']} strands x "
             f"{report['points']} points, levels {report['levels']}, "
             f"{report['atlas']}² atlas, median of {report['repeat']} after a warm-up",
             f"  strips {s['strips']:.3f} s, atlas + textures {s['atlas']:.3f} s, meshes "
             f"{s['meshes']:.3f} s: {report['total']:.3f} s; peak {report['peak_mb']:.1f} MB "
             f"(tracemalloc); measures {report['measure_s']:.3f} s",
             f"  {'level':>5} {'cards':>6} {'vertices':>9} {'budget':>7} {'IoU':>6} "
             f"{'coverage':>8} {'layers':>6} {'p95':>4} {'scalp':>6}"]
    for k, f in enumerate(report["figures"]):
        if "iou" in f:
            tail = (f" {f['iou']:6.3f} {f['coverage']:8.3f} {f['layers_mean']:6.2f} "
                    f"{f['layers_p95']:4.0f} {f['scalp_exposed']:6.3f}")
        else:
            tail = "  (no EGL: not measured)"
        lines.append(f"  {k:5d} {f['cards']:6d} {f['vertices']:9d} {f['budget']:7d}{tail}")
    lines.append(targets_heading())
    for t in report["targets"]:
        lines.append(f"  {ok_word(t):<12} {t['name']:<48} {t['measured']:g} {t['unit']}  <= "
                     f"{t['target']:g}")
    return "\n".join(lines) + "\n"


def format_head_text(report: dict) -> str:
    """`hairgen bench --head`'s report as a plain-text table: per head its counts and each
    part's median seconds, the other formats' reads, a build process's memory, the targets."""
    m, c = report["machine"], report["config"]
    lines = [f"hairgen bench --head: {c['head']['mesh']} with the head section of {c['name']} "
             f"({c['path']})",
             f"machine: {m['cpu_count']} CPUs ({m['cpu_model']}), load average "
             f"{_loadstr(m['load_average'])}",
             "", f"in-process, median of {report['repeat']} after a warm-up (seconds):",
             f"  {'head':<34} {'vertices':>9} {'faces':>9} {'read':>7} {'fit':>7} "
             f"{'conform':>8} {'measure':>8} {'total':>7}  read+fit+conform"]
    for h in report["heads"]:
        s = h["seconds"]
        lines.append(f"  {h['label'] + ': ' + h['file']:<34} {h['vertices']:9d} {h['faces']:9d} "
                     f"{s['read']:7.3f} {s['fit']:7.3f} {s['conform']:8.3f} {s['measure']:8.3f} "
                     f"{s['total']:7.3f}  {s['read+fit+conform']:.3f}")
        for fmt, r in h.get("reads", {}).items():
            lines.append(f"    the same head as {fmt} ({_mib(r['bytes'])}): read {r['read']:.3f}, "
                         f"read+fit+conform {r['read'] + s['fit'] + s['conform']:.3f}")
        p = h.get("process")
        if p:
            lines.append(f"    a build process on it (no preview): {p['seconds']:.1f} s wall, "
                         f"exit {p['returncode']}, peak RSS {_mib(p['peak_rss_bytes'])} "
                         f"(largest process), {_mib(p['tree_rss_bytes'])} (process tree)")
    hair = report["heads"][0]
    lines.append(f"  measure: the hair of a build of the config on each head (as given: "
                 f"{hair['hair_vertices']} vertices, {hair['hair_faces']} faces)")
    lines += ["", targets_heading(m.get("cpus_usable") or m.get("cpu_count"))]
    for t in report["targets"]:
        note = f"  ({t['note']})" if t["note"] else ""
        lines.append(f"  {ok_word(t):<12} {t['name']:<50} {_measured(t):>10}  {_target(t)}{note}")
    return "\n".join(lines) + "\n"
