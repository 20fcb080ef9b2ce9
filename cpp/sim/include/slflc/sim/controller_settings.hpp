// The scenario's [controller] section: the gains of every law on the three axes (x, y, z) and the
// outer loop's limits, declared once; defaults are the paper's eqs. 45-52. axis_params() and
// position_controller_params() turn them into the core's structs, and check_controller() checks
// them through the core's own checks, naming the scenario key of whatever it refuses.
#pragma once

#include <cmath>
#include <cstdio>
#include <cstring>
#include <type_traits>

#include "slflc/controller.hpp"
#include "slflc/position_controller.hpp"
#include "slflc/sim/parameters.hpp"
#include "slflc/sim/tricopter.hpp"
#include "slflc/slflc_axis.hpp"

namespace slflc::sim {

// Remark 6's dead zone: the authors' node uses 0.2 / 0.15 / 0.15 m and 0.07 m/s. FLC-I's k_int
// defaults to 10 % of each axis' Routh bound k1 k2 (the fraction of Section IV); DOB-FLC's
// observer bandwidth of 2/s is four to ten times SL-FLC's alpha_d. L1's filter bandwidth (2/s)
// and predictor pole (1/s) are the best of {1, 2, 5} x {1, 5} on Cases I-III (5/s diverges: the
// 0.18 s lag of the attitude loop is not in the predictor); INDI's filter (20/s) is Smeur et
// al.'s 3.2 Hz and its actuator model the vehicle's 1 / attitude_p + rotor_time_constant.
#define SLFLC_CONTROLLER_PARAMETERS(P)                                                            \
    P(Vec3, position_gains_desired, 0.0, gain_max, open_below, "1/s^2",                           \
      "k1_des (eq. 45): FLC's gain and SL-FLC's desired one", 4.5, 4.7, 8.0)                      \
    P(Vec3, velocity_gains_desired, 0.0, gain_max, open_below, "1/s", "k2_des (eq. 46)", 4.0, 4.1, \
      3.8)                                                                                        \
    P(Vec3, position_gains_initial, 0.0, gain_max, open_below, "1/s^2", "SL-FLC's k1(0) (eq. 47)", \
      4.3, 4.5, 7.7)                                                                              \
    P(Vec3, velocity_gains_initial, 0.0, gain_max, open_below, "1/s", "SL-FLC's k2(0) (eq. 48)",  \
      3.8, 3.9, 3.6)                                                                              \
    P(Vec3, position_learning_rates, 0.0, learning_rate_max, closed, "", "alpha_1 (eq. 49)", 0.02, \
      0.02, 0.03)                                                                                 \
    P(Vec3, velocity_learning_rates, 0.0, learning_rate_max, closed, "", "alpha_2 (eq. 50)", 0.02, \
      0.02, 0.03)                                                                                 \
    P(Vec3, disturbance_estimate_initial, -value_max, value_max, closed, "m/s^2",                 \
      "d_hat(0) (eq. 51); FLC's constant offset", 0.0, 0.0, 0.0)                                  \
    P(Vec3, disturbance_learning_rates, 0.0, learning_rate_max, closed, "", "alpha_d (eq. 52)",   \
      0.2, 0.2, 0.25)                                                                             \
    P(Vec3, dead_zone_position, 0.0, value_max, closed, "m", "Remark 6 dead zone on e1", 0.2,     \
      0.15, 0.15)                                                                                 \
    P(Vec3, dead_zone_velocity, 0.0, value_max, closed, "m/s", "Remark 6 dead zone on e2", 0.07,  \
      0.07, 0.07)                                                                                 \
    P(Vec3, integral_gains, 0.0, gain_max, open_below_or_unset, "1/s^3",                          \
      "FLC-I's k_int; unset: 10 % of k1 k2", unset, unset, unset)                                 \
    P(Vec3, observer_gains, 0.0, observer_gain_max, open_below, "1/s", "DOB-FLC's bandwidth L",   \
      2.0, 2.0, 2.0)                                                                              \
    P(Vec3, l1_adaptation_sample_time, 0.0, dt_max, open_below_or_unset, "s",                     \
      "L1's Ts of the piecewise-constant adaptation; unset: every controller step", unset, unset,  \
      unset)                                                                                      \
    P(Vec3, l1_filter_bandwidth, 0.0, l1_rate_max, open_below, "1/s",                              \
      "L1's low-pass C(s) = omega / (s + omega) on the compensation", 2.0, 2.0, 2.0)                   \
    P(Vec3, l1_predictor_pole, 0.0, l1_rate_max, open_below, "1/s",                                \
      "L1's state-predictor pole a_s = -p", 1.0, 1.0, 1.0)                                              \
    P(Vec3, l1_lipschitz, 0.0, value_max, closed, "1/s^2",                                         \
      "L of the uncertainty in the state for L1's L1-norm condition (0: time only)", 1.0, 1.0,    \
      1.0)                                                                                        \
    P(Vec3, indi_filter_bandwidth, 0.0, 1e3, open_below, "1/s",                                    \
      "INDI's low-pass on the measured acceleration and the applied command", 20.0, 20.0, 20.0)        \
    P(Vec3, indi_actuator_time_constant, 0.0, time_constant_max, closed, "s",                      \
      "INDI's model of the lag from command to acceleration (1 / attitude_p + rotor lag)",        \
      0.184, 0.184, 0.03)                                                                         \
    P(Vec3, position_gain_min, 0.0, gain_max, open_below_or_unset, "1/s^2",                    \
      "SL-FLC's lower bound on k1", unset, unset, unset)                                          \
    P(Vec3, position_gain_max, 0.0, gain_max, open_below_or_unset, "1/s^2",                    \
      "SL-FLC's upper bound on k1", unset, unset, unset)                                          \
    P(Vec3, velocity_gain_min, 0.0, gain_max, open_below_or_unset, "1/s",                      \
      "SL-FLC's lower bound on k2", unset, unset, unset)                                          \
    P(Vec3, velocity_gain_max, 0.0, gain_max, open_below_or_unset, "1/s",                      \
      "SL-FLC's upper bound on k2", unset, unset, unset)                                          \
    P(Vec3, disturbance_estimate_min, -value_max, value_max, closed_or_unset, "m/s^2",             \
      "lower bound on d_hat (SL-FLC, DOB-FLC, PID-equivalent, L1)", unset, unset, unset)                              \
    P(Vec3, disturbance_estimate_max, -value_max, value_max, closed_or_unset, "m/s^2",             \
      "upper bound on d_hat (SL-FLC, DOB-FLC, PID-equivalent, L1)", unset, unset, unset)                              \
    P(Vec3, gain_leakage, 0.0, leakage_max, closed, "1/s",                                        \
      "sigma-modification of k1, k2 toward k(0) (Ioannou and Kokotovic)", 0.0, 0.0, 0.0)          \
    P(Vec3, e_modification, 0.0, e_modification_max, closed, "",                                  \
      "e-modification of k1, k2 toward k(0) (Narendra and Annaswamy)", 0.0, 0.0, 0.0)             \
    P(Vec3, disturbance_leakage, 0.0, leakage_max, closed, "1/s",                                 \
      "sigma-modification of d_hat toward d_hat(0)", 0.0, 0.0, 0.0)                               \
    P(double, projection_width, 0.0, 0.5, closed, "",                                             \
      "smooth projection onto the bounds (Pomet and Praly): layer as a fraction of [min, max]",   \
      0.0)                                                                                        \
    P(bool, allow_unstable, 0, 1, closed, "", "fly SL-FLC even where its stability check fails",  \
      false)                                                                                      \
    P(bool, robust_learning, 0, 1, closed, "",                                                    \
      "SL-FLC's named robust preset: bounds, projection and leakage where unset (robust_learning)", \
      false)                                                                                      \
    P(double, acceleration_filter_tau, 0.0, 1.0, closed, "s", "low-pass on the x2' difference",  \
      0.05)                                                                                       \
    P(double, tilt_max_deg, 1.0, 80.0, open, "deg", "total tilt limit (eqs. 39-40)", 35.0)        \
    P(double, mass, empty_mass_min, 10.0, open_below_or_unset, "kg",                              \
      "the controller's model mass; unset: the vehicle's", unset)                                 \
    P(double, thrust_max_ratio, 1.0, 5.0, open_below, "", "thrust limit / (m g)", 1.95)           \
    P(double, thrust_min_ratio, 0.0, 1.0, open_above, "", "thrust floor / (m g)", 0.1)            \
    P(bool, body_rate_terms, 0, 1, closed, "", "keep eqs. 39-41's body-rate terms", true)
SLFLC_PARAMETER_STRUCT(ControllerSettings, "controller", SLFLC_CONTROLLER_PARAMETERS)

inline double component(const Vec3& v, int axis) noexcept { return axis == 0 ? v.x : axis == 1 ? v.y : v.z; }

// Which scenario key fills which field of a law's parameters: the one place that says it, used
// both to fill the struct and to name the key when the core refuses the field.
template <class Params>
struct SettingsField {
    const char* field;  // the core's name (as its check reports it)
    double Params::*target;
    Vec3 ControllerSettings::*source;
};

inline constexpr SettingsField<FlcParams> flc_fields[] = {
    {"k1", &FlcParams::k1, &ControllerSettings::position_gains_desired},
    {"k2", &FlcParams::k2, &ControllerSettings::velocity_gains_desired},
    // the paper's fixed d_hat(0) is FLC's constant offset (its offset-free hover trim)
    {"disturbance_offset", &FlcParams::disturbance_offset,
     &ControllerSettings::disturbance_estimate_initial}};
inline constexpr SettingsField<FlcIParams> flc_i_fields[] = {
    {"k1", &FlcIParams::k1, &ControllerSettings::position_gains_desired},
    {"k2", &FlcIParams::k2, &ControllerSettings::velocity_gains_desired},
    {"k_int", &FlcIParams::k_int, &ControllerSettings::integral_gains}};
inline constexpr SettingsField<SlflcParams> slflc_fields[] = {
    {"k1_des", &SlflcParams::k1_des, &ControllerSettings::position_gains_desired},
    {"k2_des", &SlflcParams::k2_des, &ControllerSettings::velocity_gains_desired},
    {"k1_initial", &SlflcParams::k1_initial, &ControllerSettings::position_gains_initial},
    {"k2_initial", &SlflcParams::k2_initial, &ControllerSettings::velocity_gains_initial},
    {"disturbance_estimate_initial", &SlflcParams::disturbance_estimate_initial,
     &ControllerSettings::disturbance_estimate_initial},
    {"alpha1", &SlflcParams::alpha1, &ControllerSettings::position_learning_rates},
    {"alpha2", &SlflcParams::alpha2, &ControllerSettings::velocity_learning_rates},
    {"alpha_d", &SlflcParams::alpha_d, &ControllerSettings::disturbance_learning_rates},
    {"dead_zone_e1", &SlflcParams::dead_zone_e1, &ControllerSettings::dead_zone_position},
    {"dead_zone_e2", &SlflcParams::dead_zone_e2, &ControllerSettings::dead_zone_velocity},
    {"k1_min", &SlflcParams::k1_min, &ControllerSettings::position_gain_min},
    {"k1_max", &SlflcParams::k1_max, &ControllerSettings::position_gain_max},
    {"k2_min", &SlflcParams::k2_min, &ControllerSettings::velocity_gain_min},
    {"k2_max", &SlflcParams::k2_max, &ControllerSettings::velocity_gain_max},
    {"disturbance_estimate_min", &SlflcParams::disturbance_estimate_min,
     &ControllerSettings::disturbance_estimate_min},
    {"disturbance_estimate_max", &SlflcParams::disturbance_estimate_max,
     &ControllerSettings::disturbance_estimate_max},
    {"gain_leakage", &SlflcParams::gain_leakage, &ControllerSettings::gain_leakage},
    {"e_modification", &SlflcParams::e_modification, &ControllerSettings::e_modification},
    {"disturbance_leakage", &SlflcParams::disturbance_leakage,
     &ControllerSettings::disturbance_leakage}};
inline constexpr SettingsField<DobFlcParams> dob_flc_fields[] = {
    {"k1", &DobFlcParams::k1, &ControllerSettings::position_gains_desired},
    {"k2", &DobFlcParams::k2, &ControllerSettings::velocity_gains_desired},
    {"observer_gain", &DobFlcParams::observer_gain, &ControllerSettings::observer_gains},
    {"disturbance_estimate_initial", &DobFlcParams::disturbance_estimate_initial,
     &ControllerSettings::disturbance_estimate_initial},
    {"disturbance_estimate_min", &DobFlcParams::disturbance_estimate_min,
     &ControllerSettings::disturbance_estimate_min},
    {"disturbance_estimate_max", &DobFlcParams::disturbance_estimate_max,
     &ControllerSettings::disturbance_estimate_max}};

inline constexpr SettingsField<L1Params> l1_fields[] = {
    {"k1", &L1Params::k1, &ControllerSettings::position_gains_desired},
    {"k2", &L1Params::k2, &ControllerSettings::velocity_gains_desired},
    {"adaptation_sample_time", &L1Params::adaptation_sample_time,
     &ControllerSettings::l1_adaptation_sample_time},
    {"filter_bandwidth", &L1Params::filter_bandwidth, &ControllerSettings::l1_filter_bandwidth},
    {"predictor_pole", &L1Params::predictor_pole, &ControllerSettings::l1_predictor_pole},
    {"lipschitz", &L1Params::lipschitz, &ControllerSettings::l1_lipschitz},
    {"disturbance_estimate_initial", &L1Params::disturbance_estimate_initial,
     &ControllerSettings::disturbance_estimate_initial},
    {"disturbance_estimate_min", &L1Params::disturbance_estimate_min,
     &ControllerSettings::disturbance_estimate_min},
    {"disturbance_estimate_max", &L1Params::disturbance_estimate_max,
     &ControllerSettings::disturbance_estimate_max}};
inline constexpr SettingsField<IndiParams> indi_fields[] = {
    {"k1", &IndiParams::k1, &ControllerSettings::position_gains_desired},
    {"k2", &IndiParams::k2, &ControllerSettings::velocity_gains_desired},
    {"filter_bandwidth", &IndiParams::filter_bandwidth, &ControllerSettings::indi_filter_bandwidth},
    {"actuator_time_constant", &IndiParams::actuator_time_constant,
     &ControllerSettings::indi_actuator_time_constant}};

namespace detail {
template <class Params, std::size_t N>
Params fill(const ControllerSettings& s, int axis, const SettingsField<Params> (&fields)[N]) noexcept {
    Params p{};
    for (const auto& f : fields) p.*(f.target) = component(s.*(f.source), axis);
    p.limits.acceleration_filter_tau = s.acceleration_filter_tau;
    return p;
}

// The scenario key that fills the core's `field`, or nullptr.
template <class Params, std::size_t N>
const char* key_of(const char* field, const SettingsField<Params> (&fields)[N]) noexcept {
    for (const char* same : {"acceleration_filter_tau", "projection_width", "allow_unstable"})
        if (std::strcmp(field, same) == 0) return same;
    for (const auto& f : fields) {
        if (std::strcmp(f.field, field) != 0) continue;
        const char* key = nullptr;
        Parameters<ControllerSettings>::each_member([&](const ParameterInfo& info, auto member) {
            if constexpr (std::is_same_v<decltype(member), Vec3 ControllerSettings::*>)
                if (member == f.source) key = info.name;
        });
        return key;
    }
    return nullptr;
}
}  // namespace detail

// Each law's settings table (its scenario keys), by the law's type.
inline const auto& scenario_fields(LawTag<FlcAxis>) noexcept { return flc_fields; }
inline const auto& scenario_fields(LawTag<FlcIAxis>) noexcept { return flc_i_fields; }
inline const auto& scenario_fields(LawTag<SlflcAxis>) noexcept { return slflc_fields; }
inline const auto& scenario_fields(LawTag<DobFlcAxis>) noexcept { return dob_flc_fields; }
inline const auto& scenario_fields(LawTag<PidEquivalentAxis>) noexcept { return slflc_fields; }
inline const auto& scenario_fields(LawTag<L1Axis>) noexcept { return l1_fields; }
inline const auto& scenario_fields(LawTag<IndiAxis>) noexcept { return indi_fields; }

// A law's parameters on `axis`: its settings table filled in, unless the law says more below.
template <class Axis>
typename Axis::params_type scenario_params(const ControllerSettings& s, int axis,
                                           LawTag<Axis> law) noexcept {
    return detail::fill(s, axis, scenario_fields(law));
}

// FLC-I's default k_int: 10 % of the axis' Routh bound k1 k2.
inline double default_integral_gain(const ControllerSettings& s, int axis) noexcept {
    return 0.1 * component(s.position_gains_desired, axis) * component(s.velocity_gains_desired, axis);
}
inline FlcIParams scenario_params(const ControllerSettings& s, int axis, LawTag<FlcIAxis> law) noexcept {
    FlcIParams p = detail::fill(s, axis, scenario_fields(law));
    if (std::isnan(p.k_int)) p.k_int = default_integral_gain(s, axis);
    return p;
}

// SL-FLC's parameters on `axis`, with the robust preset where the settings ask for it.
inline SlflcParams scenario_params(const ControllerSettings& s, int axis, LawTag<SlflcAxis> law) noexcept {
    SlflcParams p = detail::fill(s, axis, scenario_fields(law));
    p.projection_width = s.projection_width;
    p.allow_unstable = s.allow_unstable;
    return s.robust_learning ? robust_learning(p) : p;
}
inline SlflcParams scenario_slflc_params(const ControllerSettings& s, int axis) noexcept {
    return scenario_params(s, axis, LawTag<SlflcAxis>{});
}

// The PID-equivalent has no keys of its own: pid_equivalent_of() derives it from SL-FLC's.
inline PidEquivalentParams scenario_params(const ControllerSettings& s, int axis,
                                           LawTag<PidEquivalentAxis>) noexcept {
    return pid_equivalent_of(scenario_slflc_params(s, axis));
}

// The core's parameters of `law` (its index in the registry, Laws) on `axis` (0 x, 1 y, 2 z).
inline AxisParams axis_params(const ControllerSettings& s, int law, int axis) noexcept {
    return with_law(static_cast<std::size_t>(law),
                    [&](auto tag) -> AxisParams { return scenario_params(s, axis, tag); });
}

// Eqs. 39-41's parameters: the model mass (the vehicle's unless set), tilt and thrust limits.
inline PositionControllerParams position_controller_params(const ControllerSettings& s,
                                                           double vehicle_mass) noexcept {
    PositionControllerParams p;
    p.mass = std::isnan(s.mass) ? vehicle_mass : s.mass;
    p.gravity = standard_gravity;
    p.tilt_max = s.tilt_max_deg * (3.14159265358979323846 / 180.0);
    p.thrust_min = s.thrust_min_ratio * p.mass * standard_gravity;
    p.thrust_max = s.thrust_max_ratio * p.mass * standard_gravity;
    p.body_rate_terms = s.body_rate_terms;
    return p;
}

// The settings' ranges, then `law` as the core configures it on each axis; a refusal names the
// scenario key and the axis ("controller.integral_gains (z): must be below k1*k2 = ...").
inline ConfigCheck check_controller(const ControllerSettings& s, int law) noexcept {
    if (auto r = check_parameters(s); !r) return r;
    if (!(s.thrust_min_ratio < s.thrust_max_ratio))
        return config_error("controller.thrust_min_ratio", "must be below thrust_max_ratio = %g (got %g)",
                            s.thrust_max_ratio, s.thrust_min_ratio);
    static const char* axes[3] = {"x", "y", "z"};
    for (int axis = 0; axis < 3; ++axis) {
        AxisController trial;
        ConfigCheck c = trial.configure(axis_params(s, law, axis));
        if (c) continue;
        const char* key = with_law(static_cast<std::size_t>(law), [&](auto tag) {
            return detail::key_of(c.field, scenario_fields(tag));
        });
        const char* detail = c.message + std::strlen(c.field);  // ": must be ..."
        ConfigCheck named;
        named.ok = false;
        std::snprintf(named.field, sizeof named.field, "controller.%.36s", key ? key : c.field);
        std::snprintf(named.message, sizeof named.message, "%s (%s, %s)%s", named.field, axes[axis],
                      law_names[law].key, detail);
        return named;
    }
    return {};
}

}  // namespace slflc::sim
