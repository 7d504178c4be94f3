"""The controller on the robot: the 40 ms loop, its deadlines and cycle statistics, the
controller (world model plus behaviour tree), and the process session around them.

Nothing here imports the simulator: the same code drives a robot or ``tribots sim serve``.
"""
