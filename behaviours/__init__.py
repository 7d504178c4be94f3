"""Behaviours: the behaviour contract, arbitrators, hand-coded and learned behaviours (issue 4)."""
