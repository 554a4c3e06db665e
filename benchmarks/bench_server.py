"""Benchmarks of the studio server. One JSON document on stdout.

* ``api_latency``: p50/p99 latency of list and detail endpoints (jobs, datasets, models, line types,
  recordings) with 50 concurrent httpx async clients on loopback, while a training job runs in the
  server's LocalCluster (target p99 <= 50 ms at 1 s think time). Three load shapes: ``polling`` (each
  client waits 1 s between requests, like a browser polling job progress; clients staggered over the
  period), ``polling_fast`` (0.1 s think time) and ``saturated`` (each client sends its
  next request as soon as the previous answer arrives). Each repeat sends a bounded number of requests;
  the figures are medians over repeats. A non-200 answer or a dropped connection counts in ``errors``
  (a dropped request has no latency).
* ``sweep_throughput``: runs/s of a sweep of real headless insertions (server.workflows.insertion.insertion_task)
  through JobManager + DaskExecutor with a 2-worker LocalCluster against a 1-worker one, interleaved in
  the same run, same seeds (target ratio >= 1.7), workers at default priority. Worker start-up and
  first imports are excluded.
* ``memory``: peak RSS summed over the server process and all its children (LocalCluster nanny and
  worker processes) during an API sweep (target <= 1.5 GB), and the RSS over 100 consecutive training
  jobs (target: no growth; "met" when RSS after job 100 exceeds RSS after job 20 by at most
  max(25 MB, 3 %)).
* ``hostile_uploads``: peak RSS of the server process tree while it refuses hostile dataset and model
  uploads (an npz whose text column declares 32 GiB, one holding 200 MB of zero-filled text that
  compresses to ~200 kB, one declaring 10^12 float rows); target <= 600 MB, every answer a 4xx.

The server is ``liveline serve --no-studio`` on 127.0.0.1 with a temporary LIVELINE_DATA_DIR, killed at
the end with its whole process group. The machine's 1-minute load average and whether CFS autogroup is
on are reported: on a shared 2-core machine other work directly lowers the throughput ratio and raises
latencies.

    .venv/bin/python -m benchmarks.bench_server [--repeats N] [--sweep-runs N] [--jobs N] [--quick] [--json]
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import contextlib
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import psutil

ROOT = Path(__file__).resolve().parents[1]
LIVELINE = Path(sys.executable).with_name("liveline")
MB = 1024 * 1024
#: Think time of a "polling" client between requests, s (a browser polling job progress once a second).
POLL_PERIOD_S = 1.0
#: Think time of the faster polling shape, s.
FAST_POLL_PERIOD_S = 0.1


# ----------------------------------------------------------------------------------------- server process
class ServerProcess:
    """``liveline serve`` in its own session on a free loopback port."""

    def __init__(self, data_dir: Path) -> None:
        with socket.socket() as sock:
            sock.bind(("127.0.0.1", 0))
            self.port = sock.getsockname()[1]
        self.data_dir = data_dir
        self.url = f"http://127.0.0.1:{self.port}"
        self.log = data_dir.parent / "server.log"
        env = {**os.environ, "LIVELINE_DATA_DIR": str(data_dir)}
        for name in ("LIVELINE_DATABASE_URL", "LIVELINE_DASK_SCHEDULER"):
            env.pop(name, None)  # embedded defaults: SQLite + lazy LocalCluster
        with open(self.log, "w") as log:
            self.proc = subprocess.Popen(
                [str(LIVELINE), "serve", "--no-studio", "--port", str(self.port)],
                stdout=log,
                stderr=subprocess.STDOUT,
                env=env,
                cwd=ROOT,
                start_new_session=True,
            )
        self.client = httpx.Client(base_url=self.url, timeout=120)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"server exited: {self.log.read_text()[-2000:]}")
            try:
                if self.client.get("/api/health").status_code == 200:
                    return
            except httpx.TransportError:
                time.sleep(0.2)
        raise RuntimeError("server did not start")

    def rss_by_process(self) -> dict[str, float]:
        """RSS in MB of the server and each descendant, keyed ``"<pid> <short command>"``."""
        try:
            root = psutil.Process(self.proc.pid)
            procs = [root, *root.children(recursive=True)]
        except psutil.NoSuchProcess:
            return {}
        out = {}
        for proc in procs:
            try:
                cmd = " ".join(proc.cmdline()[1:3])[:40]
                out[f"{proc.pid} {cmd}"] = proc.memory_info().rss / MB
            except psutil.NoSuchProcess:
                pass
        return out

    def rss_bytes(self) -> int:
        """RSS of the server and every descendant process, summed (shared pages count once per process)."""
        return int(sum(self.rss_by_process().values()) * MB)

    def n_processes(self) -> int:
        return 1 + len(psutil.Process(self.proc.pid).children(recursive=True))

    def post(self, path: str, body: dict[str, Any], expect: int) -> dict[str, Any]:
        response = self.client.post(path, json=body)
        if response.status_code != expect:
            raise RuntimeError(f"POST {path} -> {response.status_code}: {response.text[:500]}")
        created: dict[str, Any] = response.json()
        return created

    def wait_job(self, job_id: str, timeout_s: float = 600) -> dict[str, Any]:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            job: dict[str, Any] = self.client.get(f"/api/jobs/{job_id}").json()
            if job["state"] in ("succeeded", "failed", "cancelled"):
                return job
            time.sleep(0.05)
        raise RuntimeError(f"job {job_id} did not finish in {timeout_s} s")

    def stop(self) -> None:
        self.client.close()
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(10)
        with contextlib.suppress(ProcessLookupError):  # LocalCluster workers that outlived a graceful stop
            os.killpg(self.proc.pid, signal.SIGKILL)


def synthetic_dataset(path: Path, *, per_class: int, seed: int) -> dict[str, Any]:
    """Upload body of a seeded synthetic 18-class dataset (5 features)."""
    from learning.dataset import Dataset

    rng = np.random.default_rng(seed)
    y = np.repeat(np.arange(1, 19), per_class)
    X = rng.normal(size=(y.size, 5)) + y[:, None] * 0.2
    Dataset.from_arrays(X, y, line="A", recording="bench", case=y.tolist(), meta={"name": "bench"}).save(path)
    return {
        "npz_base64": base64.b64encode(path.with_suffix(".npz").read_bytes()).decode(),
        "manifest": json.loads(path.with_suffix(".json").read_text()),
        "name": path.name,
    }


# ----------------------------------------------------------------------------------------- API latency
async def _client_loop(
    client: httpx.AsyncClient,
    paths: list[str],
    n: int,
    think_s: float,
    offset: int,
    clients: int,
    out: list[float],
    errors: list[str],
) -> None:
    # Polling clients are staggered evenly over one period, as independent browsers would be, instead
    # of all firing in the same millisecond every period.
    await asyncio.sleep(think_s * offset / clients)
    for i in range(n):
        path = paths[(offset + i) % len(paths)]
        start = time.perf_counter()
        try:
            response = await client.get(path)
        except httpx.TransportError as exc:  # a dropped connection is one failed request, counted in ``errors``
            errors.append(f"{path}: {type(exc).__name__}")
        else:
            out.append(time.perf_counter() - start)
            if response.status_code != 200:
                errors.append(f"{path}: {response.status_code}")
        if think_s:
            await asyncio.sleep(think_s)


async def _load(
    url: str, paths: list[str], *, clients: int, per_client: int, think_s: float
) -> tuple[list[float], list[str], float]:
    limits = httpx.Limits(max_connections=clients, max_keepalive_connections=clients)
    latencies: list[float] = []
    errors: list[str] = []
    async with httpx.AsyncClient(base_url=url, limits=limits, timeout=60) as client:
        start = time.perf_counter()
        await asyncio.gather(
            *(_client_loop(client, paths, per_client, think_s, k, clients, latencies, errors) for k in range(clients))
        )
        wall = time.perf_counter() - start
    return latencies, errors, wall


def bench_api_latency(
    server: ServerProcess, tmp: Path, *, repeats: int, clients: int, per_client: int
) -> dict[str, Any]:
    dataset = server.post("/api/datasets/upload", synthetic_dataset(tmp / "latency", per_class=2500, seed=1), 201)
    small = server.post("/api/datasets/upload", synthetic_dataset(tmp / "small", per_class=40, seed=2), 201)
    quick = server.wait_job(server.post("/api/training-jobs", {"dataset_ids": [small["id"]], "epochs": 5}, 202)["id"])
    model_id = quick["result"]["model_id"]
    paths = [
        "/api/jobs?limit=20",
        f"/api/jobs/{quick['id']}",
        "/api/datasets?limit=20",
        f"/api/datasets/{dataset['id']}",
        "/api/models?limit=20",
        f"/api/models/{model_id}",
        "/api/line-types?limit=20",
        "/api/line-types/A",
        "/api/recordings?limit=20",
    ]
    for path in paths:  # every endpoint answers before it is timed
        response = server.client.get(path)
        if response.status_code != 200:
            raise RuntimeError(f"GET {path} -> {response.status_code}: {response.text[:300]}")
    training: dict[str, str] = {}

    def ensure_training() -> str:
        job = training.get("job")
        if job is None or server.client.get(f"/api/jobs/{job}").json()["state"] != "running":
            body = {"dataset_ids": [dataset["id"]], "epochs": 2000, "n_prototypes": 60, "seed": 3}
            training["job"] = server.post("/api/training-jobs", body, 202)["id"]
            deadline = time.monotonic() + 120
            while server.client.get(f"/api/jobs/{training['job']}").json()["state"] != "running":
                if time.monotonic() > deadline:
                    raise RuntimeError("training job did not start")
                time.sleep(0.05)
        return training["job"]

    out: dict[str, Any] = {"clients": clients, "requests_per_client": per_client, "endpoints": paths}
    for shape, think_s in (("polling", POLL_PERIOD_S), ("polling_fast", FAST_POLL_PERIOD_S), ("saturated", 0.0)):
        runs = []
        for _ in range(repeats):
            job_id = ensure_training()
            latencies, errors, wall = asyncio.run(
                _load(server.url, paths, clients=clients, per_client=per_client, think_s=think_s)
            )
            still = server.client.get(f"/api/jobs/{job_id}").json()["state"] == "running"
            ms = np.asarray(latencies) * 1000
            runs.append(
                {
                    "p50_ms": float(np.percentile(ms, 50)),
                    "p99_ms": float(np.percentile(ms, 99)),
                    "max_ms": float(ms.max()),
                    "requests": int(ms.size),
                    "errors": len(errors),
                    "throughput_rps": ms.size / wall,
                    "training_running_throughout": still,
                }
            )
        out[shape] = {
            "p50_ms": statistics.median(r["p50_ms"] for r in runs),
            "p99_ms": statistics.median(r["p99_ms"] for r in runs),
            "runs": runs,
            "target_p99_ms": 50.0,
        }
        out[shape]["met"] = out[shape]["p99_ms"] <= 50.0
    server.client.post(f"/api/jobs/{training['job']}/cancel")
    return out


# ----------------------------------------------------------------------------------------- sweep throughput
def _bench_model(tmp: Path) -> tuple[bytes, str]:
    from learning.lvq import LVQClassifier
    from learning.model_file import save_model

    rng = np.random.default_rng(0)
    model = LVQClassifier(n_prototypes=36, max_epochs=5, random_state=0).fit(
        rng.standard_normal((360, 5)), np.repeat(np.arange(1, 19), 20)
    )
    save_model(model, tmp / "bench_model")
    return (tmp / "bench_model.npz").read_bytes(), (tmp / "bench_model.json").read_text()


def _timed_sweep(n_workers: int, files: tuple[bytes, str], seeds: list[int], tmp: Path) -> float:
    from server.db.session import Database
    from server.jobs import DaskExecutor, JobManager
    from server.services.sweep_job import make_sweep_job
    from server.workflows.insertion import insertion_task
    from sim.catalog import get_line
    from sim.conditions import PAPER_CONDITIONS

    line, condition = get_line("A").to_dict(), PAPER_CONDITIONS[1].to_dict()
    # Default priority: this measures how the executor scales with workers; a lowered niceness would
    # instead measure how much CPU other users of a shared machine leave to the workers.
    executor = DaskExecutor(n_workers=n_workers, threads_per_worker=1, worker_niceness=0)
    db = Database(f"sqlite:///{tempfile.mkdtemp(dir=tmp)}/bench.sqlite3")
    db.create_all()
    jobs = JobManager(db, executor=executor)
    jobs.register("sweep", make_sweep_job(lambda model_id: files), idempotent=True)
    jobs.start()
    try:
        client = executor.client()
        client.wait_for_workers(n_workers, timeout=120)
        # Warm every worker (imports of mujoco/numba, first model build) outside the timing.
        warm = [
            client.submit(
                insertion_task,
                model_npz=files[0],
                model_manifest=files[1],
                line=line,
                condition=condition,
                seed=10_000 + i,
                workers=[address],
                pure=False,
            )
            for i, address in enumerate(client.scheduler_info(n_workers=-1)["workers"])
        ]
        client.gather(warm)
        start = time.perf_counter()
        info = jobs.wait(
            jobs.submit(
                "sweep", {"model_ids": ["bench"], "lines": [line], "conditions": [condition], "seeds": seeds}
            ).id
        )
        elapsed = time.perf_counter() - start
        if info.state.value != "succeeded":
            raise RuntimeError(f"sweep failed: {info.error}")
        return elapsed
    finally:
        jobs.shutdown()
        db.dispose()


def bench_sweep_throughput(tmp: Path, *, n_runs: int, repeats: int) -> dict[str, Any]:
    files = _bench_model(tmp)
    seeds = list(range(n_runs))
    times: dict[int, list[float]] = {1: [], 2: []}
    for _ in range(repeats):
        for n_workers in (1, 2):
            times[n_workers].append(_timed_sweep(n_workers, files, seeds, tmp))
    ratios = [t1 / t2 for t1, t2 in zip(times[1], times[2], strict=True)]
    ratio = statistics.median(ratios)
    return {
        "runs_per_sweep": n_runs,
        "repeats": repeats,
        "seconds_1_worker": times[1],
        "seconds_2_workers": times[2],
        "runs_per_s_1_worker": n_runs / statistics.median(times[1]),
        "runs_per_s_2_workers": n_runs / statistics.median(times[2]),
        "speedup_2_vs_1": ratio,
        "speedups": ratios,
        "target": 1.7,
        "met": ratio >= 1.7,
    }


# ----------------------------------------------------------------------------------------- memory
class _Sampler:
    def __init__(self, server: ServerProcess, period_s: float = 0.2) -> None:
        self.server, self.period_s = server, period_s
        self.peak = 0
        self.peak_processes = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def _loop(self) -> None:
        while not self._stop.is_set():
            rss = self.server.rss_bytes()
            if rss > self.peak:
                self.peak, self.peak_processes = rss, self.server.n_processes()
            self._stop.wait(self.period_s)

    def __enter__(self) -> _Sampler:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()


def bench_memory(server: ServerProcess, tmp: Path, *, sweep_seeds: int, n_jobs: int) -> dict[str, Any]:
    small = server.post("/api/datasets/upload", synthetic_dataset(tmp / "mem", per_class=40, seed=4), 201)
    train = {"dataset_ids": [small["id"]], "epochs": 5, "seed": 0}
    model_id = server.wait_job(server.post("/api/training-jobs", train, 202)["id"])["result"]["model_id"]
    with _Sampler(server) as sampler:
        sweep = server.post(
            "/api/sweeps",
            {"model_ids": [model_id], "lines": ["A"], "conditions": [1], "seeds": list(range(sweep_seeds))},
            202,
        )
        job = server.wait_job(sweep["job_id"], timeout_s=1200)
    if job["state"] != "succeeded":
        raise RuntimeError(f"sweep failed: {job['error']}")
    rss_mb = []
    by_process = {}
    for i in range(n_jobs):
        done = server.wait_job(server.post("/api/training-jobs", {**train, "seed": i}, 202)["id"])
        if done["state"] != "succeeded":
            raise RuntimeError(f"training job {i} failed: {done['error']}")
        rss_mb.append(server.rss_bytes() / MB)
        if i in (19, n_jobs - 1):
            by_process[f"after_job_{i + 1}"] = {k: round(v, 1) for k, v in server.rss_by_process().items()}
    ref_index = min(19, n_jobs - 1)
    growth = rss_mb[-1] - rss_mb[ref_index]
    allowed = max(25.0, 0.03 * rss_mb[ref_index])
    slope = float(np.polyfit(np.arange(ref_index, n_jobs), rss_mb[ref_index:], 1)[0]) if n_jobs - ref_index > 1 else 0.0
    return {
        "sweep": {
            "runs": sweep_seeds,
            "peak_rss_mb": sampler.peak / MB,
            "processes": sampler.peak_processes,
            "target_mb": 1536,
            "met": sampler.peak / MB <= 1536,
        },
        "consecutive_jobs": {
            "jobs": n_jobs,
            "rss_mb_after_job": [round(v, 1) for v in rss_mb[::10]] + [round(rss_mb[-1], 1)],
            "reference_job": ref_index + 1,
            "growth_mb": growth,
            "slope_mb_per_job": slope,
            "allowed_growth_mb": allowed,
            "rss_mb_by_process": by_process,
            "met": growth <= allowed,
        },
    }


def _npy_header(dtype: str, shape: tuple[int, ...]) -> bytes:
    header = repr({"descr": dtype, "fortran_order": False, "shape": shape}).encode("latin1")
    header += b" " * (63 - (len(header) + 10) % 64) + b"\n"
    return b"\x93NUMPY\x01\x00" + len(header).to_bytes(2, "little") + header


def _hostile_npz(column: str, dtype: str, shape: tuple[int, ...], fill_bytes: int) -> bytes:
    """A deflated dataset npz: every column a valid 1-row array except ``column``, which declares ``shape``
    of ``dtype`` and holds ``fill_bytes`` zeros (so only the size checks on its header can refuse it)."""
    import io
    import zipfile

    small = {
        "X": np.zeros((1, 5)),
        "y": np.ones(1, dtype=np.int64),
        "line": np.array(["A"]),
        "case": np.ones(1, dtype=np.int64),
        "recording": np.array(["r"]),
        "time_s": np.zeros(1),
        "source": np.array(["measured"]),
        "flagged": np.zeros(1, dtype=bool),
    }
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, arr in small.items():
            if name != column:
                member = io.BytesIO()
                np.save(member, arr, allow_pickle=False)
                archive.writestr(f"{name}.npy", member.getvalue())
        with archive.open(f"{column}.npy", "w", force_zip64=True) as fh:
            fh.write(_npy_header(dtype, shape))
            block = b"\0" * MB
            for start in range(0, fill_bytes, MB):
                fh.write(block[: min(MB, fill_bytes - start)])
    return buf.getvalue()


def bench_hostile_uploads(server: ServerProcess) -> dict[str, Any]:
    import hashlib

    cases = {
        "text_32GiB_declared": _hostile_npz("line", "<U536870911", (16,), 0),
        "text_200MB_zero_filled": _hostile_npz("line", "<U5000000", (10,), 200_000_000),
        "float_1e12_rows_declared": _hostile_npz("X", "<f8", (10**12, 5), 0),
    }
    answers: dict[str, list[Any]] = {}
    with _Sampler(server, period_s=0.02) as sampler:
        baseline = server.rss_bytes()
        for label, npz in cases.items():
            manifest = {"format": "liveline-dataset", "format_version": 1, "n_samples": 1, "meta": {}}
            manifest["npz_sha256"] = hashlib.sha256(npz).hexdigest()
            body = {"npz_base64": base64.b64encode(npz).decode(), "manifest": manifest}
            response = server.client.post("/api/datasets/upload", json=body)
            is_json = response.headers.get("content-type", "").startswith("application/json")
            answers[label] = [response.status_code, response.json().get("field") if is_json else response.text[:80]]
    return {
        "request_kB": {label: round(len(npz) * 4 / 3 / 1024, 1) for label, npz in cases.items()},
        "status_codes": answers,
        "all_4xx": all(400 <= code < 500 for code, _field in answers.values()),
        "rss_mb_before": baseline / MB,
        "peak_rss_mb": sampler.peak / MB,
        "target_mb": 600,
        "met": sampler.peak / MB <= 600,
    }


def _autogroup() -> bool | None:
    """Whether Linux CFS autogroup is on: CPU is then shared per session, not per process, so on a busy
    shared machine a second worker in the benchmark's session gains little CPU (the ratio then says
    more about the machine than about the executor)."""
    try:
        return Path("/proc/sys/kernel/sched_autogroup_enabled").read_text().strip() == "1"
    except OSError:
        return None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_server", description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=3, help="repeats of each latency/throughput measurement")
    parser.add_argument("--sweep-runs", type=int, default=24, help="insertions per throughput sweep")
    parser.add_argument("--jobs", type=int, default=100, help="consecutive jobs for the memory-growth check")
    parser.add_argument("--clients", type=int, default=50, help="concurrent API clients")
    parser.add_argument("--requests", type=int, default=20, help="requests per client per repeat")
    parser.add_argument(
        "--only",
        choices=["api", "sweep", "memory", "hostile"],
        action="append",
        help="run only these parts (repeatable)",
    )
    parser.add_argument("--quick", action="store_true", help="small sizes for a smoke run")
    parser.add_argument("--json", action="store_true", help="accepted for run_all; the output is always JSON")
    args = parser.parse_args(argv)
    if args.quick:
        args.repeats, args.sweep_runs, args.jobs, args.requests = 1, 8, 20, 5
    parts = set(args.only or ["api", "sweep", "memory", "hostile"])
    report: dict[str, Any] = {
        "benchmark": "server",
        "cpu_count": os.cpu_count(),
        "load_avg_1m_start": os.getloadavg()[0],
        "sched_autogroup": _autogroup(),
    }
    with tempfile.TemporaryDirectory(prefix="liveline-bench-") as tmp_name:
        tmp = Path(tmp_name)
        if "sweep" in parts:
            report["sweep_throughput"] = bench_sweep_throughput(tmp, n_runs=args.sweep_runs, repeats=args.repeats)
        if parts & {"api", "memory", "hostile"}:
            server = ServerProcess(tmp / "data")
            try:
                if "hostile" in parts:
                    report["hostile_uploads"] = bench_hostile_uploads(server)
                if "api" in parts:
                    report["api_latency"] = bench_api_latency(
                        server, tmp, repeats=args.repeats, clients=args.clients, per_client=args.requests
                    )
                if "memory" in parts:
                    report["memory"] = bench_memory(
                        server, tmp, sweep_seeds=max(4, args.sweep_runs // 2), n_jobs=args.jobs
                    )
            finally:
                server.stop()
    report["load_avg_1m_end"] = os.getloadavg()[0]
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
