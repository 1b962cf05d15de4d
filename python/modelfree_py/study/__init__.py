"""Studies at scale: parameter sweeps and Monte Carlo samples of the closed loop (controller FMU +
plant FMU, ``closed_loop.run``), run on a Dask cluster, results in one table.

A study is a set of runs: the cartesian product of

* a grid over any FMU parameters (controller or plant, by variable name, e.g. ``alpha[1,1]``),
* a random sample of ``samples`` draws over other parameters (e.g. ``mu1=uniform(-20%,20%)``:
  a value ending in ``%`` is a perturbation relative to the nominal value), and
* the plant's noise seeds (``noise_seed``).

Each run gets a run id (its index in that product: grid points outermost, then the sample index,
then the seed), and the table, sorted by run id, has the parameters of each run and its metrics:
RMS and maximum tracking error per channel (against the controller's reference ``y_ref_used``
and the plant's noise-free ``y_true``), RMS control effort, ``runaway_u1``/``runaway_u2`` (1 if the
controller's runaway diagnostic ``u_runaway[i]`` was set during the run, else 0), ``status`` (ok / diverged / error),
``diverged``, ``error`` (the exception and the FMU's own error messages) and ``fmu_log`` (the
FMU's other messages, e.g. the controller's stability-margin warnings). Nothing in the table
depends on where or when a run ran, so a study re-run with the same definition (random-sample
seed included) reproduces the table exactly, serially or on any cluster.

The FMUs travel with the job: their bytes are scattered to the workers, and each worker process
writes them once to a temporary directory of its own. The runs are simulated by the Rust master
(``--master rust``, the default: ``modelfree simulate --batch``, a batch of runs per Dask task in
one process that loads the FMUs once) or by the fmpy master loop (``--master fmpy``, one run per
task); both give the same table (the same numbers to the last bit, error texts aside).

    python -m modelfree_py.study --example linear --grid 'alpha[1,1]=5,10,20' \\
        --grid 'window[1]=0.05,0.1,0.2' --seeds 3 --out out/study/sweep.parquet \\
        --map 'window[1]' 'alpha[1,1]'
    python -m modelfree_py.study --example tanks --random 'mu1=uniform(-20%,20%)' \\
        --samples 200 --seed 1 --out out/study/mc.parquet --hist
    python -m modelfree_py.study --study study.toml [--scheduler tcp://HOST:8786 | --serial]
    python -m modelfree_py.study --from out/study/sweep.parquet --map 'window[1]' 'alpha[1,1]'

A study file (TOML or JSON) has the same fields as the options::

    example = "linear"          # or "tanks"
    t_end = 20.0                # optional, default: the example's horizon (h likewise)
    seeds = 3                   # noise seeds 1..3; or a list [4, 5, 6]
    seed = 0                    # seed of the random sample
    samples = 200
    [set]                       # fixed values, e.g. noise_std = 0.0, "Kp[1]" = 3.0
    [grid]
    "alpha[1,1]" = [5, 10, 20]  # or "linspace(5, 20, 4)", "geomspace(...)", ["-20%", "0%"]
    [random]
    mu1 = "uniform(-20%, 20%)"  # uniform(a,b), loguniform(a,b), normal(mean,std), choice(v,...)
"""

# One module for each part: language (the study mini-language and Study), fmus (the FMUs shipped
# to the workers), execution (the masters that simulate runs, and the serial / Dask dispatch),
# table (the result table and its files), plots, and cli (whose --help shows the doc above).
from .cli import build_study, main, parser
from .execution import FMPY, MASTERS, FmpyMaster, Master, RustMaster, default_modelfree, default_workers, execute, result_row, run_study
from .fmus import FmuBlob, StudyFmus, local_fmu, local_fmu_dir
from .language import (ALIASES, DISTRIBUTIONS, EXAMPLES, Distribution, Study, StudyError, Value, parse_grid_values,
                       parse_seeds, parse_value)
from .table import METRICS, ROW_COLUMNS, STATUS_COLUMNS, failed_row, make_table, read_table, study_meta, summary, write_table

__all__ = [
    "ALIASES", "DISTRIBUTIONS", "EXAMPLES", "FMPY", "MASTERS", "METRICS", "RustMaster", "default_modelfree", "result_row", "ROW_COLUMNS", "STATUS_COLUMNS", "Distribution", "FmpyMaster",
    "FmuBlob", "Master", "Study", "StudyError", "StudyFmus", "Value", "build_study", "default_workers", "execute",
    "failed_row", "local_fmu", "local_fmu_dir", "main", "make_table", "parse_grid_values", "parse_seeds", "parse_value", "parser",
    "read_table", "run_study", "study_meta", "summary", "write_table",
]
