"""The fake robot, whole, with one command: ``python examples/fake_robot/start.py``.

Starts the real bridge (``python -m drivers.robot``) on the fake robot's backend
(``examples/fake_robot/robot.py``: the serial motor board on a fake board behind a pty, a
localisation from a fake world), then drives it with the real controller (``tribots run
--backend ENDPOINT --robot examples/fake_robot/robot.toml --seconds S``), checks it with
``tribots conformance ENDPOINT``, stops the bridge (its motors first) and prints what the
fake robot saw: the serial line's counts, the fake board's, the balls and how each ended.

``--serve`` only starts the bridge and waits (Ctrl-C stops it): drive it from another
terminal with ``tribots run --backend ENDPOINT --robot examples/fake_robot/robot.toml``.
"""

import argparse
import os
import signal
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
ROBOT = ROOT / "examples" / "fake_robot" / "robot.toml"
BACKEND = "examples.fake_robot.robot:make_backend"


def bridge_argv(endpoint: str) -> list[str]:
    from drivers.process import bridge_argv

    return bridge_argv(endpoint, backend=BACKEND, extra=["--robot", str(ROBOT)])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="examples/fake_robot/start.py", description=__doc__)
    p.add_argument("--endpoint", default="tcp://127.0.0.1:5599", help="where the bridge serves")
    p.add_argument("--seconds", type=float, default=20.0, help="drive it this long (default 20)")
    p.add_argument("--serve", action="store_true", help="only serve; drive it yourself")
    p.add_argument("--no-conformance", action="store_true", help="skip tribots conformance")
    args = p.parse_args(argv)
    from drivers.process import Peer

    print(f"bridge: {' '.join(bridge_argv(args.endpoint)[1:])}", flush=True)
    bridge = Peer(bridge_argv(args.endpoint), ready_timeout=120.0,
                  popen_kwargs={"cwd": str(ROOT)}, on_line=_echo_fake_robot)  # fmt: skip
    rc = 0
    try:
        ep = bridge.endpoint
        print(f"bridge: serving on {ep} (pid {bridge.proc.pid})", flush=True)
        if args.serve:
            print(f"drive it: tribots run --backend {ep} --robot {ROBOT.relative_to(ROOT)}")
            bridge.proc.wait()
            return bridge.proc.returncode or 0
        tribots = [sys.executable, "-m", "tribots.cli"]
        run = [*tribots, "run", "--backend", ep, "--robot", str(ROBOT),
               "--seconds", f"{args.seconds:g}", "--no-plots"]  # fmt: skip
        print(f"\n$ tribots {' '.join(run[3:])}", flush=True)
        rc = subprocess.call(run, cwd=ROOT)
        if rc == 0 and not args.no_conformance:
            print(f"\n$ tribots conformance {ep}", flush=True)
            rc = subprocess.call([*tribots, "conformance", ep], cwd=ROOT)
    except KeyboardInterrupt:
        rc = 130
    finally:
        if bridge.proc.poll() is None:
            bridge.proc.send_signal(signal.SIGINT)  # the bridge stops the motors and reports
            try:
                bridge.proc.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                pass
        bridge.stop(timeout=5.0)
        bridge._reader.join(timeout=5.0)  # its last lines
        print("\nthe fake robot (bridge's report):")
        for line in bridge.lines:
            if line.startswith("fake robot: ") and "motor board on" not in line:
                print("  " + line[len("fake robot: ") :])
    return rc


def _echo_fake_robot(line: str) -> None:
    if line.startswith("fake robot: motor board on"):
        print("bridge: " + line[len("fake robot: ") :], flush=True)


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    sys.exit(main())
