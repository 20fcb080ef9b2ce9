// Routh-Hurwitz stability condition of the SL-FLC closed loop, eqs. 24-30.
#pragma once

#include <cmath>

namespace slflc {

// Eq. 29: coefficients of the characteristic polynomial s^3 + b1 s^2 + b2 s + b3 of A(0) (eq. 28).
struct StabilityCoefficients {
    double b1;
    double b2;
    double b3;
};

constexpr StabilityCoefficients stability_coefficients(double k1, double k2, double k1_des,
                                                       double k2_des, double alpha_d) noexcept {
    return {k2 + alpha_d, k1 + k2_des * alpha_d, k1_des * alpha_d};
}

// Eq. 30: b1(0) b2(0) - b3(0)
//   = k2_des alpha_d^2 + (k1 + k2 k2_des - k1_des) alpha_d + k1 k2.
// Positive means A(0) is Hurwitz (given b1, b3 > 0, which hold for positive parameters).
constexpr double stability_margin(double k1, double k2, double k1_des, double k2_des,
                                  double alpha_d) noexcept {
    return k2_des * alpha_d * alpha_d + (k1 + k2 * k2_des - k1_des) * alpha_d + k1 * k2;
}

// Which Routh-Hurwitz inequality fails, if any (eq. 28: all of b1 > 0, b3 > 0, b1 b2 > b3).
enum class StabilityVerdict { stable, b1_not_positive, b3_not_positive, b1b2_not_above_b3 };

constexpr StabilityVerdict stability_verdict(double k1, double k2, double k1_des, double k2_des,
                                             double alpha_d) noexcept {
    const StabilityCoefficients b = stability_coefficients(k1, k2, k1_des, k2_des, alpha_d);
    if (!(b.b1 > 0.0)) return StabilityVerdict::b1_not_positive;
    if (!(b.b3 > 0.0)) return StabilityVerdict::b3_not_positive;
    if (!(stability_margin(k1, k2, k1_des, k2_des, alpha_d) > 0.0))
        return StabilityVerdict::b1b2_not_above_b3;
    return StabilityVerdict::stable;
}

// ---- The sampled loop as the core implements it (not in the paper) ------------------------
// Eq. 30 is a continuous-time check. The loop that flies is sampled: every dt the axis measures
// x1, x2; forms x2' by the low-passed backward difference of x2 (filtered_difference.hpp, gain
// b = 1 - exp(-dt / tau_a)); steps d_hat by forward Euler, d_hat += dt (-alpha_d c) with
// c = e2' + k2_des e2 + k1_des e1 (eqs. 12, 19); and commands v = k1 e1 + k2 e2 - d_hat (eq. 10),
// held over the sample (zero-order hold). Linearised about e = 0 the gains' updates (eq. 17,
// products of errors) vanish, so k1, k2 are frozen at k(0). With r = 0 (e = -x):
//
//   controller, state q = (x2[k-1], a[k-1], d_hat[k-1]), input y = (x1, x2), output v:
//     a = (1 - b) a[k-1] + (b / dt) (x2 - x2[k-1])
//     d_hat = d_hat[k-1] + dt alpha_d (a + k2_des x2 + k1_des x1)
//     v = -k1 x1 - k2 x2 - d_hat
//   plant x1' = x2, x2' = u + d, with u = v or, with a lag tau (the attitude and thrust response),
//   u' = (v - u) / tau, integrated exactly over dt with v and d held.
//
// Both halves as discrete-time state-space matrices (at most 3 states, no allocation).
struct SampledSystem {
    int states = 0, inputs = 0, outputs = 0;
    double A[3][3] = {}, B[3][2] = {}, C[2][3] = {}, D[2][2] = {};
};

struct SampledLoop {
    SampledSystem plant;       // inputs (v, d), outputs (x1, x2); states (x1, x2[, u])
    SampledSystem controller;  // inputs (x1, x2), output v; states (x2[k-1], a[k-1], d_hat[k-1])
};

inline SampledLoop sampled_slflc_loop(double k1, double k2, double k1_des, double k2_des,
                                      double alpha_d, double acceleration_filter_tau, double dt,
                                      double lag) noexcept {
    SampledLoop loop;
    SampledSystem& c = loop.controller;
    const double b = acceleration_filter_tau > 0.0 ? 1.0 - std::exp(-dt / acceleration_filter_tau) : 1.0;
    const double g = dt * alpha_d;
    c.states = 3, c.inputs = 2, c.outputs = 1;
    // a = (1 - b) a0 - (b/dt) x2p + (b/dt) x2
    const double a_q[3] = {-b / dt, 1.0 - b, 0.0}, a_y[2] = {0.0, b / dt};
    // d_hat = d0 + g (a + k2_des x2 + k1_des x1)
    double d_q[3], d_y[2];
    for (int j = 0; j < 3; ++j) d_q[j] = g * a_q[j] + (j == 2 ? 1.0 : 0.0);
    d_y[0] = g * (a_y[0] + k1_des);
    d_y[1] = g * (a_y[1] + k2_des);
    // next state: (x2, a, d_hat)
    c.B[0][1] = 1.0;
    for (int j = 0; j < 3; ++j) {
        c.A[1][j] = a_q[j];
        c.A[2][j] = d_q[j];
        c.C[0][j] = -d_q[j];
    }
    for (int j = 0; j < 2; ++j) {
        c.B[1][j] = a_y[j];
        c.B[2][j] = d_y[j];
    }
    c.D[0][0] = -k1 - d_y[0];
    c.D[0][1] = -k2 - d_y[1];

    SampledSystem& p = loop.plant;
    p.inputs = 2, p.outputs = 2;
    const double h2 = 0.5 * dt * dt;
    p.C[0][0] = 1.0;
    p.C[1][1] = 1.0;
    p.A[0][0] = 1.0, p.A[0][1] = dt, p.A[1][1] = 1.0;
    p.B[0][1] = h2, p.B[1][1] = dt;  // d enters x2' directly
    if (lag > 0.0) {
        const double e = std::exp(-dt / lag), s1 = lag * (1.0 - e), s2 = lag * (dt - s1);
        p.states = 3;
        p.A[0][2] = s2, p.A[1][2] = s1, p.A[2][2] = e;
        p.B[0][0] = h2 - s2, p.B[1][0] = dt - s1, p.B[2][0] = 1.0 - e;
    } else {
        p.states = 2;
        p.B[0][0] = h2, p.B[1][0] = dt;
    }
    return loop;
}

}  // namespace slflc
