"""The plant's per-step work in one C call: encoder model, firmware core tick, amplifier/motor model.

``PlantC`` binds build/libacceldrive_sim.so (hil_sim/csrc/sim_plant.c, ``make``) to the numpy
arrays of an ``EncoderBank``, a ``MotorBank`` and the drives' buffers, once (cffi ABI mode,
persistent buffers), and the firmware core through its own symbols ``adh_step`` and
``adh_tx_pending`` of build/libacceldrive_host.so (the same library the drives' DriveBank loaded:
the same process-wide drive bank). The equations are those of encoder.py and motor.py; their numpy
code stays the reference (tests/sim/test_plant_c.py checks the C against it).

Fault inputs (``MotorBank.broken``, ``i_dist_A``, ``tau_dist_Nm``, ``EncoderBank.stuck``,
``offset_counts``) are written into the bound arrays in place, so the C sees them at the next tick.
The missing-count model draws random numbers from numpy's generator: with it the encoder stays in
numpy (``enc_mode`` 2) and the C does the rest.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
from cffi import FFI

from acceldrive.drivecore import library_path
from acceldrive.sim.encoder import EncoderBank
from acceldrive.sim.motor import MotorBank

_REPO = Path(__file__).resolve().parents[2]
_SRC = _REPO / "hil_sim" / "csrc" / "sim_plant.c"
LIB_PATH = _REPO / "build" / "libacceldrive_sim.so"

_ffi = FFI()
_text = _SRC.read_text()
_m = re.search(r"(typedef int \(\*simp_step_fn\).*?void simp_encoder\(simp_plant_t \*pl, double t_s\);)", _text, re.S)
if _m is None:
    raise ImportError(f"{_SRC}: declarations block not found")
_ffi.cdef(_m.group(1))
_ffi.cdef("int adh_step(const int32_t *enc_counts, float *cur_ref_A_out, uint32_t n);\nuint32_t adh_tx_pending(void);")
_lib = None
_host = None


def available() -> bool:
    return LIB_PATH.exists() and library_path().exists()


def _load():
    global _lib, _host
    if _lib is None:
        if not LIB_PATH.exists():
            raise FileNotFoundError(f"{LIB_PATH} not found: build it with `make` (hil_sim/hil_sim.mk)")
        _lib = _ffi.dlopen(str(LIB_PATH))
        _host = _ffi.dlopen(str(library_path()))  # same path as DriveBank's: the same loaded library
    return _lib, _host


class PlantC:
    """Encoder + drives + motors of ``n`` joints, one ``tick`` per physics step."""

    def __init__(self, enc: EncoderBank, mot: MotorBank) -> None:
        lib, host = _load()
        self.lib = lib
        n = enc.n
        self.n = n
        self.pos = np.zeros(n)
        self.vel = np.zeros(n)
        self.counts = np.zeros(n, dtype=np.int32)
        self.cur_ref_A = np.zeros(n, dtype=np.float32)
        self._keep: list[object] = []
        pl = _ffi.new("simp_plant_t *")
        self._pl = pl
        pl.n = n
        pl.adh_step = host.adh_step
        pl.adh_tx_pending = host.adh_tx_pending
        self.enc = enc
        self.mot = mot
        # in-place fault arrays (the banks' setters copy into these)
        enc._stuck_u8 = np.zeros(n, dtype=np.uint8)
        mot._broken_u8 = np.zeros(n, dtype=np.uint8)
        self._enc_last = np.zeros(n, dtype=np.int64)
        self._held = np.zeros(n)
        self._i_dist = np.zeros(n)
        self._tau_dist = np.zeros(n)
        self.i_A = np.zeros(n)
        self.tau_motor_Nm = np.zeros(n)
        self.tau_joint_Nm = np.zeros(n)
        self._inv_stick = np.ascontiguousarray(mot._inv_stick, dtype=float)
        self._upd = np.ascontiguousarray(mot.update_steps, dtype=np.int64)
        for field, arr, ctype in [
                ("pos_rad", self.pos, "double *"), ("vel_rad_s", self.vel, "double *"),
                ("enc_gear", enc.gear_ratio, "double *"), ("enc_counts_per_rad", enc.counts_per_rad, "double *"),
                ("enc_counts_per_rad_gear", enc.counts_per_rad_gear, "double *"),
                ("enc_scale_err", enc.scale_err, "double *"), ("enc_scale_harm", enc.scale_harm, "double *"),
                ("enc_scale_phase", enc.scale_phase, "double *"), ("enc_micro_amp", enc.micro_amp, "double *"),
                ("enc_micro_w", enc.micro_w, "double *"), ("enc_micro_phase", enc.micro_phase, "double *"),
                ("enc_offset", enc.offset_counts, "int64_t *"), ("enc_stuck", enc._stuck_u8, "uint8_t *"),
                ("enc_last_out", self._enc_last, "int64_t *"), ("counts", self.counts, "int32_t *"),
                ("cur_ref_A", self.cur_ref_A, "float *"),
                ("kt", mot.kt, "double *"), ("ripple", mot.ripple, "double *"),
                ("ripple_periods", mot.ripple_periods, "double *"), ("i_max", mot.i_max, "double *"),
                ("gear", mot.gear, "double *"), ("coulomb", mot.coulomb, "double *"),
                ("viscous", mot.viscous, "double *"), ("inv_stick", self._inv_stick, "double *"),
                ("update_steps", self._upd, "int64_t *"), ("i_dist_A", self._i_dist, "double *"),
                ("tau_dist_Nm", self._tau_dist, "double *"), ("broken", mot._broken_u8, "uint8_t *"),
                ("held_A", self._held, "double *"), ("i_A", self.i_A, "double *"),
                ("tau_motor_Nm", self.tau_motor_Nm, "double *"), ("tau_joint_Nm", self.tau_joint_Nm, "double *")]:
            if not arr.flags.c_contiguous:
                raise ValueError(f"plant array {field} not contiguous")
            buf = _ffi.from_buffer(arr)
            self._keep.append((arr, buf))
            setattr(pl, field, _ffi.cast(ctype, buf))
        pl.any_ripple = 1 if mot._any_ripple else 0
        pl.multirate = 1 if mot._multirate else 0
        # cffi views for the hot loop: slice assignment from lists, unpack to lists
        self.pos_p = _ffi.cast("double *", _ffi.from_buffer(self.pos))
        self.vel_p = _ffi.cast("double *", _ffi.from_buffer(self.vel))
        self.tau_p = pl.tau_joint_Nm
        self.unpack = _ffi.unpack
        self.sync_faults()

    def sync_faults(self) -> None:
        """Copy the banks' fault inputs and choose the encoder mode (call after changing them)."""
        enc, mot = self.enc, self.mot
        enc._stuck_u8[:] = enc.stuck
        mot._broken_u8[:] = mot.broken
        self._i_dist[:] = mot.i_dist_A
        self._tau_dist[:] = mot.tau_dist_Nm
        if enc._any_miss:
            mode = 2
        elif enc._any_scale or enc._any_micro or enc._any_offset or enc._any_stuck:
            mode = 1
        else:
            mode = 0
        self._pl.enc_mode = mode
        self.enc_numpy = mode == 2

    def tick(self, t_s: float) -> int:
        """Encoder (unless numpy does it), drive core tick, motor model; returns frames pending (tx)."""
        if self.enc_numpy:
            self.counts[:] = self.enc.counts(self.pos, t_s)  # wraps to int32 like DriveBank.step
        r = self.lib.simp_tick(self._pl, t_s)
        if r < 0:
            raise RuntimeError(f"adh_step failed ({r})")
        return r
