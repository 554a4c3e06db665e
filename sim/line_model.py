"""The electric line as a MuJoCo 1D ``flexcomp`` (a discrete elastic rod) built from a :class:`LineType`.

Elasticity: MuJoCo's rod bending energy at an interior vertex is ``k |κb − κb₀|²`` with
``k = E·I / (ℓ₀ + ℓ₁)`` and, for the default circular section, ``I = π r⁴ / 4 = π d⁴ / 64``
(XMLreference, flex/elasticity). This is the standard discrete-elastic-rod discretisation of the
Euler–Bernoulli bending energy ``½ EI κ²`` per unit length, so the line's flexural rigidity EI is matched
exactly by passing Young's modulus

    E = EI / I = 64 · EI / (π d⁴)

(e.g. Type A: EI = 12 N·m², d = 18 mm → E ≈ 2.33 GPa; Type B: EI = 2.5 N·m², d = 14 mm → E ≈ 1.33 GPa).
Torsion: a stranded, insulated conductor is far softer in torsion than a solid rod of the same EI,
and the line turns freely in the sleeve (paper §3.3, which drops My for that reason). The shear modulus is
therefore set to :data:`TORSION_FRACTION` of the isotropic ``E / (2 (1 + ν))``; this also keeps the
per-edge twist dofs (tiny polar inertia) well conditioned. Rods do not stretch: edges carry stiff
equality constraints (time constant 2 timesteps, near-hard impedance).

Checked (tests/sim/test_line_model.py): a clamped Type A rod of 8 free 20 mm edges deflects within ~20 %
of the Euler–Bernoulli cantilever ``F L³ / (3 EI)`` (the discrete rod is slightly softer).

Discretisation: MuJoCo requires the vertex spacing to exceed the rod diameter, so a line of length ``L``
gets ``n = floor(L / (1.05 d))`` edges (capped by the vertex budget); a line that cannot be split into at
least :data:`MIN_EDGES` edges raises :class:`InvalidParameterError` naming ``outer_diameter_mm``.

Clamp: the flexcomp lives in the world body so that every vertex body slides along the world axes —
MuJoCo's fast path for rod elasticity under Newton (about half the step cost of pinning the rod into the
articulated gripper). The last edge (vertices N−1 at the clamp point and N−2 one spacing towards the tip)
is held in the left gripper by two stiff ``connect`` equalities, which fix its position and direction;
its twist is left free (the line turns freely about its own axis, which is why the paper drops My).
Vertex 0 is the tip end; the rod runs along −y from the clamp in the world at the nominal pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from sim.errors import InvalidParameterError
from sim.line_type import LineType

if TYPE_CHECKING:
    import mujoco

#: Vertex spacing must exceed the diameter (MuJoCo); this margin keeps neighbouring capsules apart.
SPACING_MARGIN = 1.05
#: Fewest edges that still bend like a rod (one clamped edge + at least two free ones).
MIN_EDGES = 3
#: Poisson ratio of the insulated conductor (sets torsional stiffness only).
POISSON = 0.3
#: Torsional stiffness relative to an isotropic solid rod.
TORSION_FRACTION = 0.02
#: Collision bit shared by the line and the sleeve bore; nothing else collides.
CONTACT_BIT = 2
#: Line–bore contact: time constant of two 1 ms steps and a near-hard impedance. MuJoCo scales contact
#: softness with the effective mass, which for a flex vertex is only grams; with the default impedance a
#: 10 N push would sink the line ~1 mm into a wall whose clearance is 0.5 mm. Both the line and the
#: bore carry these values because MuJoCo averages the two sides' solref/solimp (solmix 1:1): set on the
#: bore alone, the flex's defaults (0.02 s, 0.9) made the wall ~30× softer and let a line 5° off the
#: sleeve axis sink 1.5 mm into it instead of jamming.
CONTACT_SOLREF = "0.002 1"
CONTACT_SOLIMP = "0.999 0.9999 0.0005"


def second_moment_m4(diameter_m: float) -> float:
    """Second moment of area of a solid circular section, m⁴: ``π d⁴ / 64``."""
    return math.pi * diameter_m**4 / 64.0


def young_modulus_pa(line: LineType) -> float:
    """Young's modulus that gives the flexcomp rod the line's bending stiffness, Pa: ``E = EI / I``."""
    return line.bending_stiffness_Nm2 / second_moment_m4(line.outer_diameter_mm / 1000.0)


@dataclass(frozen=True)
class LineDiscretisation:
    """How the line is split into flex vertices.

    Attributes:
        length_m: rod length from the clamp point to the last vertex, m.
        n_vertices: number of flex vertices (edges + 1); vertices 0 and 1 are clamped.
        spacing_m: reference edge length, m (> outer diameter).
    """

    length_m: float
    n_vertices: int
    spacing_m: float


def discretise(line: LineType, length_m: float, max_vertices: int) -> LineDiscretisation:
    """Split a rod of ``length_m`` into as many edges as the diameter and ``max_vertices`` allow."""
    diameter = line.outer_diameter_mm / 1000.0
    edges = min(int(math.floor(length_m / (SPACING_MARGIN * diameter))), max_vertices - 1)
    if edges < MIN_EDGES:
        need_mm = length_m / (MIN_EDGES * SPACING_MARGIN) * 1000.0
        raise InvalidParameterError(
            "outer_diameter_mm",
            f"{line.outer_diameter_mm:g} mm is too thick to discretise a {length_m * 1000:.0f} mm rod into "
            f"{MIN_EDGES} edges longer than the diameter (vertex budget {max_vertices})",
            allowed=f"<= {need_mm:.1f} mm for this length, or a longer sleeve",
        )
    return LineDiscretisation(length_m=length_m, n_vertices=edges + 1, spacing_m=length_m / edges)


def equality_solref(timestep_s: float) -> str:
    """Stiffest constraint time constant MuJoCo resolves stably: two timesteps."""
    return f"{2 * timestep_s:.9g} 1"


#: Near-hard impedance for the no-stretch and clamp equalities (MuJoCo softness scales with the tiny
#: vertex masses, so the default would let a pushed line shorten by several mm).
EQUALITY_SOLIMP = "0.9999 0.9999 0.001"


def flexcomp_mjcf(
    line: LineType,
    disc: LineDiscretisation,
    clamp_pos: tuple[float, float, float],
    *,
    damping_s: float,
    timestep_s: float,
    rgba: str = "0.1 0.1 0.1 1",
) -> str:
    """MJCF ``<flexcomp>`` of the line in the world body: along −y from ``clamp_pos`` (m, world) to the tip."""
    n, s = disc.n_vertices, disc.spacing_m
    mass = line.linear_density_kg_m * disc.length_m
    # The grid is centred on pos along its local x, turned onto +y: vertex 0 is the tip, n-1 the clamp.
    x, y, z = clamp_pos
    y -= (n - 1) * s / 2.0
    young = young_modulus_pa(line)
    shear = TORSION_FRACTION * young / (2.0 * (1.0 + POISSON))
    return (
        f'<flexcomp name="line" type="grid" dim="1" count="{n} 1 1" spacing="{s:.9g} {s:.9g} {s:.9g}" '
        f'radius="{line.radius_m:.9g}" mass="{mass:.9g}" pos="{x:.9g} {y:.9g} {z:.9g}" '
        f'quat="0.707106781186548 0 0 0.707106781186548" rgba="{rgba}">'
        f'<edge equality="true" solref="{equality_solref(timestep_s)}" solimp="{EQUALITY_SOLIMP}"/>'
        f'<elasticity young="{young:.9g}" poisson="{POISSON}" shear="{shear:.9g}" damping="{damping_s:.9g}"/>'
        f'<contact condim="3" friction="{line.friction:.9g} 0.005 0.0001" selfcollide="none" '
        f'contype="{CONTACT_BIT}" conaffinity="{CONTACT_BIT}" solref="{CONTACT_SOLREF}" solimp="{CONTACT_SOLIMP}"/>'
        f"</flexcomp>"
    )


def clamp_mjcf(disc: LineDiscretisation, gripper: str, timestep_s: float) -> str:
    """Two ``connect`` equalities holding the clamp edge (vertices N−1, N−2) in ``gripper``.

    MuJoCo computes the gripper-side anchors from ``qpos0``; :func:`set_clamp_anchors` corrects them.
    """
    n = disc.n_vertices
    return "".join(
        f'<connect name="line_clamp{k}" body1="line_{n - 1 - k}" body2="{gripper}" anchor="0 0 0" '
        f'solref="{equality_solref(timestep_s)}" solimp="{EQUALITY_SOLIMP}"/>'
        for k in (0, 1)
    )


def set_clamp_anchors(model: mujoco.MjModel, disc: LineDiscretisation) -> None:
    """Anchor the clamp vertices at the gripper origin and one spacing along the gripper's −y."""
    for k in (0, 1):
        eq = model.equality(f"line_clamp{k}").id
        model.eq_data[eq, 3:6] = (0.0, -k * disc.spacing_m, 0.0)
