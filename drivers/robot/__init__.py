"""The robot side of the link: the bridge that serves one controller (:mod:`.bridge`), its
motor watchdog (:mod:`.watchdog`), the backend interface with a dummy point robot
(:mod:`.backends`) and the three-wheel motor-board backend (:mod:`.hardware`).

``python -m drivers.robot --backend MODULE:FACTORY`` serves a bridge (:mod:`.__main__`).
"""
