"""A fake motor board on a pseudo-terminal, alone, until Ctrl-C: something for ``tribots robot
check`` to check before the real robot is on its blocks.

    python examples/fake_robot/board.py                      # prints its port, /dev/pts/N
    tribots robot check --robot examples/fake_robot/robot.toml --port /dev/pts/N \\
        --yes-the-robot-is-on-blocks

``--wheel-response 1,-1,0.7`` makes it a miswired robot: what it measures per unit of each
wheel's set-point (-1 a reversed encoder, 0.7 a wrong gear ratio, 0 a dead motor).
"""

import argparse
import signal
import sys
import threading

from drivers.robot.fakeboard import FakeBoard, PtyBoard


def wheel_response(text: str) -> tuple[float, float, float]:
    try:
        w = tuple(float(x) for x in text.split(","))
    except ValueError:
        w = ()
    if len(w) != 3:
        raise argparse.ArgumentTypeError(f"three numbers separated by commas, got {text!r}")
    return (w[0], w[1], w[2])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="examples/fake_robot/board.py", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    p.add_argument("--wheel-response", type=wheel_response, default=(1.0, 1.0, 1.0),
                   metavar="A,B,C", help="measured per unit of set-point, per wheel "
                   "(default 1,1,1: a healthy robot)")  # fmt: skip
    args = p.parse_args(argv)
    done = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    with PtyBoard(FakeBoard(wheel_response=args.wheel_response)) as pty:
        print(pty.port, flush=True)
        try:
            done.wait()
        except KeyboardInterrupt:
            pass
        print(f"fake board: {dict(pty.board.counts)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
