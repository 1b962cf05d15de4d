"""The result table of a study: the row every master returns for a run (``ROW_COLUMNS``), the
pyarrow table sorted by run id with the study's definition in its metadata, and its Parquet /
CSV files."""

from __future__ import annotations

import json
import math
from pathlib import Path

from .fmus import StudyFmus
from .language import Study

METRICS = ["rms_e1", "max_e1", "rms_e2", "max_e2", "rms_e", "rms_u1", "rms_u2", "runaway_u1", "runaway_u2"]
STATUS_COLUMNS = ["status", "diverged", "t_stop", "error", "fmu_log"]
# What a master returns for each run: ``{"run_id": ..., **{c: ... for c in ROW_COLUMNS}}``.
ROW_COLUMNS = METRICS + STATUS_COLUMNS


def failed_row(run_id: int, exc: BaseException) -> dict:
    """The row of a run whose task itself failed (e.g. its worker died)."""
    row = {"run_id": run_id, **{m: math.nan for m in METRICS}}
    row.update(status="error", diverged=False, t_stop=0.0, error=f"task failed: {type(exc).__name__}: {exc}", fmu_log="")
    return row


def make_table(study: Study, fmus: StudyFmus, runs: list[dict], rows: dict[int, dict]):
    import pyarrow as pa

    names = list(study.grid) + list(study.random)
    cols: dict[str, list] = {"run_id": [], "example": [], "sample": [], "noise_seed": []}
    cols.update({n: [] for n in names})
    cols.update({m: [] for m in ROW_COLUMNS})
    for spec in sorted(runs, key=lambda r: r["run_id"]):
        row = rows.get(spec["run_id"]) or failed_row(spec["run_id"], RuntimeError("no result"))
        cols["run_id"].append(spec["run_id"])
        cols["example"].append(study.example)
        cols["sample"].append(spec["sample"])
        cols["noise_seed"].append(spec["noise_seed"])
        for n in names:
            cols[n].append(spec["params"][n])
        for m in ROW_COLUMNS:
            cols[m].append(row[m])
    types = {"run_id": pa.int64(), "example": pa.string(), "sample": pa.int64(), "noise_seed": pa.int64(),
             "status": pa.string(), "diverged": pa.bool_(), "t_stop": pa.float64(), "error": pa.string(), "fmu_log": pa.string()}
    for n in names:
        target, var = fmus.resolve(n)
        types[n] = pa.int64() if fmus.params[target][var][0] == "Integer" else pa.float64()
    for m in METRICS:
        types[m] = pa.float64()
    table = pa.table({k: pa.array(v, type=types[k]) for k, v in cols.items()})
    nominal = study.bases(fmus)[2]
    meta = {"study": study.to_mapping(), "nominal": nominal, "t_end": study.horizon[0], "h": study.horizon[1],
            "fmus": {k: b.sha256 for k, b in fmus.blobs.items()}, "types": {f.name: str(f.type) for f in table.schema}}
    return table.replace_schema_metadata({"modelfree.study": json.dumps(meta, sort_keys=True)})


def study_meta(table) -> dict:
    raw = (table.schema.metadata or {}).get(b"modelfree.study")
    return json.loads(raw) if raw else {}


def write_table(table, path: Path | str) -> Path:
    """Parquet for ``.parquet``, else CSV (the study definition goes in ``<path>.study.json``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".parquet":
        import pyarrow.parquet as pq

        pq.write_table(table, path)
    else:
        import pyarrow.csv as pcsv

        pcsv.write_csv(table, path)
        meta = study_meta(table)
        if meta:
            Path(str(path) + ".study.json").write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
    return path


def read_table(path: Path | str):
    path = Path(path)
    if path.suffix.lower() == ".parquet":
        import pyarrow.parquet as pq

        return pq.read_table(path)
    import pyarrow as pa
    import pyarrow.csv as pcsv

    side = Path(str(path) + ".study.json")
    meta = json.loads(side.read_text()) if side.exists() else {}
    types = {c: pa.string() for c in ("example", "status", "error", "fmu_log")}
    types.update({c: pa.type_for_alias(t) for c, t in meta.get("types", {}).items()})
    table = pcsv.read_csv(path, convert_options=pcsv.ConvertOptions(column_types=types, strings_can_be_null=False, null_values=[]))
    if meta:
        table = table.replace_schema_metadata({"modelfree.study": json.dumps(meta, sort_keys=True)})
    return table


def summary(table) -> dict:
    status = table.column("status").to_pylist()
    return {s: status.count(s) for s in ("ok", "diverged", "error")}
