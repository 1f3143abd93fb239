"""A killed run ends with its processes: SIGTERM, SIGKILL, SIGINT or SIGHUP of `ebus run
--processes` mid-run, and SIGTERM of `ebus launch`, leave no process they started alive 2 s
later (real processes: their PIDs are collected from /proc before the kill), the run's scratch
folder is gone, and a run started on the same ROS domain straight after gives its clean figures
(the batch engine's, key by key: lockstep graph = batch, tests/graph/test_engines_agree.py). Before,
the recorder and the bcu, mcu and vcu processes ran on, and a later run on the domain came out
wrong with CAN slots lost. A second graph started on the domain of a running one refuses to
start, in one line naming the nodes it found there.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ebus_msgs_py.topics import CLOCK
from ebus_sim.config.scenario import load
from ebus_sim.engines.batch import run_batch
from ebus_sim.engines.domains import DOMAIN_RANGE, release, reserve_domain_id, try_reserve
from ebus_sim.engines.runner import run_scenario
from ebus_sim.recording.reader import ReadReport, iter_messages

LONG = "ice_80_laden"  # a long stop (over 10 s simulated): the kill lands mid-run
CLEAN = "wet_asphalt_50_laden"  # the run after the kill, checked against the batch engine
#: the issue's requirement: every process a run started is gone this long after the kill [s]
GONE_WITHIN_S = 2.0


def ebus(*args: str) -> list[str]:
    return [sys.executable, "-m", "ebus_sim.cli", *args]


def _stat(pid: int) -> tuple[str, int] | None:
    """(state, parent PID) of a process from /proc, None once it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return None
    fields = text[text.rindex(")") + 2 :].split()
    return fields[0], int(fields[1])


def descendants(root: int) -> set[int]:
    """Every live process below ``root`` (children, their children, ...)."""
    parent = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit() and (st := _stat(int(entry))) is not None:
            parent[int(entry)] = st[1]
    found, frontier = set(), {root}
    while frontier:
        frontier = {p for p, pp in parent.items() if pp in frontier} - found
        found |= frontier
    return found


def alive(pids: set[int]) -> set[int]:
    """Those of ``pids`` still running (a zombie has ended: nothing of it runs)."""
    return {p for p in pids if (st := _stat(p)) is not None and st[0] != "Z"}


def cmdline(pid: int) -> list[str]:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().decode().split("\0")
    except (FileNotFoundError, ProcessLookupError):
        return []


def environ(pid: int) -> dict[str, str]:
    raw = Path(f"/proc/{pid}/environ").read_bytes().decode(errors="replace")
    return dict(kv.split("=", 1) for kv in raw.split("\0") if "=" in kv)


def wait_for_node_processes(proc: subprocess.Popen, timeout_s: float = 120.0) -> dict[str, int]:
    """Poll until the run's four node processes exist; {node: PID}."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else proc.returncode
        nodes = {}
        for pid in descendants(proc.pid):
            args = cmdline(pid)
            if "ebus_sim.engines.launcher" in args:
                nodes[args[args.index("ebus_sim.engines.launcher") + 1]] = pid
        if len(nodes) == 4:
            return nodes
        time.sleep(0.05)  # polling /proc for processes, not synchronising messages
    raise AssertionError(f"the node processes did not start within {timeout_s} s")


def wait_for_cycling(domain: int, timeout_s: float = 120.0) -> None:
    """Spin a subscriber to /clock on ``domain`` until the plant has published a cycle."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        node = rclpy.create_node("kill_test_probe", context=ctx)
        got = []
        node.create_subscription(CLOCK.msg_class, CLOCK.relative, got.append, CLOCK.qos_profile)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        deadline = time.monotonic() + timeout_s
        while not got and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        ex.remove_node(node)
        node.destroy_node()
        ex.shutdown()
        assert got, f"no /clock on domain {domain} within {timeout_s} s"
    finally:
        rclpy.try_shutdown(context=ctx)


def wait_for_recorded(path: Path, timeout_s: float = 60.0) -> int:
    """Poll the recording being written until it holds a complete chunk (messages a reader of
    a cut file gets), within ``timeout_s``; returns how many. The recorder writes a chunk at
    64 KiB or 1 s after it opened one: a kill straight after the first /clock can land before
    any (1 CI run), which is not what the test is about."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if path.exists():
            n = sum(1 for _ in iter_messages(path, decode=False, report=ReadReport(str(path))))
            if n:
                return n
        time.sleep(0.05)  # polls a file with a deadline (no message to wait on)
    raise AssertionError(f"{path}: no complete chunk within {timeout_s} s")


def wait_gone(pids: set[int], within_s: float) -> set[int]:
    """Poll until none of ``pids`` runs or ``within_s`` passed; those still running."""
    deadline = time.monotonic() + within_s
    while alive(pids) and time.monotonic() < deadline:
        time.sleep(0.02)  # polling /proc, not synchronising messages
    return alive(pids)


def scratch_dirs(pids: set[int]) -> set[Path]:
    """The run's scratch folders, from its node processes' --params-file arguments."""
    dirs = set()
    for pid in pids:
        args = cmdline(pid)
        if "--params-file" in args:
            dirs.add(Path(args[args.index("--params-file") + 1]).parent)
    return dirs


def assert_clean_run_on(domain: int) -> None:
    """A lockstep run on ``domain`` straight after: its figures are the batch engine's."""
    graph = run_scenario(CLEAN, domain_id=domain).metrics
    batch = run_batch(load(CLEAN)[0], "proposed").metrics
    graph, batch = json.loads(json.dumps(graph)), json.loads(json.dumps(batch))
    assert graph["stopping_distance_m"] == batch["stopping_distance_m"]
    different = {k for k in batch if graph.get(k) != batch[k]}
    assert not different, sorted(different)


def _kill_all(pids: set[int]) -> None:
    for pid in alive(pids):  # what a failed test left behind must not disturb the next ones
        os.kill(pid, signal.SIGKILL)


#: How `ebus` ends on each stop signal, and its last line: Ctrl-C as before (130), SIGTERM and
#: SIGHUP by the signal itself once cleaned up (the shell's 143 and 129).
ORDERLY = {
    signal.SIGINT: (130, "ebus: interrupted"),
    signal.SIGTERM: (-signal.SIGTERM, "ebus: stopped by SIGTERM"),
    signal.SIGHUP: (-signal.SIGHUP, "ebus: stopped by SIGHUP"),
}


@pytest.mark.parametrize(
    "signum",
    [signal.SIGTERM, signal.SIGKILL, signal.SIGINT, signal.SIGHUP],
    ids=["SIGTERM", "SIGKILL", "SIGINT", "SIGHUP"],
)
def test_killed_processes_run_leaves_nothing_running(tmp_path, signum):
    out = tmp_path / "k.mcap"
    proc = subprocess.Popen(
        ebus("run", LONG, "--processes", "--out", str(out)),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    started: set[int] = set()
    try:
        nodes = wait_for_node_processes(proc)
        domain = int(environ(nodes["plant"])["ROS_DOMAIN_ID"])
        wait_for_cycling(domain)
        wait_for_recorded(out)
        started = descendants(proc.pid)
        assert len(started) >= 5, started  # the recorder and the four nodes
        scratch = scratch_dirs(started)
        assert scratch and all(d.name.startswith("ebus_run_") for d in scratch)
        proc.send_signal(signum)
        left = wait_gone(started, GONE_WITHIN_S)
        assert not left, {p: cmdline(p)[2:5] for p in left}
        _, err = proc.communicate(timeout=30)
        if signum in ORDERLY:  # an orderly stop, said in one line
            status, line = ORDERLY[signum]
            assert proc.returncode == status, err
            assert "Traceback" not in err, err
            assert err.strip().splitlines()[-1] == line, err
        assert not [d for d in scratch if d.exists()]
        # the recording is readable up to its last chunk (after SIGTERM: complete)
        report = ReadReport(str(out))
        n = sum(1 for _ in iter_messages(out, decode=False, report=report))
        assert n > 0, report.error
        if signum in ORDERLY:
            assert report.complete, report.error
        size = out.stat().st_size
        # the domain is free again (its lock goes with the last of the run's processes)
        assert reserve_domain_id(domain - DOMAIN_RANGE.start) == domain
        try:
            assert_clean_run_on(domain)
        finally:
            release(domain)
        assert out.stat().st_size == size  # no leftover recorder appended the later run
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        _kill_all(started)


def test_sigterm_of_launch_leaves_nothing_running_and_a_second_graph_refuses_its_domain():
    domain = reserve_domain_id()
    release(domain)  # a free ID of the range: the launch reserves it for itself
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    proc = subprocess.Popen(
        ebus("launch", LONG),  # realtime: the stop lasts its simulated time, the probe has time
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    started: set[int] = set()
    try:
        wait_for_node_processes(proc)
        wait_for_cycling(domain)
        started = descendants(proc.pid)
        assert len(started) >= 4, started
        assert not try_reserve(domain)  # no `ebus run` can take the launch's domain meanwhile
        # a second graph on the domain refuses to start, in one line naming the first's nodes
        second = subprocess.run(
            ebus("launch", CLEAN, "--mode", "lockstep"),
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert second.returncode == 2, second.stderr
        last = second.stderr.strip().splitlines()[-1]
        assert last.startswith(f"ebus launch: error: ROS domain {domain} is in use: "), last
        named = set(re.findall(r"(/\w+) \(\d+ topics?\)", last))
        # those discovered within the probe's window: some, and only the first graph's nodes
        assert named and named <= {"/plant", "/bcu", "/mcu", "/vcu"}, last
        assert len(named) == last.count(" topics)"), last  # every name in the line checked
        assert "Traceback" not in second.stderr
        assert alive(started) == started  # the first graph runs on, undisturbed
        proc.send_signal(signal.SIGTERM)
        left = wait_gone(started, GONE_WITHIN_S)
        assert not left, {p: cmdline(p)[2:5] for p in left}
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == -signal.SIGTERM, err
        assert "Traceback" not in err, err
        assert err.strip().splitlines()[-1] == "ebus: stopped by SIGTERM", err
        assert try_reserve(domain)  # freed with the launch and its processes
        assert_clean_run_on(domain)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        _kill_all(started)
        release(domain)
