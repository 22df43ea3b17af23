"""A batch on a real Dask cluster: a scheduler and two workers started by hand on 127.0.0.1, and a local cluster.

Outputs are compared byte for byte with the serial run's (fit.json apart from its time stamp); a
worker killed during a batch changes nothing. Every process listens on 127.0.0.1 at a free port
and is stopped by the test.
"""

import contextlib
import ipaddress
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fixtures"))
import exports  # noqa: E402

from isu_bench.cli import main  # noqa: E402

pytestmark = pytest.mark.slow
LOOPBACK = "127.0.0.1"
READING = ("--column", "time_s=Time", "--column", "force_kN=Force (N)", "--column", "stroke_mm=Travel (mm)",
           "--flip", "stroke")
STUDY = """program = "damping"
samples = {samples}
seed = 5
rate_hz = 300.0
[conditions]
temperature-c = [50.0]
current-a = [0.8]
cycles = 3
[[parameter]]
name = "c_w"
value = "damper.coefficients.c_w"
distribution = "normal"
relative = 0.10
[[parameter]]
name = "precharge"
condition = "precharge-main-mpa"
distribution = "uniform"
relative = 0.03
"""


class HandCluster:
    """``dask scheduler`` and ``dask worker`` processes, as a user starts them, on 127.0.0.1 only."""

    def __init__(self, folder: Path, workers: int = 2):
        dask = Path(sys.executable).with_name("dask")
        self.file = folder / "scheduler.json"
        self.log = open(folder / "cluster.log", "wb")
        env = {k: v for k, v in os.environ.items() if k != "DASK_SCHEDULER_ADDRESS"}
        self.scheduler = subprocess.Popen([dask, "scheduler", "--host", LOOPBACK, "--port", "0", "--dashboard-address",
                                           f"{LOOPBACK}:0", "--scheduler-file", self.file],
                                          stdout=self.log, stderr=self.log, env=env)
        self.workers = []
        deadline = time.monotonic() + 120
        while not self.file.exists() or not self.file.read_text().strip():
            assert time.monotonic() < deadline and self.scheduler.poll() is None, "the scheduler did not start"
            time.sleep(0.2)
        self.address = json.loads(self.file.read_text())["address"]
        assert self.address.startswith(f"tcp://{LOOPBACK}:")
        for k in range(workers):
            self.workers.append(subprocess.Popen(
                [dask, "worker", "--scheduler-file", self.file, "--host", LOOPBACK, "--nthreads", "1", "--no-nanny",
                 "--dashboard-address", f"{LOOPBACK}:0", "--name", f"w{k}", "--death-timeout", "120"],
                stdout=self.log, stderr=self.log, env=env))
        from distributed import Client

        self.client = Client(self.address, set_as_default=False, timeout="60s")
        self.client.wait_for_workers(workers, timeout=120)

    def executed(self) -> dict:
        """Tasks each worker ran so far (by its name)."""
        counts = self.client.run(lambda dask_worker: (dask_worker.name, dask_worker.state.executed_count))
        return dict(counts.values())

    def listening(self) -> set:
        """The addresses every socket of the cluster's processes listens on (scheduler, workers, HTTP servers)."""
        return listening_hosts([self.scheduler.pid, *(w.pid for w in self.workers)])

    def close(self):
        self.client.close()
        for p in [*self.workers, self.scheduler]:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in [*self.workers, self.scheduler]:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        self.log.close()


def listening_hosts(pids) -> set:
    """The IPv4 and IPv6 addresses the processes' listening TCP sockets are bound to (Linux's /proc)."""
    inodes = set()
    for pid in pids:
        for fd in Path(f"/proc/{pid}/fd").iterdir():
            with contextlib.suppress(OSError):
                target = os.readlink(fd)
                if target.startswith("socket:["):
                    inodes.add(target[8:-1])
    hosts = set()
    for table, width in (("/proc/net/tcp", 8), ("/proc/net/tcp6", 32)):
        with contextlib.suppress(OSError):
            for line in Path(table).read_text().splitlines()[1:]:
                fields = line.split()
                if fields[3] == "0A" and fields[9] in inodes:  # LISTEN
                    raw = bytes.fromhex(fields[1].split(":")[0])
                    words = [raw[i:i + 4][::-1] for i in range(0, len(raw), 4)]  # each 32-bit word little-endian
                    hosts.add(str(ipaddress.ip_address(b"".join(words))))
    return hosts


@pytest.fixture
def hand_cluster(tmp_path):
    cluster = HandCluster(tmp_path)
    yield cluster
    cluster.close()


def isu(*argv):
    code = main([str(a) for a in argv])
    assert code == 0
    return code


def files_of(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def fit_without_time(path: Path) -> dict:
    """fit.json without its time stamp and its command line (whose --out differs here)."""
    fit = json.loads(path.read_text())
    fit.pop("created")
    command = fit["provenance"].pop("command")
    assert "--scheduler" not in command and "--serial" not in command  # where it ran is not what was computed
    return fit


@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    folder = tmp_path_factory.mktemp("archive")
    files = exports.archive(folder / "dyno", files=4)
    rows = ["file,setting,setting-gas,flip"] + [
        f"dyno/{f.path.name},{f.clicks},{f.psi}psi,{'force' if f.reversed_force else ''}" for f in files]
    (folder / "archive.csv").write_text("\n".join(rows) + "\n")
    (folder / "study.toml").write_text(STUDY.format(samples=8))
    return folder


def test_a_batch_and_a_study_on_a_scheduler_started_by_hand_and_on_a_local_cluster_equal_the_serial_run(
        tmp_path, archive, hand_cluster, capsys):
    manifest = ("--manifest", archive / "archive.csv", *READING)
    if Path("/proc/net/tcp").exists():  # nothing of the cluster is reachable from another machine
        assert hand_cluster.listening() == {LOOPBACK}
    for where, flags in (("serial", ["--serial"]), ("hand", ["--scheduler", hand_cluster.address])):
        isu("identify", "characterize", *manifest, "--out", tmp_path / where / "sheet", "--quiet", *flags)
        isu("identify", "fit", *manifest, "--model", "piecewise", "--out", tmp_path / where / "fit.json", "--quiet",
            *flags)
        isu("rig", "study", archive / "study.toml", "--out", tmp_path / where / "study", "--quiet", *flags)
    # a file the batch cannot read as given (its force recorded the other way, no flip): the serial run's one line
    errors = []
    for flags in (["--serial"], ["--scheduler", hand_cluster.address]):
        capsys.readouterr()
        assert main([str(a) for a in ("identify", "characterize", *sorted((archive / "dyno").glob("*.csv")), *READING,
                                      "--out", tmp_path / "refused", *flags)]) == 2
        errors.append(capsys.readouterr().err)
    announced, *rest = errors[1].splitlines(keepends=True)  # the cluster used is said first, then the same line
    assert announced.startswith(f"isu: Dask cluster at {hand_cluster.address}, 2 worker(s); dashboard http://127.0.0.1:")
    assert rest == [errors[0]] and errors[0].count("\n") == 1 and "Traceback" not in errors[0], errors
    assert errors[0].startswith("isu: error: ") and "t02_" in errors[0] and "--flip force" in errors[0]
    assert not (tmp_path / "refused").exists()
    ran = hand_cluster.executed()
    assert sorted(ran) == ["w0", "w1"] and all(n > 0 for n in ran.values()), ran  # both workers ran tasks
    assert sum(ran.values()) >= 4 + 4 + 4 + 8  # the files twice (sheet, fit), the fit's groups, the samples, and the
    # refused batch's (its tasks after the failing one may have run)
    isu("identify", "characterize", *manifest, "--out", tmp_path / "local" / "sheet", "--workers", "2")
    assert "local Dask cluster on 127.0.0.1, 2 worker(s)" in capsys.readouterr().err
    serial = files_of(tmp_path / "serial" / "sheet")
    assert len(serial) == 7 and serial == files_of(tmp_path / "hand" / "sheet") == files_of(tmp_path / "local" / "sheet")
    assert fit_without_time(tmp_path / "serial" / "fit.json") == fit_without_time(tmp_path / "hand" / "fit.json")
    study = files_of(tmp_path / "serial" / "study")
    assert "samples/matrix=A/part-0.parquet" in study and study == files_of(tmp_path / "hand" / "study")


def test_a_worker_killed_during_a_batch_changes_nothing(tmp_path, archive, hand_cluster):
    from isu_bench.rig.cluster import Runner, Where
    from isu_bench.rig.study import read_study, run_study
    from isu_bench.rig.unit import load_unit

    (tmp_path / "study.toml").write_text(STUDY.format(samples=16))
    study, unit = read_study(tmp_path / "study.toml"), load_unit()
    serial = run_study(study, unit, runner=Runner(Where(serial=True)))
    victim = hand_cluster.workers[1]
    killed = threading.Event()

    def kill_mid_batch():  # once both workers hold tasks and some are done, the second one dies
        client = hand_cluster.client
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            busy = [w for w, keys in client.processing().items() if keys]
            done = client.run_on_scheduler(lambda dask_scheduler: sum(ts.state == "memory"
                                                                      for ts in dask_scheduler.tasks.values()))
            if len(busy) == 2 and done >= 2:
                victim.send_signal(signal.SIGKILL)
                killed.set()
                return
            time.sleep(0.05)

    killer = threading.Thread(target=kill_mid_batch)
    killer.start()
    with Runner(Where(scheduler=hand_cluster.address, quiet=True)) as runner:
        on_cluster = run_study(study, unit, runner=runner)
    killer.join()
    assert killed.is_set() and victim.wait(timeout=20) == -signal.SIGKILL
    assert len(hand_cluster.client.scheduler_info()["workers"]) == 1
    assert on_cluster.samples.equals(serial.samples)  # every sample, to the last bit
    assert on_cluster.sensitivity.equals(serial.sensitivity) and on_cluster.quantiles.equals(serial.quantiles)
