"""Train tab: LVQ training jobs and fuzzy virtual-data generation, through Services' durable jobs.

Pick datasets (add them one by one to the selection), name the model and set the LVQ parameters, start a
training job and follow its progress bar; when it succeeds the model's validation accuracy (on held-out
takes), the epochs asked and the epochs training chose, and the 18×18 confusion matrix (rows = true class)
are shown. Generation turns a measured dataset into virtual data for a target line type and
shows the fuzzy membership functions of the source (paper Fig. 14 analogue). A single poller thread
follows the jobs this tab started; :meth:`TrainTab.stop` ends it. :attr:`TrainTab.training_done` and
:attr:`TrainTab.generation_done` complete with the new model / dataset id once the panel shows it (or
with a ``RuntimeError`` naming the job and its state when it failed or was cancelled).
"""

from __future__ import annotations

import base64
import threading
from concurrent.futures import Future
from typing import Any

import numpy as np
import viser

from sim.catalog import builtin_lines
from web.context import StudioContext
from web.errors import StudioInputError
from web.list_names import dataset_label
from web.services_port import MAX_SEED, JobInfo
from web.text import as_text

#: Seconds between job status polls.
POLL_S = 0.5
_TERMINAL = ("succeeded", "failed", "cancelled")
#: Longest model name the store keeps, characters.
MAX_MODEL_NAME = 128


class ModelNameError(StudioInputError):
    """A model name the store cannot keep; ``field`` and ``allowed`` say which and what fits."""

    def __init__(self, message: str) -> None:
        super().__init__(
            "model_name", message, allowed=f"1..{MAX_MODEL_NAME} characters, or empty for the default name"
        )


def model_name(text: str) -> str | None:
    """The name typed in the tab, stripped; None (the service's default name) when empty."""
    name = text.strip()
    if len(name) > MAX_MODEL_NAME:
        raise ModelNameError(f"model_name has {len(name)} characters, at most {MAX_MODEL_NAME} fit")
    return name or None


def epochs_text(metrics: dict[str, Any]) -> str:
    """``"epochs 100 asked, 60 chosen"`` from a model's metrics (either key set the training workflow writes)."""
    params = metrics.get("params") or {}
    asked = metrics.get("epochs_asked", params.get("epochs"))
    chosen = metrics.get("epochs_chosen", params.get("epochs_selected", asked))
    return f"epochs {asked if asked is not None else '?'} asked, {chosen if chosen is not None else '?'} chosen"


def confusion_html(matrix: np.ndarray) -> str:
    """An 18×18 confusion matrix (rows = true class, columns = predicted) as a shaded HTML table."""
    m = np.asarray(matrix, dtype=float)
    rows_total = np.maximum(m.sum(axis=1, keepdims=True), 1.0)
    share = m / rows_total
    cell = "padding:0 2px;text-align:right;font-size:10px;"
    head = "".join(f"<th style='{cell}'>{k}</th>" for k in range(1, len(m) + 1))
    body = []
    for i, row in enumerate(m):
        cells = []
        for j, value in enumerate(row):
            shade = int(255 - 200 * share[i, j])
            colour = f"rgb({shade},{shade},255)" if i == j else f"rgb(255,{shade},{shade})"
            cells.append(f"<td style='{cell}background:{colour}'>{int(value) if value else ''}</td>")
        body.append(f"<tr><th style='{cell}'>{i + 1}</th>{''.join(cells)}</tr>")
    return (
        "<div style='font-family:sans-serif'><div style='font-size:11px'>true class ↓ · predicted →</div>"
        f"<table style='border-collapse:collapse'><tr><th></th>{head}</tr>{''.join(body)}</table></div>"
    )


class TrainTab:
    """GUI and job polling of the train tab."""

    def __init__(self, context: StudioContext, tab: viser.GuiTabHandle) -> None:
        self.context = context
        self.selected: list[str] = []
        self._datasets: dict[str, str] = {}
        self.training_job_id: str | None = None
        self.generation_job_id: str | None = None
        self.model_id: str | None = None
        self.generated_dataset_id: str | None = None
        self.training_done: Future[str] | None = None
        self.generation_done: Future[str] | None = None
        self._stop = threading.Event()
        self._wake = threading.Event()
        gui = context.server.gui
        with tab:
            with gui.add_folder("LVQ training"):
                self.dataset_dropdown = gui.add_dropdown("Dataset", ["(no dataset yet)"])
                self.selection_buttons = gui.add_button_group("Selection", ["Add", "Clear", "Refresh"])
                self.selection_text = gui.add_markdown("Selected: none")
                self.model_name = gui.add_text(
                    "Model name",
                    "",
                    hint=f"shown in the model lists; empty: named after the datasets (≤ {MAX_MODEL_NAME})",
                )
                self.n_prototypes = gui.add_number("Prototypes (S1)", 30, min=18, max=1000, step=1)
                self.learning_rate = gui.add_number("Learning rate", 0.01, min=1e-6, max=1.0, step=0.001)
                self.epochs = gui.add_number("Epochs", 100, min=1, max=2000, step=1)
                self.seed = gui.add_number("Seed", 0, min=0, max=MAX_SEED, step=1)
                self.train_button = gui.add_button("Start training", color="green")
                self.train_progress = gui.add_progress_bar(0.0, visible=False)
                self.train_status = gui.add_markdown("")
                self.confusion = gui.add_html("")
            with gui.add_folder("Fuzzy virtual data"):
                self.source_dropdown = gui.add_dropdown("Source (measured)", ["(no dataset yet)"])
                self.target_dropdown = gui.add_dropdown(
                    "Target line type", list(builtin_lines()), initial_value="B" if "B" in builtin_lines() else None
                )
                self.n_samples = gui.add_number("Virtual samples", 5400, min=18, max=100_000, step=18)
                self.mf_label = gui.add_slider("Membership functions of class", min=1, max=18, step=1, initial_value=7)
                self.generate_button = gui.add_button("Generate", color="green")
                self.generate_progress = gui.add_progress_bar(0.0, visible=False)
                self.generate_status = gui.add_markdown("")
                self.membership = gui.add_html("")
        context.operator_only(
            self.dataset_dropdown,
            self.model_name,
            self.n_prototypes,
            self.learning_rate,
            self.epochs,
            self.seed,
            self.source_dropdown,
            self.target_dropdown,
            self.n_samples,
        )
        self.selection_buttons.on_click(
            lambda e: (
                self._selection(e.target.value)
                if e.target.value == "Refresh" or context.control.allows(e.client)
                else None
            )
        )
        self.train_button.on_click(context.guarded(lambda _e: self.start_training()))
        self.generate_button.on_click(context.guarded(lambda _e: self.start_generation()))
        self.mf_label.on_update(lambda e: self._show_membership(e.client))
        self.refresh()
        self._poller = threading.Thread(target=self._poll_loop, name="train-tab-poller", daemon=True)
        self._poller.start()

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()
        self._poller.join(timeout=5.0)

    # ---- lists -----------------------------------------------------------------------------------
    def refresh(self) -> None:
        rows = self.context.services.datasets.list(limit=100).items
        self._datasets = {dataset_label(r): r.id for r in rows}
        options = list(self._datasets) or ["(no dataset yet)"]
        self.dataset_dropdown.options = options
        measured = [k for k, r in zip(self._datasets, rows, strict=True) if r.n_measured > 0]
        self.source_dropdown.options = measured or ["(no dataset yet)"]
        custom = [v.name for v in self.context.services.line_types.list(limit=100, builtin=False).items]
        self.target_dropdown.options = list(builtin_lines()) + [n for n in custom if n not in builtin_lines()]

    def _selection(self, action: str) -> None:
        if action == "Add" and self.dataset_dropdown.value in self._datasets:
            dataset_id = self._datasets[self.dataset_dropdown.value]
            if dataset_id not in self.selected:
                self.selected.append(dataset_id)
        elif action == "Clear":
            self.selected.clear()
        elif action == "Refresh":
            self.refresh()
        names = {dataset_id: label for label, dataset_id in self._datasets.items()}
        self.selection_text.content = "Selected: " + (
            ", ".join(as_text(names.get(i, i)) for i in self.selected) or "none"
        )

    # ---- jobs ------------------------------------------------------------------------------------
    def start_training(self, dataset_ids: list[str] | None = None) -> str:
        """Queue a training job on the selected (or given) datasets, named as the "Model name" field says;
        returns the job id. Raises :class:`ModelNameError` for a name too long to store."""
        ids = list(dataset_ids or self.selected)
        if not ids:
            raise RuntimeError("add at least one dataset to the selection")
        job = self.context.services.start_training(
            ids,
            n_prototypes=int(self.n_prototypes.value),
            learning_rate=float(self.learning_rate.value),
            epochs=int(self.epochs.value),
            seed=int(self.seed.value),
            name=model_name(self.model_name.value),
        )
        self.training_job_id, self.model_id = job.id, None
        self.training_done = Future()
        self.train_progress.visible, self.train_progress.value = True, 0.0  # type: ignore[misc]  # viser's typed handles drop the value setter
        self.train_status.content = f"Job `{job.id}` queued."
        self.confusion.content = ""
        self._wake.set()
        return job.id

    def start_generation(self, source_id: str | None = None, target: str | None = None) -> str:
        """Queue fuzzy generation from the source dataset for the target line; returns the job id."""
        source_id = source_id or self._datasets.get(self.source_dropdown.value)
        if source_id is None:
            raise RuntimeError("pick a measured source dataset")
        job = self.context.services.start_generation(
            source_id,
            target or self.target_dropdown.value,
            n_samples=int(self.n_samples.value),
            seed=int(self.seed.value),
        )
        self.generation_job_id, self.generated_dataset_id = job.id, None
        self.generation_done = Future()
        self.generate_progress.visible, self.generate_progress.value = True, 0.0  # type: ignore[misc]  # viser's typed handles drop the value setter
        self.generate_status.content = f"Job `{job.id}` queued."
        self._wake.set()
        self._show_membership(None, source_id=source_id)
        return job.id

    def _show_membership(self, client: viser.ClientHandle | None, *, source_id: str | None = None) -> None:
        source_id = source_id or self._datasets.get(self.source_dropdown.value)
        if source_id is None:
            return
        try:
            png = self.context.services.datasets.membership_png(source_id, label=int(self.mf_label.value))
        except Exception as exc:
            self.membership.content = f"<p>Membership functions unavailable: {as_text(exc)}</p>"
            return
        data = base64.b64encode(png).decode("ascii")
        self.membership.content = f"<img style='width:100%' src='data:image/png;base64,{data}'/>"

    def _poll_loop(self) -> None:
        while not self._stop.is_set():
            self._wake.wait(POLL_S)
            self._wake.clear()
            for kind in ("training", "generation"):
                job_id = self.training_job_id if kind == "training" else self.generation_job_id
                if job_id is None:
                    continue
                try:
                    self._follow(kind, self.context.services.jobs.get(job_id))
                except Exception as exc:  # keep polling; show what went wrong
                    status = self.train_status if kind == "training" else self.generate_status
                    status.content = f"Polling failed: {as_text(f'{type(exc).__name__}: {exc}')}"
                    ended = (self.training_job_id if kind == "training" else self.generation_job_id) is None
                    done = self.training_done if kind == "training" else self.generation_done
                    if ended and done is not None and not done.done():  # failed after the job's end
                        done.set_exception(exc)

    def _follow(self, kind: str, info: JobInfo) -> None:
        bar = self.train_progress if kind == "training" else self.generate_progress
        status = self.train_status if kind == "training" else self.generate_status
        done = self.training_done if kind == "training" else self.generation_done
        state = str(getattr(info.state, "value", info.state))
        bar.value = float(info.progress) * 100.0  # type: ignore[misc]  # viser's typed handles drop the value setter
        status.content = f"Job `{info.id}`: **{state}** {as_text(info.message or '')}"
        if state not in _TERMINAL:
            return
        if kind == "training":
            self.training_job_id = None
        else:
            self.generation_job_id = None
        if state != "succeeded":
            status.content = f"Job `{info.id}` **{state}**: {as_text(info.error or '')}"
            if done is not None:
                done.set_exception(RuntimeError(f"job {info.id} {state}: {info.error or ''}"))
            return
        bar.value = 100.0  # type: ignore[misc]  # viser's typed handles drop the value setter
        result = info.result or {}
        # The new id is published last, once the status shows the result (other threads watch the id).
        new_id: str
        if kind == "training":
            model_id = result["model_id"]
            model = self.context.services.models.get(model_id)
            metrics = model.metrics or {}
            accuracy = float(metrics.get("accuracy", model.accuracy or float("nan")))
            status.content = (
                f"Model **{as_text(model.name)}** (`{model_id}`): validation accuracy **{accuracy:.1%}** "
                f"on held-out takes · {epochs_text(metrics)}"
            )
            if "confusion" in model.metrics:
                self.confusion.content = confusion_html(np.asarray(model.metrics["confusion"]))
            self.model_id = new_id = model_id
        else:
            dataset_id = result["dataset_id"]
            status.content = f"Virtual dataset `{dataset_id}` ({result.get('n_samples', '?')} samples)"
            self.generated_dataset_id = new_id = dataset_id
        self.refresh()
        if done is not None:
            done.set_result(new_id)
