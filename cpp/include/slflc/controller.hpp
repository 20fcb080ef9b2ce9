// One axis controller of any of the laws, held by value (no heap), for code that chooses
// the law at run time (simulations, the flight runtime).
#pragma once

#include <variant>

#include "slflc/dob_flc_axis.hpp"
#include "slflc/flc_axis.hpp"
#include "slflc/flc_i_axis.hpp"
#include "slflc/indi_axis.hpp"
#include "slflc/l1_axis.hpp"
#include "slflc/pid_equivalent_axis.hpp"
#include "slflc/slflc_axis.hpp"

namespace slflc {

using AxisParams = std::variant<FlcParams, FlcIParams, SlflcParams, DobFlcParams,
                                PidEquivalentParams, L1Params, IndiParams>;

// Each law's name (its key in scenarios and on the command line) and label (in tables and
// figures), declared once, in the order of AxisParams' alternatives; `accelerometer` says that
// the law is flown with a measured acceleration (AxisMeasurement::acceleration) where one exists.
struct LawName {
    const char* key;
    const char* label;
    bool accelerometer;
};
inline constexpr LawName law_names[] = {
    {"flc", "FLC", false},          {"flc_i", "FLC-I", false},
    {"sl_flc", "SL-FLC", false},    {"dob_flc", "DOB-FLC", false},
    {"pid_equivalent", "PID-equivalent", false}, {"l1", "L1", false},
    {"indi", "INDI", true}};
static_assert(sizeof(law_names) / sizeof(law_names[0]) == std::variant_size_v<AxisParams>,
              "one name per law");

class AxisController {
public:
    // On failure the controller keeps its previous law and parameters.
    ConfigCheck configure(const AxisParams& params) noexcept {
        ConfigCheck c = std::visit([this](const auto& p) { return configure_law(p); }, params);
        if (c) configured_ = true;
        return c;
    }

    // Before a successful configure() every step is refused (status not_configured, command 0).
    AxisOutput step(const AxisMeasurement& m, const AxisReference& r, double dt) noexcept {
        if (!configured_) {
            AxisOutput out;
            out.status = StepStatus::not_configured;
            return out;
        }
        return std::visit([&](auto& axis) { return axis.step(m, r, dt); }, law_);
    }
    bool configured() const noexcept { return configured_; }
    void reset() noexcept {
        std::visit([](auto& axis) { axis.reset(); }, law_);
    }
    double k1() const noexcept {
        return std::visit([](const auto& axis) { return axis.k1(); }, law_);
    }
    double k2() const noexcept {
        return std::visit([](const auto& axis) { return axis.k2(); }, law_);
    }
    double disturbance_estimate() const noexcept {
        return std::visit([](const auto& axis) { return axis.disturbance_estimate(); }, law_);
    }
    const AxisCounters& counters() const noexcept {
        return std::visit([](const auto& axis) -> const AxisCounters& { return axis.counters(); },
                          law_);
    }

private:
    using Law = std::variant<FlcAxis, FlcIAxis, SlflcAxis, DobFlcAxis, PidEquivalentAxis, L1Axis,
                             IndiAxis>;

    template <class Axis, class Params>
    ConfigCheck configure_as(const Params& p) noexcept {
        Axis axis;
        ConfigCheck c = axis.configure(p);
        if (c) law_ = axis;
        return c;
    }
    ConfigCheck configure_law(const FlcParams& p) noexcept { return configure_as<FlcAxis>(p); }
    ConfigCheck configure_law(const FlcIParams& p) noexcept { return configure_as<FlcIAxis>(p); }
    ConfigCheck configure_law(const SlflcParams& p) noexcept { return configure_as<SlflcAxis>(p); }
    ConfigCheck configure_law(const DobFlcParams& p) noexcept {
        return configure_as<DobFlcAxis>(p);
    }
    ConfigCheck configure_law(const PidEquivalentParams& p) noexcept {
        return configure_as<PidEquivalentAxis>(p);
    }
    ConfigCheck configure_law(const L1Params& p) noexcept { return configure_as<L1Axis>(p); }
    ConfigCheck configure_law(const IndiParams& p) noexcept { return configure_as<IndiAxis>(p); }

    Law law_{};
    bool configured_ = false;
};

}  // namespace slflc
