"""A real single-node SLURM on loopback, brought up inside the test run.

Use it from a test module with::

    from slurm_cluster import slurm_cluster  # noqa: F401

    def test_something(slurm_cluster):
        job_id = granopack.scheduling.submit(script, "slurm", env=slurm_cluster.env)
        records = slurm_cluster.wait(job_id, n_tasks=4)

The session-scoped fixture starts, from Debian's packages (./bootstrap installs them), its own
``munged`` (own key and socket, so it never touches a system munge), ``slurmctld`` and
``slurmd`` in the foreground as children of the test process, with a ``slurm.conf`` generated
into a temporary folder on free loopback ports; it waits (bounded) for the node to be idle and
yields a `SlurmCluster` whose ``env`` carries ``SLURM_CONF``. At teardown it cancels what is
left in its queue and stops the three daemons it started, by PID, reaping them (a killed
daemon otherwise lingers as a zombie that looks alive). It skips when not root or when the
packages are missing; it fails, with the daemons' log tails, when they do not come up.

Facts behind the configuration: ../shared/notes/slurm.md.
"""
from __future__ import annotations

import os
import re
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest

#: Bound on every wait loop, seconds.
START_TIMEOUT = 30.0

_SBIN_PATH = os.pathsep.join([os.environ.get("PATH", os.defpath), "/usr/sbin", "/sbin"])
_BINARIES = {
    "munged": "munge", "munge": "munge", "unmunge": "munge",
    "slurmctld": "slurmctld", "slurmd": "slurmd",
    "sbatch": "slurm-client", "squeue": "slurm-client", "scancel": "slurm-client",
    "sinfo": "slurm-client", "scontrol": "slurm-client",
}


def unavailable() -> str | None:
    """Why a cluster cannot be brought up here (a skip reason), or None."""
    if os.geteuid() != 0:
        return "the SLURM test cluster runs its daemons as root; run the tests as root"
    missing = sorted({pkg for exe, pkg in _BINARIES.items() if shutil.which(exe, path=_SBIN_PATH) is None})
    if missing:
        return (f"Debian packages missing for the SLURM test cluster: {' '.join(missing)} "
                f"(./bootstrap installs them)")
    return None


def _which(name: str) -> str:
    path = shutil.which(name, path=_SBIN_PATH)
    assert path is not None, name
    return path


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _proc_state(pid: int) -> str | None:
    """The State letter of /proc/PID/status ("R", "S", "Z" zombie, ...), None if gone."""
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    match = re.search(r"^State:\s*(\S)", text, re.MULTILINE)
    return match.group(1) if match else None


def _tail(path: Path, lines: int = 15) -> str:
    try:
        text = path.read_text(errors="replace").splitlines()
    except OSError:
        return f"({path}: none)"
    return "\n".join(f"    {ln}" for ln in text[-lines:]) or "    (empty)"


def _ensure_hostname_resolves(host: str) -> None:
    """Map ``host`` to 127.0.0.1 in /etc/hosts if it does not resolve: idempotent, adds one line."""
    try:
        socket.gethostbyname(host)
        return
    except OSError:
        pass
    hosts = Path("/etc/hosts")
    line = f"127.0.0.1 {host}"
    text = hosts.read_text() if hosts.exists() else ""
    if not any(ln.split()[1:] and host in ln.split()[1:] for ln in text.splitlines()
               if not ln.lstrip().startswith("#")):
        with hosts.open("a") as f:
            f.write(("" if text.endswith("\n") or not text else "\n") + line + "\n")


@dataclass
class _Daemon:
    name: str
    proc: subprocess.Popen
    log: Path

    def alive(self) -> bool:
        """Running and not a zombie (poll() reaps it if it exited)."""
        return self.proc.poll() is None and _proc_state(self.proc.pid) not in (None, "Z")

    def stop(self, timeout: float = 10.0) -> None:
        """SIGTERM this daemon by its PID, SIGKILL after ``timeout``; always reaped."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=timeout)


@dataclass
class SlurmCluster:
    """A running single-node cluster.

    Attributes
    ----------
    root : Path
        Its folder: ``slurm.conf``, state, spool, daemon logs, ``jobcomp.txt``.
    conf : Path
        The generated ``slurm.conf``.
    env : dict of str to str
        The environment for SLURM commands: this process's, without ``SLURM_*`` variables,
        plus ``SLURM_CONF``.
    partition, node : str
        The one (default) partition and the node's name.
    cpus : int
        CPUs of the node.
    jobcomp : Path
        The job-completion log: one line per finished job or array task.
    """

    root: Path
    conf: Path
    env: dict[str, str]
    partition: str
    node: str
    cpus: int
    jobcomp: Path
    daemons: list[_Daemon] = field(default_factory=list, repr=False)

    def run(self, *argv: str, check: bool = True, timeout: float = 30) -> subprocess.CompletedProcess:
        """Run a SLURM command against this cluster (argument list, no shell)."""
        return subprocess.run([_which(argv[0]), *argv[1:]], env=self.env, capture_output=True,
                              text=True, check=check, timeout=timeout)

    def completed(self, job_id: str) -> dict[int, dict[str, str]]:
        """Job-completion records of an array job so far: array index -> ``{key: value}``."""
        records: dict[int, dict[str, str]] = {}
        try:
            lines = self.jobcomp.read_text().splitlines()
        except FileNotFoundError:
            return records
        for line in lines:
            rec = dict(tok.split("=", 1) for tok in line.split() if "=" in tok)
            if rec.get("ArrayJobId") == str(job_id) and rec.get("ArrayTaskId", "").isdigit():
                records[int(rec["ArrayTaskId"])] = rec
        return records

    def wait(self, job_id: str, n_tasks: int, timeout: float = START_TIMEOUT) -> dict[int, dict[str, str]]:
        """Wait (bounded) until ``n_tasks`` tasks of array ``job_id`` have finished.

        Returns the job-completion records by array index (``JobState``, ``ExitCode`` as
        ``"3:0"``, ...). Fails the test with the queue and the daemon logs after ``timeout``.
        """
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            records = self.completed(job_id)
            if len(records) >= n_tasks:
                return records
            self._check_alive()
            time.sleep(0.2)
        queue = self.run("squeue", "-a", "-r", "-t", "all", check=False).stdout
        pytest.fail(f"job {job_id}: {len(self.completed(job_id))}/{n_tasks} tasks finished after "
                    f"{timeout:g} s\nqueue:\n{queue}\n{self.logs()}")

    def logs(self) -> str:
        """Tails of the daemons' logs, for failure messages."""
        return "\n".join(f"{d.name} ({d.log}):\n{_tail(d.log)}" for d in self.daemons)

    def _check_alive(self) -> None:
        dead = [d.name for d in self.daemons if not d.alive()]
        if dead:
            raise RuntimeError(f"SLURM test cluster: {', '.join(dead)} exited\n{self.logs()}")

    def stop(self) -> None:
        """Cancel what is left in the queue, then stop the daemons this cluster started."""
        if self.daemons and all(d.alive() for d in self.daemons):
            self.run("scancel", "--user", "root", check=False)
            deadline = time.monotonic() + 10
            while time.monotonic() < deadline:
                out = self.run("squeue", "-h", "-o", "%i", check=False)
                if out.returncode != 0 or not out.stdout.strip():
                    break
                time.sleep(0.2)
        for daemon in reversed(self.daemons):  # slurmd, slurmctld, munged
            daemon.stop()
        self.daemons.clear()


def _node_line() -> tuple[str, int, str]:
    """(node name, CPUs, the NodeName line of ``slurmd -C`` without its UpTime)."""
    out = subprocess.run([_which("slurmd"), "-C"], capture_output=True, text=True, check=True,
                         timeout=30).stdout
    line = next(ln for ln in out.splitlines() if ln.startswith("NodeName="))
    words = [w for w in line.split() if not w.startswith("UpTime=")]
    node = words[0].split("=", 1)[1]
    cpus = int(next(w for w in words if w.startswith("CPUs=")).split("=", 1)[1])
    return node, cpus, " ".join(words)


def _write_conf(root: Path, node_line: str, munge_socket: Path, partition: str) -> Path:
    host = socket.gethostname().split(".")[0]
    conf = root / "slurm.conf"
    conf.write_text("\n".join([
        "# Generated by tests/slurm_cluster.py: one node on loopback for the tests.",
        "ClusterName=granopack-test",
        f"SlurmctldHost={host}(127.0.0.1)",
        f"SlurmctldPort={_free_port()}",
        f"SlurmdPort={_free_port()}",
        "SlurmUser=root",
        "AuthType=auth/munge",
        "CredType=cred/munge",
        f"AuthInfo=socket={munge_socket}",
        "ProctrackType=proctrack/linuxproc",
        "TaskPlugin=task/none",
        "JobAcctGatherType=jobacct_gather/none",
        "AccountingStorageType=accounting_storage/none",
        "JobCompType=jobcomp/filetxt",
        f"JobCompLoc={root / 'jobcomp.txt'}",
        "SelectType=select/cons_tres",
        "SelectTypeParameters=CR_Core",
        "ReturnToService=2",
        "MailProg=/bin/true",
        # Start array tasks at once (default: waves 3 s apart); finished jobs leave after 4 s.
        "SchedulerParameters=batch_sched_delay=0,sched_min_interval=0",
        "MinJobAge=4",
        f"StateSaveLocation={root / 'state'}",
        f"SlurmdSpoolDir={root / 'spool'}",
        f"SlurmctldPidFile={root / 'slurmctld.pid'}",
        f"SlurmdPidFile={root / 'slurmd.pid'}",
        f"SlurmctldLogFile={root / 'slurmctld.log'}",
        f"SlurmdLogFile={root / 'slurmd.log'}",
        f"{node_line} NodeAddr=127.0.0.1",
        f"PartitionName={partition} Nodes=ALL Default=YES MaxTime=INFINITE State=UP",
        "",
    ]))
    return conf


def _wait_for(what: str, ready, daemons: list[_Daemon], timeout: float = START_TIMEOUT) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if ready():
            return
        dead = [d.name for d in daemons if not d.alive()]
        if dead:
            break
        time.sleep(0.1)
    logs = "\n".join(f"{d.name} ({d.log}):\n{_tail(d.log)}" for d in daemons)
    raise RuntimeError(f"SLURM test cluster: {what} not ready within {timeout:g} s\n{logs}")


def start_cluster(root: Path) -> SlurmCluster:
    """Bring up munged, slurmctld and slurmd in ``root``; stop them again on any failure."""
    if len(str(root / "munge" / "munge.socket")) > 100:  # AF_UNIX paths are limited to 108 bytes
        root = Path(tempfile.mkdtemp(prefix="gp-slurm-"))
    for sub in ("munge", "state", "spool"):
        (root / sub).mkdir(mode=0o700, parents=True, exist_ok=True)
    _ensure_hostname_resolves(socket.gethostname().split(".")[0])

    # munge, private to this cluster: its own key and socket.
    key = root / "munge" / "munge.key"
    fd = os.open(key, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(os.urandom(1024))
    sock = root / "munge" / "munge.socket"
    node, cpus, node_line = _node_line()
    partition = "debug"
    conf = _write_conf(root, node_line, sock, partition)
    env = {k: v for k, v in os.environ.items() if not k.startswith("SLURM_")}
    env["SLURM_CONF"] = str(conf)
    env["PATH"] = _SBIN_PATH
    cluster = SlurmCluster(root=root, conf=conf, env=env, partition=partition, node=node,
                           cpus=cpus, jobcomp=root / "jobcomp.txt")

    def spawn(name: str, argv: list[str], log: Path) -> None:
        out = open(root / f"{name}.stdout", "wb")
        proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT,
                                env=env, start_new_session=True)
        out.close()
        cluster.daemons.append(_Daemon(name, proc, log))

    def munge_ok() -> bool:
        enc = subprocess.run([_which("munge"), "-n", "-S", str(sock)], capture_output=True, timeout=10)
        if enc.returncode != 0:
            return False
        dec = subprocess.run([_which("unmunge"), "-S", str(sock)], input=enc.stdout,
                             capture_output=True, timeout=10)
        return dec.returncode == 0

    def node_idle() -> bool:
        out = cluster.run("sinfo", "-h", "-N", "-n", node, "-o", "%t", check=False, timeout=10)
        return out.returncode == 0 and out.stdout.strip() == "idle"

    try:
        spawn("munged", [_which("munged"), "--foreground", "--force", f"--socket={sock}",
                         f"--key-file={key}", f"--log-file={root / 'munge' / 'munged.log'}",
                         f"--pid-file={root / 'munge' / 'munged.pid'}",
                         f"--seed-file={root / 'munge' / 'munged.seed'}"],
              root / "munge" / "munged.log")
        _wait_for("munged", munge_ok, cluster.daemons)
        spawn("slurmctld", [_which("slurmctld"), "-D", "-f", str(conf)], root / "slurmctld.log")
        spawn("slurmd", [_which("slurmd"), "-D", "-f", str(conf), "-N", node], root / "slurmd.log")
        _wait_for(f"node {node} idle", node_idle, cluster.daemons)
    except BaseException:
        cluster.stop()
        raise
    return cluster


# One cluster per test session, however many modules import the fixture: pytest makes one
# session-scoped fixture definition per importing module, so they share this, counted.
_SHARED: dict[str, object] = {"cluster": None, "users": 0}


@pytest.fixture(scope="session")
def slurm_cluster(tmp_path_factory) -> SlurmCluster:
    """A real single-node SLURM shared by the session's tests (see the module docstring)."""
    reason = unavailable()
    if reason:
        pytest.skip(reason)
    if _SHARED["cluster"] is None:
        _SHARED["cluster"] = start_cluster(tmp_path_factory.mktemp("slurm"))
    _SHARED["users"] += 1
    try:
        yield _SHARED["cluster"]
    finally:
        _SHARED["users"] -= 1
        if _SHARED["users"] == 0:
            cluster, _SHARED["cluster"] = _SHARED["cluster"], None
            cluster.stop()
