"""acceldrive: acceleration control with a disturbance observer for CAN joint drives.

Packages, each living in the folder of the product's split:
  acceldrive            host/acceldrive      host controllers, tools, the CLI
  acceldrive.protocol   protocol/py          CAN protocol v1 (from protocol/acceldrive_v1.dbc)
  acceldrive.drivecore  firmware/ports/host/py  the firmware core built for the host
  acceldrive.sim        hil_sim/py           the hardware-in-the-loop simulator
"""

__version__ = "0.1.0"
