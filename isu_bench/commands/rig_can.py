"""``isu rig serve``, ``isu rig node`` and ``isu rig session``: the bench over CAN.

python-can and cantools are imported inside the commands, so ``isu --help`` stays quick.
"""

from __future__ import annotations

import sys

from isu_bench.commands.common import command_line, positive_float, positive_int
from isu_bench.commands.options import (
    add_bus_arguments,
    add_condition_arguments,
    add_format_argument,
    add_interlock_arguments,
    add_program_argument,
    add_quiet_argument,
    add_rig_arguments,
    plan_of,
    port_number,
)
from isu_bench.commands.outputs import check_out_folder, in_campaign, out_path, unit_input
from isu_bench.rig.errors import IsuError
from isu_bench.rig.layout import SOCKETCAND_CHANNEL as DEFAULT_CHANNEL, SOCKETCAND_HOST as DEFAULT_HOST
from isu_bench.rig.layout import LOG_FORMATS, SOCKETCAND_MAX_LINE_BYTES, SOCKETCAND_PORT as DEFAULT_PORT


def register(sub) -> None:
    _register_serve(sub)
    _register_node(sub)
    _register_session(sub)


def _make_node(args):
    """The rig node (the twin) with the rig's settings; and the unit it runs."""
    from isu_bench.rig.can.node import Interlocks, RigNode
    from isu_bench.rig.model import Isu
    from isu_bench.rig.unit import load_unit

    unit = load_unit(args.unit)
    isu = Isu(unit)
    interlocks = Interlocks.from_unit(unit)
    if getattr(args, "over_travel_mm", None):
        interlocks = Interlocks(-args.over_travel_mm, args.over_travel_mm, interlocks.pressure_max_MPa)
    if getattr(args, "over_pressure_mpa", None):
        interlocks = Interlocks(interlocks.travel_min_mm, interlocks.travel_max_mm, args.over_pressure_mpa)
    return RigNode(isu, rate_hz=args.rate_hz, noise=args.noise, seed=args.seed, thermal_model=args.thermal,
                   interlocks=interlocks), unit


# --- serve ----------------------------------------------------------------------------------------
def _register_serve(sub) -> None:
    p = sub.add_parser(
        "serve", help="serve the bench's CAN bus over socketcand (TCP), with the rig node on it",
        description=(
            "An asyncio socketcand server (raw mode) on 127.0.0.1: python-can's socketcand interface, can_logger, "
            "can_viewer and cantools monitor connect as clients and share one bus with the rig node. No UDP beacon."
        ))
    p.add_argument("--host", default=DEFAULT_HOST,
                   help=f"address to listen on (default {DEFAULT_HOST}); a loopback address unless --allow-remote")
    p.add_argument("--allow-remote", action="store_true",
                   help="let --host name an address beyond loopback: the bus then has no authentication against "
                        "other machines")
    p.add_argument("--port", type=port_number, default=DEFAULT_PORT, help=f"TCP port (default {DEFAULT_PORT}; 0 picks a free one)")
    p.add_argument("--channel", default=DEFAULT_CHANNEL, help=f"CAN channel name clients open (default {DEFAULT_CHANNEL})")
    p.add_argument("--no-rig", action="store_true", help="serve the bus only; a rig joins with `isu rig node`")
    p.add_argument("--max-line-bytes", type=int, default=SOCKETCAND_MAX_LINE_BYTES, metavar="N",
                   help=f"longest input element accepted (default {SOCKETCAND_MAX_LINE_BYTES})")
    p.add_argument("--slow-client-timeout-s", type=positive_float, default=5.0, metavar="S",
                   help="disconnect a client that has not read its frames for this long (default 5)")
    p.add_argument("--idle-timeout-s", type=positive_float, default=10.0, metavar="S",
                   help="close a connection that has not opened a channel in raw mode within this long (default 10)")
    p.add_argument("--max-connections", type=positive_int, default=64, metavar="N",
                   help="connections served at once; more are refused in one line (default 64, at most what "
                        "the process's file limit allows)")
    add_rig_arguments(p)
    add_interlock_arguments(p)
    add_quiet_argument(p)
    p.set_defaults(func=cmd_serve)


def cmd_serve(args) -> int:
    import asyncio
    import signal

    from isu_bench.rig.can.server import SocketcandServer, is_loopback

    if args.max_line_bytes < 64:
        raise IsuError(f"--max-line-bytes {args.max_line_bytes}: at least 64 (a valid send line has up to 43 bytes)")
    if not is_loopback(args.host) and not args.allow_remote:
        raise IsuError(f"--host {args.host} is not a loopback address (127.0.0.1, ::1, localhost): any machine that "
                       f"reaches it could drive the bench; add --allow-remote to serve beyond loopback")
    node, unit = (None, None) if args.no_rig else _make_node(args)
    if not is_loopback(args.host):
        print(f"isu rig serve: warning: --host {args.host} is not a loopback address: the bench's bus is reachable "
              f"from other machines", file=sys.stderr, flush=True)

    async def main() -> None:
        server = SocketcandServer(channel=args.channel, node=node, max_line_bytes=args.max_line_bytes,
                                  drain_timeout_s=args.slow_client_timeout_s, idle_timeout_s=args.idle_timeout_s,
                                  max_connections=args.max_connections)
        try:
            host, port = await server.start(args.host, args.port)
        except OSError as exc:
            raise IsuError(f"cannot listen on {args.host}:{args.port}: {exc.strerror or exc}; "
                           f"pick another --port (0 picks a free one)") from None
        rig = "none (join one with `isu rig node`)" if node is None else (
            f"{node.rate_hz} Hz, seed {node.seed}, noise {node.noise:g}, unit {unit.path.name}")
        print(f"isu rig serve: socketcand on {host}:{port}, channel {args.channel}" + ("" if args.quiet else f"; rig: {rig}"),
              flush=True)
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        await stop.wait()
        await server.close()
        if args.quiet:
            return
        s = server.stats
        extra = "" if node is None else f", {node.stats['runs']} run(s), {node.stats['refused']} command(s) refused"
        print(f"isu rig serve: stopped; {s['clients']} client(s), {s['frames_from_clients']} frame(s) from clients, "
              f"{s['frames_from_rig']} from the rig, {s['malformed_dropped']} malformed input(s) dropped, "
              f"{s['slow_clients_dropped']} slow client(s) dropped, {s['idle_closed']} connection(s) closed idle, "
              f"{s['refused']} refused{extra}", flush=True)

    asyncio.run(main())
    return 0


# --- node -----------------------------------------------------------------------------------------
def _register_node(sub) -> None:
    p = sub.add_parser(
        "node", help="run the rig node on a python-can bus (e.g. joining `isu rig serve --no-rig`)",
        description="Run the rig node in the foreground on any python-can bus: socketcand, socketcan (vcan0), ...")
    p.add_argument("--interface", required=True, help="python-can interface: socketcand, socketcan, ...")
    add_bus_arguments(p)
    add_rig_arguments(p)
    add_interlock_arguments(p)
    add_quiet_argument(p)
    p.set_defaults(func=cmd_node)


def cmd_node(args) -> int:
    from isu_bench.rig.can.runner import NodeRunner
    from isu_bench.rig.can.transport import open_bus

    if args.interface == "virtual":
        raise IsuError("--interface virtual: a virtual bus lives inside one process; use `isu rig session` "
                       "(its default transport runs the rig in-process) or socketcand")
    node, _ = _make_node(args)
    channel = args.channel or DEFAULT_CHANNEL
    bus = open_bus(args.interface, channel=channel, host=args.host or DEFAULT_HOST,
                   port=DEFAULT_PORT if args.port is None else args.port, bus_kwargs=dict(args.bus_kwargs))
    print(f"isu rig node: on {bus.channel_info}; Ctrl-C to stop", flush=True)
    try:
        NodeRunner(node, bus).run()
    except KeyboardInterrupt:
        pass
    finally:
        bus.shutdown()
    if not args.quiet:
        print(f"isu rig node: stopped; {node.stats['runs']} run(s), {node.stats['refused']} command(s) refused", flush=True)
    return 0


# --- session --------------------------------------------------------------------------------------
def _register_session(sub) -> None:
    p = sub.add_parser(
        "session", help="record a campaign over CAN (the acquisition client)",
        description=(
            "Command each run of a program's plan over CAN and record the decoded samples in the run file format (CSV + "
            "JSON sidecar, campaign.json) and the raw frames in a python-can log per run. The test conditions are a "
            "sweep, as in `isu rig simulate`: the plan is one run for every combination of the values given. Complete "
            "runs already in --out are kept, so an interrupted session resumes. --interface virtual runs the rig in "
            "this process."
        ))
    add_program_argument(p)
    p.add_argument("--out", type=out_path, required=True, metavar="DIR", help="campaign folder")
    add_condition_arguments(p)
    p.add_argument("--interface", default="virtual",
                   help="python-can interface: virtual (default: the rig in this process), socketcand (`isu rig serve`), "
                        "socketcan, ...")
    add_bus_arguments(p)
    p.add_argument("--fast", action="store_true", help="simulated time: the rig streams as fast as the bus takes it")
    p.add_argument("--log-format", choices=LOG_FORMATS, default="blf",
                   help="raw frame log per run, stamped with the rig's sample time (default blf; mf4 needs asammdf)")
    add_format_argument(p)
    p.add_argument("--overwrite", action="store_true", help="record complete runs again (the old files are kept aside)")
    p.add_argument("--rig-timeout-s", type=positive_float, default=1.0, metavar="S",
                   help="no frame from the rig for this long = rig lost (default 1)")
    add_rig_arguments(p, defaults=False)
    add_quiet_argument(p)
    p.set_defaults(func=cmd_session)


def cmd_session(args) -> int:
    from isu_bench.rig.can.client import RigClient
    from isu_bench.rig.can.session import run_session
    from isu_bench.rig.can.transport import in_process_rig, open_bus
    from isu_bench.rig.unit import load_unit

    check_out_folder(args.out, unit_input(args.unit), writes=in_campaign)
    plan = plan_of(args, args.program)
    virtual = args.interface == "virtual"
    if virtual:
        given = [flag for flag, v in (("--host", args.host), ("--port", args.port), ("--channel", args.channel),
                                      ("--bus-kwarg", args.bus_kwargs)) if v is not None and v != []]
        if given:
            raise IsuError(f"{', '.join(given)}: with --interface virtual the rig runs in this process; "
                           f"these are for --interface socketcand (or another python-can interface)")
        for name, default in (("seed", 0), ("noise", 1.0), ("rate_hz", 1000.0), ("thermal", "controlled")):
            if getattr(args, name) is None:
                setattr(args, name, default)
        node, unit = _make_node(args)  # the twin, as the rig in this process
        bus_context, expect = in_process_rig(node), None
    else:  # an external rig: the session needs the unit file, not the twin
        unit = load_unit(args.unit)
        host, port = args.host or DEFAULT_HOST, DEFAULT_PORT if args.port is None else args.port
        bus = open_bus(args.interface, channel=args.channel or DEFAULT_CHANNEL, host=host, port=port,
                       bus_kwargs=dict(args.bus_kwargs))
        bus_context = bus  # a python-can bus is a context manager that shuts itself down
        expect = {"seed": args.seed, "noise": args.noise, "thermal_model": args.thermal,
                  "rate_hz": None if args.rate_hz is None else int(args.rate_hz)}
    transport = args.interface if virtual or args.interface != "socketcand" else f"socketcand {host}:{port}"
    with bus_context as bus, RigClient(bus, rig_timeout_s=args.rig_timeout_s) as client:
        result = run_session(client, unit, plan, args.out, fast=args.fast, log_format=args.log_format,
                             overwrite=args.overwrite, command=command_line(), transport=transport, expect=expect,
                             data_format=args.data_format)
    _print_summary(result, quiet=args.quiet)
    incomplete = [r["stem"] for r in result.runs if not r["complete"]]
    if incomplete:
        shown = ", ".join(incomplete[:3]) + (", ..." if len(incomplete) > 3 else "")
        print(f"isu rig session: {len(incomplete)} run(s) incomplete ({shown}): frames lost or corrupted; "
              f"run the same command again to redo them", file=sys.stderr)
        return 1
    return 0


def _print_summary(result, *, quiet: bool = False) -> None:
    if result.runs and not quiet:
        width = max(len(r["stem"]) for r in result.runs)
        print(f"{'run':<{width}}  {'samples':>8} {'frames':>8} {'lost':>5} {'dup':>5} {'crc':>5} {'wall_s':>7} {'frames/s':>9}")
        for r in result.runs:
            print(f"{r['stem']:<{width}}  {r['samples_written']:>8} {r['frames_received']:>8} {r['frames_lost']:>5} "
                  f"{r['frames_duplicated']:>5} {r['frames_crc_failed']:>5} {r['wall_s']:>7.2f} {r['frames_per_s'] or 0:>9}")
    t = result.totals()
    print(f"{len(result.runs)} run(s) recorded, {len(result.kept)} complete run(s) kept, "
          f"{len(result.set_aside)} earlier attempt(s) set aside, in {result.directory}/")
    if quiet:
        return
    print(f"{t['frames_received']} frame(s) received, {t['frames_lost']} lost, {t['frames_duplicated']} duplicated, "
          f"{t['frames_crc_failed']} failing their CRC; {t['samples_written']} sample(s) written "
          f"in {t['wall_s']:.2f} s ({t['frames_per_s'] or 0} frames/s)")
