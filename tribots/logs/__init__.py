"""Logs a robotics user can open: summaries, tables, MCAP, timelines of a link log.

The log itself is written and read by :mod:`drivers.record`; this package only reads it
(:func:`drivers.record.read_log`) and turns it into something else.
"""
