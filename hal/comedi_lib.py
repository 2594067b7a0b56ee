"""comedilib through ctypes: the few calls maglevd makes, and comedi.h's structs.

Python-side calls (open, probe, ranges, calibration) go through ctypes.  The
per-sample call, comedi_do_insnlist, is made from the compiled loop: the library
is loaded into the process with llvmlite's ``load_library_permanently`` and the
kernels name the symbol (numba ``ExternalFunction``), so they stay cacheable
(hal/comedi_card.py).  Struct layouts are comedi.h's (include/comedi.h,
include/comedilib.h of comedilib 0.11/0.12); tests/test_comedi_card.py checks
them against <comedilib.h> where libcomedi-dev is installed.
"""
import ctypes

import numpy as np

DEFAULT_LIBRARY = "libcomedi.so.0"

# comedi.h
SUBDEVICE_TYPES = ("unused", "ai", "ao", "di", "do", "dio", "counter", "timer", "memory", "calib", "proc",
                   "serial", "pwm")
SUBD_AI, SUBD_AO = 1, 2
AREFS = {"ground": 0, "common": 1, "diff": 2, "other": 3}
INSN_READ = 0 | 0x4000000
INSN_WRITE = 1 | 0x8000000
SDF_SOFT_CALIBRATED = 0x2000
UNITS = {0: "V", 1: "mA", 2: ""}
COMEDI_TO_PHYSICAL, COMEDI_FROM_PHYSICAL = 0, 1


def cr_pack(chan, rng, aref):
    """comedi.h CR_PACK: a chanspec."""
    return ((aref & 0x3) << 24) | ((rng & 0xff) << 16) | chan


class ComediRange(ctypes.Structure):
    _fields_ = [("min", ctypes.c_double), ("max", ctypes.c_double), ("unit", ctypes.c_uint)]


class ComediPolynomial(ctypes.Structure):
    _fields_ = [("coefficients", ctypes.c_double * 4), ("expansion_origin", ctypes.c_double),
                ("order", ctypes.c_uint)]


class ComediCmd(ctypes.Structure):
    _fields_ = [(n, ctypes.c_uint) for n in ("subdev", "flags", "start_src", "start_arg", "scan_begin_src",
                                             "scan_begin_arg", "convert_src", "convert_arg", "scan_end_src",
                                             "scan_end_arg", "stop_src", "stop_arg")] + [
        ("chanlist", ctypes.POINTER(ctypes.c_uint)), ("chanlist_len", ctypes.c_uint),
        ("data", ctypes.POINTER(ctypes.c_ushort)), ("data_len", ctypes.c_uint)]


# struct comedi_insn and struct comedi_insnlist as numpy records, so the kernels fill
# them in place (align=True: the C compiler's padding on every 64-bit Linux ABI)
INSN_DTYPE = np.dtype([("insn", np.uint32), ("n", np.uint32), ("data", np.uint64), ("subdev", np.uint32),
                       ("chanspec", np.uint32), ("unused", np.uint32, 3)], align=True)
INSNLIST_DTYPE = np.dtype([("n_insns", np.uint32), ("insns", np.uint64)], align=True)


class ComediError(RuntimeError):
    """A comedilib call failed or the card is not what the config says; one line, for the user."""


_SIGNATURES = {
    "comedi_open": (ctypes.c_void_p, [ctypes.c_char_p]),
    "comedi_close": (ctypes.c_int, [ctypes.c_void_p]),
    "comedi_errno": (ctypes.c_int, []),
    "comedi_strerror": (ctypes.c_char_p, [ctypes.c_int]),
    "comedi_get_n_subdevices": (ctypes.c_int, [ctypes.c_void_p]),
    "comedi_get_driver_name": (ctypes.c_char_p, [ctypes.c_void_p]),
    "comedi_get_board_name": (ctypes.c_char_p, [ctypes.c_void_p]),
    "comedi_get_subdevice_type": (ctypes.c_int, [ctypes.c_void_p, ctypes.c_uint]),
    "comedi_find_subdevice_by_type": (ctypes.c_int, [ctypes.c_void_p, ctypes.c_int, ctypes.c_uint]),
    "comedi_get_subdevice_flags": (ctypes.c_int, [ctypes.c_void_p, ctypes.c_uint]),
    "comedi_get_n_channels": (ctypes.c_int, [ctypes.c_void_p, ctypes.c_uint]),
    "comedi_get_maxdata": (ctypes.c_uint, [ctypes.c_void_p, ctypes.c_uint, ctypes.c_uint]),
    "comedi_get_n_ranges": (ctypes.c_int, [ctypes.c_void_p, ctypes.c_uint, ctypes.c_uint]),
    "comedi_get_range": (ctypes.POINTER(ComediRange), [ctypes.c_void_p, ctypes.c_uint, ctypes.c_uint,
                                                       ctypes.c_uint]),
    "comedi_do_insnlist": (ctypes.c_int, [ctypes.c_void_p, ctypes.c_void_p]),
    "comedi_get_cmd_generic_timed": (ctypes.c_int, [ctypes.c_void_p, ctypes.c_uint, ctypes.POINTER(ComediCmd),
                                                    ctypes.c_uint, ctypes.c_uint]),
    "comedi_get_default_calibration_path": (ctypes.c_void_p, [ctypes.c_void_p]),
    "comedi_parse_calibration_file": (ctypes.c_void_p, [ctypes.c_char_p]),
    "comedi_cleanup_calibration": (None, [ctypes.c_void_p]),
    "comedi_get_softcal_converter": (ctypes.c_int, [ctypes.c_uint, ctypes.c_uint, ctypes.c_uint, ctypes.c_int,
                                                    ctypes.c_void_p, ctypes.POINTER(ComediPolynomial)]),
}
# the loop needs only this one; probe and open need the rest except those marked optional
OPTIONAL = {"comedi_get_cmd_generic_timed", "comedi_get_default_calibration_path", "comedi_parse_calibration_file",
            "comedi_cleanup_calibration", "comedi_get_softcal_converter"}


def resolve_library(library):
    """The path or soname to load: `library` as given, or the system's libcomedi."""
    return library or DEFAULT_LIBRARY


class Comedilib:
    """The loaded library, with typed functions as attributes (lib.comedi_open, ...)."""

    def __init__(self, library=None):
        self.name = resolve_library(library)
        try:
            self.cdll = ctypes.CDLL(self.name, use_errno=True)
        except OSError as e:
            hint = ("install Debian's libcomedi0 (or set hal.comedi.library to its path)"
                    if self.name == DEFAULT_LIBRARY else "check hal.comedi.library")
            raise ComediError(f"hal.comedi.library: cannot load {self.name} ({e}); {hint}") from None
        for name, (restype, argtypes) in _SIGNATURES.items():
            try:
                f = getattr(self.cdll, name)
            except AttributeError:
                if name in OPTIONAL:
                    setattr(self, name, None)
                    continue
                raise ComediError(f"hal.comedi.library: {self.name} has no {name}(); is it comedilib?") from None
            f.restype, f.argtypes = restype, argtypes
            setattr(self, name, f)

    def error(self):
        """comedilib's last error as text."""
        s = self.comedi_strerror(self.comedi_errno())
        return s.decode(errors="replace") if s else f"error {self.comedi_errno()}"

    def load_for_kernels(self):
        """Make the library's symbols visible to numba's compiled code (the loop calls
        comedi_do_insnlist by name).  The first library loaded this way wins for the
        life of the process."""
        import llvmlite.binding as llvm
        llvm.load_library_permanently(self.name)      # dlopen's search, as ctypes.CDLL had
