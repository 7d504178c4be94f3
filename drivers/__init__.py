"""Drivers: the ZeroMQ link between the controller and a robot-side peer (``docs/protocol.md``).

``protocol`` (messages, encoding, validation), ``driver`` (controller side), ``bridge`` (robot
side with the motor watchdog), ``backends`` and ``hardware`` (what a bridge drives),
``security`` (loopback binding, CurveZMQ keys), ``record`` and ``replay`` (crash-safe logs),
``conformance`` (checks any robot-side peer), ``steps`` (simple controller steps),
``bench`` (``tribots bench link``), ``process`` (peer processes for tests and benchmarks).
"""
