"""The numbers of the reference model (``SPEC-intercept.md``), one name each.

Plain Python, so that what only needs a number (the link's cycle, a behaviour's limits) does
not load numba; the kernels of :mod:`tribots.core.model` take them from here.
"""

# Time.
PHYSICS_DT = 0.01
"""Physics step in seconds."""
CYCLE_STEPS = 4
"""Physics steps per 40 ms control cycle."""
CYCLE_DT = PHYSICS_DT * CYCLE_STEPS
ACTION_CYCLES = 6
"""Control cycles a learned-policy action is held (0.24 s), as in the paper."""

# Ball.
BALL_RADIUS = 0.11
BALL_DECEL = 0.5
"""Rolling deceleration of the ball in m/s^2 (the spec's choice)."""

# Robot body: disc of radius 0.25 m cut by a flat front face at x = 0.15 m.
ROBOT_RADIUS = 0.25
FACE_X = 0.15
FACE_HALF_WIDTH = 0.2
CONTACT_FRONT_DISTANCE = FACE_X + BALL_RADIUS
"""Distance from robot centre to ball centre at a straight-on front touch (0.26 m)."""

# Robot drive.
A_MAX = 4.0
"""Largest commanded acceleration in m/s^2."""

ACC_MAX_WIRE = 20.0
"""Commanded acceleration per axis (m/s^2) the link carries; the robot side clips the
magnitude to its ``a_max`` (``drivers.protocol`` refuses more, the default command verifier
of ``behaviours.verification`` rejects more)."""

# Orientation controller.
HEADING_GAIN = 8.0
OMEGA_MAX = 3.0
OMEGA_DOT_MAX = 12.0

# Planning.
MAX_LOOKAHEAD = 4
"""Deepest search allowed: 8 ** 4 = 4096 leaves, ~110,000 physics steps (a few ms)."""

# Intercept.
INTERCEPT_MAX_REL_SPEED = 0.6
"""Largest ball-minus-robot speed of a front touch that counts as an intercept."""
