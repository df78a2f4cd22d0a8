"""Compiled libraries found by a description of the model, before any graph is built.

:func:`build_library` caches the compiled C by the hash of the generated source, so it
must first derive the graph (seconds to tens of seconds for a 3-D chain: the Lie
derivatives of the law) and generate the C. :func:`model_library` puts a cache in front
of it, keyed by :func:`model_key`: the *description* of what is compiled (the caller's
parts: mechanism, plant and controller data by ``repr``; the bytes of the files they read,
e.g. URDFs; closedchain's version and a digest of its own source, the generating code), the
backend, the flags, the compiler and (for -march=native) the CPU. Under that key it keeps

* ``<key>.json``: the compiled library's :meth:`Library.handle` (a later process loads the
  shared library directly: no derivation, no code generation); and
* ``<key>.casadi``: the functions serialized by CasADi (``FileSerializer``), for the VM
  backend and where the library file is gone (no derivation; code generation and the
  compile, or its cache, again).

The returned :class:`Library`'s ``model_cache`` says which was used: "library", "graph"
or "miss" (derived now). A changed URDF byte, mass, option or source line changes the
key; stale entries are never read, only left (delete the cache folder to reclaim them).
A part without a value ``repr`` (a callable trajectory, any object printed by its memory
address) cannot be described: :func:`model_key` is None for it and nothing is cached by
model (the address of one process may be another's object). The entries are written
whole (:func:`~closedchain._files.store_atomic`); a cache that cannot be written, or an
entry that cannot be read, only costs the derivation again.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import os
import re
import sys
from importlib import resources
from pathlib import Path
from typing import Callable, Sequence

import casadi as ca
import numpy as np

from ..._files import store_atomic
from ._codegen import (
    Library,
    _compiler,
    _compiler_identity,
    _cpu_identity,
    _flags,
    build_library,
    cache_dir,
    load_library,
)
from ._wrapper import Scan

__all__ = ["model_key", "model_library", "source_digest"]


@functools.cache
def source_digest() -> str:
    """sha256 (hex) of closedchain's version and every ``.py`` file of the installed package
    (relative path and bytes): the version of the code that generates the graphs."""
    from ... import __version__

    digest = hashlib.sha256(__version__.encode())
    root = resources.files("closedchain")
    for path in sorted(Path(str(root)).rglob("*.py")):
        digest.update(str(path.relative_to(str(root))).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


# An object printed by its memory address (a function: "<function f at 0x7f...>"): no description.
_ADDRESS = re.compile(r" at 0x[0-9a-fA-F]+")


def model_key(*parts, files: Sequence[str | os.PathLike] = ()) -> str | None:
    """A key (hex, 24 characters) of what a compiled library is made from: ``repr`` of each
    part (frozen dataclasses of numbers print every value that enters the graph), the bytes
    of each file in ``files`` (a missing file hashes as its name) and :func:`source_digest`;
    None where a part's ``repr`` holds a memory address (a callable, an object without a
    value ``repr``): then nothing may be cached by it.

    Parameters
    ----------
    parts : object
        What the library is made of (by ``repr``).
    files : sequence of str or path
        Files whose bytes enter (URDFs).

    Returns
    -------
    str or None
        24 hex characters, or None.
    """
    digest = hashlib.sha256(source_digest().encode())
    for part in parts:
        text = repr(part)
        if _ADDRESS.search(text):
            return None
        digest.update(text.encode())
    for name in files:
        digest.update(str(name).encode())
        try:
            digest.update(Path(name).read_bytes())
        except OSError:
            digest.update(b"<missing>")
    return digest.hexdigest()[:24]


_BY_KEY: dict[str, Library] = {}


def _scan_of(entry) -> Scan:
    return Scan(*entry) if isinstance(entry, (list, tuple)) else entry


def model_library(
    key: str | None,
    build: Callable[[], Sequence[ca.Function]],
    *,
    scans: Sequence[Scan] = (),
    backend: str = "auto",
    flags: Sequence[str] | None = None,
    directory: str | os.PathLike | None = None,
) -> Library:
    """The library of the functions ``build()`` makes, found by ``key`` (:func:`model_key`)
    where a process of this installation built it before (module docstring); otherwise
    ``build()`` runs and :func:`build_library` compiles (backend, flags, scans, directory:
    as there). A None ``key`` (a part with no description) always builds.

    Parameters
    ----------
    key : str or None
        :func:`model_key` of what ``build`` makes.
    build : callable
        ``build() -> functions``, called only on a miss.
    scans : sequence of Scan
    backend : str
        "auto", "c" or "vm".
    flags : sequence of str, optional
    directory : str or path, optional
        The cache folder (its ``models`` subfolder holds the keys).

    Returns
    -------
    Library
        Its ``model_cache`` "library", "graph" or "miss".
    """
    if key is None:
        built = build_library(list(build()), backend=backend, flags=flags, directory=directory, scans=scans)
        return dataclasses.replace(built, model_cache="miss")
    flags = tuple(flags) if flags is not None else _flags()
    compiler = _compiler() or ""
    full = hashlib.sha256(
        "\n".join(
            [
                key,
                sys.version,  # the extension module's ABI, as build_library's key
                np.__version__,
                ca.CasadiMeta.version(),
                backend,
                " ".join(flags),
                compiler,
                _compiler_identity(compiler) if compiler else "",
                _cpu_identity() if any("native" in f for f in flags) else "",
            ]
        ).encode()
    ).hexdigest()[:24]
    folder = (Path(directory) if directory is not None else cache_dir()) / "models"
    if full in _BY_KEY:
        return _BY_KEY[full]
    handle_path, graph_path = folder / f"{full}.json", folder / f"{full}.casadi"
    library = None
    if backend != "vm" and handle_path.exists():
        try:
            entry = json.loads(handle_path.read_text())
            loaded = load_library(
                (
                    entry["path"],
                    tuple(entry["functions"]),
                    tuple(_scan_of(s) for s in entry["scans"]),
                    tuple(entry["flags"]),
                )
            )
        except Exception:  # noqa: BLE001 - a damaged or foreign entry: built again
            loaded = None
        if loaded is not None:
            library = dataclasses.replace(loaded, model_cache="library", compile_seconds=0.0)
    if library is None:
        source = "miss"
        if graph_path.exists():
            try:
                functions = ca.FileDeserializer(str(graph_path)).unpack()
                source = "graph"
            except RuntimeError:
                functions = None
        if source == "miss":
            functions = list(build())

            def write(path: Path) -> None:
                serializer = ca.FileSerializer(str(path))
                serializer.pack(list(functions))
                del serializer  # flushes and closes the file

            store_atomic(graph_path, write)
        library = build_library(functions, backend=backend, flags=flags, directory=directory, scans=scans)
        library = dataclasses.replace(library, model_cache=source)
        handle = library.handle()
        if handle is not None:
            path, names, scan_list, used = handle
            text = json.dumps(
                {
                    "path": path,
                    "functions": list(names),
                    "scans": [[s.name, s.function, s.keep] for s in scan_list],
                    "flags": list(used),
                }
            )
            store_atomic(handle_path, lambda p: p.write_text(text))
    if len(_BY_KEY) >= 32:
        _BY_KEY.clear()
    _BY_KEY[full] = library
    return library
