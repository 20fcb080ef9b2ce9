// The control laws of Mehndiratta et al., "Robust Tracking Control of Aerial Robots via a Simple
// Learning Strategy-Based Feedback Linearization" (IEEE Access 2020), one equation per function.
//
// Conventions (Section II): e1 = r1 - x1, e2 = r2 - x2, and the feedback-linearised plant is
// x2' = u_b + u_f + d, so the closed loop is e2' = -u_b - d (eq. 6 for FLC).
#pragma once

#include <cmath>

namespace slflc {

// Eq. 3: traditional FLC feedback, u_b = k1 e1 + k2 e2.
constexpr double flc_feedback(double k1, double k2, double e1, double e2) noexcept {
    return k1 * e1 + k2 * e2;
}

// Eq. 4: feed-forward of the reference's acceleration, u_f = r2'.
constexpr double feedforward(double r2_dot) noexcept { return r2_dot; }

// Eq. 8: FLC-I feedback, u_b = k1 e1 + k2 e2 + k_int * integral(e1).
constexpr double flc_i_feedback(double k1, double k2, double k_int, double e1, double e2,
                                double e1_integral) noexcept {
    return k1 * e1 + k2 * e2 + k_int * e1_integral;
}

// Eq. 10: SL-FLC feedback, u_b = k e - d_hat.
constexpr double slflc_feedback(double k1, double k2, double e1, double e2,
                                double disturbance_estimate) noexcept {
    return k1 * e1 + k2 * e2 - disturbance_estimate;
}

// Eq. 12: desired closed-loop error dynamics, c = e2' + k2_des e2 + k1_des e1.
constexpr double closed_loop_error(double e2_dot, double e1, double e2, double k1_des,
                                   double k2_des) noexcept {
    return e2_dot + k2_des * e2 + k1_des * e1;
}

// Eq. 13: the cost minimised by gradient descent, C = c^2 / 2.
constexpr double closed_loop_cost(double c) noexcept { return 0.5 * c * c; }

// Eq. 17: gain learning rule, k_i' = alpha_i c e_i.
constexpr double gain_rate(double alpha_i, double c, double e_i) noexcept {
    return alpha_i * c * e_i;
}

// Eq. 19: disturbance-estimate learning rule, d_hat' = -alpha_d c.
constexpr double disturbance_estimate_rate(double alpha_d, double c) noexcept {
    return -alpha_d * c;
}

// ---- Robust modifications of the learning rules (none in the paper) -----------------------
// sigma-modification (Ioannou and Kokotovic, 1983): leakage of an adapted parameter theta toward
// its nominal value, theta' = ... - sigma (theta - theta_0). Bounds theta whenever its driving
// signal is bounded, at the price of a bias of (drive / sigma). Stepped exactly over dt (the
// decay e^{-sigma dt}), so that no rate and no sample time make the step itself unstable.
inline double leakage_step(double theta, double nominal, double sigma, double dt) noexcept {
    return nominal + (theta - nominal) * std::exp(-sigma * dt);
}

// e-modification (Narendra and Annaswamy, 1987): the leakage scaled by the size of the error that
// drives the learning, sigma = nu |c|; it vanishes as the error does.
inline double e_modification_sigma(double nu, double c) noexcept { return nu * std::fabs(c); }

// Smooth parameter projection onto [lo, hi] (Pomet and Praly, 1992, in its scalar form): inside
// [lo + w, hi - w] the rate is left alone; in the boundary layer of width w the part of the rate
// that points outward is scaled down linearly, to nothing at the bound. Continuous in theta, so
// the projected update is Lipschitz; w = 0 (or an unset bound) leaves the rate unchanged.
inline double projected_rate(double rate, double theta, double lo, double hi, double w) noexcept {
    if (!(w > 0.0)) return rate;
    if (rate > 0.0 && hi == hi && theta > hi - w)
        return rate * std::fmax(0.0, (hi - theta) / w);
    if (rate < 0.0 && lo == lo && theta < lo + w)
        return rate * std::fmax(0.0, (theta - lo) / w);
    return rate;
}

// Nonlinear disturbance observer (Remark 4, Chen et al. 2000 [40]) for x2' = v + d, with the
// auxiliary state z and p(x) = L x2:  z' = -L z - L (L x2 + v),  d_hat = z + L x2,
// so that d_hat' = L (d - d_hat).
constexpr double observer_state_rate(double gain, double z, double x2, double v) noexcept {
    return -gain * z - gain * (gain * x2 + v);
}
constexpr double observer_estimate(double gain, double z, double x2) noexcept {
    return z + gain * x2;
}
// The observer over one step of length dt with x2 and v held: the exact solution of the linear
// ODE z' = observer_state_rate(L, z, x2, v) = -L z + f, f its value at z = 0 (stable for any L dt).
inline double observer_state_step(double gain, double z, double x2, double v, double dt) noexcept {
    const double forcing = observer_state_rate(gain, 0.0, x2, v);
    const double decay = std::exp(-gain * dt);
    return decay * z + (1.0 - decay) * forcing / gain;
}

}  // namespace slflc
