// Fuzz harness of the control core: every law, the position controller and configure().
//
// Inputs are drawn from a mix of ordinary values, log-uniform magnitudes up to 1e308, denormals,
// +-0, +-Inf and NaN. After every step it checks that the command and the internal state are
// finite, the command is inside its limits, the counters add up, and for the position controller
// that the attitude and thrust are finite, the total tilt is within tilt_max and the thrust within
// its limits. It prints the counts of inputs by kind and of violations by kind and exits 1 on any
// violation.
//
//   slflc_fuzz [--steps N] [--seed S] [--quiet]
#include <cinttypes>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>

#include "slflc/sim/random.hpp"
#include "slflc/slflc.hpp"

namespace {

using namespace slflc;

constexpr double inf_v = std::numeric_limits<double>::infinity();
constexpr double nan_v = std::numeric_limits<double>::quiet_NaN();

// The simulator's generator (xoshiro256**), with the draws the harness needs.
struct Rng {
    slflc::sim::Random random;
    explicit Rng(std::uint64_t seed) : random(seed) {}
    std::uint64_t next() { return random.next(); }
    double uniform() { return random.uniform(); }  // [0, 1)
    double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
    bool chance(double p) { return uniform() < p; }
    double sign() { return (next() & 1) ? 1.0 : -1.0; }
};

enum InputKind { ordinary, log_uniform, denormal, zero, infinite, not_a_number, input_kinds };
const char* const input_names[input_kinds] = {"ordinary",  "log-uniform", "denormal",
                                              "+-0",       "+-inf",       "nan"};
std::uint64_t input_counts[input_kinds] = {};

// One input value. `weird` is the probability of leaving the ordinary range.
double draw(Rng& rng, double ordinary_scale, double weird) {
    int kind = ordinary;
    if (rng.chance(weird)) {
        const double u = rng.uniform();
        kind = u < 0.5 ? log_uniform : u < 0.65 ? denormal : u < 0.75 ? zero
               : u < 0.88 ? infinite : not_a_number;
    }
    ++input_counts[kind];
    switch (kind) {
        case ordinary: return rng.sign() * ordinary_scale * rng.uniform();
        case log_uniform: return rng.sign() * std::pow(10.0, rng.uniform(-307.0, 308.25));
        case denormal: return rng.sign() * std::numeric_limits<double>::denorm_min() *
                              std::floor(rng.uniform(1.0, 4.0e15));
        case zero: return rng.sign() * 0.0;
        case infinite: return rng.sign() * inf_v;
        default: return nan_v;
    }
}
// A positive quantity (gain, rate, dt): ordinary values log-uniform in [lo, hi].
double draw_positive(Rng& rng, double lo, double hi, double weird) {
    if (!rng.chance(weird)) {
        ++input_counts[ordinary];
        return std::exp(rng.uniform(std::log(lo), std::log(hi)));
    }
    return std::fabs(draw(rng, hi, 1.0));
}
// An optional setting: unset (NaN) half of the time.
double draw_optional(Rng& rng, double scale, double weird) {
    return rng.chance(0.5) ? unset : draw(rng, scale, weird);
}

// Violations by kind, with the first example of each.
enum Violation {
    nonfinite_command, command_out_of_limits, nonfinite_output, nonfinite_state,
    counter_mismatch, nonfinite_attitude, tilt_exceeded, thrust_out_of_limits,
    status_ok_with_bad_dt, violation_kinds
};
const char* const violation_names[violation_kinds] = {
    "nonfinite_command", "command_out_of_limits", "nonfinite_output", "nonfinite_state",
    "counter_mismatch",  "nonfinite_attitude",    "tilt_exceeded",    "thrust_out_of_limits",
    "status_ok_with_bad_dt"};
std::uint64_t violation_counts[violation_kinds] = {};
bool quiet = false;

void violate(Violation v, const char* law, double a, double b, double dt) {
    if (violation_counts[v]++ == 0 && !quiet)
        std::printf("  first %s: %s (values %g, %g, dt %g)\n", violation_names[v], law, a, b, dt);
}

AxisLimits draw_limits(Rng& rng, double weird) {
    AxisLimits l;
    if (rng.chance(0.6)) {
        const double a = draw(rng, 50.0, weird), b = draw(rng, 50.0, weird);
        l.command_min = std::fmin(a, b);
        l.command_max = std::fmax(a, b);
        if (rng.chance(0.3)) l.command_min = unset;
    }
    l.acceleration_filter_tau = rng.chance(0.5) ? 0.0 : std::fabs(draw(rng, 0.2, weird));
    return l;
}

constexpr int laws = static_cast<int>(std::variant_size_v<AxisParams>);

// Random parameters of each law: mostly plausible, with `weird` fields off the ordinary range.
// d_hat(0), optional bounds on d_hat and the command limits: the fields the estimating laws share.
template <class Params>
void draw_estimate_and_limits(Rng& rng, double weird, Params& p) {
    p.disturbance_estimate_initial = draw(rng, 2, weird);
    if (rng.chance(0.3)) {
        p.disturbance_estimate_min = draw_optional(rng, 10, weird);
        p.disturbance_estimate_max = draw_optional(rng, 10, weird);
    }
    p.limits = draw_limits(rng, weird);
}

AxisParams draw_params(Rng& rng, int law, double weird) {
    switch (law) {
        case 0: {
            FlcParams p;
            p.k1 = draw_positive(rng, 0.1, 100, weird);
            p.k2 = draw_positive(rng, 0.1, 100, weird);
            p.disturbance_offset = draw(rng, 5, weird);
            p.limits = draw_limits(rng, weird);
            return p;
        }
        case 1: {
            FlcIParams p;
            p.k1 = draw_positive(rng, 0.1, 100, weird);
            p.k2 = draw_positive(rng, 0.1, 100, weird);
            p.k_int = draw_positive(rng, 0.001, 0.9, weird) * p.k1 * p.k2;
            p.integral_limit = rng.chance(0.5) ? unset : draw_positive(rng, 0.1, 100, weird);
            p.limits = draw_limits(rng, weird);
            return p;
        }
        case 2: {
            SlflcParams p;
            p.k1_des = draw_positive(rng, 0.5, 50, weird);
            p.k2_des = draw_positive(rng, 0.5, 50, weird);
            p.k1_initial = draw_positive(rng, 0.5, 50, weird);
            p.k2_initial = draw_positive(rng, 0.5, 50, weird);
            p.disturbance_estimate_initial = draw(rng, 2, weird);
            p.alpha1 = draw_positive(rng, 0.001, 2, weird);
            p.alpha2 = draw_positive(rng, 0.001, 2, weird);
            p.alpha_d = draw_positive(rng, 0.01, 5, weird);
            p.dead_zone_e1 = rng.chance(0.5) ? 0.0 : draw_positive(rng, 0.01, 0.5, weird);
            p.dead_zone_e2 = rng.chance(0.5) ? 0.0 : draw_positive(rng, 0.01, 0.5, weird);
            if (rng.chance(0.3)) {
                p.k1_min = draw_optional(rng, 1, weird);
                p.k1_max = draw_optional(rng, 100, weird);
                p.k2_min = draw_optional(rng, 1, weird);
                p.k2_max = draw_optional(rng, 100, weird);
                p.disturbance_estimate_min = draw_optional(rng, 10, weird);
                p.disturbance_estimate_max = draw_optional(rng, 10, weird);
            }
            p.allow_unstable = rng.chance(0.2);
            p.limits = draw_limits(rng, weird);
            return p;
        }
        case 4: {
            PidEquivalentParams p;
            p.k1_des = draw_positive(rng, 0.5, 50, weird);
            p.k2_des = draw_positive(rng, 0.5, 50, weird);
            p.k1_initial = draw_positive(rng, 0.5, 50, weird);
            p.k2_initial = draw_positive(rng, 0.5, 50, weird);
            p.alpha_d = draw_positive(rng, 0.01, 5, weird);
            draw_estimate_and_limits(rng, weird, p);
            return p;
        }
        case 5: {
            L1Params p;
            p.k1 = draw_positive(rng, 0.1, 100, weird);
            p.k2 = draw_positive(rng, 0.1, 100, weird);
            p.adaptation_sample_time = rng.chance(0.5) ? unset : draw_positive(rng, 1e-3, 0.2, weird);
            p.filter_bandwidth = draw_positive(rng, 0.5, 200, weird);
            p.predictor_pole = draw_positive(rng, 0.1, 100, weird);
            p.lipschitz = rng.chance(0.85) ? 0.0 : draw_positive(rng, 0.01, 10, weird);
            draw_estimate_and_limits(rng, weird, p);
            return p;
        }
        case 6: {
            IndiParams p;
            p.k1 = draw_positive(rng, 0.1, 100, weird);
            p.k2 = draw_positive(rng, 0.1, 100, weird);
            p.filter_bandwidth = draw_positive(rng, 0.5, 200, weird);
            p.limits = draw_limits(rng, weird);
            return p;
        }
        default: {
            DobFlcParams p;
            p.k1 = draw_positive(rng, 0.1, 100, weird);
            p.k2 = draw_positive(rng, 0.1, 100, weird);
            p.observer_gain = draw_positive(rng, 0.1, 50, weird);
            draw_estimate_and_limits(rng, weird, p);
            return p;
        }
    }
}


// A known-good configuration of each law (the fallback when a drawn one is rejected).
AxisParams good_params(int law) {
    switch (law) {
        case 0: return FlcParams{};
        case 1: return FlcIParams{};
        case 2: {
            SlflcParams p;
            p.k1_des = 25, p.k2_des = 10, p.k1_initial = 9, p.k2_initial = 3;
            p.alpha1 = p.alpha2 = 0.75, p.alpha_d = 3;
            return p;
        }
        case 3: return DobFlcParams{};
        case 4: {
            PidEquivalentParams p;
            p.k1_des = 25, p.k2_des = 10, p.k1_initial = 9, p.k2_initial = 3, p.alpha_d = 3;
            return p;
        }
        case 5: return L1Params{};
        default: return IndiParams{};
    }
}

const AxisLimits& limits_of(const AxisParams& p) {
    return std::visit([](const auto& q) -> const AxisLimits& { return q.limits; }, p);
}

double draw_dt(Rng& rng, double weird) {
    if (!rng.chance(weird)) {
        ++input_counts[ordinary];
        return std::exp(rng.uniform(std::log(1e-4), std::log(0.1)));
    }
    return draw(rng, 0.1, 1.0);
}

bool within(double value, double min, double max) {
    return !(is_set(min) && value < min) && !(is_set(max) && value > max);
}

std::uint64_t status_counts[8] = {};  // axis steps and outer updates by StepStatus
void count_status(StepStatus s) { ++status_counts[static_cast<unsigned>(s) & 7u]; }

std::uint64_t configs_tried = 0, configs_accepted = 0, steps_ok = 0, steps_rejected = 0;

// Steps one axis `n` times, checking after every step.
void fuzz_axis(Rng& rng, int law, long n) {
    AxisController axis;
    const double weird = rng.chance(0.5) ? 0.0 : rng.uniform(0.0, 0.5);
    AxisParams params = draw_params(rng, law, weird);
    ++configs_tried;
    if (axis.configure(params)) {
        ++configs_accepted;
    } else {
        params = good_params(law);
        axis.configure(params);
    }
    const AxisLimits& limits = limits_of(params);
    // How often each input is off the ordinary range in this episode, and its scale.
    const double input_weird = rng.chance(0.3) ? 0.0 : rng.uniform(0.0, 0.3);
    const double scale = rng.chance(0.7) ? 5.0 : std::pow(10.0, rng.uniform(0, 8));
    for (long i = 0; i < n; ++i) {
        AxisMeasurement m{draw(rng, scale, input_weird), draw(rng, scale, input_weird),
                          rng.chance(0.7) ? unset : draw(rng, scale, input_weird)};
        AxisReference r{draw(rng, scale, input_weird), draw(rng, scale, input_weird),
                        draw(rng, scale, input_weird)};
        const double dt = draw_dt(rng, input_weird);
        const AxisCounters before = axis.counters();
        const AxisOutput out = axis.step(m, r, dt);
        const AxisCounters& after = axis.counters();
        const char* name = slflc::law_names[law].key;
        if (out.status == StepStatus::ok) ++steps_ok; else ++steps_rejected;
        count_status(out.status);
        if (!std::isfinite(out.command)) violate(nonfinite_command, name, m.position, r.position, dt);
        else if (!within(out.command, limits.command_min, limits.command_max))
            violate(command_out_of_limits, name, m.position, r.position, dt);
        if (out.status == StepStatus::ok &&
            !(std::isfinite(out.feedback) && std::isfinite(out.feedforward) &&
              std::isfinite(out.e1) && std::isfinite(out.e2) && std::isfinite(out.e2_dot)))
            violate(nonfinite_output, name, m.position, r.position, dt);
        if (!(std::isfinite(axis.k1()) && std::isfinite(axis.k2()) &&
              std::isfinite(axis.disturbance_estimate())))
            violate(nonfinite_state, name, m.position, r.position, dt);
        const bool rejected = out.status != StepStatus::ok;
        if (after.steps != before.steps + 1 || after.rejected != before.rejected + rejected ||
            after.saturated != before.saturated + (!rejected && out.saturated))
            violate(counter_mismatch, name, m.position, r.position, dt);
        if (out.status == StepStatus::ok && !(std::isfinite(dt) && dt > 0))
            violate(status_ok_with_bad_dt, name, m.position, r.position, dt);
    }
}

void fill3(Rng& rng, double v[3], double scale, double weird) {
    for (int i = 0; i < 3; ++i) v[i] = draw(rng, scale, weird);
}

std::uint64_t outer_configs_tried = 0, outer_configs_accepted = 0, outer_ok = 0,
              outer_rejected = 0;

void fuzz_position_controller(Rng& rng, long n) {
    PositionController pc;
    const double weird = rng.chance(0.5) ? 0.0 : rng.uniform(0.0, 0.4);
    PositionControllerParams p;
    p.mass = draw_positive(rng, 0.3, 10, weird);
    p.gravity = rng.chance(0.8) ? 9.81 : draw_positive(rng, 1, 30, weird);
    p.tilt_max = draw_positive(rng, 0.05, 1.3, weird);
    p.thrust_min = rng.chance(0.3) ? unset : 0.1 * p.mass * p.gravity * draw_positive(rng, 0.1, 5, weird);
    p.thrust_max = rng.chance(0.3) ? unset : 1.95 * p.mass * p.gravity * draw_positive(rng, 0.1, 5, weird);
    if (rng.chance(0.1)) p.thrust_max = -p.thrust_max;
    p.body_rate_terms = rng.chance(0.7);
    AxisParams axes[3];
    for (auto& a : axes) {
        const int law = static_cast<int>(rng.next() % laws);
        a = rng.chance(0.5) ? good_params(law) : draw_params(rng, law, weird);
    }
    ++outer_configs_tried;
    if (pc.configure(p, axes[0], axes[1], axes[2])) {
        ++outer_configs_accepted;
    } else {
        p = PositionControllerParams{};
        p.thrust_min = 0.1 * p.mass * p.gravity;
        p.thrust_max = 1.95 * p.mass * p.gravity;
        pc.configure(p, good_params(2), good_params(2), good_params(2));
    }
    const PositionControllerParams& q = pc.params();
    const double input_weird = rng.chance(0.3) ? 0.0 : rng.uniform(0.0, 0.2);
    const double scale = rng.chance(0.7) ? 3.0 : std::pow(10.0, rng.uniform(0, 8));
    for (long i = 0; i < n; ++i) {
        VehicleEstimate est;
        fill3(rng, est.position, scale, input_weird);
        fill3(rng, est.velocity, scale, input_weird);
        fill3(rng, est.rates, scale, input_weird);
        if (rng.chance(0.5)) fill3(rng, est.acceleration, scale, input_weird);
        est.roll = draw(rng, 0.5, input_weird);
        est.pitch = draw(rng, 0.5, input_weird);
        est.yaw = draw(rng, 3.0, input_weird);
        PositionReference ref;
        fill3(rng, ref.position, scale, input_weird);
        fill3(rng, ref.velocity, scale, input_weird);
        fill3(rng, ref.acceleration, scale, input_weird);
        ref.yaw = draw(rng, 3.0, input_weird);
        const double dt = draw_dt(rng, input_weird);
        const AttitudeThrustCommand cmd = pc.update(est, ref, dt);
        const char* name = "position_controller";
        if (cmd.status == StepStatus::ok) ++outer_ok; else ++outer_rejected;
        count_status(cmd.status);
        if (!(std::isfinite(cmd.roll) && std::isfinite(cmd.pitch) && std::isfinite(cmd.yaw) &&
              std::isfinite(cmd.thrust))) {
            violate(nonfinite_attitude, name, est.position[0], ref.position[0], dt);
            continue;
        }
        const double tilt = std::acos(std::cos(cmd.roll) * std::cos(cmd.pitch));
        if (!(tilt <= q.tilt_max + 1e-9)) violate(tilt_exceeded, name, cmd.roll, cmd.pitch, dt);
        const double thrust_min = is_set(q.thrust_min) ? q.thrust_min : 0.0;
        if (!(cmd.thrust >= thrust_min && within(cmd.thrust, unset, q.thrust_max)))
            violate(thrust_out_of_limits, name, cmd.thrust, q.thrust_max, dt);
        for (int a = 0; a < 3; ++a) {
            const AxisController& axis = pc.axis(a);
            if (!(std::isfinite(axis.k1()) && std::isfinite(axis.k2()) &&
                  std::isfinite(axis.disturbance_estimate())))
                violate(nonfinite_state, name, est.position[a], ref.position[a], dt);
            if (!std::isfinite(cmd.axis[a].command))
                violate(nonfinite_command, name, est.position[a], ref.position[a], dt);
        }
        if (cmd.status == StepStatus::ok && !(std::isfinite(dt) && dt > 0))
            violate(status_ok_with_bad_dt, name, est.position[0], ref.position[0], dt);
    }
}

}  // namespace

int main(int argc, char** argv) {
    long steps = 1000000;
    std::uint64_t seed = 1;
    for (int i = 1; i < argc; ++i) {
        if (!std::strcmp(argv[i], "--steps") && i + 1 < argc) {
            steps = std::atol(argv[++i]);
        } else if (!std::strcmp(argv[i], "--seed") && i + 1 < argc) {
            seed = std::strtoull(argv[++i], nullptr, 10);
        } else if (!std::strcmp(argv[i], "--quiet")) {
            quiet = true;
        } else {
            std::fprintf(stderr, "usage: %s [--steps N] [--seed S] [--quiet]\n", argv[0]);
            return 2;
        }
    }
    Rng rng(seed);
    std::printf("slflc_fuzz: %ld steps, seed %" PRIu64 "\n", steps, seed);
    long done = 0;
    while (done < steps) {
        // episodes of 1 to 300 steps: a fresh configuration, then random steps
        const long n = std::min<long>(steps - done, 1 + static_cast<long>(rng.next() % 300));
        const int which = static_cast<int>(rng.next() % (laws + 1));
        if (which < laws) fuzz_axis(rng, which, n);
        else fuzz_position_controller(rng, n);
        done += n;
    }
    std::uint64_t inputs = 0, violations = 0;
    for (auto c : input_counts) inputs += c;
    for (auto c : violation_counts) violations += c;
    std::printf("inputs: %" PRIu64 " (", inputs);
    for (int k = 0; k < input_kinds; ++k)
        std::printf("%s%s %" PRIu64, k ? ", " : "", input_names[k], input_counts[k]);
    std::printf(")\n");
    std::printf("axis configurations: %" PRIu64 " drawn, %" PRIu64 " accepted; steps: %" PRIu64
                " ok, %" PRIu64 " rejected\n",
                configs_tried, configs_accepted, steps_ok, steps_rejected);
    std::printf("position controller configurations: %" PRIu64 " drawn, %" PRIu64
                " accepted; updates: %" PRIu64 " ok, %" PRIu64 " rejected\n",
                outer_configs_tried, outer_configs_accepted, outer_ok, outer_rejected);
    std::printf("statuses:");
    for (unsigned k = 0; k < 8; ++k)
        if (status_counts[k])
            std::printf(" %s %" PRIu64, to_string(static_cast<StepStatus>(k)), status_counts[k]);
    std::printf("\n");
    std::printf("violations: %" PRIu64 "\n", violations);
    for (int k = 0; k < violation_kinds; ++k)
        if (violation_counts[k])
            std::printf("  %s: %" PRIu64 "\n", violation_names[k], violation_counts[k]);
    return violations ? 1 : 0;
}
