// Reference trajectories of the paper's experiments, each with smooth, bounded derivatives.
//
// Every periodic shape is written as p(theta) with theta = 2 pi s(t) / period, where the time warp
// s(t) starts at rest: s' rises from 0 to 1 over ramp_time as a smoothstep, so velocity and
// acceleration start at zero and stay continuous. v = p_theta theta', a = p_thetatheta theta'^2 +
// p_theta theta''.
#pragma once

#include <algorithm>
#include <cmath>

#include "slflc/filtered_difference.hpp"
#include "slflc/position_controller.hpp"
#include "slflc/sim/parameters.hpp"
#include "slflc/sim/vec.hpp"

namespace slflc::sim {

enum class TrajectoryKind : int {
    hover = 0,         // hold `center`
    figure_eight = 1,  // Case I: length size_x along x, size_y along y, through center
    circle_ground = 2, // Case II: circle of `radius` through center, descending to z_low once a lap
    vertical_sine = 3, // Case III: hover at center with z = center.z + amplitude sin(theta)
};

#define SLFLC_TRAJECTORY_PARAMETERS(P)                                                          \
    P(Vec3, center, -1e4, 1e4, closed, "m", "where the shape is centred", 0.0, 0.0, 1.5)          \
    P(double, period, 0.5, 3600.0, open_below, "s", "per lap or cycle", 14.0)                     \
    P(double, ramp_time, 0.0, 60.0, closed, "s", "for the time warp to reach full speed", 2.0)    \
    P(double, size_x, 0.0, 50.0, open_below, "m", "figure-eight: full extent along x", 2.6)       \
    P(double, size_y, 0.0, 50.0, open_below, "m", "figure-eight: full extent along y", 1.3)       \
    P(double, radius, 0.0, 50.0, open_below, "m", "circle radius", 1.0)                           \
    P(double, z_low, 0.0, 50.0, open_below, "m", "circle: height of the low half", 0.125)         \
    P(double, transition, 0.05, 1.5, open, "rad", "circle: angle of a lap to descend or climb", 1.0) \
    P(double, amplitude, 0.0, 20.0, closed, "m", "vertical sine amplitude", 0.5)

// The shape (`kind`) and its parameters; the kind's names are the enum's, bound once.
struct TrajectoryParams {
    TrajectoryKind kind = TrajectoryKind::hover;
    SLFLC_TRAJECTORY_PARAMETERS(SLFLC_PARAMETER_FIELD)
};
SLFLC_DECLARE_PARAMETERS(TrajectoryParams, "trajectory", SLFLC_TRAJECTORY_PARAMETERS)

struct ReferenceSample {
    Vec3 position{}, velocity{}, acceleration{};
};

namespace detail {

constexpr double pi = 3.14159265358979323846;

// s(t), s'(t), s''(t) of the smoothstep time warp.
struct Warp {
    double s, ds, dds;
};

inline Warp time_warp(double t, double ramp) noexcept {
    if (t <= 0.0) return {0.0, 0.0, 0.0};
    if (ramp <= 0.0 || t >= ramp) return {t - (ramp > 0 ? ramp / 2 : 0.0), 1.0, 0.0};
    const double u = t / ramp;
    return {ramp * (u * u * u - 0.5 * u * u * u * u), 3 * u * u - 2 * u * u * u,
            (6 * u - 6 * u * u) / ramp};
}

// Plateau window on a lap angle phi in [0, 2 pi): 0 outside, 1 on [pi/2, 3 pi/2], raised-cosine
// transitions of width `width` before and after. Returns w, dw/dphi, d2w/dphi2.
struct Window {
    double w, dw, ddw;
};

inline Window low_window(double phi, double width) noexcept {
    const double down = pi / 2 - width, up = 3 * pi / 2;
    const double k = pi / width;
    if (phi < down || phi >= up + width) return {0.0, 0.0, 0.0};
    if (phi < pi / 2) {
        const double x = k * (phi - down);
        return {0.5 * (1 - std::cos(x)), 0.5 * k * std::sin(x), 0.5 * k * k * std::cos(x)};
    }
    if (phi < up) return {1.0, 0.0, 0.0};
    const double x = k * (phi - up);
    return {0.5 * (1 + std::cos(x)), -0.5 * k * std::sin(x), -0.5 * k * k * std::cos(x)};
}

}  // namespace detail

inline ReferenceSample evaluate(const TrajectoryParams& p, double t) noexcept {
    using detail::pi;
    ReferenceSample r;
    r.position = p.center;
    if (p.kind == TrajectoryKind::hover) return r;
    const detail::Warp w = detail::time_warp(t, p.ramp_time);
    const double rate = 2 * pi / p.period;
    const double th = rate * w.s, dth = rate * w.ds, ddth = rate * w.dds;
    Vec3 d1{}, d2{};  // dp/dtheta, d2p/dtheta2
    switch (p.kind) {
        case TrajectoryKind::figure_eight: {
            const double ax = p.size_x / 2, ay = p.size_y / 2;
            r.position += Vec3{ax * std::sin(th), ay * std::sin(2 * th), 0.0};
            d1 = {ax * std::cos(th), 2 * ay * std::cos(2 * th), 0.0};
            d2 = {-ax * std::sin(th), -4 * ay * std::sin(2 * th), 0.0};
            break;
        }
        case TrajectoryKind::circle_ground: {
            const double R = p.radius;
            const double phi = std::fmod(th, 2 * pi);
            const detail::Window win = detail::low_window(phi, p.transition);
            const double drop = p.center.z - p.z_low;
            r.position += Vec3{R * std::cos(th) - R, R * std::sin(th), -drop * win.w};
            d1 = {-R * std::sin(th), R * std::cos(th), -drop * win.dw};
            d2 = {-R * std::cos(th), -R * std::sin(th), -drop * win.ddw};
            break;
        }
        case TrajectoryKind::vertical_sine: {
            r.position += Vec3{0.0, 0.0, p.amplitude * std::sin(th)};
            d1 = {0.0, 0.0, p.amplitude * std::cos(th)};
            d2 = {0.0, 0.0, -p.amplitude * std::sin(th)};
            break;
        }
        case TrajectoryKind::hover: break;
    }
    r.velocity = d1 * dth;
    r.acceleration = d2 * (dth * dth) + d1 * ddth;
    return r;
}

// Footnote 2: the paper differentiates the position set-points with a filter. Velocity and
// acceleration references are first-order low-passed backward differences (tau = 0: plain
// differences); `analytic_reference` uses the trajectory's exact derivatives instead.
#define SLFLC_REFERENCE_FILTER_PARAMETERS(P)                                                   \
    P(double, reference_filter_tau, 0.0, 1.0, closed, "s", "footnote-2 filter on the set-points", \
      0.02)                                                                                      \
    P(bool, analytic_reference, 0, 1, closed, "", "use the trajectory's exact derivatives", false)
SLFLC_PARAMETER_STRUCT(ReferenceFilterParams, "sensors", SLFLC_REFERENCE_FILTER_PARAMETERS)

class ReferenceFilter {
public:
    explicit ReferenceFilter(const ReferenceFilterParams& p = {}) : p_(p) {}

    ReferenceSample update(const ReferenceSample& exact, double dt) noexcept {
        if (p_.analytic_reference) return exact;
        ReferenceSample out;
        out.position = exact.position;
        if (!started_) {  // start both filters at the trajectory's exact derivatives
            velocity_.seed(exact.velocity);
            velocity_.hold(exact.position);
            acceleration_.seed(exact.acceleration);
            acceleration_.hold(exact.velocity);
            started_ = true;
        } else {
            const double blend = low_pass_blend(dt, p_.reference_filter_tau);
            velocity_.update(exact.position, dt, blend);
            acceleration_.update(velocity_.value(), dt, blend);  // of the filtered velocity
        }
        out.velocity = velocity_.value();
        out.acceleration = acceleration_.value();
        return out;
    }

private:
    ReferenceFilterParams p_;
    bool started_ = false;
    FilteredDifference<Vec3> velocity_{}, acceleration_{};
};

// The reference the position controller follows: the trajectory sampled at the controller's rate
// through the footnote-2 filter, in the core's PositionReference form.
class ReferenceGenerator {
public:
    ReferenceGenerator(const TrajectoryParams& trajectory, const ReferenceFilterParams& filter)
        : trajectory_(trajectory), filter_(filter) {}

    PositionReference update(double t, double dt) noexcept {
        const ReferenceSample r = filter_.update(evaluate(trajectory_, t), dt);
        PositionReference out;
        for (int i = 0; i < 3; ++i) {
            out.position[i] = r.position[i];
            out.velocity[i] = r.velocity[i];
            out.acceleration[i] = r.acceleration[i];
        }
        out.yaw = 0.0;
        return out;
    }

private:
    TrajectoryParams trajectory_;
    ReferenceFilter filter_;
};

// The simulated autopilot's way to a position target (hold, go-to, return, take-off, landing,
// position set-points), as PX4's trajectory generator (MPC_XY_CRUISE, MPC_ACC_HOR) and
// ArduCopter's position controller (WPNAV_SPEED, WPNAV_ACCEL) shape theirs, in the simplest form:
// the reference moves towards the target at most at the cruise speed, changes its velocity at
// most by the acceleration limit per second, and brakes so as to stop at the target
// (v = sqrt(2 a d)). Horizontal and vertical motion have limits of their own.
struct TargetApproachParams {
    double horizontal_speed = 2.0;         // m/s
    double horizontal_acceleration = 2.0;  // m/s^2
    double vertical_speed = 1.0;           // m/s
    double vertical_acceleration = 1.5;    // m/s^2
};

class TargetApproach {
public:
    explicit TargetApproach(const TargetApproachParams& p = {}) : p_(p) {}

    // Start from where the vehicle is, moving as it moves.
    void reset(const Vec3& position, const Vec3& velocity) noexcept {
        position_ = position;
        velocity_ = velocity;
    }

    PositionReference update(const Vec3& target, double dt) noexcept {
        PositionReference out;
        if (!(dt > 0.0)) dt = 1e-3;
        const Vec3 before = velocity_;
        // horizontal: towards the target along the straight line
        const double dx = target.x - position_.x, dy = target.y - position_.y;
        const double d = std::hypot(dx, dy);
        double wx = 0.0, wy = 0.0;  // the wanted horizontal velocity
        if (d > 1e-9) {
            const double v = std::min(p_.horizontal_speed, std::sqrt(2.0 * p_.horizontal_acceleration * d));
            wx = v * dx / d;
            wy = v * dy / d;
        }
        const double ex = wx - velocity_.x, ey = wy - velocity_.y, e = std::hypot(ex, ey);
        const double step = p_.horizontal_acceleration * dt;
        const double k = e > step ? step / e : 1.0;
        velocity_.x += k * ex;
        velocity_.y += k * ey;
        // vertical
        const double dz = target.z - position_.z;
        const double wz = std::copysign(
            std::min(p_.vertical_speed, std::sqrt(2.0 * p_.vertical_acceleration * std::fabs(dz))), dz);
        const double vstep = p_.vertical_acceleration * dt;
        velocity_.z += std::clamp(wz - velocity_.z, -vstep, vstep);
        position_ += velocity_ * dt;
        // at the target (within one step's travel): hold it exactly
        if (d <= std::hypot(velocity_.x, velocity_.y) * dt + 1e-6 && std::hypot(wx, wy) <= step) {
            position_.x = target.x;
            position_.y = target.y;
            velocity_.x = velocity_.y = 0.0;
        }
        if (std::fabs(dz) <= std::fabs(velocity_.z) * dt + 1e-6 && std::fabs(wz) <= vstep) {
            position_.z = target.z;
            velocity_.z = 0.0;
        }
        const Vec3 acceleration = (velocity_ - before) * (1.0 / dt);
        for (int i = 0; i < 3; ++i) {
            out.position[i] = position_[i];
            out.velocity[i] = velocity_[i];
            out.acceleration[i] = acceleration[i];
        }
        return out;
    }

    const Vec3& position() const noexcept { return position_; }
    const Vec3& velocity() const noexcept { return velocity_; }

private:
    TargetApproachParams p_;
    Vec3 position_{}, velocity_{};
};

}  // namespace slflc::sim
