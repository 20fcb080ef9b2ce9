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
struct GroundEffectParams {
    bool enabled = false;
    double ground_height = 0.0;  // m
    double rotor_plane_offset = 0.0;  // m, rotor plane above the centre of mass
    double min_height_ratio = 0.5;    // z / R below which the factor is held
};

inline double ground_effect_factor(double rotor_height, double rotor_radius,
                                   double min_height_ratio = 0.5) noexcept {
    const double z = std::max(rotor_height, min_height_ratio * rotor_radius);
    const double ratio = rotor_radius / (4.0 * z);
    return 1.0 / (1.0 - ratio * ratio);
}

// ---- Fans and turbulence (Case III) -------------------------------------------------------
// A fan's jet: speed v0_origin at distance `distance_to_origin` along its axis, decaying as
// exp(-k_long r_par) along the axis, and outside its spreading core (radius outlet_radius +
// tan(spread) r_par) as exp(-k_lat (r_perp - core)).
struct FanParams {
    Vec3 position{2.2, 0.0, 0.9};
    Vec3 direction{-1.0, 0.0, 0.0};  // unit vector it blows along
    double speed_at_origin = 4.5;    // m/s where the axis passes the origin's distance
    double outlet_radius = 0.25;     // m
    double spread = 0.1763;          // tan of the jet's half angle (10 deg)
    double k_long = 0.3;             // 1/m
    double k_lat = 8.0;              // 1/m
};

inline double fan_axis_distance(const FanParams& f) noexcept {
    return std::fabs(dot(Vec3{0, 0, f.position.z} - f.position, f.direction));
}

inline Vec3 fan_wind(const FanParams& f, const Vec3& point) noexcept {
    const Vec3 rel = point - f.position;
    const double r_par = dot(rel, f.direction);
    if (r_par <= 0.0) return {};
    const Vec3 radial = rel - f.direction * r_par;
    const double r_perp = norm(radial);
    const double core = f.outlet_radius + f.spread * r_par;
    const double v_exit = f.speed_at_origin * std::exp(f.k_long * fan_axis_distance(f));
    const double speed = v_exit * std::exp(-f.k_long * r_par) *
                         std::exp(-f.k_lat * std::max(0.0, r_perp - core));
    return f.direction * speed;
}

// Turbulence: a first-order Gauss-Markov (Dryden-like) velocity per axis with standard deviation
// intensity * (local mean wind speed) and correlation time length_scale / mean speed.
struct TurbulenceParams {
    double intensity = 0.15;     // turbulence intensity (fraction of the local mean speed)
    double length_scale = 1.0;   // m
};

class Turbulence {
public:
    Turbulence(const TurbulenceParams& p, std::uint64_t seed) : p_(p), rng_(seed) {}

    Vec3 update(double mean_speed, double dt) noexcept {
        if (p_.intensity <= 0.0 || mean_speed <= 1e-6) {
            state_ = {};
            return {};
        }
        const double sigma = p_.intensity * mean_speed;
        const double tc = p_.length_scale / mean_speed;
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

inline Vec3 mean_wind(const DisturbanceParams& d, const Vec3& point) noexcept {
    Vec3 w{};
    for (const FanParams& f : d.fans) w += fan_wind(f, point);
    return w;
}

}  // namespace slflc::sim
