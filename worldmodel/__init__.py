"""World model: Kalman filters that turn sensor frames into a WorldState (issue 5)."""
