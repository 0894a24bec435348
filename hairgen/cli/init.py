"""`hairgen init`: a shipped look's config, written out to start a look of one's own from.

The looks are the package's data (hairgen/looks, which is the repository's configs/), so that an
installed hairgen has them too; so is the head a fitted look names (heads/), which init copies
beside the config, where its relative head.mesh finds it.
"""

from __future__ import annotations

import difflib
import sys
from importlib import resources
from pathlib import Path

# One line each for `hairgen init --list`; tests/cli/test_init.py checks that it names every
# shipped look and no other.
LOOKS = {
    "default": "loose waves in shoulder-length brown hair; every key explained",
    "paper-figure3": "the paper's Figure 3 set-up: shoulder-length wavy hair with a fringe",
    "wavy-bob": "a chin-length wavy bob with a full fringe, the ends a little fuller",
    "gentle-wave": "long loose waves of dark blonde hair, the strands in slow S-curves",
    "a-line": "a blunt, straight, near-black A-line cut with a fringe, flaring at the ends",
    "tight-waves": "short black-brown hair set in small waves close to the head",
    "tight-curls": "a close curly crop: centimetre-deep coils over small crests",
    "sleek-straight": "long, straight, glossy black hair with a blunt fringe",
    "windswept": "long copper hair swept to one side by a strong sway",
    "rough": "the default's waves under strong noise: unkempt, textured hair",
    "game-cards": "game-ready with 20,000 strands and five levels of hair cards on one atlas",
    "game-ready": "the default as a LOD chain (50k, 12k, 3k) with baked normal maps",
    "film": "the default as a light mesh with a baked vector displacement map (OpenEXR)",
    "explore": "a batch of 36 variants to pick a look from (hairgen batch)",
    "fitted": "the default look fitted to a character's head (head-a.obj, copied beside it)",
}


def looks_folder():
    """The folder of the shipped looks' YAML files (a Traversable)."""
    return resources.files("hairgen").joinpath("looks")


def shipped_looks() -> list[str]:
    """The names of the shipped looks (their files' stems), sorted."""
    return sorted(f.name[:-len(".yaml")] for f in looks_folder().iterdir()
                  if f.name.endswith(".yaml"))


def listing(names: list[str], indent: str = "") -> str:
    """The looks, one line each: the name and what it is."""
    width = max(map(len, names))
    return "\n".join(f"{indent}{name:<{width}}  {LOOKS.get(name, '')}" for name in names)


def init(args) -> int:
    """`hairgen init [LOOK] [PATH]` and `hairgen init --list`: the exit status."""
    names = shipped_looks()
    if args.list:
        print(listing(names))
        return 0
    look = args.look.removesuffix(".yaml")
    if look not in names:  # one line of error, then the looks as --list gives them
        near = difflib.get_close_matches(look, names, n=1)
        hint = f" did you mean {near[0]}?" if near else ""
        print(f"hairgen: init: no look {look!r};{hint} the looks:\n{listing(names, '  ')}",
              file=sys.stderr)
        return 2
    path = Path(args.path) if args.path is not None else Path(f"{look}.yaml")
    if path.is_dir():
        path = path / f"{look}.yaml"
    text = looks_folder().joinpath(f"{look}.yaml").read_bytes()
    head = head_file(text)
    if head is not None and not can_copy_head(head, path.parent):
        print(f"hairgen: init: {path.parent / head} exists and is another head; name another "
              f"folder, e.g. hairgen init {look} my-{look}/", file=sys.stderr)
        return 2
    try:
        with open(path, "xb") as f:  # "x": never over a file the user has, even one made just now
            f.write(text)
        if head is not None:
            copy_head(head, path.parent)
    except FileExistsError:
        print(f"hairgen: init: {path} exists; name another path, e.g. hairgen init {look} "
              f"my-{look}.yaml", file=sys.stderr)
        return 2
    except FileNotFoundError:
        print(f"hairgen: init: no folder {path.parent} to write {path.name} in", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"hairgen: init: cannot write {path}: {exc.strerror}", file=sys.stderr)
        return 1
    print(f"{path}: the {look} look; build it with: hairgen build {path}")
    return 0


def head_file(text: bytes) -> str | None:
    """The head file a look's config names (head.mesh, relative to it), None where it has none."""
    import yaml

    head = yaml.safe_load(text).get("head")
    return head["mesh"] if head else None


def can_copy_head(mesh: str, folder: Path) -> bool:
    """Whether `folder` has no file at `mesh`'s path, or the shipped head's very bytes there."""
    target = folder / mesh
    return not target.exists() or (
        target.is_file() and target.read_bytes() == looks_folder().joinpath(mesh).read_bytes())


def copy_head(mesh: str, folder: Path) -> None:
    """The shipped head `mesh` copied into `folder` at the same relative path (kept where
    can_copy_head found it already there)."""
    data = looks_folder().joinpath(mesh).read_bytes()
    target = folder / mesh
    if target.is_file() and target.read_bytes() == data:
        return
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_bytes(data)
