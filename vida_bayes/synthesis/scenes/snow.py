"""Snow: particles carried by the posterior wind (paper §4.4, Fig. 9b).

Each flake's horizontal velocity relaxes to the local wind with a drag time
``tau_p``::

    dv/dt = (V(t - Delta) - v) / tau_p,     Delta = (downwind distance from the observed tree) / mean(V)

(frozen turbulence: the gust the tree felt reaches a flake ``Delta`` later, so
the field is consistent in space), and it falls at its settling speed.  The
flakes' starting positions and settling speeds come from ``--seed`` and are
the same for every draw, so draws differ only by their wind.  Positions wrap
around the frame.
"""
from __future__ import annotations

import numpy as np

from ..._errors import VidaInputError
from .._card import Key
from .._physics import periodic_interp, relax_particles
from .base import Scene, Var, bgr, fixed, SHIFT


class Snow(Scene):
    name = "snow"
    needs = "wind"
    objects = None
    scene_keys = {
        "n_particles": Key("int", "number of flakes", 1, 20000),
        "drag_time_s": Key("float", "tau_p, the time a flake takes to pick up the wind (s)", 0.0, None, lo_open=True),
        "settling_speed": Key("float", "median settling (fall) speed, m/s", 0.0),
        "settling_spread": Key("float", "sd of ln(settling speed) across flakes", 0.0, 3.0),
        "pixels_per_metre": Key("float", "image scale of the snow layer, px per m", 0.0, None, lo_open=True),
        "tree_x": Key("float", "where the observed tree stands, fraction of the frame width (distances are from it)", -10.0, 10.0),
        "wind_sign": Key("int", "+1: the wind blows towards the right of the image, -1: to the left", -1, 1),
        "oversample": Key("int", "integration steps per output frame", 1, 64),
        "radius_px": Key("float", "flake radius in pixels", 0.0, 50.0, lo_open=True),
        "color": Key("rgb", "flake colour (R, G, B)"),
    }
    csv_vars = ("x_px", "y_px")
    primary = "x"

    @classmethod
    def check_card(cls, card, where):
        if card["scene"]["wind_sign"] == 0:
                raise VidaInputError(f"{where} [scene]: 'wind_sign' must be +1 or -1")

    def simulate(self, drive):
        p = self.p
        ppm = p["pixels_per_metre"]
        w_m, h_m = drive.width / ppm, drive.height / ppm
        rng = drive.rng
        n = p["n_particles"]
        x0 = rng.uniform(0, w_m, n)
        y0 = rng.uniform(0, h_m, n)
        settle = p["settling_speed"] * np.exp(p["settling_spread"] * rng.standard_normal(n))
        V = drive.series
        mean_v = np.maximum(V.mean(axis=1), 1e-3)
        frame_dt = float(drive.t_frames[1] - drive.t_frames[0]) if drive.t_frames.size > 1 else drive.dt
        x, y, v = relax_particles(V, drive.dt, x0, y0, p["drag_time_s"], settle, p["tree_x"] * w_m, p["wind_sign"],
                                  mean_v, (0.0, w_m, 0.0, h_m), frame_dt, drive.t_frames.size, p["oversample"])
        return {
            "x": Var(x, "m", "flake position across the frame from its left edge"),
            "y": Var(y, "m", "flake height above the frame's bottom edge"),
            "vx": Var(v, "m/s", "flake horizontal velocity (+ = towards the image right)"),
            "x_px": Var((x * ppm).astype(np.float32), "px", "flake position in the image, x (right)"),
            "y_px": Var(((h_m - y) * ppm).astype(np.float32), "px", "flake position in the image, y (down)"),
            "wind_speed": Var(periodic_interp(V, drive.dt, drive.t_frames), "m/s", "wind speed at the observed tree"),
        }

    def draw(self, img, traj, d, k):
        import cv2  # OpenCV is slow to import: only where frames are read or drawn

        xs, ys = traj["x_px"].values[d, k], traj["y_px"].values[d, k]
        r = max(1, int(round(self.p["radius_px"] * (1 << SHIFT))))
        color = bgr(self.p["color"])
        for c in fixed(np.stack([xs, ys], axis=1)):
            cv2.circle(img, (int(c[0]), int(c[1])), r, color, -1, cv2.LINE_AA, SHIFT)
