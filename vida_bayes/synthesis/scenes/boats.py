"""Boats: synthetic hulls elsewhere on the water, moved by the posterior wave field (paper §5.2, Fig. 12).

``eta(t)`` is the posterior surface elevation at the observed boat, a
unidirectional sea travelling at ``wave_direction_deg`` (``phenomenon.nc``
attribute; 0 = along the observed boat's pitch axis, taken as the image's
horizontal, +x to the right).  A synthetic boat at ``(x_m, y_m)`` on the water
sees the same wave delayed by its distance along the wave direction: each
Fourier component of ``eta`` is multiplied by ``exp(-j k s)``, ``k = omega²/g``
(deep water, phase speed ``g/omega``; with the fit card's ``water_depth``, the
finite-depth ``omega² = g k tanh(k h)``, which also sets the pressure's decay).  Its rectangular block hull (length L,
beam B, draft d, height H, heading) turns the wave into a Froude–Krylov heave
force and pitch and roll moments (:func:`.._physics.froude_krylov`), and::

    alpha'' + gamma alpha' + omega0² alpha = M / (f I),   I_p = m (L² + H²)/12,  I_r = m (B² + H²)/12,
    z''     + gamma z'     + omega0² z     = F / (f m),   m = rho L B d

with the natural frequencies and damping ratios of the card and ``f`` its
added-inertia factor, integrated exactly (first-order hold, periodic steady
state).
"""
from __future__ import annotations

import numpy as np

from ..._errors import VidaInputError
from .._card import Key
from .._physics import G, froude_krylov, periodic_interp, propagate, sdof_periodic
from .base import Scene, Var, bgr, fixed, SHIFT


class Boats(Scene):
    name = "boats"
    needs = "waves"
    objects = "boat"
    scene_keys = {
        "water_density": Key("float", "rho, kg/m^3", 0.0, None, lo_open=True),
        "gravity": Key("float", "g, m/s^2", 0.0, None, lo_open=True),
        "oversample": Key("int", "integration steps per fit sample", 1, 64),
        "water_color": Key("rgb", "colour of the drawn water line at each boat (R, G, B)"),
    }
    object_keys = {
        "x_m": Key("float", "position on the water along the observed boat's pitch axis (image right), m"),
        "y_m": Key("float", "position across it (away from the camera), m"),
        "heading_deg": Key("float", "direction of the boat's bow from the +x axis, degrees"),
        "length_m": Key("float", "hull length L, m", 0.0, None, lo_open=True),
        "beam_m": Key("float", "hull beam B, m", 0.0, None, lo_open=True),
        "draft_m": Key("float", "hull draft d, m", 0.0, None, lo_open=True),
        "height_m": Key("float", "hull block height H, m (> draft)", 0.0, None, lo_open=True),
        "mast_m": Key("float", "mast height above the deck, m (0: no mast)", 0.0),
        "added_inertia_factor": Key("float", "f: multiplies the mass and inertia for added mass (1 = none)", 1.0),
        "pitch_f0_hz": Key("float", "pitch natural frequency, Hz", 0.0, None, lo_open=True),
        "pitch_damping_ratio": Key("float", "pitch damping ratio", 0.0, 2.0, lo_open=True),
        "roll_f0_hz": Key("float", "roll natural frequency, Hz", 0.0, None, lo_open=True),
        "roll_damping_ratio": Key("float", "roll damping ratio", 0.0, 2.0, lo_open=True),
        "heave_f0_hz": Key("float", "heave natural frequency, Hz (hydrostatic: sqrt(g/d)/2pi)", 0.0, None, lo_open=True),
        "heave_damping_ratio": Key("float", "heave damping ratio", 0.0, 2.0, lo_open=True),
        "view": Key("str", "what the camera sees: 'side' shows pitch (bow to the image right), 'bow' shows roll", choices=("side", "bow")),
        "image_x": Key("float", "hull centre, fraction of the frame width", -1.0, 2.0),
        "waterline_y": Key("float", "waterline, fraction of the frame height from the top", -1.0, 2.0),
        "pixels_per_metre": Key("float", "image scale at this boat, px per m (smaller = farther)", 0.0, None, lo_open=True),
        "exaggerate": Key("float", "multiplies the drawn angles and heave (1 = true motion)", 0.0, None, lo_open=True),
        "color": Key("rgb", "hull colour (R, G, B)"),
    }
    csv_vars = ("pitch", "roll", "heave", "mast_top_x_px", "mast_top_y_px")
    primary = "pitch"

    @classmethod
    def check_card(cls, card, where):
        for i, b in enumerate(card.get("boat", [])):
            if b["height_m"] <= b["draft_m"]:
                raise VidaInputError(f"{where} [[boat]] #{i + 1}: 'height_m' must exceed 'draft_m' (the hull must float)")

    def responses(self, eta, dt, wave_dir_deg, depth=None):
        """Pitch, roll (rad), heave (m) and elevation (m) at each boat on the fine grid, (D, M, B) each.

        ``depth``: the water's depth (m), ``None`` for deep water (the fit's card's ``water_depth``)."""
        rho, g, ov = self.p["water_density"], self.p["gravity"], self.p["oversample"]
        n = eta.shape[1]
        m_fine, h = n * ov, dt / ov
        th = np.radians(wave_dir_deg)
        out = {k: np.empty((eta.shape[0], m_fine, len(self.items))) for k in ("pitch", "roll", "heave", "eta")}
        for i, b in enumerate(self.items):
            s = b["x_m"] * np.cos(th) + b["y_m"] * np.sin(th)
            E, omega = propagate(eta, dt, s, g, depth)
            F, Mp, Mr = froude_krylov(omega, b["length_m"], b["beam_m"], b["draft_m"],
                                      th - np.radians(b["heading_deg"]), rho, g, depth)
            L, B, d, H, f = b["length_m"], b["beam_m"], b["draft_m"], b["height_m"], b["added_inertia_factor"]
            mass = rho * L * B * d * f

            def fine(X):
                return np.fft.irfft(X * ov, n=m_fine, axis=-1)

            out["eta"][:, :, i] = fine(E)
            for key, X, inertia in (("pitch", Mp, mass * (L**2 + H**2) / 12), ("roll", Mr, mass * (B**2 + H**2) / 12),
                                    ("heave", F, mass)):
                w0 = 2 * np.pi * b[f"{key}_f0_hz"]
                out[key][:, :, i] = sdof_periodic(fine(X * E) / inertia, w0, 2 * b[f"{key}_damping_ratio"] * w0, h)
        return out, h

    def _place(self, i, width, height):
        b = self.items[i]
        return np.array([b["image_x"] * width, b["waterline_y"] * height])

    def simulate(self, drive):
        wave_dir = float(drive.attrs.get("wave_direction_deg", 0.0))
        depth = float(drive.attrs.get("water_depth_m", 0.0)) or None  # 0: deep water
        fine, h = self.responses(drive.series, drive.dt, wave_dir, depth)
        at = {k: np.moveaxis(periodic_interp(np.moveaxis(v, 1, 2), h, drive.t_frames), 2, 1) for k, v in fine.items()}
        tilt = np.empty_like(at["pitch"])
        top = np.empty(at["pitch"].shape + (2,))
        for i, b in enumerate(self.items):
            ang = at["pitch"][:, :, i] if b["view"] == "side" else at["roll"][:, :, i]
            tilt[:, :, i] = -ang * b["exaggerate"]  # bow (or +y side) up tilts the mast to the image left
            c = self._place(i, drive.width, drive.height)
            ppm = b["pixels_per_metre"]
            lift = at["heave"][:, :, i] * b["exaggerate"] * ppm
            hgt = (b["height_m"] - b["draft_m"] + b["mast_m"]) * ppm
            top[:, :, i, 0] = c[0] + hgt * np.sin(tilt[:, :, i])
            top[:, :, i, 1] = c[1] - lift - hgt * np.cos(tilt[:, :, i])
        return {
            "pitch": Var(at["pitch"], "rad", "pitch angle, bow up positive"),
            "roll": Var(at["roll"], "rad", "roll angle, +y side up positive"),
            "heave": Var(at["heave"], "m", "heave, up positive"),
            "eta": Var(at["eta"], "m", "wave elevation at the boat"),
            "mast_tilt": Var(tilt, "rad", "drawn mast angle from vertical, + to the image right (exaggerated)"),
            "mast_top_x_px": Var(top[..., 0], "px", "mast top in the image, x (right)"),
            "mast_top_y_px": Var(top[..., 1], "px", "mast top in the image, y (down)"),
        }

    def draw(self, img, traj, d, k):
        import cv2  # OpenCV is slow to import: only where frames are read or drawn

        for i, b in enumerate(self.items):
            ppm, ex = b["pixels_per_metre"], b["exaggerate"]
            c = self._place(i, img.shape[1], img.shape[0])
            phi = traj["mast_tilt"].values[d, k, i]
            lift = traj["heave"].values[d, k, i] * ex * ppm
            span = (b["length_m"] if b["view"] == "side" else b["beam_m"]) * ppm / 2
            free, draft = (b["height_m"] - b["draft_m"]) * ppm, b["draft_m"] * ppm
            hull = np.array([[-span, -free], [span * (1.1 if b["view"] == "side" else 1.0), -free],
                             [span * 0.8, draft], [-span * 0.85, draft]])
            mast = np.array([[0.0, -free], [0.0, -free - b["mast_m"] * ppm]])
            rot = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
            shift = c + np.array([0.0, -lift])
            hull_px, mast_px = hull @ rot.T + shift, mast @ rot.T + shift
            cv2.fillPoly(img, [fixed(hull_px)], bgr(b["color"]), cv2.LINE_AA, SHIFT)
            if b["mast_m"] > 0:
                cv2.line(img, tuple(fixed(mast_px[0])), tuple(fixed(mast_px[1])), bgr(b["color"]),
                         max(1, int(round(0.08 * ppm))), cv2.LINE_AA, SHIFT)
            wl = c[1] - traj["eta"].values[d, k, i] * ex * ppm
            cv2.line(img, tuple(fixed((c[0] - 1.6 * span, wl))), tuple(fixed((c[0] + 1.6 * span, wl))),
                     bgr(self.p["water_color"]), 1, cv2.LINE_AA, SHIFT)
