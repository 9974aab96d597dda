"""The emulated drives: the firmware core itself, through its host port (build/libacceldrive_host.so).

The simulator talks to the drives only as hardware would: encoder counts in,
current references out, CAN frames both ways (firmware/ports/host/ad_host.h).
Parameters of the rig's ``[joint.drive]`` tables are written before the run,
as a drive's stored parameters would be at power-up; any refusal is an error
naming the joint, the parameter and the result code.
"""

from __future__ import annotations

import dataclasses

import can
import numpy as np

from acceldrive.drivecore import DriveBank, ParamError
from acceldrive.sim.rig import Rig, RigError

DRIVE_STATE_CODES = {"Boot": 0, "Idle": 1, "Enabled": 2, "Fault": 3, "SafeStop": 4, "Bootloader": 5}


class DriveEmulation:
    """All drives of a rig: one batched core step per physics step."""

    def __init__(self, rig: Rig) -> None:
        self.n = len(rig.joints)
        self.bank = DriveBank(self.n, node_ids=[j.node for j in rig.joints])
        first = ("ref_form", "fb_form")  # a drive checks ref_slot against the form's slot count
        for k, j in enumerate(rig.joints):
            for name, value in sorted(j.drive.items(), key=lambda kv: kv[0] not in first):
                if name == "node_id":
                    continue  # given at boot (DriveBank node_ids)
                try:
                    self.bank.set_param(k, name, value)
                except ParamError as exc:
                    raise RigError(f"{rig.toml_path.name}: joint {j.name}: drive refused {name} = {value} "
                                   f"(PsResult {exc.code} {exc.result})") from None
            self.bank.save_params(k)

    def step(self, counts: np.ndarray) -> np.ndarray:
        return self.bank.step(counts)

    def rx_all(self, msg: can.Message) -> int:
        return self.bank.rx_all(msg)

    def pop_tx(self) -> list[tuple[int, can.Message]]:
        return self.bank.tx()

    def reboot(self, k: int) -> None:
        self.bank.reboot(k)

    def states(self) -> list[int]:
        return [DRIVE_STATE_CODES.get(self.bank.status(k).state, -1) for k in range(self.n)]

    def status_arrays(self) -> dict[str, np.ndarray]:
        st = [self.bank.status(k) for k in range(self.n)]
        return {"vel_rad_s": np.array([s.vel_rad_s for s in st]), "tau_dis_Nm": np.array([s.tau_dis_Nm for s in st]),
                "tau_reac_Nm": np.array([s.tau_reac_Nm for s in st]),
                "state": np.array([DRIVE_STATE_CODES.get(s.state, -1) for s in st])}

    def status_list(self) -> list[dict]:
        out = []
        for k in range(self.n):
            d = dataclasses.asdict(self.bank.status(k))
            d["state"] = DRIVE_STATE_CODES.get(d["state"], -1)
            d["state_name"] = self.bank.status(k).state
            out.append(d)
        return out
