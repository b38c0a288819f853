"""``--set KEY=VALUE``: change a model card's keys from the command line.

A key is the card's TOML path written with dots (``phenomenon.branch_length_px``,
``prior.omega0.high``, ``sampler.n_walkers``); the value is read as a TOML value
(``600``, ``0.08``, ``"auto"``, ``[0.1, 2.0]``, ``{kind = "lognormal", median = 0.08, sd = 0.2}``)
and, when it is not one, as a bare string (``--set likelihood.kind=auto``).  The changed card is
validated exactly like a card file, so an unknown or mistyped key is refused with its name.
The overrides are kept on the card (:attr:`vida_bayes.cards.Card.overrides`) and recorded in
the fit's ``summary.json`` (``provenance.card_set``), so a fit folder says which card it used.
"""
from __future__ import annotations

import copy
import tomllib
from ._errors import VidaInputError
from .cards import Card, card_from_dict, load_card


def parse_value(text: str):
    """A ``--set`` value: a TOML value, or the text itself when it is not one."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_assignments(items) -> dict:
    """``["KEY=VALUE", ...]`` -> ``{KEY: value}`` in the order given (a later KEY wins).

    Raises
    ------
    VidaInputError
        On an item without ``=`` or with an empty key or key part.
    """
    out = {}
    for item in items or ():
        key, sep, value = str(item).partition("=")
        key = key.strip()
        if not sep or not key or any(not part for part in key.split(".")):
            raise VidaInputError(f"--set: expected KEY=VALUE with a dotted card key (e.g. prior.omega0.high=20), got {item!r}")
        out[key] = parse_value(value.strip())
    return out


def apply_overrides(raw: dict, overrides: dict) -> dict:
    """A copy of a card's parsed TOML with each dotted key set to its value.

    Tables on the way are created when missing (the card's validation then judges the key);
    a key that runs through a value that is not a table is refused.  ``raw`` is not changed.
    """
    new = copy.deepcopy(raw)
    for key, value in overrides.items():
        parts = key.split(".")
        table = new
        for i, part in enumerate(parts[:-1]):
            nxt = table.setdefault(part, {})
            if not isinstance(nxt, dict):
                where = ".".join(parts[: i + 1])
                raise VidaInputError(f"--set {key}: '{where}' is a value in the card, not a table")
            table = nxt
        table[parts[-1]] = copy.deepcopy(value)
    return new


def load_card_with(card, overrides: dict | None = None):
    """Load a model card (name, path or :class:`~vida_bayes.cards.Card`) with ``--set`` overrides applied.

    Raises
    ------
    VidaInputError
        When the card cannot be read, or the changed card is not a valid card (the message
        names the key).
    """
    base = card if isinstance(card, Card) else load_card(card)
    if not overrides:
        return base
    merged = {**getattr(base, "overrides", {}), **overrides}
    raw = apply_overrides(base.raw, overrides)
    try:
        new = card_from_dict(raw, path=base.path)
    except VidaInputError as exc:
        raise VidaInputError(f"with --set: {exc}") from None
    new.overrides = merged
    return new


def card_set_from_summary(summary: dict) -> dict:
    """The ``--set`` overrides recorded in a fit's ``summary.json`` (``{}`` when none)."""
    return dict((summary.get("provenance") or {}).get("card_set") or {})


def assignments_text(overrides: dict) -> list:
    """The overrides as ``KEY=VALUE`` strings (TOML values), e.g. for a command line."""
    return [f"{k}={_toml_value(v)}" for k, v in overrides.items()]


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"no TOML form for {v!r}")


__all__ = ["parse_value", "parse_assignments", "apply_overrides", "load_card_with", "card_set_from_summary"]
