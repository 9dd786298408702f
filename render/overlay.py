"""Text and marks drawn over a frame with Pillow (a dependency of matplotlib and imageio): the
legend (type swatches or a colour bar), the time stamp and a scale bar. Sizes scale with the
image height so a 640×360 preview and a 1920×1080 frame look alike.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from tdem.render.colors import colormap_table

#: Text height as a fraction of the image height.
FONT_FRACTION = 0.024
#: Smallest text height, px.
MIN_FONT_PX = 10
#: Distance of the marks from the image border, as a fraction of the image height.
BORDER_FRACTION = 0.025
#: The scale bar's preferred length, as a fraction of the image width.
SCALE_BAR_FRACTION = 0.15
#: Colour bar size, as fractions of the image height.
COLORBAR_LENGTH_FRACTION = 0.30
COLORBAR_THICKNESS_FRACTION = 0.022
TEXT_RGB = (25, 25, 30)
PANEL_RGBA = (255, 255, 255, 200)


@lru_cache(maxsize=8)
def _font(size_px: int):
    from matplotlib import font_manager
    from PIL import ImageFont

    return ImageFont.truetype(font_manager.findfont("DejaVu Sans"), size_px)


def nice_length(target_m: float) -> float:
    """The largest 1, 2 or 5 × 10^k m not above ``target_m``."""
    if not target_m > 0.0:
        return 0.0
    power = 10.0 ** math.floor(math.log10(target_m))
    for step in (5.0, 2.0, 1.0):
        if step * power <= target_m:
            return step * power
    return power


def format_length(length_m: float) -> str:
    if length_m >= 1.0:
        return f"{length_m:g} m"
    if length_m >= 1e-2:
        return f"{length_m * 1e2:g} cm"
    return f"{length_m * 1e3:g} mm"


#: Significant digits of a colour bar's span that its end labels show.
TICK_DIGITS = 3
#: Beyond this many decimals an end label is written in scientific notation.
MAX_TICK_DECIMALS = 6


def tick_label(value: float, low: float, high: float) -> str:
    """A colour bar end's label: ``value`` rounded to the resolution of the range [low, high]
    (:data:`TICK_DIGITS` digits of its span), so that a floor at −4e-5 m beside a top at 0.083 m
    reads 0, not -3.91e-05."""
    span = abs(high - low)
    if not span > 0.0 or not math.isfinite(span):
        return f"{value:.{TICK_DIGITS}g}"
    exponent = math.floor(math.log10(span)) - (TICK_DIGITS - 1)
    rounded = round(value / 10.0 ** exponent) * 10.0 ** exponent
    if abs(rounded) < 0.5 * 10.0 ** exponent:
        rounded = 0.0  # no "-0"
    decimals = max(0, -exponent)
    if decimals > MAX_TICK_DECIMALS:  # tiny quantities: scientific notation
        return f"{rounded:.{TICK_DIGITS}g}"
    text = f"{rounded:.{decimals}f}"
    return text.rstrip("0").rstrip(".") if "." in text else text


def draw_overlays(image: np.ndarray, legend=None, time_s: float | None = None,
                  metres_per_px: float | None = None, title: str = "") -> np.ndarray:
    """A copy of ``image`` (H, W, 3) uint8 with the legend (top right), the time stamp and title
    (top left) and a scale bar of ``metres_per_px`` (bottom left)."""
    from PIL import Image, ImageDraw

    height, width = image.shape[:2]
    font_px = max(MIN_FONT_PX, round(height * FONT_FRACTION))
    font = _font(font_px)
    border = max(4, round(height * BORDER_FRACTION))
    canvas = Image.fromarray(image).convert("RGBA")
    layer = Image.new("RGBA", canvas.size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(layer)

    lines = [text for text in (title, None if time_s is None else f"t = {time_s:.2f} s") if text]
    y = border
    for text in lines:
        draw.text((border, y), text, fill=TEXT_RGB + (255,), font=font)
        y += round(font_px * 1.3)

    if metres_per_px and metres_per_px > 0.0:
        length_m = nice_length(SCALE_BAR_FRACTION * width * metres_per_px)
        length_px = length_m / metres_per_px
        if 2.0 <= length_px < width - 2 * border:
            bar_height = max(3, round(font_px * 0.35))
            y0 = height - border - bar_height
            draw.rectangle([border, y0, border + length_px, y0 + bar_height], fill=TEXT_RGB + (255,))
            draw.text((border, y0 - round(font_px * 1.3)), format_length(length_m), fill=TEXT_RGB + (255,), font=font)

    if legend is not None:
        _draw_legend(draw, legend, width, height, font, font_px, border)
    return np.asarray(Image.alpha_composite(canvas, layer).convert("RGB"))


def _draw_legend(draw, legend, width, height, font, font_px, border):
    line = round(font_px * 1.35)
    if legend.is_colorbar:
        unit = f" ({legend.unit})" if legend.unit else ""
        title = legend.title + unit
        length = round(height * COLORBAR_LENGTH_FRACTION)
        thickness = max(6, round(height * COLORBAR_THICKNESS_FRACTION))
        labels = [tick_label(legend.high, legend.low, legend.high), tick_label(legend.low, legend.low, legend.high)]
        label_width = max(draw.textlength(text, font=font) for text in labels)
        panel_width = max(draw.textlength(title, font=font), thickness + font_px * 0.6 + label_width)
        x0 = width - border - panel_width
        draw.rectangle([x0 - font_px * 0.5, border - font_px * 0.4, width - border + font_px * 0.5,
                        border + line + length + font_px * 0.9], fill=PANEL_RGBA)
        draw.text((x0, border), title, fill=TEXT_RGB + (255,), font=font)
        table = colormap_table(legend.colormap)
        top = border + line
        for pixel in range(length):
            rgb = table[round((1.0 - pixel / max(length - 1, 1)) * (len(table) - 1))]
            draw.line([(x0, top + pixel), (x0 + thickness, top + pixel)],
                      fill=tuple(round(255 * c) for c in rgb) + (255,))
        draw.text((x0 + thickness + font_px * 0.6, top - font_px * 0.5), labels[0], fill=TEXT_RGB + (255,), font=font)
        draw.text((x0 + thickness + font_px * 0.6, top + length - font_px * 0.6), labels[1], fill=TEXT_RGB + (255,), font=font)
        return
    entries = list(legend.entries)
    swatch = round(font_px * 0.9)
    text_width = max([draw.textlength(label, font=font) for label, _ in entries] + [draw.textlength(legend.title, font=font)])
    panel_width = swatch + font_px * 0.5 + text_width
    x0 = width - border - panel_width
    draw.rectangle([x0 - font_px * 0.5, border - font_px * 0.4, width - border + font_px * 0.5,
                    border + line * (len(entries) + 1) + font_px * 0.2], fill=PANEL_RGBA)
    draw.text((x0, border), legend.title, fill=TEXT_RGB + (255,), font=font)
    for row, (label, rgb) in enumerate(entries, start=1):
        y = border + row * line
        centre = (x0 + swatch / 2, y + font_px * 0.6)
        draw.ellipse([centre[0] - swatch / 2, centre[1] - swatch / 2, centre[0] + swatch / 2, centre[1] + swatch / 2],
                     fill=tuple(round(255 * c) for c in rgb) + (255,), outline=TEXT_RGB + (255,))
        draw.text((x0 + swatch + font_px * 0.5, y), label, fill=TEXT_RGB + (255,), font=font)
