"""The LiveLine studio: one entry object, like viser's, over the service layer (``server.services.Services``).

``Studio(services, host="127.0.0.1", port=8080).start()`` opens a viser server with the live 3D cell
(stepped at 1 kHz in a background thread, drawn at >= 30 Hz), the control panel (one operator, everyone
else watches) and three tabs: Probe, Autonomous (with replay) and Train. The default view frames the
contact zone (``web.camera.frame_contact``); the lists follow the stored rows by themselves
(``web.list_watch``). ``stop()`` ends the cell threads
and the server. Nothing is built at import time.

Access follows the services' settings (``web.guard``): only configured ``Host`` names, only the studio's
own (or allowlisted) websocket ``Origin``, and the API token when one is set; only the control holder's
GUI updates reach the shared controls (``web.gui_gate``).
"""

from __future__ import annotations

import threading

import mujoco
import viser

from sim.catalog import get_line
from sim.conditions import PAPER_CONDITIONS
from sim.episode import Episode
from web.autonomous_tab import AutonomousTab
from web.camera import frame_contact
from web.cell_runner import CellRunner
from web.context import StudioContext
from web.control import ControlLock, ControlPanel
from web.guard import StudioAccess, open_guarded_server, studio_url
from web.gui_gate import GuiGate
from web.list_watch import ListWatcher
from web.probe_tab import ProbeTab
from web.scene import CellFrame, CellScene
from web.services_port import StudioServices
from web.text_rate import TEXT_RATE_HZ
from web.train_tab import TrainTab

#: Hemisphere fill light in place of the environment map (colours 0-255, three.js intensity).
FILL_SKY_RGB = (255, 255, 255)
FILL_GROUND_RGB = (110, 110, 120)
FILL_INTENSITY = 1.6


class Studio:
    """The browser studio.

    Args:
        services: the service layer (``server.services.Services``), as :class:`web.services_port.StudioServices`.
        host: bind address; loopback by default (a non-loopback host needs the API token).
        port: HTTP/websocket port of the studio (0: any free port). A taken port raises
            ``server.errors.Conflict`` from :meth:`start` (field ``studio_port``).
        line: line type the cell starts with.
        take_duration_s: recorded time per probe case, s (paper 20; tests shorten it).
        countdown_s: countdown before a take, s.
        frame_rate_hz: scene updates per second.
        run_max_time_s: cap on an autonomous run's simulated time, s (None: the workflow's budget; tests shorten it).
    """

    def __init__(
        self,
        services: StudioServices,
        *,
        host: str = "127.0.0.1",
        port: int = 8080,
        line: str = "A",
        take_duration_s: float = 20.0,
        countdown_s: float = 3.0,
        frame_rate_hz: float = 32.0,
        run_max_time_s: float | None = None,
    ) -> None:
        self._run_max_time_s = run_max_time_s
        self.services = services
        self.host, self.port = host, int(port)
        self._line_name = line
        self._take_duration_s, self._countdown_s = float(take_duration_s), float(countdown_s)
        self._frame_rate_hz = float(frame_rate_hz)
        settings = getattr(services, "settings", None)
        self.access = StudioAccess.from_settings(settings, bind_host=host) if settings is not None else StudioAccess()
        self.server: viser.ViserServer | None = None
        self.gate: GuiGate | None = None
        self.runner: CellRunner | None = None
        self.context: StudioContext | None = None
        self.probe: ProbeTab | None = None
        self.autonomous: AutonomousTab | None = None
        self.train: TrainTab | None = None
        self._scene: CellScene | None = None
        self._scene_lock = threading.Lock()
        self._live_visible = True
        self.lists: ListWatcher | None = None

    @property
    def url(self) -> str:
        """Address of the studio (the bound port when ``port=0`` asked for any free one), with
        ``?token=`` when a token is configured (the first visit turns it into a cookie)."""
        port = self.server.get_port() if self.server is not None else self.port
        return studio_url(self.host, port, self.access.token)

    def start(self) -> Studio:
        """Build the cell, open the server and start stepping. Returns self."""
        line = get_line(self._line_name)
        episode = Episode(line, PAPER_CONDITIONS[1], seed=0)
        server = open_guarded_server(
            self.access, host=self.host, port=self.port, label="LiveLine Studio", verbose=False
        )
        lock = ControlLock()
        # Gated before any control exists; a refused browser is told it only watches.
        self.gate = GuiGate(
            server, lock.is_holder, on_refused=lambda client_id: control.allows(server.get_clients().get(client_id))
        )
        server.gui.configure_theme(
            control_width="large", dark_mode=False, show_share_button=False, titlebar_content=None
        )
        frame_contact(server.initial_camera)
        server.scene.set_up_direction("+z")
        # Lighting that a browser without a GPU draws at the frame rate with time left for keys and drags (the
        # page handles input between renders): no geom casts a shadow (``CellScene``), so viser's cascaded
        # shadow maps would be passes for nothing, and the image-based environment light costs every pixel
        # texture lookups; a hemisphere light gives the same soft fill without them.
        server.scene.configure_default_lights(cast_shadow=False)
        server.scene.configure_environment_map(hdri=None)
        server.scene.add_light_hemisphere(
            "/lights/fill", sky_color=FILL_SKY_RGB, ground_color=FILL_GROUND_RGB, intensity=FILL_INTENSITY
        )
        self.server = server
        self.runner = CellRunner(episode, frame_rate_hz=self._frame_rate_hz)
        control = ControlPanel(server, lock)
        self.context = StudioContext(
            server=server,
            runner=self.runner,
            control=control,
            services=self.services,
            take_duration_s=self._take_duration_s,
            countdown_s=self._countdown_s,
            show_live_cell=self._show_live_cell,
        )
        tabs = server.gui.add_tab_group(order=1)
        self.probe = ProbeTab(self.context, tabs.add_tab("Probe"), line=line)
        self.autonomous = AutonomousTab(self.context, tabs.add_tab("Autonomous"), max_time_s=self._run_max_time_s)
        self.train = TrainTab(self.context, tabs.add_tab("Train"))
        # Views every browser may use; everything else shared answers to the operator only.
        self.gate.allow_watchers(
            self.autonomous.refresh_button,
            self.autonomous.replay_dropdown,
            self.autonomous.replay_load,
            self.autonomous.replay_close,
            self.autonomous.scrubber,
            self.train.selection_buttons,
            self.train.mf_label,
        )
        self.lists = ListWatcher(self.services)
        self.lists.on_change(self.autonomous.refresh)
        self.lists.on_change(self.train.refresh)
        self.runner.on_frame(self._draw)
        self.runner.start()
        self.lists.start()
        return self

    def stop(self) -> None:
        """Stop the cell threads, the tabs' background work and the server."""
        if self.lists is not None:
            self.lists.stop()
            self.lists = None
        if self.train is not None:
            self.train.stop()
        if self.runner is not None:
            self.runner.stop()
        if self.context is not None and (holder := self.context.control.lock.holder) is not None:
            # Nobody operates a closed studio: release now, while the browsers still listen, so the operator's
            # controls are hidden on live connections, not by the disconnects the server's stop causes.
            self.context.control.lock.release(holder)
        if self.server is not None:
            self.server.stop()
        self.server = self.runner = None
        self.gate = None

    def __enter__(self) -> Studio:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _show_live_cell(self, visible: bool) -> None:
        with self._scene_lock:
            self._live_visible = bool(visible)
            if self._scene is not None:
                self._scene.visible = self._live_visible

    def _draw(self, frame: CellFrame, model: mujoco.MjModel) -> None:
        """Display thread: rebuild the scene when the model changed (new line type), then move it."""
        server, probe, autonomous = self.server, self.probe, self.autonomous
        if server is None or probe is None or autonomous is None:
            return  # stopping: the display thread may deliver one last frame
        # One frame's poses, texts and plots go out as one message window: a browser applies them with one
        # render instead of one render per window the frame happened to straddle.
        with server.atomic():
            with self._scene_lock:
                if self._scene is None or self._scene.model is not model:
                    if self._scene is not None:
                        self._scene.remove()
                    self._scene = CellScene(server.scene, model, text_rate_hz=TEXT_RATE_HZ)
                    self._scene.visible = self._live_visible
                self._scene.update(frame)
            for tab in (probe, autonomous):
                tab.on_frame(frame)
