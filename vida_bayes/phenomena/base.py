"""The common shape of a phenomenon (one small class per phenomenon)."""
from __future__ import annotations

from .._errors import VidaInputError
from ..fit.phenomenon import PhenomenonHooks
from ..priors import Prior, parse_prior


class Phenomenon(PhenomenonHooks):
    """Base class: parsing, the fit hooks, and the mapping of draws.

    Subclasses set ``kind``, ``PRIOR_KEYS`` (lognormal physical quantities with
    their units) and ``OTHER_KEYS``, and implement :meth:`derive` and
    :meth:`simulate`; they override the fit hooks of
    :class:`~vida_bayes.fit.phenomenon.PhenomenonHooks` they need (extra
    parameters, a gain on the force spectrum, extra likelihood terms).
    """

    kind = "none"
    PRIOR_KEYS: dict = {}
    OTHER_KEYS: set = set()

    def __init__(self, table: dict):
        allowed = {"kind", "doc", "simulate"} | set(self.PRIOR_KEYS) | set(self.OTHER_KEYS)
        for key in table:
            if key not in allowed:
                raise VidaInputError(
                    f"unknown key 'phenomenon.{key}' in the model card (allowed for {self.kind}: {', '.join(sorted(allowed))})"
                )
        self.priors: dict[str, Prior] = {}
        for key, unit in self.PRIOR_KEYS.items():
            if key not in table:
                raise VidaInputError(f"the {self.kind} card needs [phenomenon.{key}] ({unit})")
            prior = parse_prior(key, table[key], f"phenomenon.{key}")
            if prior.dist != "lognormal":
                raise VidaInputError(f"phenomenon.{key}: give a lognormal prior (median, sigma) for this positive quantity")
            self.priors[key] = prior
        self.table = table
        self.sim = dict(table.get("simulate", {}))
        self.validate()

    # -- checks ------------------------------------------------------------------
    def validate(self) -> None:
        """Refuse physically impossible values (subclasses add their own)."""

    def median(self, key: str) -> float:
        return float(self.priors[key].a)

    # -- fit hooks (the defaults are :class:`~vida_bayes.fit.phenomenon.PhenomenonHooks`') ------------------
    @property
    def knots_are_correction(self) -> bool:
        """With a parametric force spectrum the knots are a correction factor on it (start at 0)."""
        return getattr(self, "spectrum", "free") != "free"

    # -- outputs ---------------------------------------------------------------------
    def derive(self, result, idx, theta, force, t, rng):
        """Phenomenon series and summaries from posterior draws; returns ``(dataset_vars, summaries)``."""
        raise NotImplementedError

    def simulate(self, card, duration, fps, rng, from_prior=False):
        """Simulate the whole chain forward; returns a ``SimulatedRecord`` with phenomenon truth in ``extra``."""
        raise NotImplementedError
