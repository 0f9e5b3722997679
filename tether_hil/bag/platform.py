"""The platform a bag was made on: what its float results may depend on (README "bag check").

:func:`platform_record` is plain, JSON-ready data: the CPU (model and the float-relevant
flags), numpy's version and SIMD (baseline compiled in, dispatch targets found), its BLAS
(name, version, the kernel core picked at run time), glibc's version (libm picks its FMA
variants of sin/cos per CPU), Python's version and the machine. The bag keeps it as the
``tether_hil.platform`` record, so that a law record or a re-simulation that differs in the
last bits can name both machines (:func:`platform_line`).
"""
from __future__ import annotations

import ctypes
import json
import platform
import sys
from pathlib import Path
from typing import Any, Mapping, Optional

CPU_FLAGS = ('sse2', 'sse4_1', 'sse4_2', 'avx', 'avx2', 'fma', 'avx512f', 'avx512dq',
             'avx512bw', 'avx512vl')
# the OpenBLAS entry points naming the kernel in use (scipy-openblas wheels prefix them)
CORENAME_SYMBOLS = ('scipy_openblas_get_corename64_', 'scipy_openblas_get_corename',
                    'openblas_get_corename64_', 'openblas_get_corename')
NOT_RECORDED = 'not recorded'


def cpu(path: str = '/proc/cpuinfo') -> dict[str, Any]:
    """Model name, vendor and the float-relevant flags of the first CPU (None off Linux)."""
    try:
        text = Path(path).read_text()
    except OSError:
        return {'model': platform.processor() or None, 'vendor': None, 'flags': None}
    first: dict[str, str] = {}
    for line in text.split('\n\n', 1)[0].splitlines():
        key, sep, value = line.partition(':')
        if sep:
            first.setdefault(key.strip(), value.strip())
    flags = set(first.get('flags', '').split())
    return {'model': first.get('model name'), 'vendor': first.get('vendor_id'),
            'flags': [f for f in CPU_FLAGS if f in flags]}


def numpy_simd() -> dict[str, Any]:
    """numpy's version, SIMD baseline and the dispatch targets this CPU runs."""
    import numpy as np

    simd = np.show_config(mode='dicts').get('SIMD Extensions', {})
    return {'version': np.__version__, 'baseline': list(simd.get('baseline', [])),
            'dispatch': list(simd.get('found', []))}


def blas_core() -> Optional[str]:
    """The kernel core of the OpenBLAS numpy loaded (e.g. Haswell), None if not OpenBLAS.

    Other packages may load an OpenBLAS of their own (scipy, casadi): numpy's, in its
    ``numpy.libs``, is asked first."""
    try:
        maps = Path('/proc/self/maps').read_text().split()
    except OSError:
        return None
    libs = {p for p in maps if 'openblas' in p.lower() and '.so' in p}
    for lib in sorted(libs, key=lambda p: ('/numpy.libs/' not in p, p)):
        try:
            so = ctypes.CDLL(lib)
        except OSError:
            continue
        for name in CORENAME_SYMBOLS:
            fn = getattr(so, name, None)
            if fn is not None:
                fn.restype = ctypes.c_char_p
                return fn().decode()
    return None


def blas() -> dict[str, Any]:
    """numpy's BLAS: name and version (as built) and the core in use here."""
    import numpy as np

    built = np.show_config(mode='dicts').get('Build Dependencies', {}).get('blas', {})
    return {'name': built.get('name'), 'version': built.get('version'), 'core': blas_core()}


def glibc() -> Optional[str]:
    """glibc's version, e.g. ``2.36``; None for another C library."""
    name, version = platform.libc_ver()
    return version if name == 'glibc' and version else None


def platform_record() -> dict[str, Any]:
    """This machine's record (module docstring); keys: machine, python, cpu, numpy, blas,
    glibc."""
    return {'machine': platform.machine(), 'python': sys.version.split()[0], 'cpu': cpu(),
            'numpy': numpy_simd(), 'blas': blas(), 'glibc': glibc()}


def platform_metadata(record: Optional[Mapping[str, Any]] = None) -> dict[str, str]:
    """The ``tether_hil.platform`` metadata record: key -> JSON (this machine's: default)."""
    record = platform_record() if record is None else record
    return {key: json.dumps(value, sort_keys=True) for key, value in record.items()}


def platform_line(record: Optional[Mapping[str, Any]]) -> str:
    """A short description: CPU model, BLAS core, numpy, glibc ('not recorded': None)."""
    if record is None:
        return NOT_RECORDED

    def get(section: str, key: str) -> Any:
        value = record.get(section)
        return value.get(key) if isinstance(value, Mapping) else None

    return (f'{get("cpu", "model") or "CPU ?"}, BLAS {get("blas", "core") or "?"}, '
            f'numpy {get("numpy", "version") or "?"}, glibc {record.get("glibc") or "?"}')
