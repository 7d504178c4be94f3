"""The conformance kit: checks a robot-side peer against ``docs/protocol.md``.

It connects to an endpoint as a controller and runs named checks in order: the handshake,
version negotiation, frames and their order and rate, commands and their echo, heartbeats, the
motor watchdog (stop within 100 ms, reported; resume on the next command), bad input of every
kind (each dropped and counted, none applied, the peer goes on), a message beyond the
transport limit, a flood of commands, resets (or their refusal), a second controller taking
over, and bye. Each check passes, fails or is skipped (with the reason). Only the wire is
looked at, so it checks a bridge written in any language.

:mod:`.client` is the bare controller socket, :mod:`.checks` one function per check,
:mod:`.bad_input` the battery of bad messages, :mod:`.runner` runs them
(:func:`~drivers.conformance.runner.run_conformance`, :func:`~drivers.conformance.runner.summary`).
"""
