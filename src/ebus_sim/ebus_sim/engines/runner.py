"""`run_scenario`: one scenario through the node graph (recorded to MCAP) or the batch engine."""

from __future__ import annotations

import os
from collections.abc import Mapping
from contextlib import ExitStack, nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ebus_sim.config.scenario import STRATEGIES, Scenario, load


@dataclass
class RunOutcome:
    scenario: Scenario
    strategy: str
    metrics: dict[str, Any]
    mcap: Path | None
    wall_s: float
    sim_s: float
    engine: str
    mode: str
    processes: bool
    series: Any = None  # analysis.series.RunSeries of the run
    #: what the nodes announced: graph runs, each node's last /diagnostics in the recording;
    #: batch runs, the ECUs' counters at the end of the run (analysis.diagnostics)
    diagnostics: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def timing(self) -> dict[str, dict[str, int]]:
        """Realtime runs: the timing counters among `diagnostics`
        (analysis.diagnostics.realtime_timing); other runs: {}."""
        if self.mode != "realtime":
            return {}
        from ebus_sim.analysis.diagnostics import realtime_timing

        return realtime_timing(self.diagnostics)

    @property
    def real_time_factor(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else float("inf")


def run_scenario(
    scenario_ref: str,
    strategy: str | None = None,
    out: str | os.PathLike | None = None,
    mode: str = "lockstep",
    processes: bool = False,
    engine: str = "graph",
    progress: bool = False,
    domain_id: int | None = None,  # None: a private domain reserved for this run
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
    live: Any = None,  # live.run.LiveOptions: serve the graph run to Foxglove as well
) -> RunOutcome:
    """Run one scenario and return its metrics (and the MCAP path when recorded)."""
    scenario, text = load(scenario_ref)
    strategy = strategy or scenario.strategy
    if strategy not in STRATEGIES:
        raise ValueError(f"unknown strategy {strategy!r}; choose one of {', '.join(STRATEGIES)}")
    refuse_unsupported(engine, mode, processes)
    scenario.refuse_unsupported(engine, mode, processes)
    if engine == "batch":
        return _run_batch(scenario, text, strategy, overrides, out)
    from ebus_sim.engines.lifeline import stop_on_signals

    # SIGTERM / SIGHUP end the run as Ctrl-C does: the finally below frees the domain and
    # removes the scratch folder; the run's processes end with it (engines.lifeline)
    with stop_on_signals():
        return _run_graph_scenario(
            scenario, text, strategy, out, mode, processes, progress, domain_id, overrides, live
        )


def _run_graph_scenario(
    scenario: Scenario,
    text: str,
    strategy: str,
    out: str | os.PathLike | None,
    mode: str,
    processes: bool,
    progress: bool,
    domain_id: int | None,
    overrides: Mapping[str, Mapping[str, Any]] | None,
    live: Any,
) -> RunOutcome:
    """run_scenario's graph run: domain, scratch folder, the run, its metrics."""
    from ebus_sim.analysis.metrics import compute_metrics
    from ebus_sim.analysis.series import series_from_mcap
    from ebus_sim.engines.domains import release, reserve_domain_id
    from ebus_sim.engines.lifeline import scratch_folder

    own_domain = domain_id is None
    if own_domain:  # a private domain: no cross-talk with other runs or tests on this machine
        domain_id = reserve_domain_id()
    tmpdir = None
    scratch = ExitStack()
    try:
        if out is None:
            tmpdir = scratch.enter_context(scratch_folder())
            out_path = tmpdir / f"{scenario.name}_{strategy}.mcap"
        else:
            out_path = Path(out)
            out_path.parent.mkdir(parents=True, exist_ok=True)
        from ebus_sim.config.parameters import run_parameters_json

        parameters = run_parameters_json(scenario, strategy, mode, overrides)
        metadata = _metadata(text, strategy, parameters)
        res = _run_graph(
            scenario,
            strategy,
            mode,
            processes,
            out_path,
            metadata,
            progress,
            domain_id,
            overrides,
            live,
            () if tmpdir is None else (tmpdir,),
        )
        series = series_from_mcap(out_path)
        metrics = compute_metrics(series)
        from ebus_sim.analysis.diagnostics import last_diagnostics

        diagnostics = last_diagnostics(out_path)
        sim_s = res.sim_s if res.sim_s == res.sim_s else float(series.t_s[-1])
        return RunOutcome(
            scenario,
            strategy,
            metrics,
            None if tmpdir else out_path,
            res.wall_s,
            sim_s,
            "graph",
            mode,
            processes,
            series,
            diagnostics,
        )
    finally:
        scratch.close()
        if own_domain:
            release(domain_id)


def refuse_unsupported(engine: str, mode: str, processes: bool) -> None:
    """ValueError, in one line, for an option ``engine`` cannot honour (never ignored)."""
    if engine not in ("graph", "batch"):
        raise ValueError(f"unknown engine {engine!r}; choose graph or batch")
    if engine == "batch" and mode != "lockstep":
        raise ValueError(f"--mode {mode}: the batch engine runs lockstep only; use --engine graph")
    if engine == "batch" and processes:
        raise ValueError("--processes: the batch engine runs in one process; use --engine graph")


def _metadata(text: str, strategy: str, parameters: str) -> dict[str, str]:
    """A recording's ``ebus`` record (the recorder adds the version); ``parameters``: every
    node's, as `ebus_sim.config.parameters.run_parameters_json` gives them."""
    return {"scenario": text, "strategy": strategy, "parameters": parameters}


def _run_batch(
    scenario: Scenario,
    text: str,
    strategy: str,
    overrides: Mapping[str, Mapping[str, Any]] | None,
    out: str | os.PathLike | None,
) -> RunOutcome:
    """The batch run; with ``out`` recorded as the lockstep graph would record it."""
    from ebus_sim.config.parameters import resolve
    from ebus_sim.engines.batch import run_batch

    params = resolve(scenario, strategy, overrides)  # once, for the run and its recording
    if out is None:
        res = run_batch(scenario, strategy, parameters=params)
        out_path = None
    else:
        from ebus_sim.recording.batch_recording import BatchRecording

        out_path = Path(out)
        out_path.parent.mkdir(parents=True, exist_ok=True)
        metadata = _metadata(text, strategy, params.ros_json())
        with BatchRecording(out_path, metadata) as recording:
            res = run_batch(scenario, strategy, parameters=params, recording=recording)
    return RunOutcome(
        scenario,
        strategy,
        res.metrics,
        out_path,
        res.wall_s,
        res.sim_s,
        "batch",
        "lockstep",
        False,
        res.series,
        diagnostics={k: dict(v) for k, v in res.diagnostics.items()},
    )


def _run_graph(
    scenario: Scenario,
    strategy: str,
    mode: str,
    processes: bool,
    out_path: Path,
    metadata: Mapping[str, str],
    progress: bool,
    domain_id: int,
    overrides: Mapping[str, Mapping[str, Any]] | None,
    live: Any = None,
    scratch: tuple[Path, ...] = (),
) -> Any:
    """The graph run recorded to ``out_path``, in one process or one process per node
    (``scratch``: folders its processes remove if this process is killed)."""
    from ebus_sim.engines.domains import isolated_env
    from ebus_sim.engines.graph import run_in_process, run_processes
    from ebus_sim.recording.recorder import Recorder

    if processes:
        return run_processes(
            scenario,
            strategy,
            mode,
            record_to=out_path,
            metadata=metadata,
            env=isolated_env(domain_id),
            progress=progress,
            overrides=overrides,
            live=live,
            scratch=scratch,
        )
    sink: Any = nullcontext(out_path)
    if live is not None:  # the recorder writes through to the live server (live.forward)
        from ebus_sim.live.run import live_writer

        sink = live_writer(live, out_path, metadata)
    with sink as out:  # the path (the recorder owns the file) or the live writer
        return run_in_process(
            scenario,
            strategy,
            mode,
            recorder_factory=lambda ctx: Recorder(
                out, metadata=metadata, lockstep=mode == "lockstep", context=ctx
            ),
            progress=progress,
            domain_id=domain_id,
            overrides=overrides,
        )
