"""What a fit asks of a phenomenon, and :class:`NoPhenomenon`, the generic card's.

The fit calls these hooks on every model; a card without a ``[phenomenon]``
table gets :class:`NoPhenomenon` (no extra parameters, no gain on the force
spectrum, no extra likelihood term), so the generic oscillator and the wind
and wave cards go through the same code.  A phenomenon
(:class:`vida_bayes.phenomena.base.Phenomenon`) subclasses
:class:`PhenomenonHooks` and overrides what it adds.
"""
from __future__ import annotations

import numpy as np

from .._errors import VidaInputError


class PhenomenonHooks:
    """The fit's hooks, each with the "no phenomenon" default.

    ``theta`` below is ``(W, D)`` in the model's sampled coordinates; the
    phenomenon's own coordinates are the last ``len(extra_names)``
    (``model.n_base`` onwards).
    """

    kind = "none"
    #: names of the phenomenon's sampled coordinates
    extra_names: tuple = ()
    #: whether the knots are a correction factor on a parametric spectrum (start at 0) rather than the spectrum
    knots_are_correction = False
    #: whether the sampler may use the noise floor's coordinates (they assume no gain at Nyquist)
    allows_floor_coordinates = False

    def bind(self, y, dt, rest, options: dict) -> "PhenomenonHooks":
        """A copy configured for one fit (signal mean, rest position, user options)."""
        self.y_mean = float(np.mean(y))
        self.rest = rest
        self.options = dict(options or {})
        return self

    def extra_priors(self) -> list:
        """The priors of the extra coordinates, in order."""
        return []

    def default_extra(self, model):
        """The extra coordinates at their priors' centres (used in starting points)."""
        return np.array([p.to_z(p.a) if p.dist != "normal" else p.a for p in self.extra_priors()])

    def log_prior(self, z):
        """Log prior of the extra coordinates ``z`` (W, E)."""
        out = np.zeros(z.shape[0])
        for i, p in enumerate(self.extra_priors()):
            out = out + p.logpdf(z[:, i])
        return out

    def sample_prior(self, rng, size):
        pri = self.extra_priors()
        return np.stack([p.sample(rng, size) for p in pri], axis=1) if pri else np.zeros((size, 0))

    def log_gain(self, model, theta, omega=None):
        """``(ln gain on G_u at omega (W, F), at Nyquist (W,))`` or ``(None, None)``; ``omega=None``: the bins."""
        return None, None

    def extra_loglike(self, model, theta):
        """Log-likelihood terms the phenomenon adds to the Whittle ones, (W,)."""
        return np.zeros(np.atleast_2d(theta).shape[0])

    def staged_hold(self, model) -> list:
        """Columns of ``theta`` held, with ``omega0`` and ``gamma``, in the first stage of a staged start."""
        return []

    def scale_coordinate(self, model):
        """``(index, power)``: the force PSD is proportional to ``exp(power * theta[index])``, or ``None``
        when the knots set the scale (used to match a start's variance to the data's)."""
        return None

    def screen_knot_level(self, card) -> float:
        """The knots' value in screened prior draws (0: the knots correct a parametric spectrum)."""
        return 0.0


class NoPhenomenon(PhenomenonHooks):
    """The hooks of a card without a phenomenon: the force spectrum is the knots' alone."""

    allows_floor_coordinates = True

    def __init__(self, card_name: str = "card"):
        self.card_name = card_name

    def bind(self, y, dt, rest, options: dict) -> "NoPhenomenon":
        if options and options.get("reference_wind") is not None:
            raise VidaInputError(f"--reference-wind needs a wind card; '{self.card_name}' has no wind phenomenon")
        return super().bind(y, dt, rest, options)

    def screen_knot_level(self, card) -> float:
        return card.level_prior.a
