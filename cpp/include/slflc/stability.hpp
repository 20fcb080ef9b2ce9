// Routh-Hurwitz stability condition of the SL-FLC closed loop, eqs. 24-30.
#pragma once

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

}  // namespace slflc
