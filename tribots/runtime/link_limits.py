"""How long the control loop waits for a silent simulator: plain numbers, apart from the loop,
so that ``tribots run``'s options can name them without loading numpy (``tribots --help``)."""

SILENCE_LIMIT_S = 2.0
"""A simulator that answers nothing for this long is lost (the driver rebuilds its socket
then too): the loop says so, its episode is cut, and it is waited for ``reconnect_s`` more
(a robot is waited for without end: the link reconnects by itself)."""

RECONNECT_S = 30.0
"""How long a lost simulator is waited for by default (a restarted ``tribots sim serve``
takes 7-10 s to load its kernels and serve again)."""
