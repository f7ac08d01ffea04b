"""The RL benchmark as a protocol: frozen suites, many seeds, aggregate scores, a leaderboard.

The package, by job:

* :mod:`.suites`: :class:`Task`, :class:`Suite`, :data:`SUITES` (``smoke``, ``v1``, ``v2``), the
  test-map checksums (:func:`maps_checksum`, :func:`verify_suite`, :func:`suite_checksums`);
* :mod:`.recipes`: the named agents (:data:`AGENTS`), :class:`GreedyPolicy`, the training
  configs of the recipes;
* :mod:`.runs`: one (agent, task, seed) run and its result file;
* :mod:`.protocol`: :func:`run_benchmark` (resume, Ray with ``address``, user policies);
* :mod:`.policy_worker`: a user policy's runs in a child process (failures, timeouts);
* :mod:`.scores`: IQM, optimality gap, stratified bootstrap, probability of improvement,
  performance profiles (a numpy implementation of rliable's algorithms);
* :mod:`.ceiling`: the clairvoyant ceiling per task and the headroom above the reference;
* :mod:`.pinned` and :mod:`.pinned_runs`: the pinned agent configs of a suite version (v2 on)
  and a run trained by them; :mod:`.intervals`: a score's interval over seeds and from the
  noise of the test episodes; :mod:`.efficiency`: sample-efficiency curves (IQM of
  normalised validation success against agent-steps, per tier);
* :mod:`.models`: trained models given to ``benchmark-rl --model``;
* :mod:`.outputs`: ``results.json``, ``statistics.json``, ``leaderboard.md``, figures;
* :mod:`.marl_eval`: the runs in InstaDeep marl-eval's JSON format, ``marl_eval.json``;
* :mod:`.animation`: a GIF per task, the best agent beside the reference.

The command is ``uavthreat benchmark-rl --suite NAME`` (:mod:`uavthreat.cli.benchmark_rl`);
the documents and the committed leaderboard are described in ``docs/leaderboard.md``.
"""

from uavthreat.rlbench.policy_worker import load_policy
from uavthreat.rlbench.protocol import BenchmarkResult, run_benchmark
from uavthreat.rlbench.recipes import AGENTS, BASELINE_AGENTS, TRAINED_AGENTS, GreedyPolicy
from uavthreat.rlbench.scores import (
    aggregate,
    iqm,
    optimality_gap,
    performance_profile,
    probability_of_improvement,
    stratified_bootstrap,
)
from uavthreat.rlbench.suites import (
    SUITES,
    Suite,
    SuiteChecksumError,
    Task,
    get_suite,
    maps_checksum,
    suite_checksums,
    verify_suite,
)

__all__ = [
    "AGENTS",
    "BASELINE_AGENTS",
    "TRAINED_AGENTS",
    "GreedyPolicy",
    "SUITES",
    "Suite",
    "SuiteChecksumError",
    "Task",
    "get_suite",
    "maps_checksum",
    "suite_checksums",
    "verify_suite",
    "BenchmarkResult",
    "load_policy",
    "run_benchmark",
    "aggregate",
    "iqm",
    "optimality_gap",
    "performance_profile",
    "probability_of_improvement",
    "stratified_bootstrap",
]
