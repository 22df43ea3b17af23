"""The bench over CAN: protocol (isu_bench.dbc), rig node, socketcand server, acquisition client.

- :mod:`isu_bench.rig.can.codec`: the DBC and all encoding/decoding (cantools).
- :mod:`isu_bench.rig.can.e2e`: the sample frames' counter and CRC (AUTOSAR E2E profile 1 style), and the
  receiver that places each frame by the rig's status.
- :mod:`isu_bench.rig.can.node`: the rig node, a state machine that knows no transport; it asks
  :mod:`isu_bench.rig.programs` for a run's samples and streams them paced by a clock.
- :mod:`isu_bench.rig.can.runner`: drives a node on any python-can bus (virtual, socketcand, socketcan, ...).
- :mod:`isu_bench.rig.can.socketcand` and :mod:`isu_bench.rig.can.server`: the socketcand wire format and the
  asyncio server (``isu rig serve``) that hosts a node and lets several clients share its bus.
- :mod:`isu_bench.rig.can.recorder`, :mod:`isu_bench.rig.can.client` and :mod:`isu_bench.rig.can.session`: the acquisition
  side (``isu rig session``): command runs, check and assemble the samples, write run files;
  :mod:`isu_bench.rig.can.heartbeat`: the host's heartbeat, from a thread of its own;
  :mod:`isu_bench.rig.can.rawlog`: each run's raw frame log (BLF, ASC, MF4), stamped with sample time.

The CAN layer never computes physics; the rig node is the only place where it meets the twin.
The acquisition side does not even import it: against a real bench it needs the unit file alone.
"""
