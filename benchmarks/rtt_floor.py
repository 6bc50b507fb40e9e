"""The floor of a Python round trip through cyclonedds-python: ``python benchmarks/rtt_floor.py``.

Both processes do nothing but the binding's C calls: the ping writes ready
``VehicleState`` bytes (``ddspy_write``) and waits for the echo (the WaitSet's
ctypes wait, then ``ddspy_take``); the echo takes and writes the bytes back,
from a WaitSet loop or (``listener``) from Cyclone's receive thread. Prints the
round trip p50/p99 and the ping's main-thread CPU per round trip
(``getrusage(RUSAGE_THREAD)``), beside ddsperf's round trip p50 when it is
installed (twice what it prints: see ``benchmarks.ddsbench.ddsperf_round_trip``). Same
loopback-only configuration and QoS as ``benchmarks.ddsbench``.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _binding():
    from cyclonedds._clayer import ddspy_take, ddspy_write
    from cyclonedds.core import InstanceState, SampleState, ViewState

    mask = SampleState.Any | ViewState.Any | InstanceState.Any
    try:  # 11.x: (reader, mask, n); 0.10: (reader, n)
        from cyclonedds.sub import DataReader

        if hasattr(DataReader, "get_subscription_matched_status"):
            return (lambda r, n: ddspy_take(r, mask, n)), ddspy_write
    except ImportError:  # pragma: no cover
        pass
    return ddspy_take, ddspy_write


def echo(tag: str, mode: str, seconds: float) -> None:
    from cyclonedds.core import Listener

    from benchmarks.peer import PING, PING_QOS, PONG, Endpoints
    from skyflock.comms.messages import VehicleState

    take, write = _binding()
    ep = Endpoints(tag, PING, VehicleState, PING_QOS, write=PONG)
    r, w = ep.reader._ref, ep.writer._ref
    if mode == "listener":
        def on_data(_reader) -> None:
            for data, _info in take(r, 16):
                write(w, data)

        ep.reader.set_listener(Listener(on_data_available=on_data))
        time.sleep(seconds)
    else:
        wait, ws, end = ep.waitset._waitset_wait, ep.waitset._ref, time.monotonic() + seconds
        while time.monotonic() < end:
            if wait(ws, None, 0, 500_000_000) > 0:
                for data, _info in take(r, 16):
                    write(w, data)
    os._exit(0)


def ping(tag: str, count: int) -> dict:
    from benchmarks.peer import PING, PING_QOS, PONG, Endpoints
    from skyflock.comms.codec import encode_vehicle_state
    from skyflock.comms.compat import publication_matched, subscription_matched
    from skyflock.comms.messages import VehicleState

    take, write = _binding()
    ep = Endpoints(tag, PONG, VehicleState, PING_QOS, write=PING)
    end = time.monotonic() + 10
    while not (subscription_matched(ep.reader) and publication_matched(ep.writer)):
        if time.monotonic() > end:
            raise RuntimeError("the echo did not match within 10 s")
        time.sleep(0.01)
    time.sleep(0.3)
    r, w, wait, ws = ep.reader._ref, ep.writer._ref, ep.waitset._waitset_wait, ep.waitset._ref
    data = encode_vehicle_state(1, 0, 0.5, [1.0] * 3, [0.0] * 3, [0.0] * 3, [0.0] * 3,
                                [0.0] * 3, 1, 1)
    rtt, clock = [], time.perf_counter
    for i in range(count + 500):
        if i == 500:
            ru0 = resource.getrusage(resource.RUSAGE_THREAD)
        t = clock()
        write(w, data)
        while not take(r, 16):
            wait(ws, None, 0, 1_000_000_000)
        if i >= 500:
            rtt.append(clock() - t)
    ru1 = resource.getrusage(resource.RUSAGE_THREAD)
    rtt.sort()
    return {"p50_us": 1e6 * rtt[len(rtt) // 2], "p99_us": 1e6 * rtt[int(0.99 * len(rtt))],
            "main_user_us": 1e6 * (ru1.ru_utime - ru0.ru_utime) / count,
            "main_sys_us": 1e6 * (ru1.ru_stime - ru0.ru_stime) / count}


def main() -> None:
    ap = argparse.ArgumentParser(prog="python benchmarks/rtt_floor.py")
    ap.add_argument("--count", type=int, default=20_000)
    ap.add_argument("--role", choices=("main", "echo"), default="main")
    ap.add_argument("--mode", choices=("waitset", "listener"), default="waitset")
    ap.add_argument("--tag", default="")
    a = ap.parse_args()
    sys.path.insert(0, ROOT)
    if a.role == "echo":
        echo(a.tag, a.mode, 30 + a.count / 10_000)
        return
    from benchmarks.ddsbench import ddsperf_round_trip
    from skyflock.comms.config import new_tag

    for mode in ("waitset", "listener"):
        tag = new_tag()
        peer = subprocess.Popen([sys.executable, __file__, "--role", "echo", "--mode", mode,
                                 "--tag", tag, "--count", str(a.count)], cwd=ROOT)
        try:
            x = ping(tag, a.count)
        finally:
            peer.kill()
            peer.wait(10)
        print(f"binding floor, echo from a {mode:8s}: p50 {x['p50_us']:.1f} us, p99 "
              f"{x['p99_us']:.1f} us; ping main thread {x['main_user_us']:.1f} us user + "
              f"{x['main_sys_us']:.1f} us system per round trip")
    perf = ddsperf_round_trip(5.0)
    print(f"ddsperf ping/pong 144 B: round trip p50 {perf['p50']:.1f} us (it prints "
          f"{perf['printed_p50']:.1f} us, half of it; its ping rate gives a mean of "
          f"{perf['mean_from_rate']:.1f} us)" if isinstance(perf, dict) else f"ddsperf: {perf}")


if __name__ == "__main__":
    main()
