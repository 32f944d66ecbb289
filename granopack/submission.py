"""Submitting a campaign to a batch system, and what its array tasks are doing.

The policy, in one place: the batch script is rendered into the campaign folder; only the
array tasks that still have a point without a result are submitted (every task on a first
submission; on a rerun the failed and missing ones: `tasks_with_work`); every submission is
recorded in ``<output>/jobs.json``; `queue` asks the batch system about the last one, and
`silent_tasks` finds the tasks that ended without leaving a record for their points.
"""
from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path

from ._files import atomic_text
from .campaign import Campaign, Point
from .errors import InputError
from .execute import is_done, prepare
from .scheduling import (QUEUED_STATES, RUNNING_STATES, BatchSettings, SchedulerError, array_size,
                         batch_system, queue_state, render_batch_script, submit, task_log)

__all__ = ["JOBS_FILE", "Submission", "notes_for", "plan_submission", "queue", "settings_for", "silent_tasks",
           "submit_campaign", "tasks_with_work", "write_script"]

#: The record of a campaign folder's submissions: a JSON list, one object per submission.
JOBS_FILE = "jobs.json"


@dataclasses.dataclass(frozen=True)
class Submission:
    """One submission of a campaign, made or planned (`plan_submission`).

    Attributes
    ----------
    job_id : str or None
        The scheduler's job id; None when nothing was submitted (planned only, or every point
        was stored already).
    kind : str
        The batch system.
    tasks : list of int
        The array tasks with work, the ones submitted; empty when every point is stored.
    indices : list of int or None
        The indices passed to the scheduler: None for every task of the script (a first
        submission, or every task has work), else `tasks`.
    points_per_task : int
    script : Path or None
        The batch script written into the campaign folder; None when there is nothing to submit.
    argv : list of str
        The submit command (as run, or as `submit_campaign` would run it); empty when there is
        nothing to submit.
    notes : list of str
        One-line remarks for the user: the resources left to the scheduler's defaults, an
        ``executor.jobs`` that does not apply.
    """

    job_id: str | None
    kind: str
    tasks: list[int]
    indices: list[int] | None
    points_per_task: int
    script: Path | None
    argv: list[str]
    notes: list[str]


def settings_for(campaign: Campaign, kind: str) -> BatchSettings:
    """The campaign's ``[executor]`` settings, or the defaults of `kind` when the campaign is
    run on another backend than its file says (``--backend``)."""
    settings = campaign.executor.get("batch")
    if settings is None or settings.kind != kind:
        settings = BatchSettings.from_table({"kind": kind})
    return settings


def write_script(campaign: Campaign, points: list[Point], kind: str) -> Path:
    """Prepare the campaign folder and write its batch script ``<output>/<name>.<kind>.sh``."""
    settings = settings_for(campaign, kind)
    prepare(campaign)
    logs = campaign.output / "logs"
    logs.mkdir(exist_ok=True)
    text = render_batch_script(settings, job_name=campaign.name, campaign_dir=campaign.output.resolve(),
                               n_points=len(points), python=sys.executable, log_dir=logs.resolve())
    script = campaign.output / f"{campaign.name}.{kind}.sh"
    atomic_text(script, text)
    return script


def tasks_with_work(campaign: Campaign, points: list[Point], points_per_task: int) -> list[int]:
    """The array indices that hold at least one point without a result, sorted."""
    return sorted({p.index // points_per_task for p in points if not is_done(campaign, p)})


def notes_for(campaign: Campaign, settings: BatchSettings) -> list[str]:
    """What the user should know before submitting: the resources for which the scheduler's
    defaults apply (none given), and an ``executor.jobs`` of a local executor table."""
    notes = []
    if settings.scheduler_defaults:
        notes.append(f"{settings.kind}: no {', '.join(settings.scheduler_defaults)} in [executor]: the scheduler's "
                     f"defaults apply (docs/cluster.md)")
    local_jobs = campaign.executor.get("jobs")
    if campaign.executor.get("batch") is None and local_jobs is not None:
        notes.append(f"executor.jobs = {local_jobs} is the local executor's worker count; the {settings.kind} "
                     f"array runs as many tasks at once as the scheduler allows")
    return notes


def plan_submission(campaign: Campaign, points: list[Point], kind: str) -> Submission:
    """What `submit_campaign` would submit, with the batch script written (none when every
    point is stored): every task on a first submission (the script as written), else only the
    tasks with a point lacking a result, as the batch system takes them
    (`BatchSystem.array_option`, with ``executor.jobs`` as the limit of running tasks)."""
    settings = settings_for(campaign, kind)
    per_task = settings.points_per_task
    notes = notes_for(campaign, settings)
    tasks = tasks_with_work(campaign, points, per_task)
    if not tasks:
        return Submission(None, kind, [], None, per_task, None, [], notes)
    script = write_script(campaign, points, kind)
    indices = None if len(tasks) == array_size(len(points), per_task) else tasks
    argv = batch_system(kind).submit_argv(script, indices=indices, max_running=settings.jobs)
    return Submission(None, kind, tasks, indices, per_task, script, argv, notes)


def submit_campaign(campaign: Campaign, points: list[Point], kind: str) -> Submission:
    """Write the batch script and submit the array tasks that still have work
    (`plan_submission`); the submission is appended to ``jobs.json``. Nothing is submitted
    when every point is stored.

    Raises
    ------
    SchedulerError
        The batch system is missing or refused the script.
    """
    plan = plan_submission(campaign, points, kind)
    if not plan.tasks:
        return plan
    job = submit(plan.script, kind, indices=plan.indices, max_running=settings_for(campaign, kind).jobs)
    record = {"job_id": job, "kind": kind, "tasks": plan.tasks, "points_per_task": plan.points_per_task,
              "submitted": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    atomic_text(campaign.output / JOBS_FILE, json.dumps(_history(campaign.output) + [record], indent=1) + "\n")
    return dataclasses.replace(plan, job_id=job)


def _history(folder: Path) -> list[dict]:
    path = folder / JOBS_FILE
    return json.loads(path.read_text()) if path.is_file() else []


def queue(folder: Path) -> dict:
    """Queued and running array tasks of the last submission, where the scheduler still knows it.

    Returns
    -------
    dict
        ``{}`` for a folder never submitted; ``{"queued": None, "running": None}`` when the
        batch system cannot be asked; else ``job_id``, ``queued``, ``running`` (counts) and
        ``states`` (array index -> state).
    """
    if not (Path(folder) / JOBS_FILE).is_file():
        return {}
    try:
        last = _history(Path(folder))[-1]
        states = queue_state(last["job_id"], last["kind"])
    except (ValueError, KeyError, IndexError, SchedulerError, InputError):
        return {"queued": None, "running": None}
    return {"job_id": last["job_id"], "queued": sum(s in QUEUED_STATES for s in states.values()),
            "running": sum(s in RUNNING_STATES for s in states.values()), "states": states}


def silent_tasks(campaign: Campaign, pending: list[Point], queued: dict) -> list[tuple[int, list[int], Path]]:
    """Array tasks of the last submission that left pending points and are no longer queued or
    running, with their log (a task that died before any point could record its failure, e.g.
    in a module or setup line).

    Parameters
    ----------
    pending : list of Point
        Points with neither a result nor an error record.
    queued : dict
        What `queue` returned for the campaign folder.

    Returns
    -------
    list of (task index, point indices, log path)
    """
    if not pending or "job_id" not in queued and "queued" not in queued:
        return []
    per_task = _history(campaign.output)[-1].get("points_per_task", 1)
    states = queued.get("states") or {}
    found = []
    for task in sorted({p.index // per_task for p in pending}):
        log = task_log(campaign.output / "logs", task)
        if log is None or states.get(task) in QUEUED_STATES | RUNNING_STATES:
            continue
        found.append((task, [p.index for p in pending if p.index // per_task == task], log))
    return found
