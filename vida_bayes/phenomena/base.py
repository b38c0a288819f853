"""The common shape of a phenomenon (one small class per phenomenon)."""
from __future__ import annotations

import numpy as np

from .._errors import VidaInputError
from ..priors import Prior, parse_prior


class Phenomenon:
    """Base class: parsing, optional fit hooks, and the mapping of draws.

    Subclasses set ``kind``, ``PRIOR_KEYS`` (lognormal physical quantities with
    their units) and ``OTHER_KEYS``, and implement :meth:`derive` and
    :meth:`simulate`.  The fit hooks default to "no extra parameters, no gain,
    no extra likelihood term".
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

    # -- fit hooks -----------------------------------------------------------------
    extra_names: tuple = ()

    def bind(self, y, dt, rest, options: dict) -> "Phenomenon":
        """A copy configured for one fit (signal mean, rest position, user options)."""
        self.y_mean = float(np.mean(y))
        self.rest = rest
        self.options = dict(options or {})
        return self

    def default_extra(self, model):
        return np.array([p.to_z(p.a) if p.dist != "normal" else p.a for p in self.extra_priors()])

    def extra_priors(self) -> list:
        return []

    def log_prior(self, z):
        out = np.zeros(z.shape[0])
        for i, p in enumerate(self.extra_priors()):
            out = out + p.logpdf(z[:, i])
        return out

    def sample_prior(self, rng, size):
        pri = self.extra_priors()
        return np.stack([p.sample(rng, size) for p in pri], axis=1) if pri else np.zeros((size, 0))

    def log_gain(self, model, theta, omega=None):
        return None, None

    def staged_hold(self, model) -> list:
        """Columns of ``theta`` held, with ``omega0`` and ``gamma``, in the first stage of a staged start."""
        return []

    def scale_coordinate(self, model):
        """``(index, power)``: the force PSD is proportional to ``exp(power * theta[index])``, or ``None``
        when the knots set the scale (used to match a start's variance to the data's)."""
        return None

    def extra_loglike(self, model, theta):
        return np.zeros(np.atleast_2d(theta).shape[0])

    # -- outputs ---------------------------------------------------------------------
    def derive(self, result, idx, theta, force, t, rng):
        """Phenomenon series and summaries from posterior draws; returns ``(dataset_vars, summaries)``."""
        raise NotImplementedError

    def simulate(self, card, duration, fps, rng, from_prior=False):
        """Simulate the whole chain forward; returns a ``SimulatedRecord`` with phenomenon truth in ``extra``."""
        raise NotImplementedError
