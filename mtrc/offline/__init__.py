"""Offline tools, run by hand and never by the server: ``mtrc synergies build`` (the grasp
synergies of ``synergies/``, from IK postures on parametrised objects)."""
