"""`ebus sweep` (issue 12 items 1-3): the spec, Dask (local and an external cluster), results.

Points are short (duration_s 1 s through the spec's ``scenario.`` fields: 0.5 s of braking) so a
whole sweep takes seconds. Waits are a condition polled against a deadline, never a fixed sleep.
"""

from __future__ import annotations

import io
import json
import os
import shlex
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from ebus_sim import cli
from ebus_sim.studies.sweep.results import MAIN_METRICS, flatten_metrics, make_row
from ebus_sim.studies.sweep.runner import Progress
from ebus_sim.studies.sweep.spec import draw, load_spec, parse_spec, plan
from ebus_sim.studies.sweep.worker import code_version, point_timeout, run_point

BIN = Path(sys.executable).parent
SPEC = """\
name: t
scenarios: [wet_asphalt_50_laden]
strategies: [proposed, friction_only]
grid:
  scenario.duration_s: [1.0]
  bcu.slip_target: [0.10, 0.14]
random:
  samples: 2
  seed: 7
  params:
    plant.sensor.accel_bias_mps2: {normal: [0.0, 0.15], clip: [-0.4, 0.4]}
    plant.sensor.noise_seed: {integers: [0, 100000]}
"""


def wait_until(cond: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < deadline, f"timed out after {timeout_s} s waiting for {what}"
        time.sleep(0.05)


def read_rows(out: Path) -> list[dict]:
    import pyarrow.parquet as pq

    return pq.read_table(out / "results.parquet").to_pylist()


def without(row: dict, *keys: str) -> dict:
    return {k: v for k, v in row.items() if k not in keys}


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory) -> tuple[Path, Path]:
    """The SPEC sweep on a LocalCluster with two workers: (spec file, out folder)."""
    d = tmp_path_factory.mktemp("sweep_local")
    spec = d / "t.yaml"
    spec.write_text(SPEC)
    out = d / "out"
    assert cli.main(["sweep", str(spec), "--out", str(out), "--workers", "2"]) == 0
    return spec, out


def test_local_cluster_rows_equal_serial_runs(local_sweep):
    spec_path, out = local_sweep
    spec, base = load_spec(spec_path)
    p = plan(spec, base, out, code_version())
    assert len(p.points) == 2 * 2 * 2
    rows = read_rows(out)
    assert [r["point"] for r in rows] == list(range(len(p.points)))
    assert all(r["error"] is None for r in rows)
    for point, row in zip(p.points, rows, strict=True):
        serial = make_row(point, run_point(point.task()), p.swept)
        assert without(row, "wall_s") == without(serial, "wall_s")
    csv_lines = (out / "results.csv").read_text().splitlines()
    assert len(csv_lines) == 1 + len(p.points)
    summary = (out / "summary.md").read_text()
    assert (
        "## wet_asphalt_50_laden / proposed, bcu.slip_target = 0.1: 2 points, 0 failed" in summary
    )
    assert (out / "plots" / "distributions.png").is_file()
    assert (out / "plots" / "grid_bcu.slip_target.png").is_file()


def test_random_sweep_reproducible_from_its_seed(local_sweep, tmp_path):
    spec_path, out = local_sweep
    spec, base = load_spec(spec_path)
    a = plan(spec, base, out, code_version())
    b = plan(spec, base, out, code_version())
    assert [(x.key, dict(x.inputs), x.seed) for x in a.points] == [
        (x.key, dict(x.inputs), x.seed) for x in b.points
    ]
    other = spec.model_copy(update={"random": spec.random.model_copy(update={"seed": 8})})
    c = plan(other, base, tmp_path, code_version())
    name = "plant.sensor.accel_bias_mps2"
    assert [x.inputs[name] for x in a.points] != [x.inputs[name] for x in c.points]
    # each row's seed alone gives its drawn values; all strategies/cells share sample j's draws
    for row in read_rows(out):
        for key, dist in spec.random.params.items():
            assert row[key] == draw(row["seed"], key, dist)
    by_sample = {}
    for x in a.points:
        by_sample.setdefault(x.sample, set()).add(x.inputs[name])
    assert all(len(v) == 1 for v in by_sample.values())


def test_rerun_command_gives_the_row(local_sweep, tmp_path):
    _, out = local_sweep
    row = next(r for r in read_rows(out) if r["strategy"] == "friction_only" and r["sample"] == 1)
    argv = shlex.split(row["rerun"])
    assert argv[:2] == ["ebus", "run"] and "--param" in argv
    metrics = tmp_path / "m.json"
    res = subprocess.run(
        [str(BIN / "ebus"), *argv[1:], "--metrics", str(metrics)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert res.returncode == 0, res.stderr
    again = flatten_metrics(json.loads(metrics.read_text()))
    assert again
    assert {k: row[k] for k in again} == again


@pytest.fixture
def dask_cluster(tmp_path) -> Iterator[str]:
    """`dask scheduler` and two `dask worker` processes on localhost; yields the address."""
    from distributed import Client

    sched_file = tmp_path / "scheduler.json"
    common = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "start_new_session": True}
    procs = [
        subprocess.Popen(
            [
                *(str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0"),
                *("--no-dashboard", "--scheduler-file", str(sched_file)),
            ],
            **common,
        )
    ]
    try:
        wait_until(sched_file.exists, 60, "the scheduler file")
        wait_until(lambda: "address" in sched_file.read_text(), 10, "the scheduler address")
        address = json.loads(sched_file.read_text())["address"]
        for _ in range(2):
            procs.append(
                subprocess.Popen(
                    [
                        *(str(BIN / "dask"), "worker", address, "--nthreads", "1"),
                        *("--no-dashboard", "--host", "127.0.0.1"),
                    ],
                    **common,
                )
            )
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=90)
        yield address
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=10)


def test_sweep_on_an_external_dask_cluster(dask_cluster, tmp_path, capsys):
    spec = tmp_path / "s.yaml"
    spec.write_text(
        "scenarios: [wet_asphalt_50_laden]\nstrategies: [proposed, no_abs]\n"
        "grid: {scenario.duration_s: [1.0], bcu.slip_target: [0.11, 0.13]}\n"
    )
    out = tmp_path / "out"
    assert cli.main(["sweep", str(spec), "--out", str(out), "--scheduler", dask_cluster]) == 0
    rows = read_rows(out)
    assert len(rows) == 4 and all(r["error"] is None for r in rows)
    assert all(r["sim_s"] == pytest.approx(1.0, abs=0.011) for r in rows)
    # a point that fails (here: its timeout) is a row with its error; the sweep exits non-zero
    out2 = tmp_path / "out2"
    rc = cli.main(["sweep", str(spec), "--out", str(out2), "--scheduler", dask_cluster])
    assert rc == 0  # the same cluster runs a second sweep
    # stops long enough (a second of a worker's time each) that the timer's thread, which a
    # loaded machine may schedule late, fires within every point: a 1 s stop took 30 ms
    long = tmp_path / "long.yaml"
    long.write_text(spec.read_text().replace("[1.0]", "[30.0]"))
    rc = cli.main(
        ["sweep", str(long), "--out", str(out2), "--scheduler", dask_cluster, "--timeout", "0.001"]
    )
    assert rc == 1
    rows = read_rows(out2)
    assert len(rows) == 4
    assert all("timed out after 0.001 s" in r["error"] for r in rows)
    assert "4 point(s) failed" in capsys.readouterr().err


def test_resume_after_a_killed_sweep(tmp_path, capsys):
    spec = tmp_path / "r.yaml"
    spec.write_text(
        "scenarios: [wet_asphalt_50_laden]\nstrategies: [proposed, friction_only]\n"
        "grid: {scenario.duration_s: [1.5]}\n"
        "random: {samples: 8, seed: 3, params: {plant.sensor.noise_seed: {integers: [0, 999]}}}\n"
    )
    out = tmp_path / "out"
    points = out / "points"
    proc = subprocess.Popen(
        [str(BIN / "ebus"), "sweep", str(spec), "--out", str(out), "--workers", "1"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        wait_until(lambda: len(list(points.glob("*.json"))) >= 3, 180, "three point results")
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    before = {f.name: f.stat().st_mtime_ns for f in points.glob("*.json")}
    assert 3 <= len(before) < 16, "the sweep was not killed mid-way"
    assert cli.main(["sweep", str(spec), "--out", str(out), "--workers", "2", "--resume"]) == 0
    assert f"{len(before)} of 16 points already done" in capsys.readouterr().err
    rows = read_rows(out)
    s, base = load_spec(spec)
    keys = [x.key for x in plan(s, base, out, code_version()).points]
    assert [r["key"] for r in rows] == keys  # every point once, none missing, none twice
    assert all(r["error"] is None for r in rows)
    assert {
        f.name: f.stat().st_mtime_ns for f in points.glob("*.json") if f.name in before
    } == before
    assert len(list(points.glob("*.json"))) == 16


@pytest.mark.parametrize(
    ("spec_text", "expected"),
    [
        (SPEC + "scenarioz: [x]\n", "scenarioz: unknown key"),
        (
            SPEC.replace("bcu.slip_target", "bcu.slip_targetz"),
            "unknown parameter(s) 'slip_targetz'",
        ),
        (SPEC.replace("bcu.slip_target", "brake.slip_target"), "unknown node 'brake'"),
        (
            SPEC.replace("{integers: [0, 100000]}", "{poisson: [3]}"),
            "random.params.plant.sensor.noise_seed.poisson: unknown key",
        ),
        (SPEC.replace("normal: [0.0, 0.15]", "normal: [0.0, -1]"), "needs sd > 0"),
        (SPEC.replace("[0.10, 0.14]", "[0.10, 0.9]"), "bcu.slip_target = 0.9: out of range"),
        (
            SPEC.replace("{integers: [0, 100000]}", "{uniform: [0.1, 0.9]}"),
            "plant.sensor.noise_seed",
        ),
        (
            SPEC.replace("clip: [-0.4, 0.4]", "clip: [-40, 40]").replace("0.15]", "15.0]"),
            "sensor.accel_bias_mps2 = ",
        ),
        (SPEC.replace("scenario.duration_s: [1.0]", "scenario.duration_s: [900]"), "duration_s"),
        (SPEC.replace("scenario.duration_s", "scenario.driver.foo"), "driver.foo: unknown key"),
        (SPEC.replace("[wet_asphalt_50_laden]", "[no_such_scenario]"), "no_such_scenario"),
        (SPEC.replace("friction_only", "friction_onl"), "invalid value 'friction_onl'"),
        (SPEC.replace("samples: 2", "samples: 0"), "random.samples"),
    ],
)
def test_spec_errors_refused_by_name_before_any_point(tmp_path, capsys, spec_text, expected):
    spec = tmp_path / "bad.yaml"
    spec.write_text(spec_text)
    out = tmp_path / "out"
    assert cli.main(["sweep", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ebus sweep: error: ") and err.count("\n") == 1, err
    assert expected in err
    assert "Traceback" not in err
    assert not out.exists()  # refused before anything ran or was written


def test_flag_form_is_the_same_spec(tmp_path, capsys):
    args = ["sweep", "--scenarios", "wet_asphalt_50_laden", "--param", "bcu.slip_targetz=0.1,0.2"]
    assert cli.main([*args, "--out", str(tmp_path / "o")]) == 2
    assert "unknown parameter(s) 'slip_targetz'" in capsys.readouterr().err
    assert cli.main(["sweep", str(tmp_path / "x.yaml"), "--scenarios", "a"]) == 2
    assert "not both" in capsys.readouterr().err
    with pytest.raises(ValueError, match="unknown key"):
        parse_spec("scenarios: [a]\nbogus: 1\n")


def test_a_failing_point_returns_its_error():
    task = {
        "key": "k",
        "scenario_name": "x",
        "scenario_text": "initial_speed_kmh: 30\nroad: {surface: snow}\nduration_s: 0.5\n",
        "strategy": "proposed",
        "param_texts": ["bcu.no_such=1"],
        "engine": "batch",
        "timeout_s": 30.0,
    }
    r = run_point(task)
    assert r["metrics"] is None and "no_such" in r["error"]
    ok = run_point({**task, "param_texts": []})
    assert ok["error"] is None and ok["sim_s"] == pytest.approx(0.5, abs=0.011)


def test_point_timeout_interrupts_a_busy_point():
    from ebus_sim.studies.sweep.worker import PointTimeout

    def busy(seconds: float) -> None:
        while time.monotonic() - t0 < seconds:
            pass

    t0 = time.monotonic()
    with point_timeout(0.05), pytest.raises(PointTimeout):
        busy(30)
    assert time.monotonic() - t0 < 10
    with point_timeout(5.0):  # a block that ends in time is untouched
        x = sum(range(1000))
    assert x == 499500


def test_progress_bar_on_a_terminal_and_plain_lines_otherwise():
    tty = io.StringIO()
    bar = Progress(10, tty, tty=True)
    bar.update(3, 1)
    bar.update(4, 1, note="point 7 failed: boom")
    bar.close()
    text = tty.getvalue()
    assert "\r" in text and "4/10" in text and "failed 1" in text and "ETA" in text
    assert "point 7 failed: boom\n" in text
    plain = io.StringIO()
    bar = Progress(2, plain, tty=False, every_s=3600)
    bar.update(1, 0)
    bar.update(2, 0)
    lines = plain.getvalue().splitlines()
    assert "\r" not in plain.getvalue()
    assert lines[0].endswith("ETA ?") or "1/2" in lines[0]
    assert "2/2" in lines[-1]


def _section_stats(summary: str, metric: str) -> dict[str, tuple[int, float]]:
    """summary.md's sections: heading -> (n, mean) of ``metric``."""
    out, heading = {}, None
    for line in summary.splitlines():
        if line.startswith("## "):
            heading = line[3:]
        elif heading and line.startswith(f"| {metric} |"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            out[heading] = (int(cells[1]), float(cells[2]))
    return out


def test_summary_keeps_the_grid_cells_apart(local_sweep):
    _, out = local_sweep
    rows = read_rows(out)
    summary = (out / "summary.md").read_text()
    # the metrics every point has (the 1 s runs do not stop: no stopping distance)
    metrics = [m for m in MAIN_METRICS if all(isinstance(r.get(m), float) for r in rows)]
    assert metrics
    moved = 0
    for metric in metrics:
        stats = _section_stats(summary, metric)
        cells: dict[tuple, list[float]] = {}
        for r in rows:
            cells.setdefault((r["strategy"], r["bcu.slip_target"]), []).append(r[metric])
        assert len(cells) == 4 and all(len(v) == 2 for v in cells.values())  # 2 samples each
        # one section per strategy and slip target (duration_s has one value: not a cell),
        # each the mean of its own two points only
        expected = {
            f"wet_asphalt_50_laden / {s}, bcu.slip_target = {t}: 2 points, 0 failed": v
            for (s, t), v in cells.items()
        }
        assert set(stats) == set(expected)
        for heading, values in expected.items():
            n, mean = stats[heading]
            assert n == 2 and mean == pytest.approx(np.mean(values), rel=1e-3), (metric, heading)
        proposed = [np.mean(v) for (s, _), v in cells.items() if s == "proposed"]
        moved += not np.isclose(proposed[0], proposed[1], rtol=1e-3)
    assert moved  # the slip target moves some metric: a mean across cells would be neither's


@pytest.fixture
def refusing_address() -> Iterator[str]:
    """tcp://127.0.0.1:PORT of a bound socket that does not listen: a connection is refused."""
    import socket

    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    try:
        yield f"tcp://127.0.0.1:{s.getsockname()[1]}"
    finally:
        s.close()


PROPOSED_ONLY = SPEC.replace("[proposed, friction_only]", "[proposed]")


def test_an_unreachable_scheduler_is_one_line_and_leaves_the_folder_alone(
    tmp_path, capsys, refusing_address
):
    spec = tmp_path / "t.yaml"
    spec.write_text(
        PROPOSED_ONLY.replace("scenario.duration_s: [1.0]", "scenario.duration_s: [1.0, 1.5]")
    )
    fresh = tmp_path / "fresh"
    earlier = tmp_path / "earlier"  # an earlier sweep's folder: its results must stay
    (earlier / "points").mkdir(parents=True)
    (earlier / "points" / "abc.json").write_text(json.dumps({"key": "abc", "metrics": {}}))
    (earlier / "spec.json").write_text("{}")
    before = {p: p.read_text() for p in earlier.rglob("*") if p.is_file()}
    for out in (fresh, earlier):
        args = ["sweep", str(spec), "--out", str(out), "--scheduler", refusing_address]
        assert cli.main([*args, "--connect-timeout", "1"]) == 2
        err = capsys.readouterr().err
        assert err == (
            f"ebus sweep: error: cannot reach the Dask scheduler at {refusing_address} within 1 s"
            " (is `dask scheduler` running there? --connect-timeout S waits longer)\n"
        )
    assert not fresh.exists()  # no points/, scenarios/ or spec.json
    assert {p: p.read_text() for p in earlier.rglob("*") if p.is_file()} == before
    assert cli.main([*args, "--connect-timeout", "0"]) == 2
    assert "--connect-timeout 0.0: needs > 0 s" in capsys.readouterr().err


def test_a_swept_parameter_a_strategy_ignores_is_warned(tmp_path, capsys, refusing_address):
    spec = tmp_path / "t.yaml"
    spec.write_text(SPEC)  # bcu.slip_target for proposed and friction_only
    args = ["sweep", str(spec), "--out", str(tmp_path / "o"), "--scheduler", refusing_address]
    assert cli.main([*args, "--connect-timeout", "1"]) == 2  # warned before connecting
    warnings = [ln for ln in capsys.readouterr().err.splitlines() if "warning" in ln]
    assert warnings == [
        "sweep: warning: strategy friction_only does not use bcu.slip_target (used by proposed "
        "here): its points differ only in the other inputs"
    ]
    spec.write_text(PROPOSED_ONLY)
    assert cli.main([*args, "--connect-timeout", "1"]) == 2
    assert "warning" not in capsys.readouterr().err


def test_the_shipped_example_sweeps_only_what_its_strategies_use():
    from ebus_sim.config.scenario import workspace_dir
    from ebus_sim.studies.sweep.reads import ignored_warnings

    s, _ = load_spec(workspace_dir() / "studies" / "sweep_example.yaml")
    assert "bcu.slip_target" in s.grid and len(s.strategy_names()) >= 2
    swept = [*s.grid, *s.random.params]
    assert ignored_warnings(swept, s.strategy_names()) == []
