"""Scene cards: TOML files that give a synthetic scene its own physics and looks.

A scene declares its keys (:class:`Key`) in three places: ``[scene]`` (the
scene-wide physics), an optional list of objects (``[[branch]]``,
``[[boat]]``) and ``[render]`` (shared by every scene).  The defaults ship in
``models/scenes/<scene>.toml``; a user's ``--scene-card`` is merged over them:
scalar keys replace the default, and a list of objects, when given, replaces
the whole default list (keys missing from a user's object fall back to the
first default object's values).  Every key is checked: an unknown key, a wrong
type or a value out of range is a :class:`~vida_bayes._errors.VidaInputError`
that names the key and the file.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path

from .._errors import VidaInputError
from .._resources import scenes_dir

#: Folder of the shipped scene cards.
SCENE_DIR = scenes_dir()


@dataclass(frozen=True)
class Key:
    """One documented card key.

    ``kind`` is ``"float"``, ``"int"``, ``"str"``, ``"rgb"`` (three integers
    0..255) or ``"bool"``; ``lo``/``hi`` bound numbers (inclusive; ``lo_open``
    makes the lower bound strict); ``choices`` restricts strings.
    """

    kind: str
    doc: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    choices: tuple = ()


RENDER_KEYS = {
    "width": Key("int", "frame width in pixels when no --video is given", 16, 8192),
    "height": Key("int", "frame height in pixels when no --video is given", 16, 8192),
    "background": Key("rgb", "plain background colour (R, G, B) when no --video is given"),
    "ensemble_alpha": Key("float", "opacity of each draw in ensemble.mp4", 0.0, 1.0, lo_open=True),
    "label": Key("bool", "write the draw number in a corner of each clip"),
}


def _check_value(key: str, spec: Key, value, where: str):
    kind = spec.kind
    if kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise VidaInputError(f"{where}: '{key}' must be a number ({spec.doc}), got {value!r}")
        value = float(value)
    elif kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise VidaInputError(f"{where}: '{key}' must be an integer ({spec.doc}), got {value!r}")
    elif kind == "bool":
        if not isinstance(value, bool):
            raise VidaInputError(f"{where}: '{key}' must be true or false ({spec.doc}), got {value!r}")
        return value
    elif kind == "str":
        if not isinstance(value, str) or (spec.choices and value not in spec.choices):
            raise VidaInputError(f"{where}: '{key}' must be one of {', '.join(spec.choices)} ({spec.doc}), got {value!r}")
        return value
    elif kind == "rgb":
        if not (isinstance(value, list) and len(value) == 3 and all(isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 255 for v in value)):
            raise VidaInputError(f"{where}: '{key}' must be [R, G, B] with integers 0..255 ({spec.doc}), got {value!r}")
        return tuple(value)
    if spec.lo is not None and (value < spec.lo or (spec.lo_open and value == spec.lo)):
        op = ">" if spec.lo_open else ">="
        raise VidaInputError(f"{where}: '{key}' must be {op} {spec.lo:g} ({spec.doc}), got {value!r}")
    if spec.hi is not None and value > spec.hi:
        raise VidaInputError(f"{where}: '{key}' must be <= {spec.hi:g} ({spec.doc}), got {value!r}")
    return value


def _check_table(table, schema: dict, where: str, require: bool = True) -> dict:
    if not isinstance(table, dict):
        raise VidaInputError(f"{where}: expected a table")
    unknown = sorted(set(table) - set(schema))
    if unknown:
        raise VidaInputError(f"{where}: unknown key '{unknown[0]}' (known: {', '.join(schema)})")
    if require:
        missing = [k for k in schema if k not in table]
        if missing:
            raise VidaInputError(f"{where}: missing key '{missing[0]}' ({schema[missing[0]].doc})")
    return {k: _check_value(k, schema[k], v, where) for k, v in table.items()}


def _read_toml(path: Path) -> dict:
    from .._io import read_toml

    return read_toml(path, f"scene card '{path}'")


def load_scene_card(scene_cls, path=None) -> dict:
    """The checked, merged card for ``scene_cls`` (its defaults, with ``path`` over them).

    Returns ``{"scene": {...}, "render": {...}, <objects>: [{...}, ...], "path": str | None}``.
    """
    default_path = SCENE_DIR / f"{scene_cls.name}.toml"
    base = _read_toml(default_path)
    card = _validate(scene_cls, base, str(default_path), require=True)
    if path is None:
        card["path"] = None
        return card
    path = Path(path)
    user = _read_toml(path)
    where = f"scene card '{path}'"
    user = _validate(scene_cls, user, where, require=False)
    merged = copy.deepcopy(card)
    merged["scene"].update(user.get("scene", {}))
    merged["render"].update(user.get("render", {}))
    if scene_cls.objects and scene_cls.objects in user:
        template = card[scene_cls.objects][0]
        merged[scene_cls.objects] = [{**template, **obj} for obj in user[scene_cls.objects]]
    merged["path"] = str(path)
    scene_cls.check_card(merged, where)
    return merged


def _validate(scene_cls, raw: dict, where: str, require: bool) -> dict:
    tables = {"scene", "render"} | ({scene_cls.objects} if scene_cls.objects else set())
    unknown = sorted(set(raw) - tables)
    if unknown:
        raise VidaInputError(f"{where}: unknown table or key '{unknown[0]}' (a {scene_cls.name} card has [{'], ['.join(sorted(tables))}])")
    out = {
        "scene": _check_table(raw.get("scene", {}), scene_cls.scene_keys, f"{where} [scene]", require),
        "render": _check_table(raw.get("render", {}), RENDER_KEYS, f"{where} [render]", require),
    }
    if scene_cls.objects:
        objs = raw.get(scene_cls.objects)
        if objs is None:
            if require:
                raise VidaInputError(f"{where}: needs at least one [[{scene_cls.objects}]] table")
        else:
            if not isinstance(objs, list) or not objs:
                raise VidaInputError(f"{where}: '{scene_cls.objects}' must be one or more [[{scene_cls.objects}]] tables")
            out[scene_cls.objects] = [
                _check_table(o, scene_cls.object_keys, f"{where} [[{scene_cls.objects}]] #{i + 1}", require)
                for i, o in enumerate(objs)
            ]
    if require:
        scene_cls.check_card(out, where)
    return out
