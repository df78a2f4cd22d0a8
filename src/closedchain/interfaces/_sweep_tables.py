"""The sweep's per-run tables (private: :mod:`.sweep_cli` is the API and re-exports
:func:`write_csv`, :func:`write_parquet` and :data:`TABLE_FORMATS`) and the JSON cleaner
of its summary."""

from __future__ import annotations

import csv
import math
from pathlib import Path

from ..errors import MissingDependencyError

__all__ = ["TABLE_FORMATS", "write_csv", "write_parquet"]

TABLE_FORMATS = ("csv", "parquet")
#: Columns of the per-run table that are not float64 (SI units, see ``columns``).
_INTEGER_COLUMNS = ("run", "samples")
_TEXT_COLUMNS = ("status", "criterion", "message")


def write_csv(path: Path, rows: list[dict], names: dict) -> None:
    """sweep.csv: the columns ``names`` (:func:`~closedchain.analysis.sweep.columns`); floats
    with repr precision. A value a run does not have (the failure time of a success, metrics
    of a run that failed early) is an empty cell, never a NaN.

    Parameters
    ----------
    path : Path
        The file written.
    rows : list of dict
        :func:`~closedchain.analysis.sweep.run_sweep`'s rows.
    names : dict
        ``{column: meaning}``, in order.
    """
    with Path(path).open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(names))
        writer.writeheader()
        for row in rows:
            writer.writerow(
                {k: ("" if v != v else repr(v)) if isinstance(v, float) else v for k, v in row.items()}
            )


def _pyarrow():
    try:
        import pyarrow
        import pyarrow.parquet
    except ImportError:
        raise MissingDependencyError(
            "--table parquet: pyarrow is not installed: pip install 'closedchain[parquet]'"
        ) from None
    return pyarrow


def write_parquet(path: Path, rows: list[dict], names: dict) -> None:
    """sweep.parquet: the columns ``names``, int64 (run, samples), string (status,
    criterion, message) or float64 (SI units); null where sweep.csv has an empty cell, never
    NaN. Each field's metadata holds its description (meaning and unit).

    Parameters
    ----------
    path : Path
        The file written.
    rows : list of dict
        :func:`~closedchain.analysis.sweep.run_sweep`'s rows.
    names : dict
        ``{column: meaning}``, in order.

    Raises
    ------
    MissingDependencyError
        pyarrow is not installed.
    """
    pa = _pyarrow()
    fields, arrays = [], []
    for name, meaning in names.items():
        kind = (
            pa.int64() if name in _INTEGER_COLUMNS else pa.string() if name in _TEXT_COLUMNS else pa.float64()
        )
        values = [row[name] for row in rows]
        if kind == pa.float64():
            values = [None if value != value else float(value) for value in values]
        fields.append(pa.field(name, kind, metadata={"description": meaning}))
        arrays.append(pa.array(values, type=kind))
    pa.parquet.write_table(pa.Table.from_arrays(arrays, schema=pa.schema(fields)), str(path))


def _json_ready(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_ready(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_json_ready(v) for v in value]
    return value
