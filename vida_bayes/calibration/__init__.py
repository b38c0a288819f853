"""Simulation-based calibration (Talts et al. 2018) of a model card: ``vida calibrate``.

Draw every sampled parameter from the card's prior, simulate with the
time-domain simulator (:func:`vida_bayes.simulate.simulate_oscillator`, not
the likelihood run backwards), fit as ``vida fit`` does, and record the rank
of each true value among roughly independent posterior draws and whether each
central 50/80/90/95 % interval covers it.  Ranks must be uniform and the
intervals must cover at their nominal rate.

* :func:`run_calibration` — run or continue a calibration in a folder and write its report.
* :func:`run_simulation` — one simulation (pure; seeded by ``SeedSequence([seed, index])``).
* :func:`read_records` — a run folder's records (``records.jsonl.gz``), in index order.
* :func:`write_report` — the report of a run folder, from its records.
* :func:`uniformity_test`, :func:`coverage_table` — the statistics, on arrays.
"""
from ._records import (
    RECORDS_FILE,
    append_record,
    compact,
    import_json_records,
    read_records,
    records_path,
    write_records,
)
from ._report import write_report
from ._runner import run_calibration, run_config
from ._sim import (
    N_RANK_DRAWS,
    card_parameter_names,
    parameter_names,
    ranks_and_coverage,
    run_simulation,
    simulation_seeds,
)
from ._stats import LEVELS, acceptance_interval, coverage_table, summarise, uniformity_test

__all__ = [
    "LEVELS",
    "N_RANK_DRAWS",
    "RECORDS_FILE",
    "acceptance_interval",
    "append_record",
    "card_parameter_names",
    "compact",
    "coverage_table",
    "import_json_records",
    "parameter_names",
    "ranks_and_coverage",
    "read_records",
    "records_path",
    "run_calibration",
    "run_config",
    "run_simulation",
    "simulation_seeds",
    "summarise",
    "uniformity_test",
    "write_records",
    "write_report",
]
