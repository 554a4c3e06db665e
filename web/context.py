"""What every studio tab shares: the viser server, the live cell, control ownership and Services."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import viser

from sim.conditions import InitialCondition
from sim.line_type import LineType
from web.cell_runner import CellRunner, IdleTask
from web.control import ControlPanel
from web.services_port import StudioServices

#: Toast colours this studio uses (a subset of viser's palette).
NotificationColor = Literal["blue", "red", "green", "yellow", "orange", "gray"]


@dataclass
class StudioContext:
    """Shared handles of one running studio.

    Attributes:
        server: the viser server (its ``gui`` is shared by every browser; callbacks check ``control``).
        runner: the live cell (physics + display threads).
        control: operator ownership; every mutating callback calls ``control.allows(event.client)``.
        services: the service layer (:class:`web.services_port.StudioServices`); every stored action goes
            through it.
        take_duration_s: recorded time per probe case, s (20 in the paper; tests shorten it).
        countdown_s: countdown before a take records, s.
        show_live_cell: ``show_live_cell(False)`` hides the live cell (a replayed one is shown instead),
            ``True`` shows it again.
    """

    server: viser.ViserServer
    runner: CellRunner
    control: ControlPanel
    services: StudioServices
    take_duration_s: float = 20.0
    countdown_s: float = 3.0
    show_live_cell: Callable[[bool], None] = lambda _visible: None

    def reset_cell(self, line: LineType | None = None, condition: InitialCondition | None = None) -> None:
        """Reset the live cell (tip at the sleeve entrance) and hold it there."""
        self.runner.submit(IdleTask(line=line, condition=condition))

    def back_to_idle(self) -> None:
        """End the current cell task (a take ends incomplete, a run stops) and hold the cell."""
        self.runner.submit(IdleTask(self.runner.last_observation))

    def notify(
        self, client: viser.ClientHandle | None, title: str, body: str, *, color: NotificationColor = "blue"
    ) -> None:
        """A toast in the browser that acted (or in every browser when ``client`` is None)."""
        targets = [client] if client is not None else list(self.server.get_clients().values())
        for target in targets:
            target.add_notification(title, body, auto_close_seconds=4.0, color=color)

    def operator_only(self, *handles: Any) -> None:
        """Inputs shared by every browser: a watcher's change is reverted (and they are told why)."""
        for handle in handles:
            last = [handle.value]

            def on_update(event: Any, handle: Any = handle, last: list[Any] = last) -> None:
                if event.client is None or self.control.lock.is_holder(event.client.client_id):
                    last[0] = handle.value
                elif handle.value != last[0]:
                    self.control.allows(event.client)
                    handle.value = last[0]

            handle.on_update(on_update)

    def guarded(self, action: Callable[[Any], object]) -> Callable[[Any], None]:
        """Wrap a GUI callback so it runs only for the operator and shows failures as notifications."""

        def callback(event: Any) -> None:
            if not self.control.allows(event.client):
                return
            try:
                action(event)
            except Exception as exc:  # every user error is shown, none kills the callback thread
                self.notify(event.client, "Error", f"{type(exc).__name__}: {exc}", color="red")

        return callback
