"""One-dimensional priors, as read from a model card.

Each prior acts on the sampler's unconstrained coordinate: positive physical
quantities (``omega0``, ``zeta``, ``sigma_noise``, PSD levels) are sampled as
their natural logarithm, so a ``loguniform`` prior is uniform in that
coordinate and a ``lognormal`` prior is normal in it.  Densities are given
with respect to the sampled coordinate and are vectorised over arrays.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._errors import VidaInputError

#: distribution name -> (required keys, whether it acts on log(value))
DISTRIBUTIONS = {
    "loguniform": (("lower", "upper"), True),
    "lognormal": (("median", "sigma"), True),
    "uniform": (("lower", "upper"), False),
    "normal": (("mean", "sd"), False),
}


@dataclass(frozen=True)
class Prior:
    """A proper one-dimensional prior.

    Parameters
    ----------
    name : str
        Parameter name (for messages).
    dist : str
        One of ``loguniform``, ``lognormal``, ``uniform``, ``normal``.
    a, b : float
        ``(lower, upper)``, ``(median, sigma)`` or ``(mean, sd)``.
    """

    name: str
    dist: str
    a: float
    b: float

    @property
    def log_scale(self) -> bool:
        """True when the sampled coordinate is ``log(value)``."""
        return DISTRIBUTIONS[self.dist][1]

    # -- sampled coordinate z -------------------------------------------------
    def logpdf(self, z):
        """Log density in the sampled coordinate ``z`` (``-inf`` outside the support)."""
        z = np.asarray(z, dtype=float)
        if self.dist in ("loguniform", "uniform"):
            lo, hi = (np.log(self.a), np.log(self.b)) if self.dist == "loguniform" else (self.a, self.b)
            inside = (z >= lo) & (z <= hi)
            return np.where(inside, -np.log(hi - lo), -np.inf)
        mu, sd = (np.log(self.a), self.b) if self.dist == "lognormal" else (self.a, self.b)
        return -0.5 * ((z - mu) / sd) ** 2 - np.log(sd * np.sqrt(2 * np.pi))

    def bounds(self):
        """Support of ``z`` as ``(lo, hi)`` (``None`` for unbounded)."""
        if self.dist == "loguniform":
            return (float(np.log(self.a)), float(np.log(self.b)))
        if self.dist == "uniform":
            return (self.a, self.b)
        return (None, None)

    def sample(self, rng: np.random.Generator, size=None):
        """Draws of the sampled coordinate ``z``."""
        if self.dist == "loguniform":
            return rng.uniform(np.log(self.a), np.log(self.b), size)
        if self.dist == "uniform":
            return rng.uniform(self.a, self.b, size)
        mu = np.log(self.a) if self.dist == "lognormal" else self.a
        return rng.normal(mu, self.b, size)

    def to_value(self, z):
        """Physical value from the sampled coordinate."""
        return np.exp(z) if self.log_scale else np.asarray(z)

    def to_z(self, value):
        """Sampled coordinate from a physical value."""
        return np.log(value) if self.log_scale else np.asarray(value, dtype=float)

    def contains(self, value) -> bool:
        """Whether ``value`` lies in the support."""
        lo, hi = self.bounds()
        z = float(self.to_z(value)) if (not self.log_scale or value > 0) else -np.inf
        if not np.isfinite(z):
            return False
        return (lo is None or z >= lo) and (hi is None or z <= hi)

    def describe(self) -> str:
        keys = DISTRIBUTIONS[self.dist][0]
        return f"{self.dist}({keys[0]}={self.a:g}, {keys[1]}={self.b:g})"


def parse_prior(name: str, table: dict, where: str) -> Prior:
    """Build a :class:`Prior` from a card table, refusing improper or empty ones."""
    if not isinstance(table, dict):
        raise VidaInputError(f"{where}: expected a table like {{dist = \"loguniform\", lower = .., upper = ..}}")
    dist = table.get("dist")
    if dist not in DISTRIBUTIONS:
        raise VidaInputError(
            f"{where}.dist: unknown or missing distribution {dist!r}; use one of {', '.join(DISTRIBUTIONS)}"
        )
    keys, log_scale = DISTRIBUTIONS[dist]
    allowed = {"dist", *keys, "doc"}
    for key in table:
        if key not in allowed:
            raise VidaInputError(f"{where}: unknown key {key!r} for a {dist} prior (allowed: {', '.join(sorted(allowed))})")
    for key in keys:
        if key not in table:
            raise VidaInputError(f"{where}: a {dist} prior needs '{key}'")
        if not isinstance(table[key], (int, float)) or isinstance(table[key], bool) or not np.isfinite(table[key]):
            raise VidaInputError(f"{where}.{key}: must be a finite number, got {table[key]!r}")
    a, b = float(table[keys[0]]), float(table[keys[1]])
    if dist in ("loguniform", "uniform"):
        if dist == "loguniform" and a <= 0:
            raise VidaInputError(f"{where}: loguniform lower bound must be > 0, got {a:g}")
        if not b > a:
            raise VidaInputError(f"{where}: the prior is empty (upper {b:g} <= lower {a:g}); give upper > lower")
    else:
        if dist == "lognormal" and a <= 0:
            raise VidaInputError(f"{where}: lognormal median must be > 0, got {a:g}")
        if not b > 0:
            raise VidaInputError(f"{where}: the prior is improper (spread {b:g} <= 0); give a positive spread")
    return Prior(name=name, dist=dist, a=a, b=b)
