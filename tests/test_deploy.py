"""The deployed C library (flexjoint.deploy): symbols, API checks, params identity, bit-for-bit replay.

One library per controller is built per session (``deployed`` fixture; the kernel objects are
cached in $TMPDIR/flexjoint-<uid>/deploy by their kernel key). The 10 s replays on miro3 and
panda are ``-m slow``; the default run replays 0.3 s on miro3 through ctypes and a C host.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import textwrap
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None,
                                reason="no C compiler")

CONTROLLERS = ("pid", "cascaded", "adaptive")
SHORT = 0.3


#: periodic trajectory parameters per robot (miro3: the paper's defaults)
TRAJECTORY_PARAMS = {"miro3": "", "panda": "params = { period = 8.0, a_deg = [10, 10, 10, 10, 10, 10, 10], "
                                           "c = [0, 0, 0, 0, 0, 0, 0], phi = [0, 0, 0, 0, 0, 0, 0] }"}


def _config(path: Path, controller: str, robot: str = "miro3", duration: float = SHORT, options: str = "") -> Path:
    path.write_text(textwrap.dedent(f"""\
        robot = "{robot}"
        scenario = "paper"
        duration = {duration}
        store_rate_hz = 0
        [controller]
        name = "{controller}"
        """) + (f"options = {{ {options} }}\n" if options else "") + '[trajectory]\nname = "periodic"\n'
        + TRAJECTORY_PARAMS[robot] + "\n")
    return path


def _deploy_and_simulate(tmp: Path, controller: str, robot: str, duration: float, options: str = ""):
    from flexjoint.deploy import deploy
    from flexjoint.experiments.config import load_config, resolve_config
    from flexjoint.experiments.runner import build_run
    from flexjoint.sim import simulate

    tag = f"{controller}_{robot}" + (f"_{abs(hash(options))}" if options else "")
    cfg = _config(tmp / f"{tag}.toml", controller, robot, duration, options)
    dep = deploy(cfg, tmp / f"dep_{tag}")
    exp, job, mapping, model = resolve_config(load_config(cfg), str(cfg), base_dir=tmp)
    plant, ctrl, traj, sc, sensors, rate, u_max = build_run(job)
    res = simulate(plant, ctrl, traj, job.duration, rate_hz=rate, sensors=sensors, u_max=u_max)
    return dep, res, u_max


@pytest.fixture(scope="session")
def deployed(tmp_path_factory):
    """{controller: (Deployment, RunResult, u_max)} on miro3, SHORT seconds, paper scenario."""
    from flexjoint import load_robot
    from flexjoint.control import make_controller
    from flexjoint.deploy.build import prebuild

    tmp = tmp_path_factory.mktemp("deploy")
    m = load_robot("miro3")  # the three objects compiled in parallel (2 processes), once per kernel key
    prebuild([make_controller(c, m).compiled().kernel for c in CONTROLLERS], jobs=2)
    return {c: _deploy_and_simulate(tmp, c, "miro3", SHORT) for c in CONTROLLERS}


def _undefined(lib: Path) -> list[tuple[str, str]]:
    """(kind, symbol@version) of every undefined dynamic symbol of ``lib``."""
    out = subprocess.run(["nm", "-D", "--undefined-only", str(lib)], capture_output=True, text=True, check=True).stdout
    return [tuple(ln.split()[-2:]) for ln in out.splitlines() if ln.strip()]


#: weak references every gcc-built shared object has (none is required at run time)
WEAK_OK = {"_ITM_deregisterTMCloneTable", "_ITM_registerTMCloneTable", "__gmon_start__", "__cxa_finalize"}


def _check_symbols(lib: Path):
    """Only glibc symbols (libc, libm, ld.so: versioned GLIBC_*), no Python/numba runtime, no libpython."""
    und = _undefined(lib)
    names = [s.split("@")[0] for _, s in und]
    bad = [s for s in names if s.startswith(("Py", "_Py", "numba", "NRT", "nrt"))]
    assert bad == [], bad
    strong = [s for kind, s in und if kind == "U"]
    assert all("@GLIBC_" in s for s in strong), [s for s in strong if "@GLIBC_" not in s]
    assert {s.split("@")[0] for kind, s in und if kind != "U"} <= WEAK_OK
    ldd = subprocess.run(["ldd", str(lib)], capture_output=True, text=True).stdout
    assert "python" not in ldd.lower()
    libs = {ln.split()[0] for ln in ldd.splitlines() if "=>" in ln}
    assert libs <= {"libm.so.6", "libc.so.6"}, libs


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_library_needs_only_libc_and_libm(deployed, controller):
    dep = deployed[controller][0]
    _check_symbols(dep.library)
    exported = subprocess.run(["nm", "-D", "--defined-only", str(dep.library)], capture_output=True, text=True).stdout
    for f in ("fj_create", "fj_last_error", "fj_n_joints", "fj_period", "fj_reset", "fj_step", "fj_destroy"):
        assert f" {f}" in exported
    assert "attempt_nocopy_reshape" not in exported  # the kernel's helper is hidden


def test_the_symbol_check_can_fail(tmp_path):
    # a library calling a Python API function must fail the check
    src = tmp_path / "bad.c"
    src.write_text("extern int PyGILState_Ensure(void); int f(void) { return PyGILState_Ensure(); }\n")
    lib = tmp_path / "libbad.so"
    subprocess.run(["cc", "-shared", "-fPIC", "-o", str(lib), str(src)], check=True)
    with pytest.raises(AssertionError):
        _check_symbols(lib)
    # and one needing a symbol of another library (unversioned, not glibc's)
    src.write_text("extern int fj_elsewhere(void); int f(void) { return fj_elsewhere(); }\n")
    subprocess.run(["cc", "-shared", "-fPIC", "-o", str(lib), str(src)], check=True)
    with pytest.raises(AssertionError):
        _check_symbols(lib)


def _replay_check(dep, res, u_max, U, codes):
    S = res.signals
    assert (codes == 0).all(), np.unique(codes)
    unsat = ~(np.abs(S["u_cmd"]) >= u_max).any(axis=1)
    assert unsat.sum() > 0.9 * len(unsat)
    same = (U == S["u_cmd"]).all(axis=1)
    bad = np.flatnonzero(unsat & ~same)
    assert bad.size == 0, (f"{bad.size} unsaturated samples differ, first k={bad[0]}: "
                           f"{U[bad[0]]} vs {S['u_cmd'][bad[0]]}")


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_replay_through_ctypes_is_bit_identical(deployed, controller):
    from flexjoint.deploy import load

    dep, res, u_max = deployed[controller]
    c = load(dep.out)
    assert (c.n, c.name, c.robot) == (3, controller, "miro3")
    assert c.period == 1.0 / 3000.0
    U, codes = c.replay(res.t, res.signals["theta_m"], res.signals["tau_m"])
    _replay_check(dep, res, u_max, U, codes)


HOST = r"""
#include <stdio.h>
#include <stdlib.h>
#include "flexjoint_controller.h"
/* replay: argv[1] params, argv[2] input (N, 1 + 2n doubles: t, theta, tau), argv[3] output (N, n);
 * argv[4] = "warm": fj_warm before every fj_step */
int main(int argc, char **argv) {
    fj_controller *c = fj_create(argv[1]);
    if (!c) { fprintf(stderr, "%s\n", fj_last_error()); return 2; }
    int n = fj_n_joints(c);
    FILE *in = fopen(argv[2], "rb"), *out = fopen(argv[3], "wb");
    double row[1 + 2 * 64], u[64];
    long k = 0;
    while (fread(row, sizeof(double), 1 + 2 * n, in) == (size_t)(1 + 2 * n)) {
        if (k == 0 && fj_reset(c, row[0], row + 1, row + 1 + n) != 0) return 3;
        if (argc > 4 && fj_warm(c, NULL) != 0) return 5;
        int rc = fj_step(c, row[0], row + 1, row + 1 + n, NULL, u);
        if (rc != 0) { fprintf(stderr, "k=%ld rc=%d %s\n", k, rc, fj_last_error()); return 4; }
        fwrite(u, sizeof(double), n, out);
        k++;
    }
    fclose(in); fclose(out); fj_destroy(c);
    return 0;
}
"""


def build_host(tmp_path: Path, dep_dir: Path) -> Path:
    src = tmp_path / "host.c"
    src.write_text(HOST)
    exe = tmp_path / "host"
    subprocess.run(["cc", "-O2", "-o", str(exe), str(src), "-I", str(dep_dir), "-L", str(dep_dir),
                    "-lflexjoint_controller", f"-Wl,-rpath,{dep_dir}", "-lm"], check=True)
    return exe


def replay_c(tmp_path, dep, res, warm=False):
    exe = build_host(tmp_path, dep.out)
    n = res.signals["theta_m"].shape[1]
    rows = np.column_stack([res.t, res.signals["theta_m"], res.signals["tau_m"]]).astype("<f8")
    rows.tofile(tmp_path / "in.f64")
    subprocess.run([str(exe), str(dep.params), str(tmp_path / "in.f64"), str(tmp_path / "out.f64"),
                    *(["warm"] if warm else [])], check=True)
    return np.fromfile(tmp_path / "out.f64", "<f8").reshape(-1, n)


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_replay_from_a_c_host_is_bit_identical(deployed, controller, tmp_path):
    dep, res, u_max = deployed[controller]
    U = replay_c(tmp_path, dep, res)
    _replay_check(dep, res, u_max, U, np.zeros(len(U), int))


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_fj_warm_changes_nothing(deployed, controller, tmp_path):
    # a warm-up step before every step (what flexjoint-rt does after sleeping): the same commands
    dep, res, u_max = deployed[controller]
    U = replay_c(tmp_path, dep, res, warm=True)
    _replay_check(dep, res, u_max, U, np.zeros(len(U), int))


def test_fj_warm_with_an_explicit_reference_and_before_reset(deployed):
    from flexjoint.deploy import load
    from flexjoint.deploy.library import ERRORS

    dep, res, _ = deployed["adaptive"]
    S = res.signals
    ref = np.stack([S["q_d"], S["dq_d"], S["ddq_d"], S["d3q_d"], S["d4q_d"]], axis=1)
    a, b = load(dep.out), load(dep.out)
    assert ERRORS[b.warm()] == "FJ_ERESET"
    a.reset(0.0, S["theta_m"][0], S["tau_m"][0])
    b.reset(0.0, S["theta_m"][0], S["tau_m"][0])
    for k in range(0, 200):
        t = res.t[k]
        assert b.warm(None if k % 2 else ref[k]) == 0  # (the table's row, or the given reference)
        assert (a.step(t, S["theta_m"][k], S["tau_m"][k], ref[k]) == b.step(t, S["theta_m"][k], S["tau_m"][k], ref[k])).all()


def test_step_checks_its_inputs(deployed):
    from flexjoint.deploy import load
    from flexjoint.deploy.library import ERRORS

    dep, res, _ = deployed["pid"]
    c = load(dep.out)
    th, ta = res.signals["theta_m"], res.signals["tau_m"]
    T = c.period
    rc, u = c.step_code(0.0, th[0], ta[0])
    assert ERRORS[rc] == "FJ_ERESET" and (u == 0).all()
    c.reset(0.0, th[0], ta[0])
    assert ERRORS[c.step_code(0.0, th[0], ta[0])[0]] == "FJ_OK"
    bad = th[1].copy()
    bad[1] = np.nan
    rc, u = c.step_code(T, bad, ta[1])
    assert ERRORS[rc] == "FJ_ENONFINITE" and (u == 0).all() and "finite" in c.last_error()
    assert ERRORS[c.step_code(0.0, th[1], ta[1])[0]] == "FJ_ETIME"  # backwards
    assert ERRORS[c.step_code(3 * T, th[1], ta[1])[0]] == "FJ_ESKIP"
    assert ERRORS[c.step_code(1.5 * T, th[1], ta[1])[0]] == "FJ_ETIME"  # off the grid
    assert ERRORS[c.step_code(T, th[1], ta[1], ref=np.full((5, 3), np.inf))[0]] == "FJ_ENONFINITE"
    # the failed calls changed nothing: the next sample is still the replay's
    rc, u = c.step_code(T, th[1], ta[1])
    assert rc == 0 and (u == res.signals["u_cmd"][1]).all()
    # a held period (lost measurement) advances the clock: the next step is at 3T, not 2T
    assert c.hold(2 * T) == 0
    assert ERRORS[c.step_code(2 * T, th[2], ta[2])[0]] == "FJ_ETIME"
    assert ERRORS[c.hold(4 * T)] == "FJ_ESKIP"
    rc, u = c.step_code(3 * T, th[3], ta[3])
    assert rc == 0 and np.isfinite(u).all()


def test_an_explicit_reference_equals_the_built_in_one(deployed):
    from flexjoint.deploy import load

    dep, res, _ = deployed["cascaded"]
    S = res.signals
    ref = np.stack([S["q_d"], S["dq_d"], S["ddq_d"], S["d3q_d"], S["d4q_d"]], axis=1)
    a, b = load(dep.out), load(dep.out)
    a.reset(0.0, S["theta_m"][0], S["tau_m"][0])
    b.reset(0.0, S["theta_m"][0], S["tau_m"][0])
    for k in range(0, 200):
        t = res.t[k]
        assert (a.step(t, S["theta_m"][k], S["tau_m"][k]) == b.step(t, S["theta_m"][k], S["tau_m"][k], ref[k])).all()


def _edit(src: Path, dst: Path, old: str, new: str) -> Path:
    text = src.read_text()
    assert old in text
    dst.write_text(text.replace(old, new, 1))
    return dst


def test_params_of_another_version_or_robot_are_refused(deployed, tmp_path):
    from flexjoint.deploy import LibraryError, load

    dep = deployed["pid"][0]
    shutil.copy(dep.out / "trajectory.f64", tmp_path / "trajectory.f64")
    p = _edit(dep.params, tmp_path / "v2.params", "flexjoint-controller-params 1", "flexjoint-controller-params 2")
    with pytest.raises(LibraryError, match="format version 2, this library reads version 1"):
        load(dep.out, p)
    p = _edit(dep.params, tmp_path / "robot.params", "robot miro3 ", "robot panda ")
    with pytest.raises(LibraryError, match="params for robot 'panda'.*built for robot 'miro3'"):
        load(dep.out, p)
    text = dep.params.read_text()
    key = text.split("\ncontroller pid ", 1)[1].split()[0]
    p = _edit(dep.params, tmp_path / "key.params", key, "0" * 64)
    with pytest.raises(LibraryError, match="kernel version 000000000000"):
        load(dep.out, p)
    other = deployed["cascaded"][0]  # a params file of another controller
    shutil.copy(other.out / "trajectory.f64", tmp_path / "trajectory.f64")
    shutil.copy(other.params, tmp_path / "c2.params")
    with pytest.raises(LibraryError, match="controller 'cascaded'.*runs 'pid'"):
        load(dep.out, tmp_path / "c2.params")
    # a changed trajectory table is detected
    shutil.copy(dep.params, tmp_path / "ok.params")
    tb = np.fromfile(dep.out / "trajectory.f64", "<f8")
    tb[10] += 1e-9
    tb.tofile(tmp_path / "trajectory.f64")
    with pytest.raises(LibraryError, match="checksum"):
        load(dep.out, tmp_path / "ok.params")


def test_fj_step_allocates_nothing(deployed, tmp_path):
    # the host defines malloc/calloc/realloc/free (counting, then glibc's): the library's calls
    # resolve to them, so any allocation inside fj_step is counted
    dep = deployed["adaptive"][0]
    pre = tmp_path / "count.c"
    pre.write_text(textwrap.dedent(r"""
        #include <stddef.h>
        extern void *__libc_malloc(size_t); extern void *__libc_calloc(size_t, size_t);
        extern void *__libc_realloc(void *, size_t); extern void __libc_free(void *);
        long fj_test_allocs = 0; int fj_test_counting = 0;
        void *malloc(size_t n) { fj_test_allocs += fj_test_counting; return __libc_malloc(n); }
        void *calloc(size_t a, size_t b) { fj_test_allocs += fj_test_counting; return __libc_calloc(a, b); }
        void *realloc(void *p, size_t n) { fj_test_allocs += fj_test_counting; return __libc_realloc(p, n); }
        void free(void *p) { fj_test_allocs += fj_test_counting; __libc_free(p); }
        """))
    host = tmp_path / "h.c"
    host.write_text(textwrap.dedent(r"""
        #include <stdio.h>
        #include "flexjoint_controller.h"
        extern long fj_test_allocs; extern int fj_test_counting;
        int main(int argc, char **argv) {
            fj_controller *c = fj_create(argv[1]);
            if (!c) { fprintf(stderr, "%s\n", fj_last_error()); return 2; }
            double th[3] = {0}, tau[3] = {0}, u[3];
            fj_reset(c, 0.0, th, tau);
            fj_test_counting = 1;
            int rc = 0;
            for (int k = 0; k < 1000; k++) rc |= fj_warm(c, NULL) | fj_step(c, k * fj_period(c), th, tau, NULL, u);
            fj_test_counting = 0;
            long during = fj_test_allocs;
            fj_test_counting = 1;
            fj_destroy(c);  /* the library's frees are counted: the interposition works */
            fj_test_counting = 0;
            printf("%ld %d %ld\n", during, rc, fj_test_allocs - during);
            return 0;
        }"""))
    exe = tmp_path / "h"
    subprocess.run(["cc", "-O1", "-o", str(exe), str(host), str(pre), "-I", str(dep.out), "-L", str(dep.out),
                    "-lflexjoint_controller", f"-Wl,-rpath,{dep.out}", "-lm"], check=True)
    out = subprocess.run([str(exe), str(dep.params)], capture_output=True, text=True, check=True).stdout
    during, rc, freed = map(int, out.split())
    assert (during, rc) == (0, 0) and freed >= 5


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["miro3", "panda"])
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_replay_10_s_bit_identical(tmp_path, controller, robot):
    from flexjoint.deploy import load

    dep, res, u_max = _deploy_and_simulate(tmp_path, controller, robot, 10.0)
    _check_symbols(dep.library)
    U, codes = load(dep.out).replay(res.t, res.signals["theta_m"], res.signals["tau_m"])
    _replay_check(dep, res, u_max, U, codes)
    _replay_check(dep, res, u_max, replay_c(tmp_path, dep, res), np.zeros(len(U), int))


def test_readme_c_example_compiles_and_runs(deployed, tmp_path):
    from flexjoint.deploy.readme import C_EXAMPLE

    dep = deployed["pid"][0]
    readme = (dep.out / "README.md").read_text()
    assert C_EXAMPLE in readme and "ros2_control" in readme
    assert len(C_EXAMPLE.strip().splitlines()) <= 32
    src = tmp_path / "myloop.c"
    src.write_text(C_EXAMPLE)
    exe = tmp_path / "myloop"
    subprocess.run(["cc", "-O2", "-Wall", "-Werror", "-o", str(exe), str(src), "-I", str(dep.out), "-L", str(dep.out),
                    "-lflexjoint_controller", f"-Wl,-rpath,{dep.out}", "-lm"], check=True)
    r = subprocess.run([str(exe)], cwd=dep.out, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("controller, options", [
    ("adaptive", "delay_samples = 2, consistency = true, adapt_params = \"all\""),
    ("cascaded", "monitor = true, delay_samples = 1, derivatives = \"numerical\""),
    ("pid", "friction_compensation = false"),
])
def test_replay_with_options_is_bit_identical(tmp_path, controller, options):
    # options are runtime values in the packed buffer: the same compiled library runs them
    from flexjoint.deploy import load

    dep, res, u_max = _deploy_and_simulate(tmp_path, controller, "miro3", 0.2, options)
    U, codes = load(dep.out).replay(res.t, res.signals["theta_m"], res.signals["tau_m"])
    _replay_check(dep, res, u_max, U, codes)


#: the ros2_control types the README's sketch uses, with the signatures of ros2_control (Humble,
#: Jazzy: controller_interface/controller_interface_base.hpp, hardware_interface/loaned_*_interface.hpp,
#: rclcpp_lifecycle's LifecycleNodeInterface), reduced to what a test needs: not ROS 2 itself
ROS2_STUB = r"""
#pragma once
#include <cstdint>
#include <cstdio>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>
namespace rclcpp {
class Time {};
class Duration {};
struct Logger {};
class Parameter {
 public:
  std::string s; std::vector<std::string> v;
  std::string as_string() const { return s; }
  std::vector<std::string> as_string_array() const { return v; }
};
}  // namespace rclcpp
#define RCLCPP_ERROR(logger, ...) (void)(logger), std::fprintf(stderr, __VA_ARGS__), std::fputc('\n', stderr)
namespace rclcpp_lifecycle {
class State {};
class LifecycleNode {
 public:
  std::map<std::string, rclcpp::Parameter> params;
  rclcpp::Parameter get_parameter(const std::string &name) const { return params.at(name); }
  rclcpp::Logger get_logger() const { return {}; }
};
namespace node_interfaces {
class LifecycleNodeInterface {
 public:
  enum class CallbackReturn : uint8_t { SUCCESS = 97, FAILURE = 98, ERROR = 99 };
  virtual ~LifecycleNodeInterface() = default;
  virtual CallbackReturn on_configure(const State &) { return CallbackReturn::SUCCESS; }
  virtual CallbackReturn on_activate(const State &) { return CallbackReturn::SUCCESS; }
  virtual CallbackReturn on_deactivate(const State &) { return CallbackReturn::SUCCESS; }
};
}  // namespace node_interfaces
}  // namespace rclcpp_lifecycle
namespace hardware_interface {
class LoanedCommandInterface {
  double *v_;
 public:
  explicit LoanedCommandInterface(double *v) : v_(v) {}
  void set_value(double x) { *v_ = x; }
};
class LoanedStateInterface {
  const double *v_;
 public:
  explicit LoanedStateInterface(const double *v) : v_(v) {}
  double get_value() const { return *v_; }
};
}  // namespace hardware_interface
namespace controller_interface {
using CallbackReturn = rclcpp_lifecycle::node_interfaces::LifecycleNodeInterface::CallbackReturn;
enum class return_type : std::uint8_t { OK = 0, ERROR = 1 };
enum class interface_configuration_type : std::uint8_t { ALL = 0, INDIVIDUAL = 1, NONE = 2 };
struct InterfaceConfiguration { interface_configuration_type type; std::vector<std::string> names = {}; };
class ControllerInterface : public rclcpp_lifecycle::node_interfaces::LifecycleNodeInterface {
 public:
  virtual InterfaceConfiguration command_interface_configuration() const = 0;
  virtual InterfaceConfiguration state_interface_configuration() const = 0;
  virtual CallbackReturn on_init() = 0;
  virtual return_type update(const rclcpp::Time &time, const rclcpp::Duration &period) = 0;
  virtual void assign_interfaces(std::vector<hardware_interface::LoanedCommandInterface> &&command_interfaces,
                                 std::vector<hardware_interface::LoanedStateInterface> &&state_interfaces) {
    command_interfaces_ = std::move(command_interfaces); state_interfaces_ = std::move(state_interfaces);
  }
  std::shared_ptr<rclcpp_lifecycle::LifecycleNode> get_node() { return node_; }
  unsigned int get_update_rate() const { return update_rate_; }
  template <typename ParameterT> void auto_declare(const std::string &name, const ParameterT &) {
    if (!node_->params.count(name)) throw std::runtime_error("stub: parameter " + name + " not set");
  }
  // (the stub's stand-in for controller_manager's init(): the node's parameters and update rate)
  void stub_init(std::map<std::string, rclcpp::Parameter> params, unsigned int rate) {
    node_ = std::make_shared<rclcpp_lifecycle::LifecycleNode>(); node_->params = std::move(params); update_rate_ = rate;
  }
 protected:
  std::vector<hardware_interface::LoanedCommandInterface> command_interfaces_;
  std::vector<hardware_interface::LoanedStateInterface> state_interfaces_;
 private:
  std::shared_ptr<rclcpp_lifecycle::LifecycleNode> node_;
  unsigned int update_rate_ = 0;
};
}  // namespace controller_interface
"""

#: drives the sketch like controller_manager: init, configure, interfaces, activate, one update per
#: sample of a replayed run (argv: params, rate, input rows t|theta|tau, output u)
ROS2_DRIVER = r"""
#include <cstdlib>
#include "sketch.cpp"
int main(int argc, char **argv) {
  (void)argc;
  FlexjointController c;
  rclcpp::Parameter params, joints;
  params.s = argv[1];
  joints.v = {"j1", "j2", "j3"};
  c.stub_init({{"params", params}, {"joints", joints}}, (unsigned)std::atoi(argv[2]));
  if (c.on_init() != controller_interface::CallbackReturn::SUCCESS) return 2;
  if (c.on_configure(rclcpp_lifecycle::State()) != controller_interface::CallbackReturn::SUCCESS) return 3;
  auto ci = c.command_interface_configuration(), si = c.state_interface_configuration();
  if (ci.names.size() != 3 || si.names.size() != 6 || si.names[1] != "j2/motor_position" || si.names[5] != "j3/torque")
    return 4;
  std::vector<double> cmd(3), st(6);
  std::vector<hardware_interface::LoanedCommandInterface> lc;
  std::vector<hardware_interface::LoanedStateInterface> ls;
  for (auto &x : cmd) lc.emplace_back(&x);
  for (auto &x : st) ls.emplace_back(&x);
  c.assign_interfaces(std::move(lc), std::move(ls));
  FILE *in = std::fopen(argv[3], "rb"), *out = std::fopen(argv[4], "wb");
  double row[7];
  bool active = false;
  while (std::fread(row, sizeof(double), 7, in) == 7) {
    for (int i = 0; i < 6; i++) st[i] = row[1 + i];
    if (!active) {
      if (c.on_activate(rclcpp_lifecycle::State()) != controller_interface::CallbackReturn::SUCCESS) return 5;
      active = true;
    }
    if (c.update(rclcpp::Time(), rclcpp::Duration()) != controller_interface::return_type::OK) return 6;
    std::fwrite(cmd.data(), sizeof(double), 3, out);
  }
  std::fclose(in); std::fclose(out);
  return 0;
}
"""


@pytest.mark.skipif(shutil.which("c++") is None, reason="no C++ compiler")
def test_readme_ros2_control_sketch_compiles_and_replays_the_simulation(deployed, tmp_path):
    # the sketch, compiled against the stub above and driven like controller_manager drives a
    # controller, gives the simulator's commands bit for bit (C3 on miro3)
    from flexjoint.deploy.readme import ROS2

    dep, res, u_max = deployed["adaptive"]
    assert ROS2 in (dep.out / "README.md").read_text()
    inc = tmp_path / "include" / "controller_interface"
    inc.mkdir(parents=True)
    (inc / "controller_interface.hpp").write_text(ROS2_STUB)
    (tmp_path / "sketch.cpp").write_text(ROS2)
    (tmp_path / "driver.cpp").write_text(ROS2_DRIVER)
    exe = tmp_path / "driver"
    r = subprocess.run(["c++", "-std=c++17", "-O2", "-Wall", "-Wextra", "-Werror", "-o", str(exe),
                        str(tmp_path / "driver.cpp"), "-I", str(tmp_path), "-I", str(tmp_path / "include"),
                        "-I", str(dep.out), "-L", str(dep.out), "-lflexjoint_controller", f"-Wl,-rpath,{dep.out}",
                        "-lm"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    S = res.signals
    rows = np.column_stack([res.t, S["theta_m"], S["tau_m"]]).astype("<f8")
    rows.tofile(tmp_path / "in.f64")
    r = subprocess.run([str(exe), str(dep.params), "3000", str(tmp_path / "in.f64"), str(tmp_path / "out.f64")],
                       capture_output=True, text=True)
    assert r.returncode == 0, (r.returncode, r.stderr)
    U = np.fromfile(tmp_path / "out.f64", "<f8").reshape(-1, 3)
    assert U.shape == S["u_cmd"].shape
    _replay_check(dep, res, u_max, U, np.zeros(len(U), int))
    # a controller_manager at another rate is refused in on_configure
    r = subprocess.run([str(exe), str(dep.params), "1000", str(tmp_path / "in.f64"), str(tmp_path / "o2.f64")],
                       capture_output=True, text=True)
    assert r.returncode == 3 and "needs 3 joints at 3000 Hz" in r.stderr


@pytest.mark.skipif(os.environ.get("FLEXJOINT_REQUIRE_AOT") != "1",
                    reason="an install without ahead-of-time kernels (FLEXJOINT_BUILD_KERNELS=0, editable)")
def test_the_install_built_every_shipped_controllers_object():
    # pip install builds the deployable objects (setup.py, build_shipped); a deployment uses them
    from flexjoint import load_robot
    from flexjoint.control import make_controller
    from flexjoint.deploy.build import PREBUILT, SHIPPED_CONTROLLERS, kernel_key, kernel_object

    key, m = kernel_key(), load_robot("miro3")
    for c in SHIPPED_CONTROLLERS:
        assert kernel_object(make_controller(c, m).compiled().kernel, key).parent == PREBUILT, c
