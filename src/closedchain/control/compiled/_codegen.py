"""Compilation of CasADi functions to a cached shared library, or the VM fallback."""

from __future__ import annotations

import functools
import hashlib
import importlib.machinery
import importlib.util
import os
import platform
import shlex
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import casadi as ca
import numpy as np

from ...errors import ParameterError, ShapeError
from ._inline_math import inline_min_max, inline_trigonometry
from ._vm import _scans, _vm_fast
from ._wrapper import _WRAPPER_HEAD, Scan, _binding, _wrapper_source

DEFAULT_FLAGS = ("-O2", "-march=native")
#: Flags always added: position-independent code, only the API exported (so
#: the generated helpers inline), math that never sets errno (sqrt inlines), and calls
#: between the library's own exported functions bound inside it: without
#: -fno-semantic-interposition, -O2 calls the generated ``step`` through the PLT, and in a
#: process where the library was loaded by the CPython importer alone (``load_library``)
#: that resolved to glibc's regexp ``step`` (a hang, seen on the 3-D rollout).
_BASE_FLAGS = (
    "-shared",
    "-fPIC",
    "-fvisibility=hidden",
    "-DGCC_HASCLASSVISIBILITY",
    "-fno-math-errno",
    "-fno-semantic-interposition",
)
#: Flags added AFTER the user's: the failure flags of the compiled loops test for NaN
#: and inf by comparisons, which -ffast-math (-ffinite-math-only) would fold away.
_FINAL_FLAGS = ("-fno-finite-math-only",)
BACKENDS = ("auto", "c", "vm")


class CompilationWarning(UserWarning):
    """The compiled path is unavailable (no C compiler or headers); a slower fallback is used."""


def cache_dir() -> Path:
    """Folder of compiled libraries: $CLOSEDCHAIN_CACHE_DIR, $XDG_CACHE_HOME/closedchain or
    ~/.cache/closedchain.

    Returns
    -------
    Path
        The folder (not created here).
    """
    if os.environ.get("CLOSEDCHAIN_CACHE_DIR"):
        return Path(os.environ["CLOSEDCHAIN_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "closedchain"


def _compiler() -> str | None:
    for candidate in filter(None, (os.environ.get("CC"), "cc", "gcc", "clang")):
        path = shutil.which(shlex.split(candidate)[0]) if candidate.strip() else None
        if path:
            return candidate if os.environ.get("CC") == candidate else path
    return None


@functools.cache
def _compiler_identity(compiler: str) -> str:
    try:
        return subprocess.run(
            [*shlex.split(compiler), "--version"], capture_output=True, text=True, timeout=30
        ).stdout.splitlines()[0]
    except (OSError, subprocess.SubprocessError, IndexError):
        return compiler


@functools.cache
def _cpu_identity() -> str:
    try:
        text = Path("/proc/cpuinfo").read_text()
        lines = [line for line in text.splitlines() if line.startswith(("model name", "flags"))]
        return "\n".join(dict.fromkeys(lines))
    except OSError:
        return platform.processor() or platform.machine()


def _flags() -> tuple[str, ...]:
    return (
        tuple(shlex.split(os.environ["CLOSEDCHAIN_CFLAGS"]))
        if os.environ.get("CLOSEDCHAIN_CFLAGS")
        else DEFAULT_FLAGS
    )


def compiler_info() -> dict:
    """What compiles the generated code here: {"compiler": path or None, "version": its
    first ``--version`` line, "flags": the flags used, "cpu": the CPU model name}.

    Returns
    -------
    dict
        The four entries above ("version" "none" without a compiler).
    """
    compiler = _compiler()
    cpu = (_cpu_identity().splitlines() or [""])[0].split(":")[-1].strip()
    return {
        "compiler": compiler,
        "version": _compiler_identity(compiler) if compiler else "none",
        "flags": list(_flags()),
        "cpu": cpu,
    }


@dataclass
class Library:
    """CasADi functions compiled into one shared library, or their VM fallback.

    kind: "c-extension" (CPython wrapper, fastest calls), "c" (library loaded
    with ``casadi.external`` only) or "vm" (CasADi's virtual machine).
    functions: name -> ca.Function (external or the original SX/MX one).
    fast: name -> callable taking numpy arrays and returning numpy arrays
    (outputs of several columns as (columns, rows) arrays, 1x1 outputs as float), and
    each :class:`Scan`'s name -> its runtime-length loop (see :class:`Scan`).
    path: the shared library (None for "vm"). compile_seconds: code
    generation plus compilation this time (0 when found in the cache).
    flags: compiler flags used. message: why a fallback was taken.
    cached: the library was found in the cache folder (not compiled now).
    model_cache: where :func:`~._model_cache.model_library` found it: "library" (the
    shared library by the model's key: no graph built), "graph" (the serialized functions:
    no derivation), "miss" (derived now); "" when built by :func:`build_library` alone.

    Attributes
    ----------
    kind : str
        "c-extension", "c" or "vm".
    functions : dict of str to casadi.Function
    fast : dict of str to callable
    path : Path or None
    compile_seconds : float
        s.
    flags : tuple of str
    message : str
    cached : bool
    scans : tuple of Scan
        The library's runtime-length loops.
    model_cache : str
        "library", "graph", "miss" or "".
    """

    kind: str
    functions: dict
    fast: dict
    path: Path | None = None
    compile_seconds: float = 0.0
    flags: tuple[str, ...] = ()
    message: str = ""
    cached: bool = False
    scans: tuple = ()
    model_cache: str = ""

    def handle(self) -> tuple | None:
        """A picklable reference to this compiled library (None for the VM): another
        process of the same installation loads it with :func:`load_library` without
        building any graph (the sweep's workers do).

        Returns
        -------
        tuple or None
            (path, function names, scans, flags).
        """
        if self.kind != "c-extension" or self.path is None:
            return None
        return (str(self.path), tuple(self.functions), tuple(self.scans), self.flags)


def _vm_library(functions: Sequence[ca.Function], message: str, scans: Sequence[Scan] = ()) -> Library:
    by_name = {f.name(): f for f in functions}
    return Library(
        "vm",
        by_name,
        {**{f.name(): _vm_fast(f) for f in functions}, **_scans(by_name, scans)},
        message=message,
    )


def _load_extension(module: str, path: Path):
    loader = importlib.machinery.ExtensionFileLoader(module, str(path))
    spec = importlib.util.spec_from_file_location(module, str(path), loader=loader)
    extension = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]  # a loader is given
    loader.exec_module(extension)
    extension._configure(ShapeError)
    return extension


def _compile(
    compiler: str, flags: Sequence[str], source: Path, target: Path, include: Sequence[str]
) -> subprocess.CompletedProcess:
    """Compile (the user's flags) and then link (``-shared`` alone): linked with -ffast-math,
    gcc < 13 adds crtfastmath.o, whose constructor sets flush-to-zero and denormals-are-zero
    for the WHOLE process when the library loads (1e-320 then compares equal to 0 in every
    later Python float operation)."""
    program = shlex.split(compiler)
    compiled = target.with_name(target.name + ".o")
    command = [
        *program,
        *[f for f in _BASE_FLAGS if f != "-shared"],
        *flags,
        *_FINAL_FLAGS,
        *[f"-I{path}" for path in include],
        "-c",
        str(source),
        "-o",
        str(compiled),
    ]
    process = subprocess.run(command, capture_output=True, text=True)
    if process.returncode == 0:
        process = subprocess.run(
            [*program, "-shared", "-fPIC", str(compiled), "-o", str(target), "-lm"],
            capture_output=True,
            text=True,
        )
    compiled.unlink(missing_ok=True)
    return process


_LOADED: dict[Path, Library] = {}


def load_library(handle) -> Library | None:
    """The library of a :meth:`Library.handle`, or None where its file is not on this
    machine (a remote worker: it builds its own).

    Parameters
    ----------
    handle : tuple or None
        :meth:`Library.handle`'s (path, function names, scans, flags).

    Returns
    -------
    Library or None
        Kind "c-extension", ``cached`` True.
    """
    if handle is None:
        return None
    path, names, scans, flags = handle
    path = Path(path)
    if path in _LOADED:
        return _LOADED[path]
    if not path.exists():
        return None
    loaded = _load_extension(path.stem, path)
    external = {name: ca.external(name, str(path)) for name in names}
    fast = {name: getattr(loaded, name) for name in [*names, *(scan.name for scan in scans)]}
    library = Library("c-extension", external, fast, path, 0.0, tuple(flags), "", True, tuple(scans))
    _LOADED[path] = library
    return library


def build_library(
    functions: Sequence[ca.Function],
    *,
    backend: str = "auto",
    flags: Sequence[str] | None = None,
    directory: str | os.PathLike | None = None,
    extension: bool = True,
    scans: Sequence[Scan] = (),
) -> Library:
    """Generate C for ``functions``, compile it (or reuse the cache) and load it.

    backend: "auto" (C if a compiler works, else the VM with a
    :class:`CompilationWarning`), "c" (raise if compilation fails) or "vm".
    flags: optimisation flags (default ``$CLOSEDCHAIN_CFLAGS`` or :data:`DEFAULT_FLAGS`).
    directory: cache folder (default :func:`cache_dir`).
    extension: also build the CPython wrapper (needs Python and numpy headers).
    scans: runtime-length loops over some of the functions (:class:`Scan`), in C in the
    CPython wrapper, else CasADi's ``mapaccum``/``fold`` per run length.

    Parameters
    ----------
    functions : sequence of casadi.Function
    backend : str
    flags : sequence of str, optional
    directory : str or path, optional
    extension : bool
    scans : sequence of Scan

    Returns
    -------
    Library
        Kind "c-extension", "c" or "vm" (:attr:`Library.message` says why a fallback).

    Raises
    ------
    ParameterError
        An unknown backend.
    RuntimeError
        backend "c" without a compiler or with a failed compilation.
    """
    if backend not in BACKENDS:
        raise ParameterError(f"backend = {backend!r}: expected one of {', '.join(BACKENDS)}")
    functions, scans = list(functions), tuple(scans)
    if backend == "vm":
        return _vm_library(functions, "backend='vm' requested", scans)
    compiler = _compiler()
    if compiler is None:
        message = (
            "no C compiler found ($CC, cc, gcc, clang): the compiled control law and "
            "closed loop run on CasADi's virtual machine instead (same numbers, ~10x "
            "slower); install gcc to compile them"
        )
        if backend == "c":
            raise RuntimeError(message)
        warnings.warn(message, CompilationWarning, stacklevel=2)
        return _vm_library(functions, message, scans)
    flags = tuple(flags) if flags is not None else _flags()
    started = time.perf_counter()
    generator = ca.CodeGenerator("closedchain_generated", {"with_header": False})
    for function in functions:
        generator.add(function)
    generated = inline_trigonometry(inline_min_max(generator.dump()))
    bindings = [_binding(function) for function in functions]
    wrapper = _WRAPPER_HEAD + _wrapper_source(bindings, "_closedchain_MODULE", scans)
    identity = "\n".join(
        [
            generated,
            wrapper,
            compiler,
            _compiler_identity(compiler),
            " ".join(flags),
            " ".join(_BASE_FLAGS + _FINAL_FLAGS) + " link-apart",
            sys.version,
            np.__version__,
            _cpu_identity() if any("native" in flag for flag in flags) else "",
        ]
    )
    digest = hashlib.sha256(identity.encode()).hexdigest()[:20]
    module = f"_closedchain_{digest}"
    folder = Path(directory) if directory is not None else cache_dir()
    folder.mkdir(parents=True, exist_ok=True)
    attempts = []
    if extension:
        include = [sysconfig.get_paths()["include"], np.get_include()]
        source = _WRAPPER_HEAD + generated + _wrapper_source(bindings, module, scans)
        attempts.append(("c-extension", folder / f"{module}.so", source, include))
    attempts.append(("c", folder / f"{module}_plain.so", generated, []))
    errors = []
    for kind, target, source, include in attempts:
        cached = target.exists()
        if target in _LOADED:
            return _LOADED[target]
        if not cached:
            with tempfile.TemporaryDirectory(dir=folder) as scratch:
                source_path = Path(scratch) / f"{module}.c"
                source_path.write_text(source)
                partial = Path(scratch) / target.name
                process = _compile(compiler, flags, source_path, partial, include)
                if process.returncode != 0:
                    errors.append(f"{kind}: {process.stderr.strip()[-600:]}")
                    continue
                os.replace(partial, target)  # atomic: concurrent builders agree
                shutil.copyfile(source_path, target.with_suffix(".c"))
        elapsed = 0.0 if cached else time.perf_counter() - started
        external = {f.name(): ca.external(f.name(), str(target)) for f in functions}
        if kind == "c-extension":
            loaded = _load_extension(module, target)
            fast = {name: getattr(loaded, name) for name in [*external, *(scan.name for scan in scans)]}
        else:
            fast = {**{name: _vm_fast(f) for name, f in external.items()}, **_scans(external, scans)}
        library = Library(kind, external, fast, target, elapsed, flags, "; ".join(errors), cached, scans)
        if errors and kind == "c":
            warnings.warn(
                "the CPython wrapper did not compile (Python or numpy headers "
                "missing?); calls go through casadi.external (slower): " + errors[-1],
                CompilationWarning,
                stacklevel=2,
            )
        _LOADED[target] = library
        return library
    message = "compilation failed: " + " | ".join(errors)
    if backend == "c":
        raise RuntimeError(message)
    warnings.warn(message + "; using CasADi's virtual machine", CompilationWarning, stacklevel=2)
    return _vm_library(functions, message, scans)
