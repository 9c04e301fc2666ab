"""flexjoint-rt and robot-sim: the protocol's checks and the faults (robot or runner killed).

The controller runs at 200 Hz here (T = 5 ms) so that the Python stand-ins for a robot or a
controller answer well within the runner's receive window on a loaded machine; the timing of a
3 kHz run is the benchmark's (benchmarks/bench_deploy.py), not a test's.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from flexjoint.deploy.robot_sim import COMMAND, HELLO, STATE, STOP, pack, parse

pytestmark = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None,
                                reason="no C compiler")

RATE = 200.0


def _free_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


@pytest.fixture(scope="module")
def dep200(tmp_path_factory):
    from flexjoint.deploy import deploy

    tmp = tmp_path_factory.mktemp("rt")
    cfg = tmp / "pid200.toml"
    cfg.write_text(textwrap.dedent(f"""\
        robot = "miro3"
        scenario = "paper"
        duration = 3.0
        rate_hz = {RATE}
        [controller]
        name = "pid"
        [trajectory]
        name = "periodic"
        """))
    d = deploy(cfg, tmp / "dep")
    assert d.runner is not None and d.runner.exists()
    return d, cfg


FAKE_ROBOT = r"""
import socket, sys, time, numpy as np
from flexjoint.deploy.robot_sim import pack, parse, HELLO, STATE, COMMAND
port, n, n_states, mode = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind(("127.0.0.1", port))
print("listening", flush=True)
th, tau = np.zeros(n), np.zeros(n)
while True:
    d, peer = s.recvfrom(4096)
    p = parse(d, n)
    if p and p[0] == HELLO:
        break
s.sendto(pack(STATE, 0, n, 0.0, th, tau), peer)
sent = 1
commands = 0
while sent < n_states:
    d = s.recv(4096)
    p = parse(d, n)
    if p is None or p[0] != COMMAND or p[1] != sent - 1:
        continue
    commands += 1
    state = pack(STATE, sent, n, 0.0, th, tau)
    s.sendto(state, peer)
    if mode == "noisy" and sent >= 3:
        s.sendto(state[:-3], peer)                                   # malformed: short
        bad = bytearray(state); bad[40] ^= 1; s.sendto(bytes(bad), peer)  # malformed: checksum
        s.sendto(state, peer)                                        # duplicate
        s.sendto(pack(STATE, sent - 2, n, 0.0, th, tau), peer)       # reordered (older)
    sent += 1
print("sent", sent, commands, flush=True)
time.sleep(3600)   # silent until killed
"""


def _start_fake_robot(tmp_path, port, n_states, mode):
    script = tmp_path / "fake_robot.py"
    script.write_text(FAKE_ROBOT)
    p = subprocess.Popen([sys.executable, str(script), str(port), "3", str(n_states), mode], stdout=subprocess.PIPE,
                         text=True)
    assert p.stdout.readline().strip() == "listening"
    return p


def test_runner_counts_and_rejects_bad_packets_then_trips_when_the_robot_is_killed(dep200, tmp_path):
    d, _ = dep200
    port = _free_port()
    robot = _start_fake_robot(tmp_path, port, 200, "noisy")
    stats = tmp_path / "stats.json"
    rt = subprocess.Popen([str(d.runner), "--robot", f"127.0.0.1:{port}", "--duration", "30", "--stats", str(stats),
                           "--connect-timeout", "20"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = robot.stdout.readline().split()
    assert line[0] == "sent"
    t_kill = time.monotonic()
    robot.send_signal(signal.SIGKILL)  # the robot process dies
    robot.wait()
    out, err = rt.communicate(timeout=30)
    dt = time.monotonic() - t_kill
    assert rt.returncode == 3, (out, err)
    m = re.search(r"TRIP .*: (\d+) consecutive STATE packets lost \(limit 20\)", err)
    assert m and int(m.group(1)) >= 20, err  # (more after a late wake-up: the periods it skipped count)
    s = json.loads(stats.read_text())
    assert s["status"] == "tripped" and s["max_losses"] == 20
    # every bad packet the robot sent after sample 3 is counted (a few of the last ones may be
    # drained only after the trip): 2 malformed, 1 duplicate, 1 reordered per state
    ns = 200 - 3
    assert 2 * ns - 8 <= s["malformed"] <= 2 * ns
    assert ns - 4 <= s["duplicate"] <= ns
    assert ns - 4 <= s["reordered"] <= ns
    # it tripped within k periods of the robot's last packet (+ a generous scheduling margin)
    assert s["lost"] + s["stalls"]["skipped_periods"] >= 20
    assert dt < 20 / RATE + 2.0
    for k in ("step_us", "wake_latency_us", "command_us"):
        assert set(s[k]) == {"p50", "p99", "p999", "max"}
    assert s["spin_us"] == 150.0 and s["warm"] is True
    assert isinstance(s["pm_qos"], bool)
    # the standby thread (default with two CPUs or more) on another CPU than the primary's
    if len(os.sched_getaffinity(0)) >= 2:
        assert s["standby"]["on"] is True and s["cpu"] >= 0 and s["standby"]["cpu"] not in (-1, s["cpu"])
        assert s["standby"]["delay_us"] == 100.0 and 0 <= s["standby"]["cycles"] <= s["cycles"]
    else:
        assert s["standby"]["on"] is False
    assert s["cpu_s"] > 0 and s["context_switches"]["voluntary"] > 0


GAP_ROBOT = r"""
import json, socket, sys, time, numpy as np
from flexjoint.deploy.robot_sim import pack, parse, HELLO, STATE, COMMAND
port, n = int(sys.argv[1]), 3
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind(("127.0.0.1", port))
print("listening", flush=True)
while True:
    d, peer = s.recvfrom(4096)
    p = parse(d, n)
    if p and p[0] == HELLO:
        break
def state(seq):
    return np.array([0.01, -0.02, 0.03]) * (1 + seq), np.array([0.5, -1.0, 0.25]) * (1 + 0.1 * seq)
got = {}
def send_and_wait(seq):
    s.sendto(pack(STATE, seq, n, 0.0, *state(seq)), peer)
    while True:
        p = parse(s.recv(4096), n)
        if p and p[0] == COMMAND and p[1] == seq:
            got[seq] = (p[3], p[4].tolist())
            return
send_and_wait(0)
send_and_wait(1)
time.sleep(0.02)          # ~4 periods without a STATE: the runner sends its last command again
send_and_wait(9)          # the robot's sample 9: samples 2..8 never arrive
print(json.dumps(got), flush=True)
time.sleep(3600)          # silent until killed
"""


def test_runner_steps_a_state_at_its_own_samples_time(dep200, tmp_path):
    # a STATE arriving after a gap is stepped at its robot sample's time (9 T), the samples in
    # between held: the command equals the library's for that sequence, not the one stepped at the
    # runner's cycle time (about 6 T here)
    from flexjoint.deploy import load

    d, _ = dep200
    port = _free_port()
    script = tmp_path / "gap_robot.py"
    script.write_text(GAP_ROBOT)
    robot = subprocess.Popen([sys.executable, str(script), str(port)], stdout=subprocess.PIPE, text=True)
    assert robot.stdout.readline().strip() == "listening"
    stats, clog = tmp_path / "stats.json", tmp_path / "cycles.f64"
    rt = subprocess.Popen([str(d.runner), "--robot", f"127.0.0.1:{port}", "--duration", "30", "--stats", str(stats),
                           "--cycle-log", str(clog), "--connect-timeout", "20"], stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True)
    got = {int(k): v for k, v in json.loads(robot.stdout.readline()).items()}
    robot.send_signal(signal.SIGKILL)
    robot.wait()
    out, err = rt.communicate(timeout=30)
    assert rt.returncode == 3 and "TRIP" in err
    T = 1.0 / RATE
    c = load(d.out)

    def state(seq):
        return np.array([0.01, -0.02, 0.03]) * (1 + seq), np.array([0.5, -1.0, 0.25]) * (1 + 0.1 * seq)

    c.reset(0.0, *state(0))
    want = {0: c.step(0.0, *state(0)), 1: c.step(T, *state(1))}
    for h in range(2, 9):
        assert c.hold(h * T) == 0
    want[9] = c.step(9 * T, *state(9))
    for seq in (0, 1, 9):
        assert np.array_equal(np.array(got[seq][1]), want[seq]), seq
        assert got[seq][0] == seq * T  # (COMMAND.t: the time it was stepped at)
    cyc = np.fromfile(clog).reshape(-1, 4)
    stepped = cyc[cyc[:, 0] >= 0, 0].astype(int).tolist()
    assert stepped == [0, 1, 9]
    s = json.loads(stats.read_text())
    assert s["held_samples"] == 7 and s["robot_samples"] == 10


def test_runner_refuses_params_of_another_robot(dep200, tmp_path):
    d, _ = dep200
    text = d.params.read_text().replace("robot miro3 ", "robot panda ", 1)
    (tmp_path / "p.params").write_text(text)
    shutil.copy(d.out / "trajectory.f64", tmp_path / "trajectory.f64")
    r = subprocess.run([str(d.runner), "--robot", "127.0.0.1:9", "--duration", "1", "--params",
                        str(tmp_path / "p.params")], capture_output=True, text=True)
    assert r.returncode == 2 and "params for robot 'panda'" in r.stderr


def test_runner_arguments(dep200):
    d, _ = dep200
    r = subprocess.run([str(d.runner), "--duration", "1"], capture_output=True, text=True)
    assert r.returncode == 2 and "--robot HOST:PORT is required" in r.stderr
    r = subprocess.run([str(d.runner), "--robot", "nohostport", "--duration", "1"], capture_output=True, text=True)
    assert r.returncode == 2 and "expected HOST:PORT" in r.stderr
    r = subprocess.run([str(d.runner), "--robot", "127.0.0.1:9", "--duration", "1", "--spin-us", "-5"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "--spin-us must be >= 0" in r.stderr
    for cpu in ("-1", "x", str(os.cpu_count() + 64)):  # (the last: valid, but not this machine's)
        r = subprocess.run([str(d.runner), "--robot", "127.0.0.1:9", "--duration", "1", "--cpu", cpu],
                           capture_output=True, text=True)
        assert r.returncode == 2 and f"--cpu {cpu}" in r.stderr, r.stderr
    for cpu in ("-1", "x", str(os.cpu_count() + 64)):
        r = subprocess.run([str(d.runner), "--robot", "127.0.0.1:9", "--duration", "1", "--standby-cpu", cpu],
                           capture_output=True, text=True)
        assert r.returncode == 2 and f"--standby-cpu {cpu}" in r.stderr, r.stderr
    r = subprocess.run([str(d.runner), "--robot", "127.0.0.1:9", "--duration", "1", "--standby-us", "-1"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "--standby-us must be >= 0" in r.stderr
    cpu0 = str(min(os.sched_getaffinity(0)))
    r = subprocess.run([str(d.runner), "--robot", "127.0.0.1:9", "--duration", "1", "--cpu", cpu0, "--standby-cpu",
                        cpu0], capture_output=True, text=True)
    assert r.returncode == 2 and (f"--standby-cpu {cpu0} is the primary's --cpu" in r.stderr
                                  or "only one CPU" in r.stderr), r.stderr


HOG = r"""
import os, sys, time
cpu, at, ms = int(sys.argv[1]), [float(x) for x in sys.argv[2].split(",")], float(sys.argv[3])
os.sched_setaffinity(0, {cpu})
os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(99))
print("ready", flush=True)
t0 = time.monotonic()
for a in at:
    while time.monotonic() < t0 + a:
        time.sleep(0.001)
    end = time.monotonic() + ms / 1e3
    while time.monotonic() < end:  # CPU `cpu` is taken: the runner's thread there cannot run
        pass
"""


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="one CPU")
@pytest.mark.parametrize("standby", [True, False])
def test_standby_thread_takes_the_cycles_while_the_primarys_cpu_is_taken(dep200, tmp_path, standby):
    # a SCHED_FIFO 99 process busy on the primary's CPU for 3 x 60 ms (12 periods each at 200 Hz)
    # stands for a VM's host descheduling that vCPU: the standby on the other CPU runs the cycles
    # meanwhile; without it they are skipped (missed)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except PermissionError:
        pytest.skip("SCHED_FIFO not permitted")
    d, cfg = dep200
    cpus = sorted(os.sched_getaffinity(0))
    primary, other = cpus[0], cpus[1]
    port = _free_port()
    rs = _robot_sim(cfg, port, None, 2.0, cpu=other)
    hog_py = tmp_path / "hog.py"
    hog_py.write_text(HOG)
    hog = subprocess.Popen([sys.executable, str(hog_py), str(primary), "0.5,1.0,1.5", "60"], stdout=subprocess.PIPE,
                           text=True)
    assert hog.stdout.readline().strip() == "ready"
    stats = tmp_path / "stats.json"
    args = ["--cpu", str(primary)] + (["--standby-cpu", str(other)] if standby else ["--no-standby"])
    rt = subprocess.run([str(d.runner), "--robot", f"127.0.0.1:{port}", "--duration", "2", "--stats", str(stats),
                         "--max-losses", "1000", *args], capture_output=True, text=True, timeout=60)
    hog.wait(timeout=30)
    rs.communicate(timeout=60)
    assert rt.returncode == 0, rt.stderr
    s = json.loads(stats.read_text())
    if standby:
        assert s["standby"]["on"] is True and s["standby"]["cpu"] == other and s["cpu"] == primary
        # (a hog that starts while the primary is inside a cycle holds that cycle: at most one of
        # three; the host's own stalls of both CPUs add a few)
        assert s["standby"]["cycles"] >= 16, s
        assert s["missed"] <= 18, s  # (the hogs alone take 36 periods)
    else:
        assert s["standby"] == {"on": False, "cpu": -1, "delay_us": 100.0, "cycles": 0}
        assert s["stalls"]["skipped_periods"] >= 30 and s["missed"] >= 30, s


def _robot_sim(cfg, port, out, duration, cpu=None):
    code = (f"import json; from flexjoint.deploy.robot_sim import run_robot_sim; "
            f"print(json.dumps(run_robot_sim({str(cfg)!r}, {port}, duration={duration}, out={(None if out is None else str(out))!r}, wait_s=60)))")
    if cpu is not None:
        code = f"import os; os.sched_setaffinity(0, {{{cpu}}}); " + code
    p = subprocess.Popen([sys.executable, "-u", "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = p.stdout.readline()  # "robot-sim: ... waiting"
    assert "waiting" in line, line + p.stderr.read()
    return p


def test_robot_sim_holds_brakes_and_records_when_the_runner_is_killed(dep200, tmp_path):
    # through the command (`flexjoint robot-sim ... --out`), which also builds the report
    d, cfg = dep200
    port = _free_port()
    out = tmp_path / "out"
    rs = subprocess.Popen([sys.executable, "-u", "-m", "flexjoint", "robot-sim", str(cfg), "--port", str(port),
                           "--duration", "3", "--out", str(out), "--wait", "60"], stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True)
    head = ""
    while "waiting" not in head:
        line = rs.stdout.readline()
        assert line, head + rs.stderr.read()
        head += line
    rt = subprocess.Popen([str(d.runner), "--robot", f"127.0.0.1:{port}", "--duration", "3", "--max-losses", "1000"],
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert "flexjoint-rt:" in rt.stdout.readline()
    time.sleep(1.0)
    rt.send_signal(signal.SIGKILL)  # the runner dies mid-run
    rt.wait()
    text, err = rs.communicate(timeout=120)
    assert rs.returncode == 1, text + err
    assert "controller_lost" in text and "stopped talking" in text
    from flexjoint.sim import RunResult

    res = RunResult.load(next((out / "runs").iterdir()))
    info = res.meta["robot_sim"]
    assert res.status == "controller_lost" and "stopped talking" in res.message and "braked" in res.message
    assert info["braked_from_sample"] is not None and info["commands"] > 0.5 * RATE
    # braked: the motors stopped (velocity ~ 0 at the end)
    assert np.abs(res.signals["dtheta"][-1]).max() < 0.05
    assert "e_theta" in res.signals and res.signals["e_theta"].shape[1] == 3
    # the loop's timing per sample: the command applied answers the sample's own STATE (but where
    # a late wake-up on this loaded machine made the robot hold) until the runner died, then the
    # last one is held for h periods, and the brake applies none
    b, h = info["braked_from_sample"], info["hold_periods"]
    age = np.arange(res.t.size) - res.signals["cmd_seq"]
    assert (age[:b] >= 0).all() and (age[:b - h] == 0).mean() > 0.5
    assert (np.diff(age[b - h:b]) == 1).all() and (res.signals["cmd_seq"][b:] == -1).all()
    assert (out / "summary.json").exists() and (out / "report.html").exists()
    assert "report.html" in text


def test_robot_sim_counts_and_rejects_bad_commands(dep200, tmp_path):
    _, cfg = dep200
    port = _free_port()
    rs = _robot_sim(cfg, port, None, 0.5)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.settimeout(10)
    n, T = 3, 1.0 / RATE
    s.sendto(pack(HELLO, 0, n, 0.5), ("127.0.0.1", port))  # wrong period: refused, no answer
    s.sendto(pack(HELLO, 1, n, T), ("127.0.0.1", port))
    u = np.zeros(n)
    sent_bad = 0
    seq_seen = []
    while True:
        try:
            d = s.recv(4096)
        except (socket.timeout, ConnectionRefusedError):
            break
        p = parse(d, n)
        if p is None or p[0] != STATE:
            continue
        k = p[1]
        seq_seen.append(k)
        c = pack(COMMAND, k, n, k * T, u)
        s.sendto(c, ("127.0.0.1", port))
        if k >= 2:
            s.sendto(c + b"x", ("127.0.0.1", port))                       # malformed
            s.sendto(c, ("127.0.0.1", port))                              # duplicate
            s.sendto(pack(COMMAND, k - 2, n, 0.0, u), ("127.0.0.1", port))  # reordered
            sent_bad += 1
        if k >= int(0.5 * RATE) - 1:
            break
    out, err = rs.communicate(timeout=60)
    info = json.loads(out.strip().splitlines()[-1])
    assert seq_seen[:3] == [0, 1, 2]
    assert info["malformed"] >= sent_bad - 3 and info["duplicate"] >= sent_bad - 3
    assert info["reordered"] >= sent_bad - 3
    assert info["malformed"] <= sent_bad and info["duplicate"] <= sent_bad and info["reordered"] <= sent_bad


def test_module_command_line_refuses_bad_input(dep200, tmp_path):
    from flexjoint.deploy.__main__ import main

    _, cfg = dep200
    assert main(["robot-sim", str(cfg), "--port", "0"]) == 2
    assert main(["robot-sim", str(cfg), "--port", "5999", "--wait", "10"]) == 2
    assert main(["deploy", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "d")]) == 2
    bad = tmp_path / "ideal.toml"
    bad.write_text(cfg.read_text().replace('scenario = "paper"', 'scenario = "ideal"'))
    assert main(["deploy", str(bad), "--out", str(tmp_path / "d")]) == 2
