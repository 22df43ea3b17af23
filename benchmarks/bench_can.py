"""Throughput, losses and jitter of the CAN rig session.

    .venv/bin/python benchmarks/bench_can.py           # (c) streams 60 s in real time
    .venv/bin/python benchmarks/bench_can.py --quick   # (c) streams 5 s

(a) the paper's damping campaign (24 runs, 10 cycles at 1 kHz) in FAST mode on the virtual
bus, rig and client in this process; (b) the same over socketcand, ``isu rig serve`` in its
own process; (c) one run streamed in real time at 1 kHz over socketcand, with each sample
frame's arrival measured against its due time (its index over the rate); (d) one 30-cycle
run in FAST mode on the virtual bus with each raw log format (blf, asc, mf4): frames/s and
bytes per frame, against blf.

Peers measured in the same process, for the ratios:

- python-can recording the same frames: its virtual bus between two threads, a sender of a
  real run's MotionA/MotionB frames (a new ``can.Message`` each, as a rig makes them) and a
  receiver that writes each to python-can's own BLF writer (``can.Logger``), as a python-can
  user records a bus; no decoding, checking or run files. The session does all of that
  and also writes a BLF log of every frame, so this is the fair peer for (a). It is measured
  right before and right after (a), and (a) is compared with their mean, so a machine whose
  load changes meanwhile moves both sides.
- The worst-case capacity of a 500 kbit/s classic CAN bus, 3,703 frames/s (135 bits per
  8-byte frame with stuffing).

Goals (ratios, no absolute times): zero lost frames everywhere; (a) >= 0.75 x the python-can
peer; (b) >= 5 x 3,703 frames/s. The host's heartbeat has its own thread and the rig timeout
is 5 s here, so a loaded machine slows the benchmark but does not cut it short.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import can
import numpy as np

from isu_bench.rig.can.client import RigClient
from isu_bench.rig.can.codec import Codec
from isu_bench.rig.can.node import RigNode
from isu_bench.rig.can.session import run_session
from isu_bench.rig.can.transport import in_process_rig, open_bus
from isu_bench.rig.model import Isu
from isu_bench.rig.programs import simulate
from isu_bench.rig.programs.damping import damping_plan
from isu_bench.rig.unit import load_unit

BUS_CAPACITY = 3703  # frames/s, 500 kbit/s, 8 data bytes, worst-case stuffing
RIG_TIMEOUT_S = 5.0  # a loaded machine may hold the rig's frames for a while: slower, not cut short
PEER_GOAL = 0.75
ISU = [sys.executable, "-m", "isu_bench"]


def run_frames(isu, spec) -> list[tuple[int, bytes]]:
    """A run's sample frames as the rig sends them: (ID, data), MotionA and MotionB of each sample in turn."""
    codec = Codec()
    run = simulate(isu, spec)
    columns = {k: v for k, v in run.columns.items() if k != "time_s"}
    blocks = codec.encode_samples(spec.program, columns, 0)
    ids = [f.frame_id for f in codec.sample_frames[spec.program]]
    return [(fid, block[k].tobytes()) for k in range(len(blocks[0])) for fid, block in zip(ids, blocks)]


def python_can_peer(frames: list[tuple[int, bytes]], log_path: Path, n: int = 200_000) -> float:
    """Frames/s of python-can recording ``n`` of ``frames`` to BLF over its virtual bus (see the module notes)."""
    a, b = can.Bus(interface="virtual", channel="peer"), can.Bus(interface="virtual", channel="peer")
    writer = can.Logger(str(log_path))

    def send():
        for k in range(n):
            fid, data = frames[k % len(frames)]
            a.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))

    started = time.perf_counter()
    sender = threading.Thread(target=send)
    sender.start()
    got = 0
    while got < n:
        msg = b.recv(1.0)
        if msg is not None:
            writer.on_message_received(msg)
            got += 1
    sender.join()
    writer.stop()
    rate = n / (time.perf_counter() - started)
    a.shutdown()
    b.shutdown()
    return rate


class ArrivalClock(can.BusABC):
    """Pass a bus through, noting when each sample frame arrives (for the jitter of (c))."""

    def __init__(self, inner, sample_ids):
        self.inner, self.sample_ids = inner, set(sample_ids)
        self.arrivals: list[tuple[float, int]] = []
        super().__init__(channel="clock")
        self.channel_info = inner.channel_info

    def _recv_internal(self, timeout):
        msg = self.inner.recv(timeout)
        if msg is not None and msg.arbitration_id == 0x200:
            self.arrivals.append((time.monotonic(), msg.data[1]))
        return msg, True

    def send(self, msg, timeout=None):
        self.inner.send(msg, timeout)


def start_server() -> tuple[subprocess.Popen, int]:
    proc = subprocess.Popen([*ISU, "rig", "serve", "--port", "0"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            text=True)
    line = proc.stdout.readline()
    return proc, int(line.split("127.0.0.1:")[1].split(",")[0])


def campaign(label, bus_context, isu, plan, out, *, fast=True, wrap=None) -> dict:
    started = time.perf_counter()
    with bus_context as bus:
        host = wrap(bus) if wrap else bus
        try:
            with RigClient(host, rig_timeout_s=RIG_TIMEOUT_S) as client:
                result = run_session(client, isu.unit, plan, out, fast=fast, progress=False, transport=label)
        finally:
            if wrap:
                host.shutdown()
    wall = time.perf_counter() - started
    t = result.totals()
    return {"label": label, "runs": len(result.runs), "frames": t["frames_received"], "lost": t["frames_lost"],
            "duplicated": t["frames_duplicated"], "crc": t["frames_crc_failed"], "stream_s": t["wall_s"],
            "stream_fps": t["frames_per_s"], "wall_s": wall, "wall_fps": t["frames_received"] / wall,
            "host": host}


def jitter(arrivals, rate_hz: float) -> dict:
    """Arrival of each sample frame after its due time, the earliest arrival taken as on time [ms]."""
    t = np.array([a for a, _ in arrivals])
    index = np.unwrap(np.array([c for _, c in arrivals], dtype=float), period=256)
    late = t - index / rate_hz
    late = (late - late.min()) * 1e3
    gaps = np.diff(t) * 1e3
    return {"p50_ms": float(np.percentile(late, 50)), "p99_ms": float(np.percentile(late, 99)),
            "max_ms": float(late.max()), "max_gap_ms": float(gaps.max()), "samples": len(t),
            "window_s": float(t[-1] - t[0])}


def log_formats(isu, tmp: Path) -> list[dict]:
    """(d): the same FAST run recorded with each raw log format."""
    spec = damping_plan(temperatures=[50], currents=[1.0], frequencies=[2.0], cycles=30)[0]
    rows = []
    for fmt in ("blf", "asc", "mf4"):
        out = tmp / f"d-{fmt}"
        with in_process_rig(RigNode(isu)) as bus, RigClient(bus) as client:
            result = run_session(client, isu.unit, [spec], out, fast=True, progress=False, log_format=fmt)
        run = result.runs[0]
        size = (out / f"{spec.stem}.{fmt}").stat().st_size
        rows.append({"format": fmt, "frames": run["frames_received"], "fps": run["frames_per_s"],
                     "bytes_per_frame": size / run["frames_received"]})
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="stream (c) for 5 s instead of 60 s")
    args = ap.parse_args()
    isu = Isu(load_unit())
    plan = damping_plan()  # 24 runs, 10 cycles, 1 kHz
    tmp = Path(tempfile.mkdtemp(prefix="bench_can_"))
    frames = run_frames(isu, plan[0])
    rows = []
    try:
        before = python_can_peer(frames, tmp / "peer-before.blf")
        rows.append(campaign("virtual", in_process_rig(RigNode(isu)), isu, plan, tmp / "a"))
        after = python_can_peer(frames, tmp / "peer-after.blf")
        peer = (before + after) / 2
        print("peers:")
        print(f"  python-can recording the same frames to BLF over its virtual bus: {peer:,.0f} frames/s "
              f"({before:,.0f} before (a), {after:,.0f} after)")
        print(f"  500 kbit/s bus, worst case: {BUS_CAPACITY:,} frames/s")
        proc, port = start_server()
        try:
            rows.append(campaign(f"socketcand 127.0.0.1:{port}", open_bus("socketcand", channel="isu0", port=port),
                                 isu, plan, tmp / "b"))
            cycles = 5 if args.quick else 60
            rt_plan = damping_plan(temperatures=[50], currents=[1.0], frequencies=[1.0], cycles=cycles)
            clock = {}

            def wrap(bus):
                clock["bus"] = ArrivalClock(bus, [0x200])
                return clock["bus"]

            rt = campaign("socketcand real time", open_bus("socketcand", channel="isu0", port=port),
                          isu, rt_plan, tmp / "c", fast=False, wrap=wrap)
            rt["jitter"] = jitter(clock["bus"].arrivals, 1000.0)
        finally:
            proc.terminate()
            proc.wait(10)
        formats = log_formats(isu, tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    print("\n(a), (b): the paper's damping campaign in FAST mode (24 runs x 10 cycles at 1 kHz, 502,656 frames)")
    for r in rows:
        print(f"  {r['label']:<28} {r['frames']:>8,} frames, lost {r['lost']}, duplicated {r['duplicated']}, "
              f"CRC failures {r['crc']}")
        print(f"  {'':<28} streaming {r['stream_fps']:>8,.0f} frames/s ({r['stream_fps'] / BUS_CAPACITY:.1f} x bus capacity, "
              f"{r['stream_fps'] / peer:.2f} x the python-can peer); campaign {r['wall_s']:.1f} s end to end "
              f"({r['wall_fps']:,.0f} frames/s)")
    j = rt["jitter"]
    fps = rt["frames"] / j["window_s"]  # over the streaming window, first to last sample frame
    print(f"\n(c) real time over socketcand, 1 kHz, {j['window_s']:.1f} s: {rt['frames']:,} frames, lost {rt['lost']}, "
          f"duplicated {rt['duplicated']}, CRC failures {rt['crc']}; {fps:,.0f} frames/s "
          f"({fps / BUS_CAPACITY * 100:.0f} % of the bus's worst-case capacity)")
    print(f"    arrival after due time: median {j['p50_ms']:.2f} ms, 99th percentile {j['p99_ms']:.2f} ms, "
          f"max {j['max_ms']:.2f} ms; longest gap between frames {j['max_gap_ms']:.2f} ms")
    print("\n(d) raw log formats, one 30-cycle run in FAST mode on the virtual bus (python-can's writers)")
    blf = formats[0]
    for f in formats:
        print(f"  {f['format']}: {f['frames']:,} frames at {f['fps']:>8,.0f} frames/s ({f['fps'] / blf['fps']:.2f} x blf), "
              f"{f['bytes_per_frame']:.1f} bytes per frame ({f['bytes_per_frame'] / blf['bytes_per_frame']:.2f} x blf)")
    a, b = rows
    lost = sum(r["lost"] for r in (*rows, rt))
    goals = [("zero lost frames", lost == 0, f"{lost} lost"),
             (f"virtual >= {PEER_GOAL} x the python-can peer", a["stream_fps"] / peer >= PEER_GOAL,
              f"{a['stream_fps'] / peer:.2f} x"),
             ("socketcand >= 5 x the bus's worst-case capacity", b["stream_fps"] >= 5 * BUS_CAPACITY,
              f"{b['stream_fps'] / BUS_CAPACITY:.1f} x")]
    print("\ngoals:")
    for name, ok, ratio in goals:
        print(f"  {'met' if ok else 'NOT met':<8} {name}: {ratio}")
    return 0 if all(ok for _, ok, _ in goals) else 1


if __name__ == "__main__":
    sys.exit(main())
