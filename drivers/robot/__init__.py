"""The robot side of the link: the bridge that serves one controller (:mod:`.bridge`), its
motor watchdog (:mod:`.watchdog`), the backend interface with a dummy point robot
(:mod:`.backends`) and the three-wheel motor-board backend (:mod:`.hardware`); the robot
description file (:mod:`.description`), the serial motor board (:mod:`.serialboard`) with its
line protocol (:mod:`.boardline`), and a fake board on a pseudo-terminal (:mod:`.fakeboard`).

``python -m drivers.robot --backend MODULE:FACTORY [--robot FILE]`` serves a bridge
(:mod:`.__main__`).
"""
