"""A magnified section of the sleeve bore: where the line tip is (and is commanded to be) across the bore.

The 3D view cannot show a 1 mm clearance next to two arms, and viser has one camera per browser, so the
close-up is a 2D drawing: an SVG of the x–z plane of the sleeve-entrance frame (x to the right, z up,
seen from the line looking down the sleeve axis), the bore circle, the line's cross-section at the actual
tip and a cross at the commanded tip. Every length is drawn at :data:`PX_PER_MM`.
"""

from __future__ import annotations

import numpy as np

#: Magnification of the section: pixels per millimetre.
PX_PER_MM = 8.0
#: Side of the square drawing, px.
SIZE_PX = 200


def bore_svg(
    tip_pos_m: np.ndarray,
    commanded_tip_m: np.ndarray,
    *,
    bore_radius_m: float,
    line_radius_m: float,
    insertion_depth_m: float,
) -> str:
    """SVG markup of the bore section with the actual tip (filled disc) and the commanded tip (cross).

    ``tip_pos_m`` and ``commanded_tip_m`` are (3,) points of the sleeve-entrance frame, m (only x and z are
    drawn); the radii are m. Points outside the drawing are clamped to its edge (the disc turns red).
    """
    half = SIZE_PX / 2.0

    def px(point_m: np.ndarray) -> tuple[float, float, bool]:
        x = half + float(point_m[0]) * 1e3 * PX_PER_MM
        y = half - float(point_m[2]) * 1e3 * PX_PER_MM
        inside = 0.0 <= x <= SIZE_PX and 0.0 <= y <= SIZE_PX
        return float(np.clip(x, 0.0, SIZE_PX)), float(np.clip(y, 0.0, SIZE_PX)), inside

    tx, ty, tip_inside = px(tip_pos_m)
    cx, cy, _ = px(commanded_tip_m)
    bore_px = bore_radius_m * 1e3 * PX_PER_MM
    line_px = line_radius_m * 1e3 * PX_PER_MM
    inside_bore = np.hypot(tip_pos_m[0], tip_pos_m[2]) + line_radius_m <= bore_radius_m + 1e-6
    fill = "#1f77b4" if inside_bore and tip_inside else "#d62728"
    where = "inside" if insertion_depth_m > 0.0 else "outside"
    return (
        f"<div style='font-family:sans-serif;font-size:11px'>Tip in the bore ({where}, depth "
        f"{insertion_depth_m * 1e3:.1f} mm) · section seen down the sleeve, x →, z ↑ · 1 mm = {PX_PER_MM:g} px"
        f"<br/><svg width='{SIZE_PX}' height='{SIZE_PX}' viewBox='0 0 {SIZE_PX} {SIZE_PX}' "
        "style='background:#f7f7f7;border:1px solid #ccc'>"
        f"<line x1='{half}' y1='0' x2='{half}' y2='{SIZE_PX}' stroke='#ddd'/>"
        f"<line x1='0' y1='{half}' x2='{SIZE_PX}' y2='{half}' stroke='#ddd'/>"
        f"<circle cx='{half}' cy='{half}' r='{bore_px:.1f}' fill='white' stroke='#555' stroke-width='2'/>"
        f"<circle cx='{tx:.1f}' cy='{ty:.1f}' r='{line_px:.1f}' fill='{fill}' fill-opacity='0.55' stroke='{fill}'/>"
        f"<path d='M{cx - 6:.1f},{cy:.1f}H{cx + 6:.1f}M{cx:.1f},{cy - 6:.1f}V{cy + 6:.1f}' "
        "stroke='#2ca02c' stroke-width='2'/>"
        "</svg><br/><span style='color:#1f77b4'>●</span> actual tip · "
        "<span style='color:#2ca02c'>✚</span> commanded tip</div>"
    )
