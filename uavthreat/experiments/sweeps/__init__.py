"""Sweeps: a grid of mission evaluations run as Ray tasks or local processes (paper §7, §9).

A sweep is the product of scenarios (registered names with generator seeds, or ``.npz``
files), routing strategies (:mod:`planners.team.strategies`), team sizes m, mission thresholds k,
risk models and Monte Carlo episode counts. Each combination is one **cell**, evaluated by
:func:`run_cell` with :func:`uavthreat.experiments.strategy_eval.evaluate_strategy` (the evaluation of
``uavthreat compare``). Every cell's Monte Carlo seed is derived from the config's ``seed``
and the cell itself (not from the order or the machine it runs on), so the same config gives
the same table with Ray and locally.

The package, by job:

* :mod:`.config`: :class:`SweepConfig`, :func:`parse_config`, :func:`load_config`,
  :class:`SweepConfigError` (the file format);
* :mod:`.cells`: :class:`SweepCell`, :func:`expand_cells`, :func:`run_cell`;
* :mod:`.records`: the ``cells.jsonl`` file that makes a sweep resumable;
* :mod:`.runners`: :func:`run_sweep` (local pool or Ray, retries, failures), :func:`table_rows`.

The figure is :func:`uavthreat.experiments.figures.plot_sweep`; the command ``uavthreat sweep`` is
:mod:`uavthreat.cli.sweep`.
"""

from uavthreat.experiments.figures import plot_sweep
from uavthreat.experiments.sweeps.cells import (
    SweepCell,
    build_cell_scenario,
    derive_seed,
    expand_cells,
    run_cell,
)
from uavthreat.experiments.sweeps.records import append_record, read_records
from uavthreat.experiments.sweeps.runners import (
    DONE_STATUSES,
    FAILURES,
    FIGURE,
    RECORDS,
    TABLE,
    SweepResult,
    failure_record,
    run_sweep,
    table_rows,
)
from uavthreat.experiments.sweeps.sweep_config import (
    CONFIG_KEYS,
    DEFAULT_C,
    ScenarioSpec,
    SweepConfig,
    SweepConfigError,
    load_config,
    parse_config,
)

__all__ = [
    "CONFIG_KEYS",
    "DEFAULT_C",
    "DONE_STATUSES",
    "FAILURES",
    "FIGURE",
    "RECORDS",
    "TABLE",
    "ScenarioSpec",
    "SweepCell",
    "SweepConfig",
    "SweepConfigError",
    "SweepResult",
    "append_record",
    "build_cell_scenario",
    "derive_seed",
    "expand_cells",
    "failure_record",
    "load_config",
    "parse_config",
    "plot_sweep",
    "read_records",
    "run_cell",
    "run_sweep",
    "table_rows",
]
