"""Drivers: the ZeroMQ wire protocol, controller-side driver and robot-side bridge (issue 6)."""
