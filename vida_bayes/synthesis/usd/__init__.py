"""Posterior batches and phenomenon draws as USD stages (``vida synth --usd``, ``vida export --usd``).

Needs Pixar's ``pxr`` modules (``pip install 'vida_bayes[usd]'``, which
installs ``usd-core``); without them the ``--usd`` options stop with one line
saying so, before any work.  One module per scene (``shrub.py``,
``snow.py``, ``boats.py``) authors one draw's prims; adding a scene is one
module and one line in :data:`WRITERS`.

Every stage
-----------
* ``metersPerUnit = 1``, ``upAxis = "Z"``; geometry in metres.
* ``timeCodesPerSecond = framesPerSecond =`` the frame rate of the batch
  (``vida synth``'s output rate, the fit's by default; the fit's sample rate
  for ``vida export``); time code ``= t * fps`` with ``t`` the record's time
  in s, so ``startTimeCode``/``endTimeCode`` are the first and last frame
  (``t_start * fps`` and ``t_start * fps + n - 1``).
* ``defaultPrim`` ``/VIDA`` (an ``Xform`` of kind ``assembly``).
* The root layer's ``customLayerData["vida_bayes"]``: the provenance —
  ``command``, ``vida_bayes`` version, ``fit_dir``, ``input_path`` and
  ``input_sha256`` (the tracks file the fit read), ``card``, ``fit_seed``,
  ``seed`` (of this batch), ``phenomenon``, ``phenomenon_draws`` (the
  indices into ``phenomenon.nc`` of the draws in the stage, in order),
  ``fps``, ``t_start``.

A synthesis batch (``<scene>.usdc`` beside the clips)
-----------------------------------------------------
* ``/VIDA/draw_<k>`` (``Xform``), one per selected draw ``k = 0..D-1``, in
  the order of ``trajectories.nc``'s ``draw`` axis, holding the scene's
  objects for that draw (see each scene module for its geometry):
  ``branch_<i>`` (``BasisCurves``), ``flakes`` (``Points``) or ``boat_<i>``
  (``Xform`` over ``hull`` ``Mesh`` and ``mast`` ``Cylinder``).
* A VariantSet ``draw`` on ``/VIDA`` with variants ``draw_0`` ...
  ``draw_<D-1>`` (only that draw active) and ``ensemble`` (every draw at
  once, overlaid; the default selection).

Attributes an artist can wire (custom, namespaced ``vida:``, each with its
documentation and ``customData.units``; sampled at every time code unless
said otherwise):

==========================  ===========================  =====  ==============================================
attribute                   on                           units  meaning
==========================  ===========================  =====  ==============================================
``vida:phenomenonDraw``     ``draw_<k>``                 --     index of this draw in ``phenomenon.nc`` (int, not sampled)
``vida:windSpeed``          ``draw_<k>`` (shrub, snow)   m/s    posterior wind speed V(t) at the plant (shrub) or the observed tree (snow)
``vida:tipDisplacement``    ``branch_<i>``               m      the branch's tip displacement x'(t), + downwind
``vida:eta``                ``boat_<i>``                 m      posterior wave elevation eta(t) at that boat
==========================  ===========================  =====  ==============================================

The phenomenon alone (``vida export FIT_DIR --usd``)
----------------------------------------------------
One prim, ``/VIDA/phenomenon`` (a ``Scope``), with
``vida:windSpeed:draw_<k>`` (m/s) or ``vida:eta:draw_<k>`` (m) per exported
draw, ``vida:<name>:median``, ``:q05`` and ``:q95`` (over every draw in
``phenomenon.nc``), sampled at the fit's samples, and
``vida:phenomenonDraws`` (int[], not sampled).  The draws are chosen as
``vida synth`` chooses them, so the same ``--draws`` and ``--seed`` give the
same draws in the same order.
"""
from __future__ import annotations

from ._stage import INSTALL_HINT, ROOT, require_pxr
from ._write import write_batch, write_phenomenon

__all__ = ["INSTALL_HINT", "ROOT", "require_pxr", "write_batch", "write_phenomenon"]
