"""Assembly of the dual-arm live-line cell as one MuJoCo model (paper Section 2, Figs. 1-3).

World frame = paper frame: origin at the centre of the sleeve entrance at its nominal pose, y the
insertion axis (the line moves in −y into the sleeve), x lateral, z up, gravity −z.

* ``left/`` arm: holds the line. The line (a 1D flexcomp, :mod:`sim.line_model`) is clamped in
  ``left/gripper`` (two connect equalities) and points along −y; the wrist F/T sensor sits at ``left/ft``
  (the clamp).
* ``right/`` arm: holds the sleeve (:mod:`sim.sleeve`) in ``right/gripper``; its control point
  ``right/tcp`` is the centre of the sleeve entrance, so a commanded roll turns the sleeve about its mouth.

The initial joint angles come from inverse kinematics so that, for an :class:`InitialCondition`, the
sleeve entrance is at the origin rolled by φ, and the physical end of the (gravity-sagged) line tip lies
in the entrance plane offset by (x, z) from the axis. The clamp is raised by the small-deflection sag
``q L⁴ / (8 EI)``, which holds only for a line that sags little and settles within ``settle_s``;
:func:`check_start_pose` refuses the others (:func:`start_error_m` explains the bound).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from sim.arm import ArmGeometry, actuators_mjcf, arm_dof_addresses, arm_mjcf, arm_qpos_addresses, solve_ik
from sim.conditions import InitialCondition
from sim.errors import InvalidParameterError
from sim.ft_sensor import FTSensorConfig
from sim.impedance import ImpedanceGains
from sim.line_model import LineDiscretisation, clamp_mjcf, discretise, flexcomp_mjcf, set_clamp_anchors
from sim.line_type import FIELD_RANGES, MIN_SLEEVE_LENGTH_DIAMETERS, LineType
from sim.mujoco_log import route_warnings_to_logging
from sim.sleeve import sleeve_geoms_mjcf

#: Horizontal distance from an arm's base axis to its gripper, and base height below the line, m.
ARM_REACH_M = 0.69
BASE_HEIGHT_M = -0.55
#: Gap between the right gripper face and the far end of the sleeve, m.
SLEEVE_HOLDER_GAP_M = 0.04
#: IK seed: elbow up, tool horizontal (j2 + j3 + j5 = 0).
IK_GUESS = np.array([0.0, -0.6, 1.2, 0.0, -0.6, 0.0])


def _default_left_gains() -> ImpedanceGains:
    # Stiff laterally (20 kN/m, 1 kN·m/rad) as a heavy hydraulic arm is: a misaligned push then bends the
    # line against the bore and jams, instead of the arm yielding to the sleeve. Softer along the insertion
    # axis (5 kN/m) so the push force builds up gently while the tip is held back.
    return ImpedanceGains(stiffness=(20000.0, 5000.0, 20000.0, 1000.0, 1000.0, 1000.0))


def _default_right_gains() -> ImpedanceGains:
    # The sleeve arm holds its pose and its roll (2.5 kN·m/rad keeps the roll within ~0.05° of command).
    return ImpedanceGains(stiffness=(20000.0, 20000.0, 20000.0, 2500.0, 2500.0, 2500.0))


@dataclass(frozen=True)
class CellConfig:
    """Everything about the cell that is not the line type or the initial condition.

    Attributes:
        timestep_s: physics and control period, s (paper: 1 kHz).
        max_line_vertices: vertex budget of the line (cost grows with it; Type A gets 9 edges of 20 mm).
            Much finer rods (12+ vertices for Type B) make MuJoCo's rod solve ill-conditioned.
        line_outside_length_m: line length left outside the sleeve when fully inserted, m.
        line_damping_s: Rayleigh damping of the rod's elasticity, s.
        insertion_speed_m_s: reference speed of the line tip along −y, m/s (paper Fig. 10: 0.01).
        left_gains / right_gains: Cartesian impedance of the line arm and of the sleeve arm.
        sensor: wrist F/T sensor model.
        encoder_resolution_rad: joint encoder resolution, rad (paper: 0.044°).
        settle_s: simulated time spent at reset letting the arms and the line settle before taring, s.
        max_offset_m: limit on each component of the commanded line offset x_d, m.
        max_offset_rate_m_s: slew-rate limit of x_d, m/s.
        max_roll_rad: limit on the commanded sleeve roll, rad.
        max_roll_rate_rad_s: slew-rate limit of the sleeve roll reference, rad/s.
        force_limit_N: "jammed" when the sensed force magnitude, smoothed over ``force_smoothing_s``,
            exceeds this, N (a safe push on a live-line sleeve; an aligned insertion stays below ~3 N).
        force_smoothing_s: time constant of that smoothing, s (so sensor spikes do not end a run).
        stall_time_s: "jammed" when, while advancing in contact, depth grows less than ``stall_progress_m``
            over this long, s.
        stall_progress_m: see ``stall_time_s``, m.
        escape_margin_m: "escaped" when the tip, still outside the bore, is farther than the mouth radius
            plus this margin from the sleeve axis, or backs out more than this beyond the entrance, m.
        diverge_speed_m_s: "diverged" when any line vertex moves faster than this, m/s (also NaN/Inf and
            MuJoCo's bad-acceleration warning).
        insert_tolerance_m: "inserted" when the tip is within this of the sleeve end, m.
    """

    timestep_s: float = 0.001
    max_line_vertices: int = 10
    line_outside_length_m: float = 0.10
    line_damping_s: float = 0.002
    insertion_speed_m_s: float = 0.01
    left_gains: ImpedanceGains = field(default_factory=_default_left_gains)
    right_gains: ImpedanceGains = field(default_factory=_default_right_gains)
    sensor: FTSensorConfig = field(default_factory=FTSensorConfig)
    encoder_resolution_rad: float = math.radians(0.044)
    settle_s: float = 0.4
    max_offset_m: float = 0.008
    max_offset_rate_m_s: float = 0.02
    max_roll_rad: float = math.radians(10.0)
    max_roll_rate_rad_s: float = math.radians(10.0)
    force_limit_N: float = 15.0
    force_smoothing_s: float = 0.05
    stall_time_s: float = 2.0
    stall_progress_m: float = 0.002
    escape_margin_m: float = 0.006
    diverge_speed_m_s: float = 2.0
    insert_tolerance_m: float = 0.001

    def __post_init__(self) -> None:
        for name in (
            "timestep_s",
            "line_outside_length_m",
            "insertion_speed_m_s",
            "encoder_resolution_rad",
            "settle_s",
            "max_offset_rate_m_s",
            "max_roll_rate_rad_s",
            "force_limit_N",
            "force_smoothing_s",
            "stall_time_s",
            "stall_progress_m",
            "escape_margin_m",
            "diverge_speed_m_s",
            "insert_tolerance_m",
        ):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not value > 0:  # NaN fails too; inf is allowed
                raise InvalidParameterError(name, f"{value!r} must be a positive number", allowed="(0, inf]")
        for name in ("max_offset_m", "max_roll_rad", "line_damping_s"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not 0 <= value < math.inf:
                raise InvalidParameterError(name, f"{value!r} must be a finite number >= 0", allowed="[0, inf)")
        if self.timestep_s > 0.002:
            raise InvalidParameterError(
                "timestep_s", f"{self.timestep_s} s is too coarse for the servo valves", allowed="(0, 0.002]"
            )
        if not isinstance(self.max_line_vertices, int) or self.max_line_vertices < 4:
            raise InvalidParameterError(
                "max_line_vertices", f"{self.max_line_vertices!r} is too few", allowed="integers >= 4"
            )


@dataclass
class Cell:
    """A compiled cell: the model plus the addresses the controllers need (all read-only)."""

    model: mujoco.MjModel
    line: LineType
    condition: InitialCondition
    disc: LineDiscretisation
    qpos_init: np.ndarray  # (nq,) joint angles after IK
    left_qadr: np.ndarray  # (6,) qpos addresses of the line arm
    left_dadr: np.ndarray  # (6,) dof addresses of the line arm
    right_qadr: np.ndarray
    right_dadr: np.ndarray
    left_act: np.ndarray  # (6,) actuator ids
    right_act: np.ndarray
    left_site: int  # clamp / F/T site id
    right_site: int  # sleeve entrance site id
    sleeve_body: int
    flex_id: int
    vert_adr: int  # first vertex index of the line in flexvert_xpos
    clamp_to_tip_m: float  # distance from the clamp point to the physical line end along the rod
    left_target_pos: np.ndarray  # (3,) initial clamp position, world
    right_target_quat: np.ndarray  # (4,) initial sleeve orientation, world


#: Gravity used by the sag formulas, m/s² (the model's ``gravity``).
GRAVITY_M_S2 = 9.81


def roll_quat(roll_rad: float) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation by ``roll_rad`` about the x axis."""
    return np.array([math.cos(roll_rad / 2.0), math.sin(roll_rad / 2.0), 0.0, 0.0])


def gravity_sag_m(line: LineType, length_m: float) -> float:
    """Tip deflection of a clamped line under its own weight, m: ``q L⁴ / (8 EI)``."""
    return line.linear_density_kg_m * GRAVITY_M_S2 * length_m**4 / (8.0 * line.bending_stiffness_Nm2)


# ---------------------------------------------------------------------- the start pose's validity bound
#: How far the line's own sag may move the settled tip from where :func:`build_cell` places it, m. The arms
#: themselves hold the tip to ~0.5 mm (one encoder count at the shoulder); the sag adds at most this.
START_TOLERANCE_M = 5e-4
#: The line fields its sag depends on (the start-pose and reach errors name them all; any one can fix it).
SAG_FIELDS = ("sleeve_length_mm", "bending_stiffness_Nm2", "linear_density_kg_m")
#: ``(β₁ L)⁴`` of a clamped-free beam's first bending mode: ``ω₁² = (β₁L)⁴ EI / (ρ L⁴) = (β₁L)⁴ g / (8 sag)``.
_FIRST_MODE_BETA4 = 1.8751040687**4


def first_mode_hz(sag_m: float) -> float:
    """First bending frequency of a clamped line whose static sag is ``sag_m``, Hz (depends on the sag only)."""
    return math.sqrt(_FIRST_MODE_BETA4 * GRAVITY_M_S2 / (8.0 * sag_m)) / (2.0 * math.pi)


def shortest_rod_m(config: CellConfig) -> float:
    """Length of the shortest line the cell builds (shortest sleeve + the line left outside), m."""
    return FIELD_RANGES["sleeve_length_mm"][0] / 1000.0 + config.line_outside_length_m


def start_error_m(sag_m: float, config: CellConfig) -> float:
    """Bound on how far a sag of ``sag_m`` (``q L⁴ / (8 EI)``) moves the settled tip from the entrance, m.

    :func:`build_cell` starts the line straight with the clamp raised by the sag, and the episode holds it
    for ``settle_s``. Two things keep the tip from the entrance:

    * the swing: released straight, the line oscillates about its static shape with an amplitude of the
      sag, damped only by the rod's Rayleigh damping ``d`` (``line_damping_s``): the first mode decays as
      ``exp(-ω₁² d t / 2)``, and ``ω₁² = (β₁L)⁴ g / (8 sag)``, so after the settle what is left is
      ``sag · exp(-(β₁L)⁴ g d settle_s / (16 sag))`` — a function of the sag alone;
    * the shape: ``q L⁴ / (8 EI)`` is the small-deflection sag; the arc length is kept, so the tip also
      comes back along the line by ``∫ ½ w'² = 4 sag² / (7 L)`` (taken at the shortest rod, the worst).

    Measured (35 lines: sag 0.3-10 mm, rod 180-500 mm, diameter 5-40 mm, condition 0): the tip moved ≤ 0.45 mm over
    the 0.3 s after the settle up to 3 mm of sag, 0.3-1.35 mm at 4-6 mm, 2-4.5 mm at 10 mm, as this bound
    says (0.39 mm at 3 mm, 2.2 mm at 6 mm); the QA's 129 mm line is still swinging ±50 mm at 2.2 Hz and its
    static tip is 53 mm above and 21 mm behind the entrance.
    """
    if sag_m <= 0.0:
        return 0.0
    rate = _FIRST_MODE_BETA4 * GRAVITY_M_S2 * config.line_damping_s / (16.0 * sag_m)
    swing = sag_m * math.exp(-rate * config.settle_s) if rate > 0.0 else sag_m
    return swing + 4.0 * sag_m**2 / (7.0 * shortest_rod_m(config))


def max_start_sag_m(config: CellConfig) -> float:
    """Largest sag whose :func:`start_error_m` is within :data:`START_TOLERANCE_M`, m (3.1 mm by default).

    :func:`start_error_m` grows with the sag, so this is a bisection on plain arithmetic (~60 µs).
    """
    low, high = 0.0, math.sqrt(7.0 * shortest_rod_m(config) * START_TOLERANCE_M / 4.0)  # the shape term alone
    for _ in range(50):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if start_error_m(middle, config) <= START_TOLERANCE_M else (low, middle)
    return low


def sag_field_ranges(line: LineType, config: CellConfig, max_sag_m: float) -> str:
    """The value of each of :data:`SAG_FIELDS` that brings the sag within ``max_sag_m`` (the others unchanged)."""
    weight = line.linear_density_kg_m * GRAVITY_M_S2
    length = (8.0 * line.bending_stiffness_Nm2 * max_sag_m / weight) ** 0.25  # rod length at the limit, m
    sleeve_mm = (length - config.line_outside_length_m) * 1000.0
    length_now = line.sleeve_length_m + config.line_outside_length_m
    stiffness = weight * length_now**4 / (8.0 * max_sag_m)
    density = 8.0 * line.bending_stiffness_Nm2 * max_sag_m / (GRAVITY_M_S2 * length_now**4)
    shortest_sleeve_mm = max(FIELD_RANGES["sleeve_length_mm"][0], MIN_SLEEVE_LENGTH_DIAMETERS * line.outer_diameter_mm)
    parts = []
    if math.floor(sleeve_mm * 10) / 10 >= shortest_sleeve_mm:
        parts.append(f"sleeve_length_mm <= {math.floor(sleeve_mm * 10) / 10:g}")
    if math.ceil(stiffness * 1000) / 1000 <= FIELD_RANGES["bending_stiffness_Nm2"][1]:
        parts.append(f"bending_stiffness_Nm2 >= {math.ceil(stiffness * 1000) / 1000:g}")
    if math.floor(density * 1000) / 1000 >= FIELD_RANGES["linear_density_kg_m"][0]:
        parts.append(f"linear_density_kg_m <= {math.floor(density * 1000) / 1000:g}")
    if not parts:  # no single field within its range is enough: say which way to move them together
        return "a shorter sleeve, a stiffer or a lighter line together"
    return " or ".join(parts) + " (each with the other fields unchanged)"


def check_start_pose(line: LineType, sag_m: float, config: CellConfig) -> None:
    """Raise :class:`InvalidParameterError` if a line sagging ``sag_m`` does not start at the sleeve entrance
    (:func:`start_error_m` above :data:`START_TOLERANCE_M`).

    Like the arms' reach rule (:func:`sim.buildability.check_buildable`) its ``field`` is
    ``sleeve_length_mm``; the message names all of :data:`SAG_FIELDS` and ``allowed`` the value of each that
    works.
    """
    if start_error_m(sag_m, config) <= START_TOLERANCE_M:
        return
    limit = max_start_sag_m(config)
    raise InvalidParameterError(
        "sleeve_length_mm",
        f"the line sags {sag_m * 1000:.{1 if sag_m < 0.1 else 0}f} mm under its own weight over a {line.sleeve_length_mm:g} mm sleeve "
        f"(EI {line.bending_stiffness_Nm2:g} N·m², {line.linear_density_kg_m:g} kg/m): it is still swinging "
        f"at {first_mode_hz(sag_m):.3g} Hz after the cell's {config.settle_s:g} s settle, so its tip would not "
        f"start at the sleeve entrance; the cell simulates lines that sag at most {limit * 1000:.1f} mm "
        f"(fields: {', '.join(SAG_FIELDS)})",
        allowed=sag_field_ranges(line, config, limit),
    )


def cell_mjcf(line: LineType, disc: LineDiscretisation, config: CellConfig, clamp_pos: np.ndarray) -> str:
    """MJCF text of the whole cell for a line discretised as ``disc`` with the clamp at ``clamp_pos`` (m)."""
    clamp_y_m = float(clamp_pos[1])
    geometry = ArmGeometry()
    sleeve_y = -(SLEEVE_HOLDER_GAP_M + line.sleeve_length_m)
    sleeve_body = (
        f'<body name="right/sleeve" pos="0 {sleeve_y:.9g} 0" quat="0 0 0 1" gravcomp="1">'
        f"{sleeve_geoms_mjcf(line)}</body>"
    )
    left_base = (0.0, clamp_y_m + ARM_REACH_M, BASE_HEIGHT_M)
    right_base = (0.0, sleeve_y - ARM_REACH_M, BASE_HEIGHT_M)
    left = arm_mjcf("left/", left_base, -math.pi / 2, "", geometry, rgba="0.85 0.55 0.15 1")
    rod = flexcomp_mjcf(line, disc, tuple(clamp_pos), damping_s=config.line_damping_s, timestep_s=config.timestep_s)
    right = arm_mjcf("right/", right_base, math.pi / 2, sleeve_body, geometry, rgba="0.2 0.5 0.8 1")
    return f"""<mujoco model="liveline_cell">
  <compiler angle="radian"/>
  <option timestep="{config.timestep_s:.9g}" integrator="discrete" solver="Newton" cone="elliptic" gravity="0 0 -9.81"
          iterations="30" ls_iterations="10" tolerance="1e-8"/>
  <visual><global offwidth="1280" offheight="720"/></visual>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="2 2 0.1" pos="0 0 {BASE_HEIGHT_M:.9g}" rgba="0.9 0.9 0.9 1"
          contype="0" conaffinity="0"/>
    {left}
    {right}
    {rod}
  </worldbody>
  <equality>
    {clamp_mjcf(disc, "left/gripper", config.timestep_s)}
  </equality>
  <actuator>
    {actuators_mjcf("left/")}
    {actuators_mjcf("right/")}
  </actuator>
</mujoco>"""


def build_cell(line: LineType, condition: InitialCondition, config: CellConfig | None = None) -> Cell:
    """Compile the cell for ``line`` and solve the arms' initial pose for ``condition``.

    Raises :class:`InvalidParameterError` (:func:`check_start_pose`) for a line so soft or heavy that its
    tip would not start at the sleeve entrance, rather than letting its episode end "escaped" at 0 s.
    MuJoCo's warnings go to the ``mujoco`` logger from then on (:func:`sim.mujoco_log.route_warnings_to_logging`).
    """
    config = config or CellConfig()
    length = line.sleeve_length_m + config.line_outside_length_m
    disc = discretise(line, length, config.max_line_vertices)
    clamp_to_tip = disc.length_m + line.radius_m
    sag = gravity_sag_m(line, disc.length_m)
    check_start_pose(line, sag, config)
    x0, z0 = condition.x_offset_mm / 1000.0, condition.z_offset_mm / 1000.0
    left_target = np.array([x0, clamp_to_tip, z0 + sag])
    route_warnings_to_logging()  # a diverging episode must not leave MUJOCO_LOG.TXT in the user's folder
    model = mujoco.MjModel.from_xml_string(cell_mjcf(line, disc, config, left_target))
    set_clamp_anchors(model, disc)
    data = mujoco.MjData(model)
    right_quat = roll_quat(math.radians(condition.sleeve_roll_deg))
    solve_ik(model, data, "right/tcp", "right/", np.zeros(3), right_quat, IK_GUESS)
    solve_ik(model, data, "left/ft", "left/", left_target, np.array([1.0, 0.0, 0.0, 0.0]), IK_GUESS)
    flex_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_FLEX, "line")
    return Cell(
        model=model,
        line=line,
        condition=condition,
        disc=disc,
        qpos_init=data.qpos.copy(),
        left_qadr=arm_qpos_addresses(model, "left/"),
        left_dadr=arm_dof_addresses(model, "left/"),
        right_qadr=arm_qpos_addresses(model, "right/"),
        right_dadr=arm_dof_addresses(model, "right/"),
        left_act=np.array([model.actuator(f"left/j{i}_valve").id for i in range(1, 7)]),
        right_act=np.array([model.actuator(f"right/j{i}_valve").id for i in range(1, 7)]),
        left_site=model.site("left/ft").id,
        right_site=model.site("right/tcp").id,
        sleeve_body=model.body("right/sleeve").id,
        flex_id=flex_id,
        vert_adr=int(model.flex_vertadr[flex_id]),
        clamp_to_tip_m=clamp_to_tip,
        left_target_pos=left_target,
        right_target_quat=right_quat,
    )
