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

// ---- The equivalent PID (not in the paper) ------------------------------------------------
// With its gains frozen, SL-FLC is a PID: integrating eq. 19 gives
// d_hat = d_hat(0) - alpha_d (e2 + k2_des e1 + k1_des integral(e1)) + const, so eq. 10 becomes
// u_b = b2 e1 + b1 e2 + b3 integral(e1) + const with b1, b2, b3 of eq. 29 (stability.hpp). The
// PID's accumulated part q (so u_b = k1 e1 + k2 e2 + q) moves per unit time by
//   q' = (b1 - k2) e2' + (b2 - k1) e2 + b3 e1,
// i.e. the P and D actions beyond k(0) are integrated from the derivatives of their errors
// (the incremental, "velocity" form of the PID), the I action from e1.
constexpr double pid_increment_rate(double b1, double b2, double b3, double k1, double k2,
                                    double e1, double e2, double e2_dot) noexcept {
    return (b1 - k2) * e2_dot + (b2 - k1) * e2 + b3 * e1;
}
constexpr double pid_feedback(double k1, double k2, double e1, double e2, double q) noexcept {
    return k1 * e1 + k2 * e2 + q;
}

// ---- L1 adaptive augmentation (Hovakimyan and Cao, "L1 Adaptive Control Theory", SIAM 2010,
// Sec. 2.1 and 3.3 (piecewise-constant adaptation); Wu et al., "L1Quad: L1 Adaptive Augmentation
// of Geometric Control for Agile Quadrotors with Performance Guarantees", 2023, eqs. 10-13) ----
// Per axis, with x2' = v + sigma (sigma the lumped, matched uncertainty) and the predictor pole
// a_s = -p < 0:
//   state predictor      x2_hat' = v + sigma_hat + a_s (x2_hat - x2)
//   adaptation (pw-const) sigma_hat(i Ts) = -Phi(Ts)^-1 e^{a_s Ts} x2_tilde(i Ts),
//                          Phi(Ts) = (e^{a_s Ts} - 1) / a_s, x2_tilde = x2_hat - x2
//   control              v = u_bl - u_ad, u_ad = C(s) sigma_hat, C(s) = omega / (s + omega)
// The predictor over one step of length dt with x2, v and sigma_hat held (exact; stable for any
// p dt > 0):
inline double l1_predictor_step(double x2_hat, double x2, double v, double sigma_hat, double p,
                                double dt) noexcept {
    const double decay = std::exp(-p * dt);
    return x2 + decay * (x2_hat - x2) + (1.0 - decay) / p * (v + sigma_hat);
}
// The piecewise-constant adaptation law: -Phi(Ts)^-1 e^{a_s Ts} = -p / (e^{p Ts} - 1) (scalar).
inline double l1_adaptation(double x2_tilde, double p, double ts) noexcept {
    return -p / std::expm1(p * ts) * x2_tilde;
}
// The low-pass filter C(s) = omega / (s + omega) over dt with its input held (exact).
inline double low_pass_step(double y, double input, double omega, double dt) noexcept {
    return input + (y - input) * std::exp(-omega * dt);
}

// ---- INDI of the outer loop (Smeur, Chu and de Croon, "Cascaded incremental nonlinear dynamic
// inversion for MAV disturbance rejection", Control Eng. Practice 2018 (arXiv 2016), eq. 14;
// Tal and Karaman, "Accurate tracking of aggressive quadrotor trajectories using incremental
// nonlinear dynamic inversion and differential flatness", IEEE TCST 2021, eq. 22) ------------
// For x2' = G v + d with G = 1 (v is the virtual acceleration of eq. 5), the increment of the
// control from the acceleration error: v = v0_f + G^-1 (a_des - a_f), with v0_f the applied
// command and a_f the measured acceleration through the same filter (so they are synchronised).
constexpr double indi_command(double command_filtered, double a_desired,
                              double a_filtered) noexcept {
    return command_filtered + (a_desired - a_filtered);
}

}  // namespace slflc
