"""The embedded demo (``vida demo``, what ``make demo`` runs): the whole pipeline, no download.

Stages, each timed (wall seconds, in ``demo_summary.json`` and printed):

1. **truth** -- the ``cantilever_tree`` card's wind simulation (60 s at 30 fps:
   tip displacement ``x`` in px about ``x_rest`` = 100 px, the true wind
   ``V(t)``) and the ``sailboat_pitch`` card's wave simulation (120 s at
   10 fps: mast angle in rad, the true elevation ``eta(t)`` in m).
2. **render** -- two videos with that truth (:mod:`vida_bayes.demo._render`):
   a textured branch whose tip moves by ``x - x_rest`` px (bending like the
   cantilever shape ``phi(h)``), and a sailboat whose mast rotates about its
   base by the angle (and heaves with ``eta``).
3. **track** -- :func:`vida_bayes.track_video`: one point on the tree's tip blob;
   two (mast top, then base) on the boat, giving ``angle``.
4. **fit** -- :func:`vida_bayes.fit_tracks` with the wind card (rest position
   known from the render, ``--rest X,0.5``) and the wave card.
5. **report** -- :func:`vida_bayes.report.make_report` for both fits.
6. **synth** -- :func:`vida_bayes.synthesize`: a shrub and a snow
   batch over the tree video, a boats batch over the boat video (8 draws each
   by default).

Everything is written under ``out``; :func:`truth_table` compares the truth
with the posterior's 90 % interval.  The wave height is compared with the
truth computed over the band the hull can see (the fit's
``visible_band_hz``): outside it the elevation is only its prior.
"""
from ._render import cantilever_shape, render_boat, render_tree
from ._run import BOAT_DURATION, BOAT_FPS, TREE_DURATION, TREE_FPS, run_demo
from ._truth import covered, format_table, realised_peak_period, truth_table, visible_band_height

__all__ = [
    "BOAT_DURATION",
    "BOAT_FPS",
    "TREE_DURATION",
    "TREE_FPS",
    "cantilever_shape",
    "covered",
    "format_table",
    "realised_peak_period",
    "render_boat",
    "render_tree",
    "run_demo",
    "truth_table",
    "visible_band_height",
]
