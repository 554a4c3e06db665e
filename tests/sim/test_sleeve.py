"""The sleeve bore holds the line: contact parameters as designed, no sinking into the wall under load."""

from __future__ import annotations

import math

import numpy as np

from sim.catalog import get_line
from sim.conditions import InitialCondition
from sim.episode import Episode
from sim.line_model import CONTACT_SOLIMP, CONTACT_SOLREF
from sim.sleeve import CHAMFER_DEPTH_M, N_STAVES

#: Allowed sinking into the wall beyond the polygon's geometry, m (a near-hard contact sinks microns).
WALL_SINK_TOLERANCE_M = 0.0001


def _push_straight(episode: Episode, max_time_s: float = 12.0):
    """Yield observations of a straight push (no correction) until an event or ``max_time_s``."""
    while True:
        obs = episode.step(episode.initial_command)
        yield obs
        if obs.event is not None or obs.time_s > max_time_s:
            return


def test_line_bore_contacts_use_the_designed_stiffness():
    # MuJoCo mixes the two sides' solref/solimp: both must carry the near-hard values, or the mix is soft.
    episode = Episode(get_line("B"), InitialCondition(x_offset_mm=4.0), seed=0)
    for _ in _push_straight(episode, max_time_s=4.0):
        if episode.data.ncon:
            break
    data = episode.data
    assert data.ncon > 0, "the offset line never touched the sleeve"
    want_ref = [float(v) for v in CONTACT_SOLREF.split()]
    want_imp = [float(v) for v in CONTACT_SOLIMP.split()]
    for contact in data.contact[: data.ncon]:
        np.testing.assert_allclose(contact.solref, want_ref)
        np.testing.assert_allclose(contact.solimp[:3], want_imp)


def test_misaligned_line_stays_inside_the_bore_until_it_jams():
    # A sleeve rolled 5° off the line's axis: the stiff line cannot follow the bore, so it must jam; it
    # must not sink into the wall (the soft-contact fault let its end drift 2 mm off-axis in a bore with
    # 0.5 mm of radial clearance and report the run as inserted or escaped).
    line = get_line("B")
    episode = Episode(line, InitialCondition(sleeve_roll_deg=5.0), seed=0)
    in_bore = CHAMFER_DEPTH_M + line.radius_m
    worst = 0.0
    for obs in _push_straight(episode):
        if obs.insertion_depth_m > in_bore:
            worst = max(worst, episode.end_cap_off_axis_m)
    assert obs.event == "jammed"
    half_clearance = line.sleeve_inner_radius_m - line.radius_m
    polygon_corner = line.sleeve_inner_radius_m * (1.0 / math.cos(math.pi / N_STAVES) - 1.0)
    assert worst > 0.0, "the line never got into the bore"
    assert worst <= half_clearance + polygon_corner + WALL_SINK_TOLERANCE_M, f"end cap {worst * 1e3:.2f} mm off-axis"


def test_aligned_line_inserts_under_the_jam_limit():
    # The aligned case is what the corrections aim for: it must insert under the jam limit.
    line = get_line("B")
    episode = Episode(line, InitialCondition(), seed=0)
    peak = 0.0
    for obs in _push_straight(episode):
        peak = max(peak, float(np.linalg.norm(obs.wrench[:3])))
    assert obs.event == "inserted"
    assert peak < episode.config.force_limit_N
