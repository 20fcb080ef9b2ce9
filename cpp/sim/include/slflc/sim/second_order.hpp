// The paper's Section IV example plant (eq. 33) and its closed loop with any axis law.
//   x1' = x2,  x2' = x2^3 + u + Delta(x) + w,  Delta(x) = delta_gain * x1^2,  w constant.
// The controller runs at the sample time Ts; the plant is integrated by fixed-step RK4 with
// `substeps` steps per sample and the input held (zero-order hold). The feedback-linearising map
// (eq. 5) for this plant is u = v - x2^3, so the controller's virtual control v is x2' without
// disturbance.
#pragma once

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "slflc/sim/exit_status.hpp"
#include "slflc/controller.hpp"
#include "slflc/sim/parameters.hpp"

namespace slflc::sim {

// The Section IV study, declared once; defaults are the paper's: k_des = [25, 10], k(0) = [9, 3],
// alpha_i = 0.75, alpha_d = 3, d_hat(0) = 0, x(0) = (5, 0), Delta = x1^2, w = 5, Ts = 0.01 s.
// FLC-I's integral gain is not given by the paper: k_int = 25 keeps s^3 + 10 s^2 + 25 s + 25
// well inside its Routh bound (k_int < k1 k2 = 250); the nominal double pole at -5 moves to
// -6.9 and the integrator adds a slow, lightly damped pair at -1.55 +- 1.1j, the overshoot and
// long settling the paper describes (Remark 3).
#define SLFLC_SECTION_IV_PARAMETERS(P)                                                            \
    P(double, duration, 0.0, 3600.0, open_below, "s", "simulated time", 5.0)                      \
    P(double, sample_time, 0.0, 1.0, open_below, "s", "controller sample time Ts", 0.01)          \
    P(int, substeps, 1, 10000, closed, "", "RK4 steps per sample", 10)                            \
    P(double, x1_0, -100.0, 100.0, closed, "", "initial x1", 5.0)                                 \
    P(double, x2_0, -100.0, 100.0, closed, "", "initial x2", 0.0)                                 \
    P(double, k1_des, 0.0, gain_max, open_below, "", "desired k1 (NCP's and FLC's gain)", 25.0)  \
    P(double, k2_des, 0.0, gain_max, open_below, "", "desired k2", 10.0)                         \
    P(double, k1_initial, 0.0, gain_max, open_below, "", "SL-FLC's k1(0)", 9.0)                  \
    P(double, k2_initial, 0.0, gain_max, open_below, "", "SL-FLC's k2(0)", 3.0)                  \
    P(double, disturbance_estimate_initial, -value_max, value_max, closed, "", "d_hat(0)", 0.0)  \
    P(double, alpha_gains, 0.0, learning_rate_max, closed, "", "alpha_1 = alpha_2", 0.75)        \
    P(double, alpha_d, 0.0, learning_rate_max, closed, "", "alpha_d", 3.0)                       \
    P(double, k_int, 0.0, gain_max, open_below, "", "FLC-I's integral gain", 25.0)               \
    P(double, w, -1e3, 1e3, closed, "", "external disturbance w", 5.0)                           \
    P(double, delta_gain, -1e3, 1e3, closed, "", "modelling error Delta(x) = delta_gain x1^2", 1.0)
SLFLC_PARAMETER_STRUCT(SecondOrderStudy, "second_order", SLFLC_SECTION_IV_PARAMETERS)

// The study's SL-FLC.
inline SlflcParams slflc_params(const SecondOrderStudy& s) noexcept {
    SlflcParams p;
    p.k1_des = s.k1_des;
    p.k2_des = s.k2_des;
    p.k1_initial = s.k1_initial;
    p.k2_initial = s.k2_initial;
    p.disturbance_estimate_initial = s.disturbance_estimate_initial;
    p.alpha1 = p.alpha2 = s.alpha_gains;
    p.alpha_d = s.alpha_d;
    return p;
}

// The SL-FLC of the paper's Section IV study.
inline SlflcParams section_iv_slflc_params() noexcept { return slflc_params(SecondOrderStudy{}); }

struct SecondOrderPlant {
    double delta_gain = 0.0;  // Delta(x) = delta_gain * x1^2 (the paper: 1)
    double w = 0.0;           // external disturbance (the paper: 5)
};

struct SecondOrderState {
    double x1 = 0.0;
    double x2 = 0.0;
};

// Eq. 33.
inline SecondOrderState plant_derivative(const SecondOrderPlant& p, const SecondOrderState& s,
                                         double u) noexcept {
    return {s.x2, s.x2 * s.x2 * s.x2 + u + p.delta_gain * s.x1 * s.x1 + p.w};
}

// Lumped disturbance d = Delta(x) + w (eq. 7).
inline double lumped_disturbance(const SecondOrderPlant& p, const SecondOrderState& s) noexcept {
    return p.delta_gain * s.x1 * s.x1 + p.w;
}

// Eq. 5 for f(x, u) = x2^3 + u: the input that makes x2' = v (+ d).
inline double linearising_input(const SecondOrderState& s, double v) noexcept {
    return v - s.x2 * s.x2 * s.x2;
}

inline SecondOrderState rk4_step(const SecondOrderPlant& p, const SecondOrderState& s, double u,
                                 double h) noexcept {
    const auto add = [](const SecondOrderState& a, const SecondOrderState& k, double f) {
        return SecondOrderState{a.x1 + f * k.x1, a.x2 + f * k.x2};
    };
    const SecondOrderState k1 = plant_derivative(p, s, u);
    const SecondOrderState k2 = plant_derivative(p, add(s, k1, h / 2), u);
    const SecondOrderState k3 = plant_derivative(p, add(s, k2, h / 2), u);
    const SecondOrderState k4 = plant_derivative(p, add(s, k3, h), u);
    return {s.x1 + h / 6 * (k1.x1 + 2 * k2.x1 + 2 * k3.x1 + k4.x1),
            s.x2 + h / 6 * (k1.x2 + 2 * k2.x2 + 2 * k3.x2 + k4.x2)};
}

struct SecondOrderRun {
    std::vector<double> time, x1, x2, u, v, k1, k2, disturbance_estimate, disturbance;
    std::vector<std::uint8_t> status;
    ExitStatus exit = ExitStatus::running;
    std::string exit_status;  // says in words why the run ended
};

// Fly `controller` from x0 for `duration` s at sample time Ts with reference r = 0 (constant
// r1 = reference_position). Sample k is taken at t = k Ts, before the command of step k.
inline SecondOrderRun simulate_second_order(AxisController& controller,
                                            const SecondOrderPlant& plant, SecondOrderState x0,
                                            double duration, double Ts, int substeps,
                                            double reference_position = 0.0) {
    SecondOrderRun run;
    const long steps = std::lround(duration / Ts);
    const auto n = static_cast<std::size_t>(steps + 1);
    for (auto* series : {&run.time, &run.x1, &run.x2, &run.u, &run.v, &run.k1, &run.k2,
                         &run.disturbance_estimate, &run.disturbance})
        series->reserve(n);
    run.status.reserve(n);

    SecondOrderState s = x0;
    const AxisReference reference{reference_position, 0.0, 0.0};
    const double h = Ts / substeps;
    run.exit = ExitStatus::completed;
    run.exit_status = "completed: reached the end time";
    for (long k = 0; k <= steps; ++k) {
        const AxisOutput out = controller.step({s.x1, s.x2}, reference, Ts);
        const double u = linearising_input(s, out.command);
        run.time.push_back(k * Ts);
        run.x1.push_back(s.x1);
        run.x2.push_back(s.x2);
        run.u.push_back(u);
        run.v.push_back(out.command);
        run.k1.push_back(controller.k1());
        run.k2.push_back(controller.k2());
        run.disturbance_estimate.push_back(controller.disturbance_estimate());
        run.disturbance.push_back(lumped_disturbance(plant, s));
        run.status.push_back(static_cast<std::uint8_t>(out.status));
        if (k == steps) break;
        for (int i = 0; i < substeps; ++i) s = rk4_step(plant, s, u, h);
        if (!std::isfinite(s.x1) || !std::isfinite(s.x2) || std::fabs(s.x1) > 1e6 ||
            std::fabs(s.x2) > 1e6) {
            run.exit = ExitStatus::diverged;
            run.exit_status = "diverged: the state left |x| <= 1e6 at t = " +
                              std::to_string((k + 1) * Ts) + " s";
            break;
        }
    }
    return run;
}

}  // namespace slflc::sim
