"""acceldrive.sim: the hardware-in-the-loop simulator (hil_sim/).

pybullet rigs (URDF + TOML, ``rig``, ``world``), encoder and amplifier/motor models (``encoder``,
``motor``), the drives as the firmware core itself (``drives``), the CAN bus with arbitration and bit
timing (``bus``, ``canbits``), host connections (``hostlink``: in-process pipe, python-can virtual,
emulated slcan adapter, udp_multicast), the lockstep loop with recording and summary (``sim``),
scripted faults (``faults``), a minimal protocol host (``minihost``, ``harness``), the seed's
experiments (``experiments``), figures (``plots``) and ``acceldrive sim`` (``cli``). See hil_sim/README.md.
"""
