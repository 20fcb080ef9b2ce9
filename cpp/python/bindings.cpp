// Python bindings of the slflc core and simulations (nanobind). Configuration errors become
// ValueError with the core's one-line message naming the field; nothing here re-implements a law.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/array.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/variant.h>

#include <cmath>
#include <vector>

#include "bind_common.hpp"
#include "slflc/slflc.hpp"
#include "slflc/sim/second_order.hpp"
#include "slflc/sim/timing.hpp"
#include "slflc/sim/vec.hpp"

namespace nb = nanobind;
using namespace nb::literals;

namespace {

using slflc_bindings::raise_if_failed;
using slflc_bindings::to_numpy;

nb::dict counters_dict(const slflc::AxisCounters& c) {
    nb::dict d;
    d["steps"] = c.steps;
    d["rejected"] = c.rejected;
    d["saturated"] = c.saturated;
    return d;
}

// One law of the core's registry (slflc/controller.hpp) in the module's `laws` table.
template <class Axis>
void add_law(nb::dict& laws) {
    nb::dict law;
    law["label"] = Axis::law.label;
    law["accelerometer"] = Axis::law.accelerometer;
    law["colour"] = Axis::law.colour;
    law["params"] = nb::type<typename Axis::params_type>();
    law["axis"] = nb::type<Axis>();
    laws[Axis::law.key] = law;
}
template <std::size_t... I>
void add_laws(nb::dict& laws, std::index_sequence<I...>) {
    (add_law<std::variant_alternative_t<I, slflc::Laws::Law>>(laws), ...);
}

template <class Axis, class Params>
void bind_axis(nb::module_& m, const char* name, const char* doc) {
    nb::class_<Axis>(m, name, doc)
        .def(
            "__init__",
            [](Axis* self, const Params& params) {
                raise_if_failed(slflc::check(params));
                new (self) Axis();
                self->configure(params);
            },
            "params"_a)
        .def(
            "step",
            [](Axis& self, double position, double velocity, double reference_position,
               double reference_velocity, double reference_acceleration, double dt,
               double acceleration) {
                return self.step({position, velocity, acceleration},
                                 {reference_position, reference_velocity, reference_acceleration},
                                 dt);
            },
            "position"_a, "velocity"_a, "reference_position"_a = 0.0,
            "reference_velocity"_a = 0.0, "reference_acceleration"_a = 0.0, "dt"_a = 0.01,
            "acceleration"_a = slflc::unset,
            "One controller step. Returns an AxisOutput; a rejected step holds the last command.")
        .def("reset", &Axis::reset)
        .def_prop_ro("k1", &Axis::k1)
        .def_prop_ro("k2", &Axis::k2)
        .def_prop_ro("disturbance_estimate", &Axis::disturbance_estimate)
        // a copy: changing parameters goes through construction and its checks
        .def_prop_ro(
            "params", [](const Axis& a) { return a.params(); },
            "A copy of the parameters (read-only: mutating it does not affect the axis).")
        .def_prop_ro("counters", [](const Axis& a) { return counters_dict(a.counters()); });
}

nb::dict run_dict(slflc::sim::SecondOrderRun&& run) {
    nb::dict d;
    d["time"] = to_numpy(std::move(run.time));
    d["x1"] = to_numpy(std::move(run.x1));
    d["x2"] = to_numpy(std::move(run.x2));
    d["u"] = to_numpy(std::move(run.u));
    d["v"] = to_numpy(std::move(run.v));
    d["k1"] = to_numpy(std::move(run.k1));
    d["k2"] = to_numpy(std::move(run.k2));
    d["disturbance_estimate"] = to_numpy(std::move(run.disturbance_estimate));
    d["disturbance"] = to_numpy(std::move(run.disturbance));
    d["status"] = to_numpy(std::move(run.status));
    d["exit"] = run.exit;
    d["exit_status"] = run.exit_status;
    return d;
}

}  // namespace

NB_MODULE(_core, m) {
    m.doc() = "slflc control core (C++17, header-only) and simulations";
    slflc_bindings::bind_flight(m);

    nb::enum_<slflc::StepStatus>(m, "StepStatus")
        .value("ok", slflc::StepStatus::ok)
        .value("rejected_measurement", slflc::StepStatus::rejected_measurement)
        .value("rejected_reference", slflc::StepStatus::rejected_reference)
        .value("rejected_dt", slflc::StepStatus::rejected_dt)
        .value("rejected_overflow", slflc::StepStatus::rejected_overflow)
        .value("not_configured", slflc::StepStatus::not_configured);

    nb::class_<slflc::AxisOutput>(m, "AxisOutput")
        .def_ro("command", &slflc::AxisOutput::command)
        .def_ro("feedback", &slflc::AxisOutput::feedback)
        .def_ro("feedforward", &slflc::AxisOutput::feedforward)
        .def_ro("e1", &slflc::AxisOutput::e1)
        .def_ro("e2", &slflc::AxisOutput::e2)
        .def_ro("e2_dot", &slflc::AxisOutput::e2_dot)
        .def_ro("c", &slflc::AxisOutput::c)
        .def_ro("saturated", &slflc::AxisOutput::saturated)
        .def_ro("status", &slflc::AxisOutput::status)
        .def_prop_ro("rejected",
                     [](const slflc::AxisOutput& o) { return o.status != slflc::StepStatus::ok; });

    nb::class_<slflc::AxisLimits>(m, "AxisLimits")
        .def(nb::init<>())
        .def_rw("command_min", &slflc::AxisLimits::command_min)
        .def_rw("command_max", &slflc::AxisLimits::command_max)
        .def_rw("acceleration_filter_tau", &slflc::AxisLimits::acceleration_filter_tau);

    using slflc::FlcParams, slflc::FlcIParams, slflc::SlflcParams, slflc::DobFlcParams;
    using slflc::PidEquivalentParams, slflc::L1Params, slflc::IndiParams;
    // the laws' parameters, bound from their declarations (SLFLC_*_PARAMETERS in the laws' headers)
    slflc_bindings::bind_parameters<FlcParams>(m, "FlcParams", "Traditional FLC (eqs. 3-4)")
        .def_rw("limits", &FlcParams::limits);
    slflc_bindings::bind_parameters<FlcIParams>(m, "FlcIParams", "FLC with integral action (eq. 8)")
        .def_rw("limits", &FlcIParams::limits);
    slflc_bindings::bind_parameters<SlflcParams>(m, "SlflcParams", "Simple-learning FLC (eqs. 10-19)")
        .def_rw("limits", &SlflcParams::limits);
    slflc_bindings::bind_parameters<DobFlcParams>(m, "DobFlcParams", "FLC with a nonlinear disturbance observer")
        .def_rw("limits", &DobFlcParams::limits);
    slflc_bindings::bind_parameters<PidEquivalentParams>(
        m, "PidEquivalentParams", "SL-FLC's equivalent PID at its initial gains (eq. 29)")
        .def_rw("limits", &PidEquivalentParams::limits);
    slflc_bindings::bind_parameters<L1Params>(m, "L1Params", "L1 adaptive augmentation of FLC")
        .def_rw("limits", &L1Params::limits);
    slflc_bindings::bind_parameters<IndiParams>(m, "IndiParams", "INDI of the outer loop")
        .def_rw("limits", &IndiParams::limits);
    m.def("pid_equivalent_of", &slflc::pid_equivalent_of, "params"_a,
          "The equivalent PID (pid_equivalent) of SL-FLC's parameters.");
    m.def(
        "pid_gains",
        [](const PidEquivalentParams& p) {
            const auto b = slflc::pid_gains(p);
            return std::make_tuple(b.b2, b.b1, b.b3);
        },
        "params"_a, "(kp, kd, ki) = (b2, b1, b3) of eq. 29 at k(0).");
    m.def("l1_filter_norm", &slflc::l1_filter_norm, "k1"_a, "k2"_a, "omega"_a,
          "||G||_L1 of L1's filter condition, G = (sI - Am)^-1 b (1 - C(s)) (NaN: not computable).");

    m.def("robust_learning", &slflc::robust_learning, "params"_a,
          "SL-FLC parameters with the named robust preset filled in where they leave it unset.");

    m.def(
        "check_params",
        [](const slflc::AxisParams& params) {
            std::visit([](const auto& p) { raise_if_failed(slflc::check(p)); }, params);
        },
        "params"_a, "Raise ValueError naming the field if the parameters are invalid.");

    bind_axis<slflc::FlcAxis, FlcParams>(m, "FlcAxis", "Traditional FLC of one axis (eqs. 3-4)");
    bind_axis<slflc::FlcIAxis, FlcIParams>(m, "FlcIAxis", "FLC-I of one axis (eq. 8)");
    bind_axis<slflc::SlflcAxis, SlflcParams>(m, "SlflcAxis", "SL-FLC of one axis (eqs. 10-19)");
    bind_axis<slflc::DobFlcAxis, DobFlcParams>(m, "DobFlcAxis",
                                               "FLC with a nonlinear disturbance observer");
    bind_axis<slflc::PidEquivalentAxis, PidEquivalentParams>(
        m, "PidEquivalentAxis", "SL-FLC's equivalent PID of one axis");
    bind_axis<slflc::L1Axis, L1Params>(m, "L1Axis", "L1 adaptive augmentation of FLC, one axis");
    bind_axis<slflc::IndiAxis, IndiParams>(m, "IndiAxis", "INDI of one outer-loop axis");

    // {key: {"label", "accelerometer", "colour", "params", "axis"}}, from the core's registry
    nb::dict laws;
    add_laws(laws, std::make_index_sequence<slflc::Laws::size>{});
    m.attr("laws") = laws;

    m.def(
        "quaternion_from_euler",
        [](double roll, double pitch, double yaw) {
            const slflc::Quaternion q = slflc::quaternion_from_euler(roll, pitch, yaw);
            return std::make_tuple(q.w, q.x, q.y, q.z);
        },
        "roll"_a, "pitch"_a, "yaw"_a,
        "(w, x, y, z) of R = Rz(yaw) Ry(pitch) Rx(roll) (the core's slflc/attitude.hpp).");
    m.def(
        "euler_from_quaternion",
        [](const std::array<double, 4>& q) {
            const slflc::sim::Euler e = slflc::sim::to_euler({q[0], q[1], q[2], q[3]});
            return std::make_tuple(e.roll, e.pitch, e.yaw);
        },
        "q"_a, "(roll, pitch, yaw) of q = (w, x, y, z), R = Rz(yaw) Ry(pitch) Rx(roll).");

    m.def("stability_margin", &slflc::stability_margin, "k1"_a, "k2"_a, "k1_des"_a, "k2_des"_a,
          "alpha_d"_a, "Eq. 30: b1(0) b2(0) - b3(0); positive means A(0) is Hurwitz.");
    m.def(
        "stability_coefficients",
        [](double k1, double k2, double k1_des, double k2_des, double alpha_d) {
            const auto b = slflc::stability_coefficients(k1, k2, k1_des, k2_des, alpha_d);
            return std::make_tuple(b.b1, b.b2, b.b3);
        },
        "k1"_a, "k2"_a, "k1_des"_a, "k2_des"_a, "alpha_d"_a, "Eq. 29: (b1(0), b2(0), b3(0)).");
    m.def(
        "stability_verdict",
        [](double k1, double k2, double k1_des, double k2_des, double alpha_d) {
            return std::string(
                slflc::describe(slflc::stability_verdict(k1, k2, k1_des, k2_des, alpha_d)));
        },
        "k1"_a, "k2"_a, "k1_des"_a, "k2_des"_a, "alpha_d"_a,
        "'stable' or the Routh-Hurwitz inequality of eqs. 28-30 that fails.");

    m.def(
        "sampled_slflc_loop",
        [](double k1, double k2, double k1_des, double k2_des, double alpha_d, double tau_a,
           double dt, double lag) {
            const slflc::SampledLoop loop =
                slflc::sampled_slflc_loop(k1, k2, k1_des, k2_des, alpha_d, tau_a, dt, lag);
            const auto matrices = [](const slflc::SampledSystem& s) {
                nb::list A, B, C, D;
                for (int i = 0; i < s.states; ++i) {
                    nb::list a, b;
                    for (int j = 0; j < s.states; ++j) a.append(s.A[i][j]);
                    for (int j = 0; j < s.inputs; ++j) b.append(s.B[i][j]);
                    A.append(a);
                    B.append(b);
                }
                for (int i = 0; i < s.outputs; ++i) {
                    nb::list c, d;
                    for (int j = 0; j < s.states; ++j) c.append(s.C[i][j]);
                    for (int j = 0; j < s.inputs; ++j) d.append(s.D[i][j]);
                    C.append(c);
                    D.append(d);
                }
                return nb::make_tuple(A, B, C, D);
            };
            nb::dict d;
            d["plant"] = matrices(loop.plant);
            d["controller"] = matrices(loop.controller);
            return d;
        },
        "k1"_a, "k2"_a, "k1_des"_a, "k2_des"_a, "alpha_d"_a, "acceleration_filter_tau"_a, "dt"_a,
        "lag"_a = 0.0,
        "The sampled SL-FLC loop's (A, B, C, D) of plant (inputs v, d) and controller (inputs x1, x2).");

    m.def(
        "simulate_second_order",
        [](const slflc::AxisParams& params, double delta_gain, double w, double x1_0, double x2_0,
           double duration, double sample_time, int substeps) {
            if (!(std::isfinite(duration) && duration > 0))
                throw nb::value_error("duration: must be a finite number > 0");
            if (!(std::isfinite(sample_time) && sample_time > 0 && sample_time <= duration))
                throw nb::value_error("sample_time: must be > 0 and <= duration");
            if (substeps < 1 || substeps > 10000)
                throw nb::value_error("substeps: must be an integer in [1, 10000]");
            if (!std::isfinite(delta_gain) || !std::isfinite(w) || !std::isfinite(x1_0) ||
                !std::isfinite(x2_0))
                throw nb::value_error("plant: delta_gain, w and x0 must be finite");
            slflc::AxisController controller;
            raise_if_failed(controller.configure(params));
            slflc::sim::SecondOrderRun run;
            {
                nb::gil_scoped_release release;
                run = slflc::sim::simulate_second_order(controller, {delta_gain, w},
                                                        {x1_0, x2_0}, duration, sample_time,
                                                        substeps);
            }
            return run_dict(std::move(run));
        },
        "params"_a, "delta_gain"_a, "w"_a, "x1_0"_a, "x2_0"_a, "duration"_a, "sample_time"_a,
        "substeps"_a = 10,
        "Closed loop of eq. 33 (x2' = x2^3 + u + delta_gain x1^2 + w) at the sample time, RK4.");

    m.def(
        "time_slflc_axis_step",
        [](long steps) {
            if (steps < 1) throw nb::value_error("steps: must be >= 1");
            nb::gil_scoped_release release;
            return slflc::sim::time_slflc_axis_step(steps);
        },
        "steps"_a = 1000000, "Mean ns of one SL-FLC axis step in C++ (benchmark helper).");
}
