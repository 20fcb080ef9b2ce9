// The disturbances of the paper's three experiments: payload drops, ground effect and fan wind
// with turbulence. All are deterministic given their parameters and the seed.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "slflc/sim/random.hpp"
#include <vector>

#include "slflc/sim/tricopter.hpp"
#include "slflc/sim/vec.hpp"

namespace slflc::sim {

// ---- Payload drops (Case I) ---------------------------------------------------------------
struct MassDrop {
    double time = 0.0;  // s
    double mass = 0.0;  // kg released
};

// The vehicle's mass at time t: the initial mass less every drop whose time has come.
inline double mass_at(double initial_mass, const std::vector<MassDrop>& drops, double t) noexcept {
    double m = initial_mass;
    for (const MassDrop& d : drops)
        if (t >= d.time) m -= d.mass;
    return m;
}

// ---- Ground effect (Case II) --------------------------------------------------------------
// Cheeseman-Bennett: T_IGE / T_OGE = 1 / (1 - (R / 4 z)^2), z the rotor plane's height above the
// ground, with z held at no less than R / 2 (factor 4/3) where the formula stops being valid.
#define SLFLC_GROUND_EFFECT_PARAMETERS(P)                                                      \
    P(bool, enabled, 0, 1, closed, "", "model ground effect", false)                             \
    P(double, ground_height, -1e4, 1e4, closed, "m", "height of the ground", 0.0)                \
    P(double, rotor_plane_offset, -0.5, 0.5, closed, "m", "rotor plane above the centre of mass", \
      0.0)                                                                                       \
    P(double, min_height_ratio, 0.5, 2.0, closed, "",                                           \
      "z / R below which the factor is held (the formula is singular at 1/4)", 0.5)
SLFLC_PARAMETER_STRUCT(GroundEffectParams, "disturbances.ground_effect",
                       SLFLC_GROUND_EFFECT_PARAMETERS)

inline double ground_effect_factor(double rotor_height, double rotor_radius,
                                   double min_height_ratio = 0.5) noexcept {
    const double z = std::max(rotor_height, min_height_ratio * rotor_radius);
    const double ratio = rotor_radius / (4.0 * z);
    return 1.0 / (1.0 - ratio * ratio);
}

// ---- Fans and turbulence (Case III) -------------------------------------------------------
// A fan's jet: speed v0_origin at distance `distance_to_origin` along its axis, decaying as
// exp(-k_long r_par) along the axis, and outside its spreading core (radius outlet_radius +
// tan(spread_deg) r_par) as exp(-k_lat (r_perp - core)). position and direction have no default.
#define SLFLC_FAN_PARAMETERS(P)                                                                  \
    P(Vec3, position, -1e4, 1e4, closed, "m", "centre of the outlet")                           \
    P(Vec3, direction, -1e3, 1e3, closed, "", "direction it blows along (any length but 0)")     \
    P(double, speed_at_origin, 0.0, 30.0, closed, "m/s", "on the axis abreast of the origin", 4.5) \
    P(double, outlet_radius, 0.0, 5.0, open_below, "m", "radius of the outlet", 0.25)            \
    P(double, spread_deg, 0.0, 60.0, open_above, "deg", "half angle of the jet", 10.0)           \
    P(double, k_long, 0.0, 10.0, closed, "1/m", "decay along the axis", 0.3)                     \
    P(double, k_lat, 0.0, 100.0, closed, "1/m", "decay outside the jet's core", 8.0)
SLFLC_PARAMETER_STRUCT(FanParams, "disturbances.wind.fans", SLFLC_FAN_PARAMETERS)

inline double fan_axis_distance(const FanParams& f) noexcept;

inline constexpr double fan_outlet_speed_max = 100.0;  // m/s

inline ConfigCheck check(const FanParams& f) noexcept {
    if (auto r = check_parameters(f); !r) return r;
    if (!(norm(f.direction) > 1e-9))
        return config_error("disturbances.wind.fans.direction", "must not be the zero vector");
    // speed_at_origin is met at the origin's distance: the outlet blows faster by exp(k_long d)
    const double exponent = f.k_long * fan_axis_distance(f);
    if (!(exponent < std::log(fan_outlet_speed_max / std::max(f.speed_at_origin, 1e-3))))
        return config_error("disturbances.wind.fans.k_long",
                            "with the fan %g m from the origin's abreast point needs an outlet "
                            "faster than %g m/s (k_long d = %g)",
                            fan_axis_distance(f), fan_outlet_speed_max, exponent);
    return {};
}

// The unit vector a fan blows along.
inline Vec3 fan_axis(const FanParams& f) noexcept {
    const double n = std::sqrt(f.direction.x * f.direction.x + f.direction.y * f.direction.y +
                               f.direction.z * f.direction.z);
    return {f.direction.x / n, f.direction.y / n, f.direction.z / n};
}

inline double fan_axis_distance(const FanParams& f) noexcept {
    return std::fabs(dot(Vec3{0, 0, f.position.z} - f.position, fan_axis(f)));
}

// A fan's jet with what a flight does not change worked out once: its unit axis, the tangent of
// its spread and its outlet speed.
struct FanJet {
    Vec3 position{}, axis{};
    double outlet_radius = 0.0, spread = 0.0, v_exit = 0.0, k_long = 0.0, k_lat = 0.0;
};

inline FanJet jet_of(const FanParams& f) noexcept {
    return {f.position,
            fan_axis(f),
            f.outlet_radius,
            std::tan(f.spread_deg * (3.14159265358979323846 / 180.0)),
            f.speed_at_origin * std::exp(f.k_long * fan_axis_distance(f)),
            f.k_long,
            f.k_lat};
}

inline Vec3 fan_wind(const FanJet& j, const Vec3& point) noexcept {
    const Vec3 rel = point - j.position;
    const double r_par = dot(rel, j.axis);
    if (r_par <= 0.0) return {};
    const Vec3 radial = rel - j.axis * r_par;
    const double r_perp = norm(radial);
    const double core = j.outlet_radius + j.spread * r_par;
    const double speed = j.v_exit * std::exp(-j.k_long * r_par) *
                         std::exp(-j.k_lat * std::max(0.0, r_perp - core));
    return j.axis * speed;
}

inline Vec3 fan_wind(const FanParams& f, const Vec3& point) noexcept {
    return fan_wind(jet_of(f), point);
}

// Turbulence: a first-order Gauss-Markov (Dryden-like) velocity per axis with standard deviation
// intensity * (local mean wind speed) and correlation time length_scale / mean speed.
#define SLFLC_TURBULENCE_PARAMETERS(P)                                                          \
    P(double, turbulence_intensity, 0.0, 2.0, closed, "", "fraction of the local mean wind speed", \
      0.15)                                                                                       \
    P(double, turbulence_length_scale, 0.0, 100.0, open_below, "m", "correlation length", 1.0)
SLFLC_PARAMETER_STRUCT(TurbulenceParams, "disturbances.wind", SLFLC_TURBULENCE_PARAMETERS)

class Turbulence {
public:
    Turbulence(const TurbulenceParams& p, std::uint64_t seed) : p_(p), rng_(seed) {}

    Vec3 update(double mean_speed, double dt) noexcept {
        if (p_.turbulence_intensity <= 0.0 || mean_speed <= 1e-6) {
            state_ = {};
            return {};
        }
        const double sigma = p_.turbulence_intensity * mean_speed;
        const double tc = p_.turbulence_length_scale / mean_speed;
        const double a = std::exp(-dt / tc);
        const double b = sigma * std::sqrt(1.0 - a * a);
        state_ = {a * state_.x + b * rng_.normal(), a * state_.y + b * rng_.normal(),
                  a * state_.z + b * rng_.normal()};
        return state_;
    }

private:
    TurbulenceParams p_;
    Random rng_;
    Vec3 state_{};
};

struct DisturbanceParams {
    std::vector<MassDrop> drops;
    GroundEffectParams ground_effect;
    std::vector<FanParams> fans;
    TurbulenceParams turbulence;
    Vec3 constant_force{};  // world (N)
};


}  // namespace slflc::sim
