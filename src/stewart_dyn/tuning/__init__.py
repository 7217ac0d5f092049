r"""GA tuning of the SMCSPO design (Sec. 3.2, Fig. 5, Eqs. 18-20), one package:

* :mod:`.settings`: :class:`TuningSettings`, validated, TOML;
* :mod:`.fitness`: the fitness of Eqs. 19-20 (or the true-error objective) of a whole
  population in one compiled batch, locally or on dask;
* :mod:`.runner`: the pymoo GA with checkpoints and resume, outputs;
* :mod:`.grid`: the GA's design grid; each distinct design simulated once;
* :mod:`.convergence`: the GA's convergence figure;
* :mod:`.command`: ``stewart-dyn tune``;
* :mod:`.checkpoint`: data-only checkpoints (JSON + npz);
* :mod:`.landscape`: the fitness over a dense :math:`\lambda_d` grid, scipy's optimum;
* :mod:`.pareto`: NSGA-II over the design variables, two objectives.

May import: core, hydraulics, model, sim, viz, control, identification, scenario.
"""

from typing import TYPE_CHECKING

from ..core.lazy import lazy_exports

if TYPE_CHECKING:  # imported on first use (core.lazy): start-up time of the CLI
    from .fitness import STATUS, DaskFitness, Evaluation, RolloutFitness, fitness_values, sliding_error, split_population
    from .convergence import PAPER_LAMBDAS, plot_convergence
    from .runner import (CHECKPOINT_FORMAT, CHECKPOINT_NAME, GenerationRecord, TuningResult,
                         load_checkpoint, reproduce_stage, resume_conflict, run_tuning,
                         save_checkpoint, settings_from_scenario, write_outputs)
    from .arguments import PAPER_GA
    from .command import main
    from .settings import TuningSettings

__all__ = ["STATUS", "CHECKPOINT_FORMAT", "CHECKPOINT_NAME", "PAPER_GA", "PAPER_LAMBDAS", "DaskFitness",
           "Evaluation", "GenerationRecord", "RolloutFitness", "TuningResult", "TuningSettings",
           "fitness_values", "load_checkpoint", "main", "plot_convergence", "reproduce_stage",
           "resume_conflict", "run_tuning", "save_checkpoint", "settings_from_scenario", "sliding_error",
           "split_population", "write_outputs"]
if not TYPE_CHECKING:  # a type checker sees the imports above, and flags a name not among them
    __getattr__, __dir__ = lazy_exports(__name__, __file__)
