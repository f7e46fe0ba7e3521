"""A sweep's folder: the spec it runs and its results, streamed to Parquet as they finish.

Layout: ``sweep.json`` (the validated spec and its digest), ``results/part-NNNNNN.parquet``
(rows in the order they finished, each part written whole and renamed into place, so an
interrupted sweep leaves only whole parts) and, after the report, ``report.json`` and the
plots. A sweep resumed in the same folder with the same spec runs only the cases that no
part holds; another spec is refused.
"""
from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from .case import FIGURES, RUNTIME
from .spec import SweepSpec

_TYPES = {'bool': pa.bool_(), 'string': pa.string(), 'float64': pa.float64(),
          'int64': pa.int64()}


class SweepStoreError(ValueError):
    """A sweep folder that cannot be used (names the folder and what to do)."""


def schema(spec: SweepSpec) -> pa.Schema:
    """The columns of every part: case, nominal, seed, the varied fields, the choices, the
    judged figures and the runtime."""
    cols = [('case', pa.int64()), ('nominal', pa.bool_()), ('seed', pa.int64())]
    cols += [(p.name, pa.float64()) for p in spec.parameters]
    cols += [(k, pa.string()) for k, _ in spec.choices]
    cols += [(name, _TYPES[t]) for name, t in FIGURES]
    cols.append((RUNTIME, pa.float64()))
    return pa.schema(cols)


class ResultStore:
    """The results folder of one sweep (see the module doc)."""

    def __init__(self, folder: str | Path, spec: SweepSpec, flush_rows: int = 64,
                 flush_s: float = 5.0) -> None:
        self.folder = Path(folder)
        self.spec = spec
        self.schema = schema(spec)
        self.parts = self.folder / 'results'
        self._rows: list[dict[str, Any]] = []
        self._flush_rows, self._flush_s = flush_rows, flush_s
        self._last = time.monotonic()
        self._open()

    def _open(self) -> None:
        pinned = self.folder / 'sweep.json'
        digest = self.spec.digest()
        try:
            if pinned.exists():
                have = json.loads(pinned.read_text()).get('digest')
                if have != digest:
                    raise SweepStoreError(f'{self.folder} holds another sweep (spec digest '
                                          f'{str(have)[:12]}, this one {digest[:12]}); give '
                                          f'another --out, or remove the folder to start over')
            self.parts.mkdir(parents=True, exist_ok=True)
            if not pinned.exists():
                _write_atomic(pinned, json.dumps({'digest': digest,
                                                  'spec': self.spec.to_dict()}, indent=2))
        except OSError as exc:
            raise SweepStoreError(f'cannot use the sweep folder {self.folder}: '
                                  f'{exc.strerror or exc}; give another --out') from None
        for tmp in self.parts.glob('*.tmp'):       # a part cut short by an interruption
            tmp.unlink()

    def done(self) -> set[int]:
        """The case numbers that some part holds."""
        out: set[int] = set()
        for part in sorted(self.parts.glob('part-*.parquet')):
            out.update(pq.read_table(part, columns=['case']).column('case').to_pylist())
        return out

    def add(self, row: dict[str, Any]) -> None:
        """Keep one finished row; a part is written every ``flush_rows`` rows or
        ``flush_s`` seconds."""
        self._rows.append(row)
        if (len(self._rows) >= self._flush_rows
                or time.monotonic() - self._last >= self._flush_s):
            self.flush()

    def flush(self) -> None:
        """Write the kept rows as one new part (whole or not at all)."""
        self._last = time.monotonic()
        if not self._rows:
            return
        cols = {f.name: [r.get(f.name) for r in self._rows] for f in self.schema}
        table = pa.table(cols, schema=self.schema)
        n = len(list(self.parts.glob('part-*.parquet')))
        path = self.parts / f'part-{n:06d}.parquet'
        while path.exists():
            n += 1
            path = self.parts / f'part-{n:06d}.parquet'
        tmp = path.with_suffix('.tmp')
        pq.write_table(table, tmp)
        os.replace(tmp, path)
        self._rows = []


def read_results(folder: str | Path) -> pa.Table:
    """Every row of a sweep folder, by case number."""
    parts = sorted((Path(folder) / 'results').glob('part-*.parquet'))
    if not parts:
        raise SweepStoreError(f'{folder} has no results yet (results/part-*.parquet); run '
                              f'`maglev sweep SPEC --out {folder}`')
    table = pa.concat_tables(pq.read_table(p) for p in parts)
    return table.sort_by('case')


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_suffix(path.suffix + '.tmp')
    tmp.write_text(text)
    os.replace(tmp, path)
