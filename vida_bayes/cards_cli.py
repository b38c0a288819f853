"""``vida card``: list the shipped cards, show one, copy one to start a card of your own.

``vida card list`` names the model cards (``models/*.toml``) and the scene cards
(``models/scenes/*.toml``); ``vida card show NAME`` prints a card's file, comments and all;
``vida card copy NAME --out FILE`` writes that file for you to edit (then pass it as
``--model FILE`` or ``--scene-card FILE``).  A name may also be a path to a TOML file.
"""
from __future__ import annotations

from pathlib import Path

from ._errors import VidaInputError


def register(sub) -> None:
    p = sub.add_parser(
        "card",
        help="list, show or copy the shipped model and scene cards",
        description="The model cards (vida fit/simulate/calibrate --model NAME) and the scene cards "
        "(vida synth --scene NAME) shipped with vida_bayes. Copy one to describe your own scene, "
        "or change single keys on the command line with --set KEY=VALUE.",
    )
    action = p.add_subparsers(dest="card_command", metavar="ACTION")
    a = action.add_parser("list", help="the shipped cards, one a line")
    a.set_defaults(func=run_list)
    s = action.add_parser("show", help="print a card's TOML file")
    s.add_argument("name", help="card name (see 'vida card list') or a TOML path")
    s.set_defaults(func=run_show)
    c = action.add_parser("copy", help="copy a card's TOML file to edit it")
    c.add_argument("name", help="card name (see 'vida card list') or a TOML path")
    c.add_argument("--out", required=True, help="file to write (refused if it exists)")
    c.set_defaults(func=run_copy)
    p.set_defaults(func=lambda args: _usage(p))


def _usage(parser) -> int:
    parser.print_help()
    return 2


def shipped_cards() -> dict:
    """``{"model": {name: path}, "scene": {name: path}}`` of the cards shipped with the package."""
    from ._resources import models_dir, scenes_dir

    return {
        "model": {q.stem: q for q in sorted(models_dir().glob("*.toml"))},
        "scene": {q.stem: q for q in sorted(scenes_dir().glob("*.toml"))},
    }


def card_file(name: str) -> Path:
    """The TOML file of a model card, a scene card (``scene/NAME`` or a name only a scene has) or a path."""
    cards = shipped_cards()
    p = Path(name)
    if p.is_file():
        return p
    stem = name[:-5] if name.endswith(".toml") else name
    if stem.startswith("scene/") or stem.startswith("scenes/"):
        stem = stem.split("/", 1)[1]
        if stem in cards["scene"]:
            return cards["scene"][stem]
    elif stem in cards["model"]:
        return cards["model"][stem]
    elif stem in cards["scene"]:
        return cards["scene"][stem]
    names = [*cards["model"], *(f"scene/{k}" for k in cards["scene"])]
    raise VidaInputError(f"card '{name}' not found: give a path to a TOML file or one of: {', '.join(names)}")


def _description(path: Path) -> str:
    """``[card] description`` of a model card, or the first comment line of a scene card."""
    import tomllib

    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError):
        return ""
    desc = raw.get("card", {}).get("description") if isinstance(raw.get("card"), dict) else None
    if desc:
        return str(desc)
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.startswith("#"):
            return line.lstrip("# ").split(" — ", 1)[-1].split(" (`", 1)[0].strip()
    return ""


def run_list(args) -> int:
    cards = shipped_cards()
    print("model cards (--model NAME):")
    for name, path in cards["model"].items():
        print(f"  {name:<28} {_description(path)}")
    print("scene cards (vida synth --scene NAME; vida card show scene/NAME):")
    for name, path in cards["scene"].items():
        print(f"  {name:<28} {_description(path)}")
    return 0


def run_show(args) -> int:
    print(card_file(args.name).read_text(encoding="utf-8"), end="")
    return 0


def run_copy(args) -> int:
    from ._io import write_text_atomic

    src = card_file(args.name)
    out = Path(args.out)
    if out.exists():
        raise VidaInputError(f"--out {out}: exists; give a new file name")
    if not out.parent.is_dir():
        raise VidaInputError(f"--out {out}: the folder {out.parent} does not exist")
    write_text_atomic(out, src.read_text(encoding="utf-8"))
    kind = "--scene-card" if src.parent.name == "scenes" else "--model"
    print(f"wrote {out}: edit it, then pass {kind} {out}")
    return 0
