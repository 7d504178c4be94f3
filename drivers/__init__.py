"""Drivers: the ZeroMQ link between the controller and a robot-side peer (``docs/protocol.md``).

By role:

- ``protocol``: the messages, encoding, decoding and validation, counting what is dropped;
- ``client``: the controller side (:class:`drivers.client.Driver`), which the control loop of
  ``tribots.runtime`` polls and sends through;
- ``robot``: the robot side: the bridge, its motor watchdog, the backends it drives (the
  dummy, the motor boards); ``python -m drivers.robot`` serves one;
- ``conformance``: the kit that checks any robot-side peer (a client, one function per check,
  a runner);
- ``security`` (loopback binding, CurveZMQ keys), ``record`` and ``replay`` (crash-safe logs
  and re-running a controller over them), ``steps`` (simple controller steps),
  ``factories`` (``MODULE:FACTORY`` specs), ``process`` (peer processes for tests and
  benchmarks).
"""
