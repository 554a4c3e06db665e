"""One insertion episode of the simulated cell, stepped at the 1 kHz control rate.

An :class:`Episode` owns a compiled cell (:mod:`sim.cell`), the two impedance controllers, the reference
trajectory and the wrist F/T sensor. Each :meth:`Episode.step` applies a :class:`Command`, runs both
controllers, advances the physics by one 1 ms step and returns an :class:`Observation`.

Events (terminal; after one, :meth:`Episode.step` keeps returning the final observation):

* ``inserted``: the line tip is within ``insert_tolerance_m`` (1 mm) of the sleeve end, in the bore.
* ``jammed``: the sensed force magnitude (smoothed, 50 ms) exceeds ``force_limit_N`` (15 N), or the line
  is pushed (``advance``) in contact for ``stall_time_s`` (2 s) with less than ``stall_progress_m`` (2 mm)
  of depth gained.
* ``escaped``: the tip, still outside the bore, slid more than ``escape_margin_m`` (6 mm) beyond the
  mouth radius away from the axis, or backed out more than that beyond the entrance; or it is past the
  mouth (by more than a line radius) with its end-cap centre farther off-axis than the bore allows (half
  the clearance + 1.5 mm): it slid along the outside.
* ``diverged``: NaN/Inf in the state, MuJoCo's bad qpos/qvel/qacc warnings (it resets the data on them),
  a line vertex faster than ``diverge_speed_m_s`` (2 m/s) or a MuJoCo fatal error. Reported, never raised.

Note on roll: ``Command.sleeve_roll_rad`` is the absolute commanded roll, so a default ``Command()``
rolls the sleeve to 0. To push without correcting, send :attr:`Episode.initial_command`.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from sim.cell import Cell, CellConfig, build_cell
from sim.conditions import InitialCondition
from sim.errors import InvalidParameterError
from sim.ft_sensor import FTSensor, clamp_constraint_rows, clamp_wrench
from sim.hydraulics import torque_limits_Nm
from sim.impedance import ArmBinding, ImpedanceController
from sim.line_type import LineType
from sim.readout import FORCE, N_READOUT, read_step, sense_and_read
from sim.reference import ReferenceTrajectory
from sim.sleeve import CHAMFER_DEPTH_M, CHAMFER_RADIAL_M

EVENTS = ("inserted", "jammed", "escaped", "diverged")
#: Off-axis tolerance beyond half the clearance within which the tip still counts as in the bore, m.
BORE_SLACK_M = 0.0015
#: MuJoCo's warnings that mean the state blew up (it resets the data on them).
_INSTABILITY_WARNINGS = np.array(
    [mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQACC],
    dtype=np.intp,
)


@dataclass(frozen=True)
class Command:
    """What a controller or operator sends each 1 ms step (paper frame).

    Attributes:
        line_offset_m: x_d added to the line reference x_r, m (limited and slewed, see :mod:`sim.reference`).
        sleeve_roll_rad: commanded absolute sleeve roll about x, rad.
        advance: True: the reference moves in −y at the insertion speed; False: it holds.
    """

    line_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sleeve_roll_rad: float = 0.0
    advance: bool = True

    def __post_init__(self) -> None:
        # Out-of-range values are limited by the reference; only malformed ones are refused here.
        try:
            x, y, z = (float(v) for v in self.line_offset_m)
        except (TypeError, ValueError):
            raise InvalidParameterError(
                "line_offset_m", f"{self.line_offset_m!r} is not three numbers", allowed="(x, y, z) in m"
            ) from None
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
            raise InvalidParameterError(
                "line_offset_m", f"{self.line_offset_m!r} is not finite", allowed="finite (x, y, z) in m"
            )
        if not isinstance(self.sleeve_roll_rad, (int, float)) or not math.isfinite(self.sleeve_roll_rad):
            raise InvalidParameterError(
                "sleeve_roll_rad", f"{self.sleeve_roll_rad!r} is not a finite number", allowed="finite rad"
            )

    @classmethod
    def unchecked(cls, line_offset_m: tuple[float, float, float], sleeve_roll_rad: float, advance: bool) -> Command:
        """The same command without the checks, for a caller that builds it every 1 kHz step from finite
        floats it computed itself (a frozen dataclass's checked ``__init__`` costs as much as its maths)."""
        command = object.__new__(cls)
        command.__dict__.update(line_offset_m=line_offset_m, sleeve_roll_rad=sleeve_roll_rad, advance=advance)
        return command


@dataclass(frozen=True)
class Observation:
    """What the cell reports after each step.

    Attributes:
        time_s: time since the end of the settling period, s.
        wrench: (6,) sensed Fx, Fy, Fz [N], Mx, My, Mz [N·m] (tared, noisy, 12-bit, low-passed), paper frame;
            the wrench the sleeve exerts on the line, about the clamp.
        tip_pos_m: (3,) physical end of the line in the sleeve-entrance frame (origin at the entrance centre,
            axes of the rolled sleeve: y its axis pointing out of the mouth), m.
        insertion_depth_m: how far the tip is inside the sleeve along its axis, m (< 0 outside).
        sleeve_length_m: sleeve length, m.
        sleeve_roll_rad: measured sleeve roll about x, rad.
        line_offset_m: (3,) x_d actually applied (after limits), m.
        in_contact: whether the line touches the sleeve.
        event: None or one of ``inserted``, ``jammed``, ``escaped``, ``diverged`` (terminal).
        entrance_distance_m: distance from the F/T sensor origin (the clamp) along the sensor's −y axis (the
            clamped line's direction) to where it crosses the sleeve entrance plane, m — what the two arms'
            kinematics give; it turns the sensed moment into the moment about the entrance
            (:mod:`sim.discrete_event`). NaN when unknown.
    """

    time_s: float
    wrench: npt.NDArray[np.float64]
    tip_pos_m: npt.NDArray[np.float64]
    insertion_depth_m: float
    sleeve_length_m: float
    sleeve_roll_rad: float
    line_offset_m: npt.NDArray[np.float64]
    in_contact: bool
    event: str | None = None
    entrance_distance_m: float = math.nan


def _new_observation(**fields: object) -> Observation:
    """An :class:`Observation` from all its fields, without the generated ``__init__``.

    A frozen dataclass's ``__init__`` sets each field through ``object.__setattr__``, which costs as much as
    the observation's maths at 1 kHz; the instance made here is the same (Observation has no
    ``__post_init__``, so nothing is skipped).
    """
    obs = object.__new__(Observation)
    obs.__dict__.update(fields)
    return obs


@dataclass(frozen=True)
class EpisodeSnapshot:
    """An episode's whole state at one step (:meth:`Episode.snapshot`), to return to with :meth:`Episode.restore`."""

    model: mujoco.MjModel
    data: mujoco.MjData
    controller: dict[str, np.ndarray]
    reference: dict[str, object]
    sensor: dict[str, object]
    readout: npt.NDArray[np.float64]
    true_wrench: npt.NDArray[np.float64]
    fields: dict[str, object]


#: Episode attributes that change between (or are set at) resets: a snapshot keeps them, arrays copied.
_EPISODE_STATE = (
    "_line",
    "_condition",
    "_seed",
    "_clamp_rows",
    "_roll0",
    "_roll_half",
    "done",
    "last_event",
    "_time",
    "_instability_baseline",
    "_steps",
    "_stall_depth",
    "_stall_clock",
    "_force_avg",
    "_force_alpha",
    "_push_clock",
    "_last_obs",
    "_cap_radial",
)


@dataclass
class _Settled:
    """An episode's state at the end of settling, so that resets need not settle again."""

    data: mujoco.MjData
    controller: dict[str, np.ndarray]
    sensor_inputs: npt.NDArray[np.float64]  # (settle steps + 1, 6) true wrenches the sensor saw
    tare_from: int
    steps: int


class Episode:
    """A resettable insertion episode (see module docstring). ``seed`` drives the sensor noise."""

    def __init__(
        self, line: LineType, condition: InitialCondition, *, seed: int = 0, config: CellConfig | None = None
    ) -> None:
        self.config = config or CellConfig()
        self.timestep_s = self.config.timestep_s
        self._line = line
        self._condition = condition
        self._seed = seed
        self.cell: Cell
        self.model: mujoco.MjModel
        self.data: mujoco.MjData
        self.done = False
        self.last_event: str | None = None
        # Building here rather than in reset() keeps cell, model and data set from construction on.
        self._build()
        self.reset()

    # ------------------------------------------------------------------ setup
    def _build(self) -> None:
        cfg = self.config
        cell = build_cell(self._line, self._condition, cfg)
        self.cell = cell
        self.model = cell.model
        self.data = mujoco.MjData(cell.model)
        limits = np.tile(torque_limits_Nm(), 2)
        arms = (
            ArmBinding(cell.left_site, int(cell.left_qadr[0]), int(cell.left_dadr[0]), int(cell.left_act[0])),
            ArmBinding(cell.right_site, int(cell.right_qadr[0]), int(cell.right_dadr[0]), int(cell.right_act[0])),
        )
        self.controller = ImpedanceController(
            cell.model, arms, (cfg.left_gains, cfg.right_gains), limits, cfg.encoder_resolution_rad
        )
        self._reference = ReferenceTrajectory(
            cfg.timestep_s,
            cfg.insertion_speed_m_s,
            cfg.max_offset_m,
            cfg.max_offset_rate_m_s,
            cfg.max_roll_rad,
            cfg.max_roll_rate_rad_s,
            position=self.controller.target_pos[0],  # x_r + x_d is the line arm's impedance target
        )
        self._sensor = FTSensor(cfg.sensor, cfg.timestep_s, np.random.default_rng(self._seed))
        n = cell.disc.n_vertices
        self._verts = slice(cell.vert_adr, cell.vert_adr + n)
        self._line_bodies = np.array([cell.model.body(f"line_{i}").id for i in range(n)])
        first = int(cell.model.body_dofadr[self._line_bodies[0]])
        self._line_dofs = slice(first, first + 3 * n)  # flexcomp vertex bodies: 3 slides each, in order
        # Views into the data's arrays (they never move; resets copy into them).
        d = self.data
        self._clamp0 = d.xpos[cell.model.body(f"line_{n - 1}").id]
        self._clamp1 = d.xpos[cell.model.body(f"line_{n - 2}").id]
        self._sensor_frame = d.site_xmat[cell.left_site].reshape(3, 3)
        # Tip vertex and its neighbour as one flat (6,) view: one ``tolist`` reads both.
        self._tip_pair = d.flexvert_xpos.reshape(-1)[3 * cell.vert_adr : 3 * cell.vert_adr + 6]
        self._sleeve_pos = d.site_xpos[cell.right_site]
        self._sleeve_mat = d.site_xmat[cell.right_site]
        self._sensor_pos = d.site_xpos[cell.left_site]
        self._sensor_y_axis = self._sensor_frame[:, 1]  # a view: the column is not re-sliced every step
        self._warnings = d.warning.number  # a live view of the per-warning counts
        self._line_speed = d.qvel[self._line_dofs]
        self._speed_sq_limit = 0.99 * cfg.diverge_speed_m_s**2
        self._mouth_radius = self._line.sleeve_inner_radius_m + CHAMFER_RADIAL_M
        # Inside the bore the end-cap centre is off-axis by at most half the clearance (+ contact penetration).
        self._bore_radial_limit = self._line.sleeve_inner_radius_m - self._line.radius_m + BORE_SLACK_M
        self._true = np.zeros(6)
        self._readout = np.zeros(N_READOUT)
        sensor = self._sensor
        # The arguments of the per-step kernels that are arrays written only in place (and constants), bound
        # once per build: gathering them per step would cost as much as the kernels' maths.
        self._read_args = (
            self._tip_pair,
            self._sleeve_pos,
            self._sleeve_mat,
            self._sensor_pos,
            self._sensor_y_axis,
            self._line_speed,
            sensor.output,
            self._line.radius_m,
            self._readout,
        )
        self._sense_args = (
            self._clamp0,
            self._clamp1,
            self._sensor_frame,
            self._true,
            *sensor.sample_state,
            d.qacc,
            d.qpos,
            self._warnings,
            _INSTABILITY_WARNINGS,
            *self._read_args,
        )
        self._cap_radial = 0.0
        self._instability_baseline = 0
        self._settled: _Settled | None = None

    def reset(
        self, line: LineType | None = None, condition: InitialCondition | None = None, seed: int | None = None
    ) -> Observation:
        """Start a new episode; returns its first observation (time 0, tip at the entrance, sensor tared).

        A different ``line`` or ``condition`` rebuilds the model (new :attr:`model` / :attr:`data` objects)
        and settles the cell for ``settle_s``; otherwise the settled state cached at the last rebuild is
        restored and only the sensor chain is replayed with the new ``seed`` — bit-identical to a fresh
        :class:`Episode`, since the physics never reads the sensor noise.
        """
        rebuild = False
        if line is not None and line != self._line:
            self._line, rebuild = line, True
        if condition is not None and condition != self._condition:
            self._condition, rebuild = condition, True
        if seed is not None:
            self._seed = seed
        if rebuild:
            self._build()
        cell, m, d, cfg = self.cell, self.model, self.data, self.config
        mujoco.mj_resetData(m, d)
        d.qpos[:] = cell.qpos_init
        mujoco.mj_forward(m, d)
        self._clamp_rows = clamp_constraint_rows(m, d, ("line_clamp0", "line_clamp1")).ravel()
        self._roll0 = math.radians(self._condition.sleeve_roll_deg)
        self._reference.reset(cell.left_target_pos, self._roll0)
        ctl = self.controller
        ctl.target_pos[0] = cell.left_target_pos
        ctl.target_quat[0] = (1.0, 0.0, 0.0, 0.0)
        ctl.target_pos[1] = 0.0
        ctl.target_quat[1] = cell.right_target_quat
        self._roll_half = math.nan  # the sleeve's target quaternion was just replaced: recompute it next step
        ctl.feedforward[:6] = self._payload_wrench()
        ctl.reset(d)
        self._sensor.reset(np.random.default_rng(self._seed), self._read_true_wrench())
        self.done = False
        self.last_event = None
        self._time = 0.0
        self._instability_baseline = self._instability_count()
        self._steps = 0
        self._stall_depth = 0.0
        self._stall_clock = 0.0
        self._force_avg = 0.0
        self._force_alpha = 1.0 - math.exp(-cfg.timestep_s / cfg.force_smoothing_s)
        self._push_clock = 0.0
        settled = self._settled
        if rebuild or settled is None:
            self._settle()
        else:
            self._restore_settled(settled)
        self._time = 0.0
        self._push_clock = 0.0
        read_step(*self._read_args)  # after the tare, which changed the sensor's output
        obs = self._observe()
        self._last_obs = obs
        return obs

    def _settle(self) -> None:
        """Hold the initial pose for ``settle_s`` and tare; remember the result for later resets."""
        cfg, sensor = self.config, self._sensor
        hold = Command(sleeve_roll_rad=self._roll0, advance=False)
        settle = int(round(cfg.settle_s / cfg.timestep_s))
        tare_from = settle - max(1, settle // 3)
        inputs = [self._true.copy()]
        for i in range(settle):
            self._advance_physics(hold)
            inputs.append(self._true.copy())
            if self.last_event is not None:
                break
            if i >= tare_from:
                sensor.accumulate_tare()
        sensor.apply_tare()
        if self.last_event is None:
            # The physics and the controllers do not depend on the seed (noise is in the sensor only), so a
            # later reset can start from this settled state and only replay the sensor over the same inputs.
            self._settled = _Settled(
                data=copy.copy(self.data),
                controller=self.controller.snapshot(),
                sensor_inputs=np.array(inputs),
                tare_from=tare_from,
                steps=self._steps,
            )

    def _restore_settled(self, settled: _Settled) -> None:
        sensor = self._sensor
        mujoco.mj_copyData(self.data, self.model, settled.data)
        self.controller.restore(settled.controller)
        inputs = settled.sensor_inputs
        sensor.reset(np.random.default_rng(self._seed), inputs[0])
        for i in range(1, len(inputs)):
            sensor.update(inputs[i])
            if i - 1 >= settled.tare_from:
                sensor.accumulate_tare()
        sensor.apply_tare()
        self._steps = settled.steps

    def snapshot(self) -> EpisodeSnapshot:
        """The whole state of this episode now: physics, both controllers, reference, sensor chain (noise
        generator included) and event clocks. :meth:`restore` returns to it, after which the same commands give
        the same observations to the last bit — so runs that share their first steps can share their physics."""
        return EpisodeSnapshot(
            model=self.model,
            data=copy.copy(self.data),
            controller=self.controller.snapshot(),
            reference=self._reference.snapshot(),
            sensor=self._sensor.snapshot(),
            readout=self._readout.copy(),
            true_wrench=self._true.copy(),
            fields={name: getattr(self, name) for name in _EPISODE_STATE},
        )

    def restore(self, snapshot: EpisodeSnapshot) -> None:
        """Return to a :meth:`snapshot` of this episode (it can be restored again later).

        Raises:
            InvalidParameterError: the snapshot is of another model (this episode was rebuilt since, or it is
                another episode's).
        """
        if snapshot.model is not self.model:
            raise InvalidParameterError(
                "snapshot", "was taken of another model", allowed="a snapshot of this episode since its last rebuild"
            )
        mujoco.mj_copyData(self.data, self.model, snapshot.data)
        self.controller.restore(snapshot.controller)
        self._reference.restore(snapshot.reference)
        self._sensor.restore(snapshot.sensor)
        self._readout[:] = snapshot.readout
        self._true[:] = snapshot.true_wrench
        for name, value in snapshot.fields.items():
            setattr(self, name, value.copy() if isinstance(value, np.ndarray) else value)

    def _payload_wrench(self) -> npt.NDArray[np.float64]:
        """Wrench (world, about the clamp) that carries the line's weight: the line arm's payload term."""
        m, d = self.model, self.data
        masses = m.body_mass[self._line_bodies]
        total = float(masses.sum())
        com = (d.xipos[self._line_bodies] * masses[:, None]).sum(axis=0) / total
        force = np.array([0.0, 0.0, total * -m.opt.gravity[2]])
        moment = np.cross(com - d.site_xpos[self.cell.left_site], force)
        return np.concatenate([force, moment])

    # ------------------------------------------------------------------ stepping
    @property
    def initial_command(self) -> Command:
        """The command that pushes straight on without correcting: no offset, the initial sleeve roll."""
        return Command(sleeve_roll_rad=math.radians(self._condition.sleeve_roll_deg))

    def _read_true_wrench(self) -> npt.NDArray[np.float64]:
        """Wrench the line transmits to the clamp, sensor frame (6,) (see :mod:`sim.ft_sensor`)."""
        return clamp_wrench(
            self.data.efc_force, self._clamp_rows, self._clamp0, self._clamp1, self._sensor_frame, self._true
        )

    def _advance_physics(self, command: Command) -> None:
        m, d, ref, ctl = self.model, self.data, self._reference, self.controller
        ref.step(command.line_offset_m, command.sleeve_roll_rad, command.advance)
        half = 0.5 * ref.roll_rad
        if half != self._roll_half:  # the roll reference only moves while it slews
            self._roll_half = half
            ctl.target_quat[1, 0] = math.cos(half)
            ctl.target_quat[1, 1] = math.sin(half)
        ctl.step(d)
        try:
            mujoco.mj_step(m, d)
        except mujoco.FatalError:
            read_step(*self._read_args)
            self._finish("diverged")
            return
        sound = sense_and_read(
            d.efc_force, self._clamp_rows, self._sensor.take_sample(), self._instability_baseline, *self._sense_args
        )
        self._time += self.timestep_s
        self._steps += 1
        # MuJoCo answers a NaN/huge state by resetting the data (finite again) and counting a bad-qpos/qvel/qacc
        # warning, which the baseline (0 in a sound episode: a reset clears the counters) no longer matches.
        if not sound:
            self._finish("diverged")

    def _instability_count(self) -> int:
        """MuJoCo's count of bad qpos/qvel/qacc warnings (it resets the state itself when it sees NaN)."""
        return int(self._warnings[_INSTABILITY_WARNINGS].sum())

    def _finish(self, event: str) -> None:
        self.done = True
        self.last_event = event

    def step(self, command: Command = Command()) -> Observation:
        """One 1 kHz control period; after a terminal event returns the final observation unchanged."""
        if self.done:
            return self._last_obs
        self._advance_physics(command)
        if command.advance:
            self._push_clock += self.timestep_s
        obs = self._observe()
        self._last_obs = obs
        return obs

    # ------------------------------------------------------------------ observation and events
    def _observe(self) -> Observation:
        """The observation of the state :attr:`_readout` was last computed from (by :func:`sense_and_read`)."""
        readout = self._readout
        tx, ty, tz, roll, entrance, cap_u, cap_w, speed_sq, speed_max, force = readout.tolist()
        self._cap_radial = math.hypot(cap_u, cap_w)
        depth = -ty
        contact = self.data.ncon > 0
        event = self.last_event
        if event is None:
            event = self._check_events(tx, tz, depth, contact, speed_sq, speed_max, force)
            if event is not None:
                self._finish(event)
        return _new_observation(
            time_s=self._time,
            wrench=self._sensor.output.copy(),
            tip_pos_m=readout[:3].copy(),
            insertion_depth_m=depth,
            sleeve_length_m=self._line.sleeve_length_m,
            sleeve_roll_rad=roll,
            line_offset_m=self._reference.offset,  # read-only, replaced when it changes
            in_contact=contact,
            event=event,
            entrance_distance_m=entrance,
        )

    def _check_events(  # noqa: PLR0911 (one return per event rule)
        self,
        tip_x: float,
        tip_z: float,
        depth: float,
        contact: bool,
        speed_sq: float,
        speed_max: float,
        force: float,
    ) -> str | None:
        """The terminal event of this step, if any (module docstring); lengths in m, speeds m/s, force N."""
        cfg = self.config
        in_bore = self._cap_radial < self._bore_radial_limit
        if depth >= self._line.sleeve_length_m - cfg.insert_tolerance_m and in_bore:
            return "inserted"
        # The sum of squares bounds every vertex speed: only when it comes near the limit (or is NaN) is
        # the exact per-component test needed.
        if not speed_sq < self._speed_sq_limit and speed_max > cfg.diverge_speed_m_s:
            return "diverged"
        self._force_avg += self._force_alpha * (force - self._force_avg)
        if self._force_avg > cfg.force_limit_N:
            return "jammed"
        if depth > self._stall_depth + cfg.stall_progress_m or not contact:
            self._stall_depth = max(depth, self._stall_depth)
            self._stall_clock = self._push_clock
        elif self._push_clock - self._stall_clock > cfg.stall_time_s:
            return "jammed"
        if depth < 0.0:
            if math.hypot(tip_x, tip_z) > self._mouth_radius + cfg.escape_margin_m or depth < -cfg.escape_margin_m:
                return "escaped"
        elif depth > CHAMFER_DEPTH_M + self._line.radius_m and not in_bore:
            return "escaped"  # past the mouth but not in the bore: the line slid along the outside
        return None

    @property
    def sensed_force_N(self) -> float:
        """Magnitude of the sensed force |(Fx, Fy, Fz)| of the last observation, N (NaN if the state is)."""
        return float(self._readout[FORCE])

    @property
    def end_cap_off_axis_m(self) -> float:
        """Distance of the line's end-cap centre (the tip vertex) from the sleeve axis, m, at the last step."""
        return self._cap_radial

    def line_vertices_m(self) -> npt.NDArray[np.float64]:
        """(N, 3) flex vertex positions of the line, world frame, m (a copy), from the tip (0) to the clamp."""
        vertices: npt.NDArray[np.float64] = self.data.flexvert_xpos[self._verts].copy()
        return vertices
