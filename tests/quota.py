"""A process whose every file or folder creation fails with EDQUOT (disk quota exceeded).

This kernel has no disk quotas (no CONFIG_QUOTA, tmpfs without ``quota``), so a user over quota
is made the way the kernel would answer one: a seccomp filter, installed in the child before
it executes ``wbwarp``, answers the calls that make a new file or folder (``open``/``openat``
with ``O_CREAT | O_EXCL``, ``mkdir``, ``mkdirat``) with ``EDQUOT``; everything else (reading,
opening existing files such as ``/dev/null`` for writing, the terminal) runs.
"""

from __future__ import annotations

import ctypes
import errno
import platform
import struct

_LD_W_ABS, _AND, _JEQ, _RET = 0x20, 0x54, 0x15, 0x06
_ALLOW, _ERRNO = 0x7FFF0000, 0x00050000
_AUDIT_ARCH_X86_64 = 0xC000003E
_O_CREAT_EXCL = 0o300
_OPENAT, _OPEN, _MKDIR, _MKDIRAT = 257, 2, 83, 258


def _program() -> bytes:
    """The filter (classic BPF over ``struct seccomp_data``: nr at 0, arch at 4, args from 16)."""
    allow, deny = 14, 15
    ins = [
        (_LD_W_ABS, 0, 0, 4),                        # 0: arch
        (_JEQ, 0, allow - 2, _AUDIT_ARCH_X86_64),    # 1
        (_LD_W_ABS, 0, 0, 0),                        # 2: syscall number
        (_JEQ, 8 - 4, 0, _OPENAT),                   # 3 -> 8
        (_JEQ, 11 - 5, 0, _OPEN),                    # 4 -> 11
        (_JEQ, deny - 6, 0, _MKDIR),                 # 5
        (_JEQ, deny - 7, 0, _MKDIRAT),               # 6
        (_RET, 0, 0, _ALLOW),                        # 7
        (_LD_W_ABS, 0, 0, 16 + 8 * 2),               # 8: openat's flags
        (_AND, 0, 0, _O_CREAT_EXCL),                 # 9
        (_JEQ, deny - 11, allow - 11, _O_CREAT_EXCL),  # 10
        (_LD_W_ABS, 0, 0, 16 + 8 * 1),               # 11: open's flags
        (_AND, 0, 0, _O_CREAT_EXCL),                 # 12
        (_JEQ, deny - 14, allow - 14, _O_CREAT_EXCL),  # 13
        (_RET, 0, 0, _ALLOW),                        # 14
        (_RET, 0, 0, _ERRNO | errno.EDQUOT),         # 15
    ]
    return b"".join(struct.pack("HBBI", *i) for i in ins)


def available() -> bool:
    return platform.system() == "Linux" and platform.machine() == "x86_64"


def over_quota() -> None:
    """``preexec_fn``: from here on this process (and what it executes) creates nothing."""
    libc = ctypes.CDLL(None, use_errno=True)
    prog = ctypes.create_string_buffer(_program())

    class SockFprog(ctypes.Structure):
        _fields_ = [("len", ctypes.c_ushort), ("filter", ctypes.c_void_p)]

    fprog = SockFprog(len(prog.raw) // 8, ctypes.cast(prog, ctypes.c_void_p))
    if libc.prctl(38, 1, 0, 0, 0) != 0 or libc.prctl(22, 2, ctypes.byref(fprog), 0, 0) != 0:  # NO_NEW_PRIVS, SECCOMP
        raise OSError(ctypes.get_errno(), "seccomp filter refused")
