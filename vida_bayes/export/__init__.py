"""``vida export``: a fit's posterior phenomenon draws as animation data, for artists who bring their own objects.

``vida export FIT_DIR --usd --out FILE`` (:func:`export_usd`) writes the
draws of the wind ``V(t)`` or wave elevation ``eta(t)`` as time-sampled
attributes on one prim of a USD stage; the layout is documented in
:mod:`vida_bayes.synthesis.usd`.  Needs ``usd-core`` (``pip install
'vida_bayes[usd]'``).
"""
from __future__ import annotations

from ._usd import export_usd

__all__ = ["export_usd"]
