"""index.html (SPEC §9): a static review page of the batch, written by hairgen itself.

One file beside the variant folders, opened from `file://` with no server and no network: its
style and its script are inline, its images and links are relative paths into the variant
folders. A card per variant shows its preview, id, varied values, status (a failed one its
error), faces, links to its GLB, USD and OBJ, and the command that writes its config to start a
look from (`hairgen config <out>/<name>/<folder> > my-look.yaml`, with --out as the batch was
given it, so it runs where the batch ran) beside a copy button. The cards are in the page itself
(readable with the script off); the script only sorts them, by any varied value, id, status,
faces or seconds, and copies a card's command. A variant with hair cards (SPEC §13) or strands
(§12) shows their previews beside its shell's (shell, cards, strands: the look's levels), on a
card a column wider for each.
"""

from __future__ import annotations

import html
import shlex

from hairgen.batch.sheet import PICTURES, key_labels, sheet_names
from hairgen.batch.variants import format_value

_STYLE = """
body { font: 14px/1.4 system-ui, sans-serif; margin: 16px; background: #1e1e1e; color: #e6e6e6; }
h1 { font-size: 18px; margin: 0 0 4px; }
.bar { margin: 8px 0 16px; display: flex; gap: 8px; align-items: center; flex-wrap: wrap; }
select, button { font: inherit; padding: 2px 6px; }
#cards { display: grid; grid-template-columns: repeat(auto-fill, minmax(260px, 1fr)); gap: 12px; }
.card { background: #2b2b2b; border-radius: 6px; padding: 8px; }
.card.failed { outline: 2px solid #d9534f; }
.card img { width: 100%; aspect-ratio: 1; object-fit: contain; background: #7f7f7f; display: block; }
.card.wide-2 { grid-column: span 2; }
.card.wide-3 { grid-column: span 3; }
.card .pair { display: grid; grid-auto-columns: 1fr; grid-auto-flow: column; gap: 6px; }
.card .none { width: 100%; aspect-ratio: 1; display: flex; align-items: center;
  justify-content: center; background: #3a3a3a; color: #bbb; }
.id { font-family: ui-monospace, monospace; font-weight: bold; }
table { border-collapse: collapse; margin: 4px 0; }
td { padding: 0 8px 0 0; vertical-align: top; overflow-wrap: anywhere;
  font-variant-numeric: tabular-nums; }
td.key { color: #aaa; white-space: nowrap; overflow: hidden; text-overflow: ellipsis;
  max-width: 130px; }
td.seed { font: 12px/1.63 ui-monospace, monospace; white-space: nowrap; }
.status-failed { color: #ff7b72; }
.error { color: #ff7b72; font-size: 12px; white-space: pre-wrap; word-break: break-word; }
a { color: #8ab4f8; margin-right: 8px; }
.config { display: flex; gap: 6px; align-items: flex-start; margin-top: 6px; }
.config code { flex: 1; user-select: all; font: 12px ui-monospace, monospace; word-break: break-all;
  background: #1e1e1e; padding: 2px 4px; border-radius: 3px; }
"""

# Sorting: numbers by value, everything else as text; a missing value sorts last.
_SCRIPT = """
(function () {
  const cards = document.getElementById("cards");
  const key = document.getElementById("sort-key");
  const order = document.getElementById("sort-order");
  function value(card, k) {
    const raw = card.dataset["s" + k];
    if (raw === undefined || raw === "") return null;
    const x = Number(raw);
    return Number.isFinite(x) && raw.trim() !== "" ? x : raw;
  }
  function sort() {
    const k = key.value, sign = order.dataset.dir === "desc" ? -1 : 1;
    const list = Array.from(cards.children);
    list.sort(function (a, b) {
      const x = value(a, k), y = value(b, k);
      if (x === null || y === null) return (x === null) - (y === null);
      if (typeof x === "number" && typeof y === "number") return sign * (x - y) ||
        Number(a.dataset.n) - Number(b.dataset.n);
      return sign * String(x).localeCompare(String(y)) || Number(a.dataset.n) - Number(b.dataset.n);
    });
    list.forEach(function (card) { cards.appendChild(card); });
  }
  key.addEventListener("change", sort);
  // Copy a card's command; where the clipboard is not offered (an older browser, a file://
  // page it refuses), the command is selected for Ctrl-C instead.
  cards.addEventListener("click", function (event) {
    const button = event.target.closest("button.copy");
    if (!button) return;
    const line = button.parentElement.querySelector("code");
    function say(word) {
      button.textContent = word;
      setTimeout(function () { button.textContent = "copy"; }, 1500);
    }
    function select() {
      const range = document.createRange();
      range.selectNodeContents(line);
      window.getSelection().removeAllRanges();
      window.getSelection().addRange(range);
      say("selected");
    }
    if (navigator.clipboard && navigator.clipboard.writeText) {
      navigator.clipboard.writeText(line.textContent).then(function () { say("copied"); }, select);
    } else {
      select();
    }
  });
  order.addEventListener("click", function () {
    order.dataset.dir = order.dataset.dir === "desc" ? "asc" : "desc";
    order.textContent = order.dataset.dir === "desc" ? "descending" : "ascending";
    sort();
  });
})();
"""


# what each picture beside the shell's shows, for its alt text
_ALT = {"preview_cards.png": "cards", "preview_strands.png": "strands"}


def _e(text) -> str:
    return html.escape(str(text), quote=True)


def _links(record: dict) -> list[tuple[str, str]]:
    """(label, file) of the asset's GLB, USD and OBJ, where it has them (a LOD chain's: LOD0's,
    SPEC §4)."""
    out = []
    for label, suffixes in (("GLB", (".glb",)), ("USD", (".usda", ".usdc", ".usdz")),
                            ("OBJ", (".obj",))):
        for name in sorted(record["files"]):
            if name.endswith(suffixes) and ("_LOD" not in name or "_LOD0." in name):
                out.append((label, name))
                break
    return out


def config_line(batch_dir: str, folder: str) -> str:
    """The command that writes a variant's resolved config to start a look from, run where the
    batch ran: `batch_dir` is the batch folder as the batch was given it (<out>/<name>)."""
    return f"hairgen config {shlex.quote(f'{batch_dir}/{folder}')} > my-look.yaml"


def index_html(name: str, keys: list[str], records: list[dict], batch_dir: str | None = None
               ) -> bytes:
    """The page's bytes for `records` (in batch order) varied over `keys`; `batch_dir`: the
    batch folder as the batch was given it (<out>/<name>), for each card's `hairgen config`."""
    batch_dir = name if batch_dir is None else batch_dir
    # the cards come in batch order: the first choice says so
    sort_keys = [("n", "batch order"), ("id", "id")] + [
        (f"k{i}", k) for i, k in enumerate(keys)] + [
        ("status", "status"), ("faces", "faces"), ("seconds", "seconds")]
    options = "".join(f'<option value="{_e(v)}">{_e(label)}</option>' for v, label in sort_keys)
    failed = sum(r["status"] == "failed" for r in records)
    short = key_labels(keys)
    cards = []
    for n, rec in enumerate(records):
        data = {"n": n, "sn": n, "sid": rec["id"], "sstatus": rec["status"],
                "sfaces": "" if rec["faces"] is None else rec["faces"],
                "sseconds": "" if rec["seconds"] is None else rec["seconds"]}
        for i, k in enumerate(keys):
            value = rec["values"].get(k)
            data[f"sk{i}"] = (value if isinstance(value, (int, float)) and
                              not isinstance(value, bool) else format_value(value))
        attrs = " ".join(f'data-{k}="{_e(v)}"' for k, v in data.items())
        folder = rec["name"]
        picture = (f'<img src="{_e(folder)}/preview.png" loading="lazy" '
                   f'alt="preview of {_e(rec["id"])}">'
                   if "preview.png" in rec["files"] else
                   f'<div class="none">{"failed" if rec["status"] == "failed" else "no preview"}'
                   "</div>")
        # SPEC §13, §12: the cards and the strands beside the shell, a column wider for each
        levels = [p for p in PICTURES[1:] if p in rec["files"]]
        if levels:
            picture = '<div class="pair">' + picture + "".join(
                f'<img src="{_e(folder)}/{p}" loading="lazy" alt="{_ALT[p]} of {_e(rec["id"])}">'
                for p in levels) + "</div>"
        rows = "".join(f'<tr><td class="key" title="{_e(k)}">{_e(short[k])}</td>'
                       f'<td>{_e(format_value(rec["values"][k]))}</td></tr>'
                       for k in keys if k in rec["values"])
        rows += (f'<tr><td class="key">seed</td><td class="seed">{_e(rec["seed"])}</td></tr>'
                 f'<tr><td class="key">status</td><td class="status-{_e(rec["status"])}">'
                 f'{_e(rec["status"])}</td></tr>')
        if rec["faces"] is not None:
            rows += f'<tr><td class="key">faces</td><td>{_e(rec["faces"])}</td></tr>'
        error = f'<div class="error">{_e(rec["error"])}</div>' if rec["error"] else ""
        links = "".join(f'<a href="{_e(folder)}/{_e(f)}">{_e(label)}</a>'
                        for label, f in _links(rec))
        config = ("" if rec["status"] == "failed" else
                  f'<div class="config"><code title="run it where the batch ran">'
                  f'{_e(config_line(batch_dir, folder))}</code>'
                  '<button type="button" class="copy">copy</button></div>')
        cls = ("card failed" if rec["status"] == "failed" else
               f"card wide-{1 + len(levels)}" if levels else "card")
        cards.append(f'<div class="{cls}" id="v-{_e(rec["id"])}" {attrs}>{picture}'
                     f'<div class="id">{_e(rec["id"])}</div><table>{rows}</table>{error}'
                     f'<div class="links">{links}</div>{config}</div>')
    summary = f"{len(records)} variants" + (f", {failed} failed" if failed else "")
    names = sheet_names(len(records))
    sheets = "".join(f'<a href="{_e(n)}">contact sheet{f" {k}" if len(names) > 1 else ""}</a>'
                     for k, n in enumerate(names, start=1))
    page = f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{_e(name)}: hairgen batch</title>
<style>{_STYLE}</style>
</head>
<body>
<h1>{_e(name)}</h1>
<div id="summary">{_e(summary)}; varied: {_e(", ".join(keys) or "seed only")}</div>
<div class="bar">
<label for="sort-key">sort by</label>
<select id="sort-key">{options}</select>
<button id="sort-order" type="button" data-dir="asc">ascending</button>
<a href="batch.json">batch.json</a><a href="batch.csv">batch.csv</a>
{sheets}
</div>
<div id="cards">
{chr(10).join(cards)}
</div>
<script>{_SCRIPT}</script>
</body>
</html>
"""
    return page.encode("utf-8")
