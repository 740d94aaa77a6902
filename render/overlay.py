"""Annotations drawn on rendered frames with OpenCV: time, title, scale bar, colour bar.

Every function takes an (H, W, 3) uint8 RGB frame, draws on it in place and
returns it.  Colours are RGB triples (OpenCV only sees channel values here, so
no BGR conversion is involved).  Text size follows the frame height.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from .palette import colormap

_FONT = cv2.FONT_HERSHEY_SIMPLEX


def text_color(background) -> tuple[int, int, int]:
    """Dark text on a light background, white text on a dark one."""
    r, g, b = background
    return (20, 20, 20) if 0.2126 * r + 0.7152 * g + 0.0722 * b > 128 else (245, 245, 245)


def _font(frame):
    h, w = frame.shape[:2]
    scale = max(0.3, 0.7 * min(h / 720.0, w / 1280.0))
    return scale, max(1, int(round(scale * 2)))


def _margin(frame) -> int:
    return max(3, min(frame.shape[0] // 60, frame.shape[1] // 100))


def put_text(frame, text, org, color=(20, 20, 20), anchor="left"):
    """Draw ``text`` with its baseline-left (or -centre/-right) at ``org``, kept in frame."""
    scale, thick = _font(frame)
    (w, th), base = cv2.getTextSize(text, _FONT, scale, thick)
    x, y = org
    if anchor == "center":
        x -= w // 2
    elif anchor == "right":
        x -= w
    x = max(0, min(x, frame.shape[1] - w))  # keep the text inside the frame
    y = max(th, min(y, frame.shape[0] - base - 1))
    cv2.putText(frame, text, (int(x), int(y)), _FONT, scale, color, thick, cv2.LINE_AA)
    return frame


def _line_height(frame) -> int:
    scale, thick = _font(frame)
    (_, h), base = cv2.getTextSize("Tg", _FONT, scale, thick)
    return h + base


def draw_time(frame, t, color=(20, 20, 20)):
    """Time stamp "t = 0.250 s" in the top-left corner."""
    m = _margin(frame)
    return put_text(frame, f"t = {t:.3f} s", (m, m + _line_height(frame)), color)


def draw_title(frame, title, color=(20, 20, 20)):
    """Title centred at the top."""
    m = _margin(frame)
    return put_text(frame, str(title), (frame.shape[1] // 2, m + _line_height(frame)),
                    color, anchor="center")


def nice_length(span: float, fraction: float = 0.2) -> float:
    """Largest 1, 2 or 5 x 10^k not above ``fraction * span``."""
    target = span * fraction
    if not target > 0:
        raise ValueError("span must be positive")
    p = 10.0 ** math.floor(math.log10(target))
    return max(m * p for m in (1, 2, 5) if m * p <= target * (1 + 1e-9))


def format_length(length: float) -> str:
    """'0.1 m', '2 m', '5 mm' (millimetres below 1 cm)."""
    if length < 0.01:
        return f"{length * 1000:.3g} mm"
    return f"{length:.3g} m"


def draw_scale_bar(frame, px_per_unit, window_width, color=(20, 20, 20)):
    """Scale bar of a round length (about 1/5 of the window) in the top-right corner."""
    length = nice_length(window_width)
    n = int(round(length * px_per_unit))
    m = _margin(frame)
    w = frame.shape[1]
    tick = max(2, m // 2)
    thick = max(1, frame.shape[0] // 360)
    x0, x1 = w - m - n, w - m
    put_text(frame, format_length(length), ((x0 + x1) // 2, m + _line_height(frame)), color,
             anchor="center")
    y = m + _line_height(frame) + tick + 3
    cv2.line(frame, (x0, y), (x1, y), color, thick)
    cv2.line(frame, (x0, y - tick), (x0, y + tick), color, thick)
    cv2.line(frame, (x1, y - tick), (x1, y + tick), color, thick)
    return frame


def colorbar_rect(frame):
    """(x0, y0, x1, y1) of the colour-bar strip (right side, vertically centred)."""
    h, w = frame.shape[:2]
    m = _margin(frame)
    bw = max(4, w // 64)
    lh = _line_height(frame)
    bh = max(8, int(h * 0.45))
    x1 = w - 2 * m - _text_width(frame, "-0.000e+00") // 2
    y0 = max((h - bh) // 2, 2 * lh + m + 12)  # room for the name and max labels above
    return x1 - bw, y0, x1, y0 + bh


def _text_width(frame, text):
    scale, thick = _font(frame)
    return cv2.getTextSize(text, _FONT, scale, thick)[0][0]


def draw_colorbar(frame, vmin, vmax, cmap="viridis", label=None, color=(20, 20, 20)):
    """Vertical gradient strip (vmax at top) with min/max labels and an optional name."""
    x0, y0, x1, y1 = colorbar_rect(frame)
    grad = colormap(np.linspace(1.0, 0.0, y1 - y0), 0.0, 1.0, cmap)
    frame[y0:y1, x0:x1] = grad[:, None, :]
    cv2.rectangle(frame, (x0 - 1, y0 - 1), (x1, y1), color, 1)
    lh = _line_height(frame)
    xc = (x0 + x1) // 2
    put_text(frame, f"{vmax:.3g}", (xc, y0 - 4), color, anchor="center")
    put_text(frame, f"{vmin:.3g}", (xc, y1 + lh + 2), color, anchor="center")
    if label:
        put_text(frame, str(label), (xc, y0 - 8 - lh), color, anchor="center")
    return frame
