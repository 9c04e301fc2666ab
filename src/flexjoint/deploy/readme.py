"""``DIR/README.md`` of a deployment: how to call the library from C, from ros2_control, and check it."""

from __future__ import annotations

from pathlib import Path

__all__ = ["write_readme", "C_EXAMPLE", "ROS2"]

#: the C example of the README (tests compile it against a deployed library)
C_EXAMPLE = r"""#include <stdio.h>
#include "flexjoint_controller.h"

/* your robot's I/O: replace these two with your driver's calls */
static void read_robot(double *theta, double *tau, int n) { for (int i = 0; i < n; i++) theta[i] = tau[i] = 0.0; }
static void write_robot(const double *u, int n) { (void)u; (void)n; }

int main(void) {
    fj_controller *c = fj_create("controller.params");
    if (!c) { fprintf(stderr, "fj_create: %s\n", fj_last_error()); return 1; }
    int n = fj_n_joints(c);
    double T = fj_period(c), theta[64], tau[64], u[64];
    read_robot(theta, tau, n);
    fj_reset(c, 0.0, theta, tau);                 /* the robot at rest */
    for (long k = 0; k < 3000; k++) {             /* your loop: one call per period T */
        read_robot(theta, tau, n);
        int rc = fj_step(c, k * T, theta, tau, NULL, u);  /* NULL: the built-in trajectory */
        if (rc != 0) {                            /* u is 0 (the safe value); stop the robot */
            fprintf(stderr, "fj_step: %s\n", fj_last_error());
            break;
        }
        write_robot(u, n);
    }
    fj_destroy(c);
    return 0;
}
"""

#: the ros2_control sketch of the README (tests compile it with c++ against a stub of the
#: ros2_control types it uses, drive it and compare its commands with the simulator's)
ROS2 = r"""#include <cmath>
#include <string>
#include <vector>
#include "controller_interface/controller_interface.hpp"
#include "flexjoint_controller.h"

// parameters: params (path of controller.params), joints (names); the controller_manager's
// update_rate must be the deployed controller's rate. Export with PLUGINLIB_EXPORT_CLASS.
class FlexjointController : public controller_interface::ControllerInterface {
  fj_controller *c_ = nullptr;
  std::vector<std::string> joints_;
  std::vector<double> theta_, tau_, u_;
  long k_ = 0;
  void read_state() {  // state interfaces: every joint's motor_position, then every joint's torque
    for (size_t i = 0; i < theta_.size(); ++i) {
      theta_[i] = state_interfaces_[i].get_value();
      tau_[i] = state_interfaces_[theta_.size() + i].get_value();
    }
  }
 public:
  controller_interface::CallbackReturn on_init() override {
    auto_declare<std::string>("params", "controller.params");
    auto_declare<std::vector<std::string>>("joints", {});
    return controller_interface::CallbackReturn::SUCCESS;
  }
  controller_interface::InterfaceConfiguration command_interface_configuration() const override {
    controller_interface::InterfaceConfiguration cfg{controller_interface::interface_configuration_type::INDIVIDUAL, {}};
    for (const auto &j : joints_) cfg.names.push_back(j + "/effort");  // motor torque [Nm]
    return cfg;
  }
  controller_interface::InterfaceConfiguration state_interface_configuration() const override {
    controller_interface::InterfaceConfiguration cfg{controller_interface::interface_configuration_type::INDIVIDUAL, {}};
    for (const auto &j : joints_) cfg.names.push_back(j + "/motor_position");  // link-side rad
    for (const auto &j : joints_) cfg.names.push_back(j + "/torque");          // joint torque [Nm]
    return cfg;
  }
  controller_interface::CallbackReturn on_configure(const rclcpp_lifecycle::State &) override {
    c_ = fj_create(get_node()->get_parameter("params").as_string().c_str());  // allocates here, not in update
    joints_ = get_node()->get_parameter("joints").as_string_array();
    if (!c_) { RCLCPP_ERROR(get_node()->get_logger(), "%s", fj_last_error()); return controller_interface::CallbackReturn::ERROR; }
    if ((int)joints_.size() != fj_n_joints(c_) || get_update_rate() != (unsigned)std::lround(1.0 / fj_period(c_))) {
      RCLCPP_ERROR(get_node()->get_logger(), "needs %d joints at %.0f Hz", fj_n_joints(c_), 1.0 / fj_period(c_));
      return controller_interface::CallbackReturn::ERROR;
    }
    theta_.resize(joints_.size()); tau_.resize(joints_.size()); u_.resize(joints_.size());
    return controller_interface::CallbackReturn::SUCCESS;
  }
  controller_interface::CallbackReturn on_activate(const rclcpp_lifecycle::State &) override {
    read_state(); fj_reset(c_, 0.0, theta_.data(), tau_.data()); k_ = 0;  // the robot at rest
    return controller_interface::CallbackReturn::SUCCESS;
  }
  controller_interface::return_type update(const rclcpp::Time &, const rclcpp::Duration &) override {
    read_state();
    int rc = fj_step(c_, k_++ * fj_period(c_), theta_.data(), tau_.data(), nullptr, u_.data());
    for (size_t i = 0; i < u_.size(); ++i) command_interfaces_[i].set_value(u_[i]);  // u = 0 on an error
    return rc == 0 ? controller_interface::return_type::OK : controller_interface::return_type::ERROR;
  }
  ~FlexjointController() override { fj_destroy(c_); }
};
"""


def write_readme(out, *, ctrl, model, name) -> Path:
    """Write ``out/README.md``.

    Parameters
    ----------
    out : path
        The deployment directory.
    ctrl : Controller
        The deployed controller (its rate).
    model : RobotModel
        Its robot (name, n).
    name : str
        The controller's name.
    """
    n = int(model.n)
    rate = float(ctrl.rate_hz)
    text = f"""# Deployed flexjoint controller: `{name}` on `{model.name}`

{n} joints, {rate:g} Hz (period {1e6 / rate:.4g} µs). Files:

| file | what |
|---|---|
| `libflexjoint_controller.so` | the controller, its measurement processing (filtered differences of θ and τ, the delay predictor) and the built-in trajectory; needs only libc and libm |
| `flexjoint_controller.h` | the C API |
| `controller.params` (+ `trajectory.f64`) | gains, model, options, filter settings, trajectory (read by `fj_create`; retuning = a new params file) |
| `flexjoint-rt` | real-time runner speaking flexjoint's UDP robot protocol (`./flexjoint-rt --robot HOST:PORT --duration S --stats stats.json`) |

Units: `theta` motor angles [rad, link side], `tau` joint torques [Nm], `u` motor torque command [Nm];
`ref` = NULL (built-in trajectory) or 5·n doubles (q_d and 4 derivatives, derivative-major).
Call `fj_step` once per period with `t = t0 + k·T`; it allocates nothing and takes no lock.
On a negative return code `u` is 0 (zero torque): stop the robot. A loop that sleeps between
steps calls `fj_warm(c, NULL)` shortly before each `fj_step` (the next step on a scratch copy of
the state, nothing changes): after a sleep the step's code and data are out of the caches and
`fj_step` takes up to twice as long.

`flexjoint-rt` sleeps until `--spin-us` (default 150 µs) before each deadline, runs `fj_warm`
(`--no-warm`: not) and spins until the deadline; `--cpu N` pins it to CPU N; it holds the CPUs'
wake-up latency at 0 through `/dev/cpu_dma_latency` when permitted (`--no-pm-qos`: not). With two
CPUs or more a standby thread on another CPU (`--standby-cpu N`) wakes `--standby-us` (default 100 µs)
after each deadline and runs the cycle when the primary has not (`--no-standby`: not). Its `--stats` file
has `step_us` (the `fj_step` call), `wake_latency_us` and `command_us` (deadline to COMMAND sent),
`missed` and `standby.cycles` (the cycles the standby ran).

## From your own C/C++ loop

```c
{C_EXAMPLE}```

Build: `cc -O2 -o myloop myloop.c -I. -L. -lflexjoint_controller -Wl,-rpath,'$ORIGIN' -lm`

## From ros2_control (a sketch)

A controller plugin (`controller_interface::ControllerInterface`). flexjoint's tests compile it
with `c++ -std=c++17` against a stub that declares the ros2_control types it uses and drive it
through a replayed simulation; it has not been built against ROS 2 itself.

```cpp
{ROS2}```

## Check it

- `nm -D --undefined-only libflexjoint_controller.so` lists only libc/libm symbols; `ldd` shows no libpython.
- From Python: `flexjoint.deploy.load(".")` gives `reset(t0, theta, tau)` and `step(t, theta, tau, ref=None)`.
- Replay a simulation: `flexjoint simulate CONFIG.toml --log-measurements` (with `store_rate_hz = 0`),
  then `fj_reset` with its first `theta_meas`/`tau_meas` sample and `fj_step` on every sample: the
  library's `u` equals the logged `u` bit for bit wherever the run did not saturate.
- Against the simulated robot: `flexjoint robot-sim CONFIG.toml --port 5555 --out run/` in one shell,
  `./flexjoint-rt --robot 127.0.0.1:5555 --duration 10 --stats stats.json` in another; then
  `flexjoint report run/`.
"""
    p = Path(out) / "README.md"
    p.write_text(text)
    return p
