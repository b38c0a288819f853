"""Batches of seeded tasks: one executor (this process, local processes or Dask) and one records store.

* :func:`run_tasks`, :class:`Task`, :class:`Failure` — run a batch, yield outcomes as tasks finish.
* :func:`connect_dask`, :func:`default_jobs`, :func:`check_executor_args`, :func:`describe` — choose the executor.
* :func:`append_record`, :func:`read_records`, :func:`compact` — the append-only ``records.jsonl.gz``
  that makes a batch resumable; :func:`check_run_folder`, :func:`start_run_folder` and :func:`record_outcomes` — a run folder
  and the loop that records a batch's outcomes as they finish.
"""
from .executor import Failure, Task, check_executor_args, connect_dask, default_jobs, describe, run_tasks
from .records import (RECORDS_FILE, append_record, check_run_folder, compact, read_records, record_outcomes, records_path,
                      start_run_folder, write_records)

__all__ = [
    "Failure",
    "RECORDS_FILE",
    "Task",
    "append_record",
    "check_executor_args",
    "check_run_folder",
    "compact",
    "connect_dask",
    "default_jobs",
    "describe",
    "read_records",
    "record_outcomes",
    "records_path",
    "run_tasks",
    "start_run_folder",
    "write_records",
]
