"""``tribots bench link``: round-trip time of the link, frame -> command -> next frame.

For each transport (tcp on loopback, ipc) with and without CurveZMQ a ``tribots sim serve
--lockstep`` process is started; a :class:`drivers.client.Driver` in this process answers each
frame with a command, and the time from sending the command to receiving the frame it caused
is one round trip: both directions of the link, encoding and validation on both sides, and one
simulator cycle. Episodes that end are reset (not timed).
"""

import os
import shutil
import tempfile
import time

import numpy as np

from drivers.client import Driver
from drivers.process import Peer, sim_serve_argv
from drivers.security import generate_keys, load_client_keys
from drivers.steps import DriveAtBall


def _measure(endpoint: str, keys, samples: int, warmup: int) -> np.ndarray:
    step = DriveAtBall()
    rtts: list[float] = []
    with Driver(endpoint, curve=keys, name="bench") as d:
        frame = d.wait_frame(20.0)
        if frame is None:
            raise RuntimeError(f"no frame from {endpoint}")
        end = time.monotonic() + 120.0
        while len(rtts) < samples + warmup and time.monotonic() < end:
            if frame.episode is not None and frame.episode.outcome != "running":
                r = d.reset()
                f = d.wait_frame(
                    5.0, lambda f, r=r: f.episode is not None and f.episode.reset_seq == r
                )
                if f is None:
                    raise RuntimeError("reset not answered")
                frame = f
                continue
            cmd = step(frame.sensor)
            t0 = time.perf_counter()
            seq = d.send(cmd, frame.sensor.seq)
            f = d.wait_frame(5.0, lambda f, s=seq: f.cmd_seq == s)
            t1 = time.perf_counter()
            if f is None:
                raise RuntimeError(f"no frame answered command {seq}")
            rtts.append(t1 - t0)
            frame = f
    return np.array(rtts[warmup:]) * 1e6


def bench_link(samples: int = 2000, warmup: int = 200) -> dict:
    """Round-trip times in microseconds (p50, p99, max) per transport, with and without curve."""
    tmp = tempfile.mkdtemp(prefix="tblink")
    out: dict = {}
    try:
        generate_keys(os.path.join(tmp, "keys"))
        client = load_client_keys(os.path.join(tmp, "keys"))
        for transport in ("tcp", "ipc"):
            for curve in (False, True):
                ep = "tcp://127.0.0.1:*" if transport == "tcp" else f"ipc://{tmp}/link.sock"
                extra = ["--curve", os.path.join(tmp, "keys")] if curve else []
                extra += ["--max-seconds", "300"]
                with Peer(sim_serve_argv(ep, extra=extra)) as peer:
                    us = _measure(peer.endpoint, client if curve else None, samples, warmup)
                name = transport + ("_curve" if curve else "")
                out[f"{name}_rtt_us_p50"] = float(np.percentile(us, 50))
                out[f"{name}_rtt_us_p99"] = float(np.percentile(us, 99))
                out[f"{name}_rtt_us_max"] = float(us.max())
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return {
        "rtt_us_p99": out["tcp_rtt_us_p99"],
        "rtt_us_p50": out["tcp_rtt_us_p50"],
        **out,
        "samples": samples,
        "server": "tribots sim serve --lockstep --preset lattice (a separate process)",
        "measures": "command sent -> the frame it caused received, on the controller",
        "cores": os.cpu_count(),
        "load_1min": os.getloadavg()[0],
    }
