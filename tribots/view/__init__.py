"""The live view: a page on loopback that shows a run as it happens (``tribots run --view``)
or a recorded one with a time slider (``tribots replay LOG --view``).

The control loop only hands references to a :class:`~tribots.view.publisher.Publisher`
(a latest-value slot); everything else -- encoding, the websocket server, the clients -- runs
in the server's own thread (:mod:`tribots.view.server`), so the loop never waits for a
browser. The page (``static/``) is plain HTML and JavaScript, no build step, no network.
"""
