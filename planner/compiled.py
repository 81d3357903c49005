"""CasADi SX Functions compiled to machine code, for the ones Python calls in a loop (the face IK's step).

CasADi evaluates an SX Function in its virtual machine, one instruction at a time. The face IK's
step (:func:`planner.seeds.face_ik_step`, 1700-2100 instructions on the built-in robots) costs 10-17 us
there, and is called once per Levenberg-Marquardt iteration: thousands of times in a plan that runs the
branch search. :func:`compiled` turns such a Function into C with CasADi's code generator, compiles it
with the machine's C compiler and loads it back (``casadi.external``): 2-4 us per call
(``python -m planner.benchmarks.kinematics`` times both, interleaved).

**The same numbers, bit for bit.** The generated C performs the virtual machine's scalar operations in
its order. Compiled without fused multiply-adds (``-ffp-contract=off``) and without fast-math, each one is
the same IEEE operation, and ``sin``, ``cos`` and ``sqrt`` come from the same C library. :func:`compiled`
checks it on every build: the compiled Function must reproduce the virtual machine's outputs bit for bit
on :data:`CHECK_INPUTS` random inputs, or the virtual machine's Function is kept (with a warning). So a
plan is the same with a compiler or without one.

**Cache.** The shared library is kept in a cache folder, named by a hash of its C source, the compiler
and the flags: a later process, or a later model of the same kinematics, loads it in about 1 ms instead of
compiling it again (0.5 s).

**Settings** (environment variables, read at each build):

- ``PALMGRASP_COMPILE``: ``1`` (the default) compiles where a C compiler is found; ``0`` keeps CasADi's
  virtual machine.
- ``PALMGRASP_CACHE_DIR``: the cache folder (default ``$XDG_CACHE_HOME/palmgrasp``, else
  ``~/.cache/palmgrasp``).
- ``CC``: the compiler (default: the first of ``cc``, ``gcc`` and ``clang`` on the ``PATH``).

Without a compiler, or where compiling fails, the planner runs as before on the virtual machine (the
reason is logged: INFO for no compiler, WARNING for a failure).
"""

from __future__ import annotations

import hashlib
import logging
import os
import shlex
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

from .exceptions import InputError

__all__ = ["CHECK_INPUTS", "FLAGS", "cache_dir", "compiled", "compiled_library", "compiler", "enabled"]

logger = logging.getLogger(__name__)

FLAGS = ("-O1", "-ffp-contract=off", "-fPIC", "-shared")
"""The compiler's flags: no fused multiply-adds (the virtual machine rounds each product); ``-O1``, as fast
as ``-O2`` on the face IK's step (3.6 against 3.6 us on dual_ur5) and quicker to compile (0.46 against
0.57 s; a one-off)."""

CHECK_INPUTS = 16
"""Random inputs on which a compiled Function must reproduce the virtual machine bit for bit."""

_COMPILERS = ("cc", "gcc", "clang")


def enabled() -> bool:
    """Whether ``PALMGRASP_COMPILE`` allows compiling (unset: yes).

    Raises:
        InputError: It is set to anything but ``0`` or ``1``.
    """
    value = os.environ.get("PALMGRASP_COMPILE", "1").strip()
    if value not in ("0", "1"):
        raise InputError("PALMGRASP_COMPILE", f"{value!r} is not allowed: 1 (compile the face IK's step where a C "
                                              "compiler is found, the default) or 0 (CasADi's virtual machine)")
    return value == "1"


def compiler() -> list[str] | None:
    """The C compiler's command: ``$CC`` if set (split like a shell would), else the first of
    ``cc``, ``gcc`` and ``clang`` found on the ``PATH``; None if there is none."""
    if os.environ.get("CC", "").strip():
        command = shlex.split(os.environ["CC"])
        return command if shutil.which(command[0]) else None
    for name in _COMPILERS:
        path = shutil.which(name)
        if path:
            return [path]
    return None


def cache_dir() -> Path:
    """The folder of the compiled libraries (module docstring)."""
    if os.environ.get("PALMGRASP_CACHE_DIR"):
        return Path(os.environ["PALMGRASP_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "palmgrasp"


def compiled(function: ca.Function) -> ca.Function:
    """``function`` compiled to machine code (module docstring), or ``function`` itself where compiling is
    off, no compiler is found, compiling fails, or the compiled code does not reproduce it bit for bit.

    Args:
        function: An SX Function whose name is a C identifier.

    Raises:
        InputError: ``PALMGRASP_COMPILE`` is malformed.
    """
    return compiled_library(function)[0]


def compiled_library(function: ca.Function, extra_source: str = "") -> tuple[ca.Function, Path | None]:
    """:func:`compiled`, and the shared library it loaded (None where ``function`` itself is returned).

    ``extra_source``: C code compiled into the same library after the generated code, with the same flags, which
    may call the generated function by its name (``function.name()``, with the generated ``_work`` function's
    sizes): a loop in C around it (:func:`planner.seeds.face_ik_step`'s), loaded from the library with
    :mod:`ctypes`.
    """
    if not enabled():
        return function, None
    command = compiler()
    if command is None:
        logger.info("no C compiler found (cc, gcc, clang or $CC): %s runs in CasADi's virtual machine",
                    function.name())
        return function, None
    try:
        library = _library(function, command, extra_source)
        out = ca.external(function.name(), str(library))
    except (OSError, RuntimeError, subprocess.SubprocessError) as e:
        logger.warning("could not compile %s (%s): it runs in CasADi's virtual machine (set PALMGRASP_CACHE_DIR to a "
                       "writable folder, CC to another compiler, or PALMGRASP_COMPILE=0)", function.name(),
                       _first_line(e))
        return function, None
    if not same_numbers(function, out):
        logger.warning("the compiled %s differs from CasADi's virtual machine (compiler %s): the virtual machine "
                       "is used", function.name(), command[0])
        return function, None
    return out, library


def same_numbers(reference: ca.Function, candidate: ca.Function, count: int = CHECK_INPUTS) -> bool:
    """Whether ``candidate`` gives ``reference``'s outputs bit for bit (a NaN where it gives a NaN) on ``count``
    random inputs (a fixed seed; each input's entries normal, at scales from 1e-3 to 10)."""
    rng = np.random.default_rng(0xC0DE)
    for _ in range(count):
        args = [rng.normal(size=reference.sparsity_in(k).shape) * rng.choice([1e-3, 1.0, 10.0])
                for k in range(reference.n_in())]
        for a, b in zip(reference.call(args), candidate.call(args), strict=True):
            a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
            nan = np.isnan(a)
            if a.shape != b.shape or not np.array_equal(nan, np.isnan(b)) or a[~nan].tobytes() != b[~nan].tobytes():
                return False
    return True


def _library(function: ca.Function, command: list[str], extra_source: str = "") -> Path:
    """The shared library of ``function``'s generated C (and ``extra_source`` after it), from the cache or
    compiled into it."""
    generator = ca.CodeGenerator(f"{function.name()}.c")
    generator.add(function)
    source = generator.dump() + extra_source
    key = hashlib.sha256("\0".join([source, *command, *FLAGS, ca.__version__]).encode()).hexdigest()[:20]
    folder = cache_dir()
    library = folder / f"{function.name()}-{key}.so"
    if library.exists():
        return library
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=folder, prefix=".build-") as build:
        c_file = Path(build) / f"{function.name()}.c"
        c_file.write_text(source)
        built = Path(build) / library.name
        subprocess.run([*command, *FLAGS, str(c_file), "-o", str(built), "-lm"], check=True, capture_output=True,
                       timeout=120)
        os.replace(built, library)  # atomic: a process loading it never sees half a file
    return library


def _first_line(error: BaseException) -> str:
    stderr = getattr(error, "stderr", None)
    text = stderr.decode(errors="replace") if isinstance(stderr, bytes) and stderr.strip() else str(error)
    return text.strip().splitlines()[0] if text.strip() else type(error).__name__
