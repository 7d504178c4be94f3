"""Runs against the simulator: the offline scenario runner, the episode hooks of runs over
the link, the lab protocol, the simulator served over the link, the ``tribots run`` job and
its pictures."""
