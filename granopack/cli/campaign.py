"""`granopack campaign`, `campaign-task`, `collect`, `status`: run a sweep locally or on a cluster."""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from ..errors import InputError
from ._common import add_json_flag, number, print_json, print_table

JOBS_FILE = "jobs.json"


def add_parser(sub) -> None:
    p = sub.add_parser(
        "campaign",
        help="run a campaign file: every point rendered, run, analysed, modelled and stored",
        description="Run the sweep of a campaign TOML file (see campaigns/ls_sweep.toml). Points "
        "already stored are skipped, failed or interrupted ones rerun. Results: <output>/campaign.h5 "
        "(docs/hdf5.md), one run folder per point under <output>/runs/. Exit code 0 if every point "
        "succeeded, 1 if some failed, 2 for a bad campaign file.",
    )
    p.add_argument("file", metavar="FILE", help="the campaign file (TOML)")
    p.add_argument("--jobs", type=number(int, 1, 1024), default=None,
                   help="local worker processes (default [executor] jobs, else the number of cores)")
    p.add_argument("--backend", choices=("local", "slurm", "pbs"), default=None,
                   help="where to run (default [executor] kind); slurm/pbs submit a job array")
    p.add_argument("-o", "--output", metavar="DIR", default=None,
                   help="the campaign folder, instead of the file's [campaign] output (which must stay "
                   "next to the campaign file): e.g. a folder on scratch")
    p.add_argument("--dry-run", action="store_true",
                   help="render every input and print the plan (cluster: write the batch script) without running")
    add_json_flag(p)
    p.set_defaults(run=run_campaign)

    t = sub.add_parser(
        "campaign-task",
        help="run one cluster array task of a campaign (what the batch script calls)",
        description="Run points [INDEX*K, (INDEX+1)*K) of the campaign in DIR, skipping stored ones; "
        "each point writes its own result file (never campaign.h5). MPI ranks come from "
        "$GRANOPACK_NTASKS. Exit code 1 if a point failed.",
    )
    t.add_argument("folder", metavar="DIR", help="the campaign folder")
    t.add_argument("index", metavar="INDEX", type=number(int, 0), help="array task index, from 0")
    t.add_argument("--points-per-task", type=number(int, 1), default=1, metavar="K", help="points per task (default 1)")
    t.set_defaults(run=run_task)

    c = sub.add_parser(
        "collect",
        help="merge finished points into the campaign HDF5 and list missing and failed ones",
        description="Merge every finished point of the campaign in DIR into DIR/campaign.h5 (single "
        "writer, atomic, idempotent); list the points that are missing or failed. Submitting the "
        "campaign again reruns only those.",
    )
    c.add_argument("folder", metavar="DIR", help="the campaign folder")
    add_json_flag(c)
    c.set_defaults(run=run_collect)

    s = sub.add_parser(
        "status",
        help="counts of done, failed and pending points of a campaign (queued/running on a cluster)",
        description="Counts of the points of the campaign in DIR: done, failed, pending, and, for a "
        "submitted cluster job that the scheduler still knows, queued and running. Failed points "
        "show their error and the tail of their log.",
    )
    s.add_argument("folder", metavar="DIR", help="the campaign folder")
    add_json_flag(s)
    s.set_defaults(run=run_status)


def run_campaign(args: argparse.Namespace) -> int:
    from ..campaign import load
    from ..execute import prepare, run_local, status

    campaign = load(args.file, output=None if args.output is None else Path(args.output).absolute())
    backend = args.backend or campaign.executor["kind"]
    if args.dry_run:
        return _dry_run(campaign, backend, args.json)
    points = prepare(campaign)
    if backend != "local":
        return _submit(campaign, points, backend, args.json)
    jobs = args.jobs or campaign.executor.get("jobs") or len(os.sched_getaffinity(0))
    start = time.perf_counter()
    outcomes = run_local(campaign, points, jobs=jobs, progress=sys.stderr.isatty() and not args.json)
    state = status(campaign, points)
    summary = {"campaign": campaign.name, "output": str(campaign.output), "total": state.total,
               "done": len(state.done), "failed": len(state.failed), "pending": len(state.pending),
               "ran": sum(o.status != "skipped" for o in outcomes), "wall_s": time.perf_counter() - start}
    if args.json:
        print_json(summary)
    else:
        print_table([(k, v) for k, v in summary.items()])
        for p, record in state.failed:
            print(f"failed: point {p.index} ({p.key}): {record.get('error', '')}", file=sys.stderr)
    return 0 if not state.failed and not state.pending else 1


def _dry_run(campaign, backend: str, as_json: bool) -> int:
    from ..engines import render
    from ..execute import is_done

    points = campaign.points
    for p in points:
        render(p.params, p.engine)  # every input renders, or the first bad one says why
    plan = [{"index": p.index, "key": p.key, **p.swept, "replica": p.replica, "seed": p.params.seed,
             "done": is_done(campaign, p)} for p in points]
    script = None
    if backend != "local":
        script = _write_script(campaign, points, backend)
    if as_json:
        print_json({"campaign": campaign.name, "output": str(campaign.output), "backend": backend,
                    "points": plan, "script": None if script is None else str(script)})
        return 0
    swept = sorted({k for table in campaign.sweep for k in table})
    print(f"campaign {campaign.name}: {len(points)} points, engine {campaign.engine}, backend {backend}, "
          f"output {campaign.output}")
    print("  ".join(["index", "key".ljust(16), *swept, "replica", "seed", "done"]))
    for row in plan:
        print("  ".join([f"{row['index']:5d}", row["key"], *(_cell(row.get(k, "-")) for k in swept),
                         f"{row['replica']:7d}", str(row["seed"]), "yes" if row["done"] else "no"]))
    if script is not None:
        print(f"batch script written (not submitted): {script}")
    return 0


def _cell(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _write_script(campaign, points, backend: str) -> Path:
    from ..execute import prepare
    from ..scheduler import BatchSettings, render_batch_script
    from .._files import atomic_text

    settings = campaign.executor.get("batch")
    if settings is None or settings.kind != backend:
        settings = BatchSettings.from_table({"kind": backend})
    prepare(campaign)
    logs = campaign.output / "logs"
    logs.mkdir(exist_ok=True)
    text = render_batch_script(settings, job_name=campaign.name, campaign_dir=campaign.output.resolve(),
                               n_points=len(points), python=sys.executable, log_dir=logs.resolve())
    script = campaign.output / f"{campaign.name}.{backend}.sh"
    atomic_text(script, text)
    return script


def _submit(campaign, points, backend: str, as_json: bool) -> int:
    from ..execute import is_done
    from ..scheduler import submit
    from .._files import atomic_text

    script = _write_script(campaign, points, backend)
    per_task = campaign.executor["batch"].points_per_task if campaign.executor.get("batch") else 1
    tasks = sorted({p.index // per_task for p in points if not is_done(campaign, p)})
    n_tasks = -(-len(points) // per_task)
    if not tasks:
        job = None
    else:
        indices = None if len(tasks) == n_tasks else tasks
        job = submit(script, backend, indices=indices)
        record = {"job_id": job, "kind": backend, "tasks": tasks, "points_per_task": per_task,
                  "submitted": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        jobs_file = campaign.output / JOBS_FILE
        history = json.loads(jobs_file.read_text()) if jobs_file.is_file() else []
        atomic_text(jobs_file, json.dumps(history + [record], indent=1) + "\n")
    out = {"campaign": campaign.name, "output": str(campaign.output), "backend": backend, "job_id": job,
           "tasks": len(tasks), "script": str(script)}
    if as_json:
        print_json(out)
    elif job is None:
        print(f"campaign {campaign.name}: every point is stored; nothing to submit")
    else:
        print(f"submitted {backend} job {job}: {len(tasks)} array task(s) of {per_task} point(s); "
              f"then 'granopack collect {campaign.output}'")
    return 0


def run_task(args: argparse.Namespace) -> int:
    from ..execute import load_folder, run_task as task

    campaign = load_folder(args.folder)
    ranks = int(os.environ.get("GRANOPACK_NTASKS", "1") or 1)
    outcomes = task(campaign, campaign.points, args.index, args.points_per_task, ranks=ranks)
    for o in outcomes:
        print(f"point {o.index} ({o.key}): {o.status}{': ' + o.message if o.message else ''}", flush=True)
    return 1 if any(o.status == "failed" for o in outcomes) else 0


def run_collect(args: argparse.Namespace) -> int:
    from ..execute import CAMPAIGN_FILE, collect, load_folder

    campaign = load_folder(args.folder)
    state = collect(campaign, campaign.points)
    out = {"file": str(campaign.output / CAMPAIGN_FILE), **_counts(state),
           "missing": [p.index for p in state.pending],
           "failed_points": [{"index": p.index, "key": p.key, "error": r.get("error", "")} for p, r in state.failed]}
    if args.json:
        print_json(out)
        return 0
    print_table([(k, out[k]) for k in ("file", "done", "failed", "pending", "total")])
    if state.pending:
        print("missing points: " + " ".join(str(p.index) for p in state.pending))
    for p, r in state.failed:
        print(f"failed point {p.index} ({p.key}): {r.get('error', '')}")
    return 0


def run_status(args: argparse.Namespace) -> int:
    from ..execute import load_folder, status

    campaign = load_folder(args.folder)
    state = status(campaign, campaign.points)
    out = _counts(state)
    queue = _queue(Path(args.folder))
    out.update({k: v for k, v in queue.items() if k != "states"})
    silent = _silent_tasks(campaign, state.pending, queue)
    if args.json:
        if queue:  # a cluster submission: also the array tasks that died without a record
            out["failed_tasks"] = [{"task": t, "points": pts, "log": str(log)} for t, pts, log in silent]
        print_json(out)
        return 0
    print_table(list(out.items()))
    for p, r in state.failed:
        print(f"\nfailed point {p.index} ({p.key}): {r.get('error', '')}")
        _print_tail(r.get("log_tail") or "")
    for task, pts, log in silent:
        print(f"\narray task {task} ended without a result for point(s) {', '.join(map(str, pts))}; {log}:")
        _print_tail(log.read_text(encoding="utf-8", errors="replace"))
    return 0


def _print_tail(text: str, lines: int = 8) -> None:
    for line in text.strip().splitlines()[-lines:]:
        print(f"    {line}")


def _silent_tasks(campaign, pending, queue: dict) -> list:
    """Array tasks of the last submission that left pending points and are no longer queued or
    running, with their log (a task that died before any point could record its failure, e.g.
    in a module or setup line): (task index, point indices, log path)."""
    from ..scheduler import QUEUED_STATES, RUNNING_STATES, task_log

    if not pending or "job_id" not in queue and "queued" not in queue:
        return []
    per_task = json.loads((campaign.output / JOBS_FILE).read_text())[-1].get("points_per_task", 1)
    states = queue.get("states") or {}
    found = []
    for task in sorted({p.index // per_task for p in pending}):
        log = task_log(campaign.output / "logs", task)
        if log is None or states.get(task) in QUEUED_STATES | RUNNING_STATES:
            continue
        found.append((task, [p.index for p in pending if p.index // per_task == task], log))
    return found


def _counts(state) -> dict:
    return {"done": len(state.done), "failed": len(state.failed), "pending": len(state.pending), "total": state.total}


def _queue(folder: Path) -> dict:
    """Queued and running array tasks of the last submission, where the scheduler still knows it."""
    from ..scheduler import QUEUED_STATES, RUNNING_STATES, SchedulerError, queue_state

    jobs_file = folder / JOBS_FILE
    if not jobs_file.is_file():
        return {}
    try:
        last = json.loads(jobs_file.read_text())[-1]
        states = queue_state(last["job_id"], last["kind"])
    except (ValueError, KeyError, IndexError, SchedulerError, InputError):
        return {"queued": None, "running": None}
    return {"job_id": last["job_id"], "queued": sum(s in QUEUED_STATES for s in states.values()),
            "running": sum(s in RUNNING_STATES for s in states.values()), "states": states}
