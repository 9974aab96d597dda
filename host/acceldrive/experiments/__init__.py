"""The seed's experiments as function sets: bilateral control (ch. 3) and decentralized control (4.5).

These are control laws only; they run against any plant that gives joint positions,
velocities and reaction forces: the numpy plant models of tests/host today, the
simulator's rigs (acceldrive.sim) and real drives through acceldrive.drive later.
"""
