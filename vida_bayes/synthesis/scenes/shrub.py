"""Shrub: a synthetic plant of a few cantilever branches swaying in the posterior wind (paper §4.4, Fig. 9a).

Each branch is a cantilever of its own length ``l``, diameter ``D``, wood
density, drag coefficient, natural frequency and damping ratio.  Its tip
displacement ``x'`` (m) obeys the generalised SDOF of DESIGN.md "Phenomena"::

    x'' + gamma' x' + omega0'² x' = kappa' V(t - Delta)²,
    kappa' = c_shape C_D sigma_air 2 / (pi rho_wood D)   (m/s² per (m/s)², c_shape = 81/52)

integrated exactly (first-order hold, periodic steady state), and the branch
bends as ``phi(h) x'`` with ``phi(h) = (h/l)²(6 - 4h/l + (h/l)²)/3``.  ``V`` is
the posterior wind at the observed tree, delayed by ``Delta = distance /
mean(V)`` when the plant stands downwind of it (frozen turbulence).
"""
from __future__ import annotations

import numpy as np

from .._card import Key
from .._physics import beam_shape, drag_factor, fine_grid, periodic_interp, sdof_periodic
from .base import Scene, Var, bgr, fixed, SHIFT


class Shrub(Scene):
    name = "shrub"
    needs = "wind"
    objects = "branch"
    scene_keys = {
        "air_density": Key("float", "sigma_air, air density in kg/m^3", 0.0, 10.0, lo_open=True),
        "pixels_per_metre": Key("float", "image scale at the plant, px per m", 0.0, None, lo_open=True),
        "base_x": Key("float", "plant base, fraction of the frame width from the left", 0.0, 1.0),
        "base_y": Key("float", "plant base, fraction of the frame height from the top", 0.0, 1.0),
        "wind_sign": Key("int", "+1: the wind blows towards the right of the image, -1: to the left", -1, 1),
        "downwind_distance_m": Key("float", "distance of the plant downwind of the observed tree (m; negative = upwind)"),
        "oversample": Key("int", "integration steps per fit sample", 1, 64),
        "segments": Key("int", "polyline segments per branch", 2, 200),
    }
    object_keys = {
        "length_m": Key("float", "branch length l, m", 0.0, None, lo_open=True),
        "diameter_m": Key("float", "branch diameter D, m", 0.0, None, lo_open=True),
        "wood_density": Key("float", "rho_wood, kg/m^3", 0.0, None, lo_open=True),
        "drag_coefficient": Key("float", "C_D of the branch and its leaves", 0.0, None, lo_open=True),
        "f0_hz": Key("float", "natural frequency f0' = omega0'/2pi, Hz", 0.0, None, lo_open=True),
        "damping_ratio": Key("float", "zeta' = gamma'/(2 omega0')", 0.0, 2.0, lo_open=True),
        "lean_deg": Key("float", "rest angle of the branch from vertical, degrees, + leans right", -89.0, 89.0),
        "color": Key("rgb", "branch colour (R, G, B)"),
        "thickness_px": Key("int", "line thickness in pixels", 1, 50),
    }
    csv_vars = ("tip_displacement", "tip_x_px", "tip_y_px")
    primary = "tip_displacement"

    def kappa(self) -> np.ndarray:
        """``kappa'`` of every branch, m/s² per (m/s)²."""
        return np.array([drag_factor(b["drag_coefficient"], self.p["air_density"], b["wood_density"], b["diameter_m"])
                         for b in self.items])

    def omega_gamma(self):
        w = np.array([2 * np.pi * b["f0_hz"] for b in self.items])
        return w, np.array([2 * b["damping_ratio"] for b in self.items]) * w

    def _geometry(self, width, height):
        base = np.array([self.p["base_x"] * width, self.p["base_y"] * height])
        th = np.radians([b["lean_deg"] for b in self.items])
        axis = np.stack([np.sin(th), -np.cos(th)], axis=1)  # image coordinates, y down
        perp = np.stack([np.cos(th), np.sin(th)], axis=1) * self.p["wind_sign"]
        return base, axis, perp

    def simulate(self, drive):
        V = drive.series
        n = V.shape[1]
        ov = self.p["oversample"]
        tf, h = fine_grid(n, drive.dt, ov)
        mean_v = np.maximum(V.mean(axis=1, keepdims=True), 1e-3)
        delay = self.p["downwind_distance_m"] / mean_v
        v_plant = periodic_interp(V, drive.dt, tf[None, :] - delay)  # (D, M)
        kap = self.kappa()
        w0, gam = self.omega_gamma()
        tips = np.empty((V.shape[0], drive.t_frames.size, len(self.items)))
        for i in range(len(self.items)):
            x = sdof_periodic(kap[i] * v_plant**2, w0[i], gam[i], h)
            tips[:, :, i] = periodic_interp(x, h, drive.t_frames)
        base, axis, perp = self._geometry(drive.width, drive.height)
        ppm = self.p["pixels_per_metre"]
        length = np.array([b["length_m"] for b in self.items])
        tip_px = base + (length[:, None] * axis)[None, None] * ppm + tips[..., None] * perp[None, None] * ppm
        return {
            "tip_displacement": Var(tips, "m", "tip displacement x' of each branch, perpendicular to its rest axis, + downwind"),
            "tip_x_px": Var(tip_px[..., 0], "px", "tip position in the image, x (right)"),
            "tip_y_px": Var(tip_px[..., 1], "px", "tip position in the image, y (down)"),
            "wind_speed": Var(periodic_interp(v_plant, h, drive.t_frames), "m/s", "wind speed at the plant"),
        }

    def draw(self, img, traj, d, k):
        import cv2  # OpenCV is slow to import: only where frames are read or drawn

        base, axis, perp = self._geometry(img.shape[1], img.shape[0])
        ppm = self.p["pixels_per_metre"]
        frac = np.linspace(0.0, 1.0, self.p["segments"] + 1)
        shape = beam_shape(frac)
        tips = traj["tip_displacement"].values
        for i, b in enumerate(self.items):
            h = frac * b["length_m"]
            pts = base + (h[:, None] * axis[i] + shape[:, None] * tips[d, k, i] * perp[i]) * ppm
            color = bgr(b["color"])
            cv2.polylines(img, [fixed(pts)], False, color, b["thickness_px"], cv2.LINE_AA, SHIFT)
            cv2.circle(img, tuple(fixed(pts[-1])), (b["thickness_px"] + 2) << SHIFT, color, -1, cv2.LINE_AA, SHIFT)
