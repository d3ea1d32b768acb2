"""The animated robot of a study page, and the frames ``twbr animate`` writes to a file.

:func:`animation_data` decimates each case's run to a common clock (at most :data:`FPS`
frames a second and :data:`MAX_FRAMES` frames in all, so the page stays small) and keeps
what a drawing needs: the pose ``x, y, theta`` [m, m, rad], the tilt ``gamma`` [rad] and the
wheel angles ``phi1, phi2`` [rad] (:mod:`twbr_cli.sim.wheels`: absolute, positive rolling
forward, zero at the start), with the robot's size (``l``, ``r_w``, ``h``). The same data feed
:func:`player_html` (an inline SVG and a small script in the page: no network, no library) and
:func:`frames` (Pillow images for GIF or MP4).

Views, both drawn the same way in the page and in the file:

- **top**: the whole path of the case (thin), the path so far (thick), and the robot seen from
  above: the axle (length ``2 l``) across the heading, wheel 1 on the left (``+l`` along the
  axle), wheel 2 on the right, an arrow along the heading ``theta`` (counter-clockwise from
  the x axis). The robot is drawn to scale, enlarged to at least :data:`MIN_ROBOT` of the
  view when the path is much larger than the robot (the caption says so).
- **side**: seen from the robot's right (its heading to the right), the camera following the
  axle: the ground with marks every ``pi r_w / 2`` that slide back as the robot rolls forward,
  the wheel (radius ``r_w``) with a spoke for each wheel at ``phi1`` and ``phi2`` (positive
  turns clockwise in this view: rolling forward), and the chassis from the axle to the
  centre of mass at height ``h``, tilted by ``gamma`` from the upward vertical (positive leans
  forward).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from markupsafe import Markup
from PIL import Image, ImageDraw

from ..dynamics.state import Idx
from ..sim.wheels import wheel_angles
from . import figures, figures_closed
from .common import ENV

#: Most frames a second the animation keeps.
FPS = 30.0
#: Most frames in all (a long run is shown at a lower frame rate, the clock unchanged).
MAX_FRAMES = 900
#: Smallest size of the drawn robot, as a fraction of the top view's span.
MIN_ROBOT = 0.06
#: Path points kept for the thin whole-path line of the top view.
PATH_POINTS = 600


def _round(a: np.ndarray, digits: int = 4) -> list[float]:
    return [float(v) for v in np.round(np.where(np.isfinite(a), a, 0.0), digits)]


def _bounds(xs: np.ndarray, ys: np.ndarray) -> list[float]:
    """``[x_min, x_max, y_min, y_max]`` over the finite points (JSON has no NaN)."""
    ok = np.isfinite(xs) & np.isfinite(ys)
    if not ok.any():
        return [0.0, 0.0, 0.0, 0.0]
    return [float(np.min(xs[ok])), float(np.max(xs[ok])), float(np.min(ys[ok])), float(np.max(ys[ok]))]


def animation_data(results: Sequence[Any], styles: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Decimated poses of every case on one clock (see the module docstring).

    ``results`` need ``case_id``, ``t``, ``states`` and ``trajectory.params``; ``styles`` one
    ``{"color", "label"}`` a case (the page's colours).
    """
    t_end = max(float(r.t[-1]) for r in results)
    t0 = min(float(r.t[0]) for r in results)
    span = max(t_end - t0, 1e-9)
    n = int(min(MAX_FRAMES, max(2, math.floor(span * FPS) + 1)))
    clock = np.linspace(t0, t_end, n)
    cases = []
    for r, st in zip(results, styles):
        S = r.states
        p = r.trajectory.params
        phi1, phi2 = wheel_angles(r.t, S, p)
        finite = np.all(np.isfinite(S), axis=0)
        last = int(np.nonzero(finite)[0][-1]) if finite.any() else 0
        tt = r.t[: last + 1]

        def at(v: np.ndarray, tt: np.ndarray = tt, last: int = last) -> np.ndarray:
            return np.interp(clock, tt, v[: last + 1])  # held at the last finite sample

        xs, ys = S[Idx.x, : last + 1], S[Idx.y, : last + 1]
        keep = np.unique(np.linspace(0, last, min(PATH_POINTS, last + 1)).astype(int))
        cases.append({
            "id": r.case_id, "label": st["label"], "color": st["color"],
            "l": float(p.l), "r_w": float(p.r_w), "h": float(p.h),
            "t_last": float(tt[-1]),
            "x": _round(at(S[Idx.x])), "y": _round(at(S[Idx.y])), "theta": _round(at(S[Idx.theta])),
            "gamma": _round(at(S[Idx.gamma])), "phi1": _round(at(phi1), 3), "phi2": _round(at(phi2), 3),
            "path": [_round(xs[keep]), _round(ys[keep])],
            "bounds": _bounds(xs, ys),
        })
    return {"t": _round(clock, 4), "fps": (n - 1) / span, "cases": cases, "min_robot": MIN_ROBOT}


def case_styles(results: Sequence[Any]) -> list[dict[str, Any]]:
    """The colours and labels the study page gives its cases: by the controller's model in a
    closed-loop study, by the plant's model otherwise."""
    if all(getattr(r.case, "controller", None) is not None for r in results):
        return figures_closed.styles(results)
    return figures._style(results)


def player_html(results: Sequence[Any], styles: Sequence[dict[str, Any]]) -> Markup:
    """The page's player: SVG views of every case side by side, play, pause, scrub and speed."""
    data = animation_data(results, styles)
    payload = json.dumps(data, separators=(",", ":")).replace("<", "\\u003c")  # no tag can close
    return Markup(ENV.get_template("_player.html").render(data=data, payload=Markup(payload)))


# ---- frames for a file (twbr animate)


def view_box(case: dict[str, Any]) -> tuple[float, float, float, float, float]:
    """The top view's square window ``(cx, cy, half-span, robot scale, robot half-width)``: the
    path with 12 % to spare and room for the robot, drawn at its size or enlarged to
    ``min_robot`` of the window, at any point of the path (on a path shorter than the robot the
    wheels were cut at the frame). The page's player computes the same (``_player.html``)."""
    x0, x1, y0, y1 = case["bounds"]
    path_half = 0.5 * max(x1 - x0, y1 - y0, 4 * case["l"], 1e-6) * 1.12
    real = case["l"] + case["r_w"]
    m = case.get("min_robot", MIN_ROBOT)
    half, scale = path_half + real, 1.0
    if m * 2 * half / real > 1.0:  # enlarged: its half-size m * 2 * half on top of the path's
        half = path_half / (1.0 - 2.0 * m)
        scale = m * 2 * half / real
    return 0.5 * (x0 + x1), 0.5 * (y0 + y1), half, scale, real


def frames(data: dict[str, Any], size: int = 260) -> list[Any]:
    """Pillow images of the animation (every case side by side, top view over side view)."""

    cases = data["cases"]
    w, h = size * len(cases), size * 2 + 22
    out = []
    for k, t in enumerate(data["t"]):
        img = Image.new("RGB", (w, h), "white")
        d = ImageDraw.Draw(img)
        d.text((6, h - 18), f"t = {t:7.2f} s", fill="#1d2430")
        for j, c in enumerate(cases):
            _draw_top(d, c, k, j * size, 0, size)
            _draw_side(d, c, k, j * size, size, size)
            d.text((j * size + 6, 4), c["label"], fill=c["color"])
        out.append(img)
    return out


def _draw_top(d: Any, c: dict[str, Any], k: int, ox: float, oy: float, size: int) -> None:
    cx, cy, half, scale, _ = view_box(c)

    def px(x: float, y: float) -> tuple[float, float]:
        sc = size / 2 * 0.92 / half
        return ox + size / 2 + (x - cx) * sc, oy + size / 2 - (y - cy) * sc

    d.rectangle([ox + 1, oy + 1, ox + size - 2, oy + size - 2], outline="#dfe3e8")
    px_path = [px(x, y) for x, y in zip(*c["path"])]
    if len(px_path) > 1:
        d.line(px_path, fill="#c9ced6", width=1)
    step = max(1, (k + 1) // 300)
    so_far = [px(c["x"][i], c["y"][i]) for i in range(0, k + 1, step)] + [px(c["x"][k], c["y"][k])]
    if len(so_far) > 1:
        d.line(so_far, fill=c["color"], width=2)
    x, y, th = c["x"][k], c["y"][k], c["theta"][k]
    l, r = c["l"] * scale, c["r_w"] * scale
    ex, ey = math.cos(th), math.sin(th)  # heading
    nx, ny = -ey, ex  # to the left (wheel 1)
    for side in (1, -1):
        wx, wy = x + side * l * nx, y + side * l * ny
        d.line([px(wx - r * ex, wy - r * ey), px(wx + r * ex, wy + r * ey)], fill="#1d2430", width=4)
    d.line([px(x + l * nx, y + l * ny), px(x - l * nx, y - l * ny)], fill="#1d2430", width=2)
    d.line([px(x, y), px(x + 1.6 * l * ex, y + 1.6 * l * ey)], fill=c["color"], width=3)


def _draw_side(d: Any, c: dict[str, Any], k: int, ox: float, oy: float, size: int) -> None:
    r_w, hh = c["r_w"], c["h"]
    unit = size * 0.8 / (2 * hh + 2 * r_w)  # px per metre: the chassis fits whichever way it leans
    gx, gy = ox + size / 2, oy + size * 0.72  # ground point under the axle
    ax_, ay = gx, gy - r_w * unit
    d.rectangle([ox + 1, oy + 1, ox + size - 2, oy + size - 2], outline="#dfe3e8")
    d.line([(ox + 4, gy), (ox + size - 4, gy)], fill="#5b6675", width=2)
    travel = r_w * 0.5 * (c["phi1"][k] + c["phi2"][k])
    step = math.pi * r_w / 2
    first = math.floor((travel - size / unit) / step)
    for i in range(first, first + int(2 * size / unit / step) + 2):
        mx = gx + (i * step - travel) * unit
        if ox + 4 < mx < ox + size - 4:
            d.line([(mx, gy), (mx - 6, gy + 8)], fill="#9aa4b1", width=1)
    R = r_w * unit
    d.ellipse([ax_ - R, ay - R, ax_ + R, ay + R], outline="#1d2430", width=2)
    for phi, col in ((c["phi1"][k], "#1d2430"), (c["phi2"][k], "#9aa4b1")):
        d.line([(ax_, ay), (ax_ + R * math.sin(phi), ay - R * math.cos(phi))], fill=col, width=2)
    g = c["gamma"][k]
    tx, ty = ax_ + hh * unit * math.sin(g), ay - hh * unit * math.cos(g)
    d.line([(ax_, ay), (tx, ty)], fill=c["color"], width=5)
    d.ellipse([tx - 5, ty - 5, tx + 5, ty + 5], fill=c["color"])
