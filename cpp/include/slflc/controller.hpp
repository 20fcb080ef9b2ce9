// One axis controller of any of the four laws, held by value (no heap), for code that chooses
// the law at run time (simulations, the flight runtime).
#pragma once

#include <variant>

#include "slflc/dob_flc_axis.hpp"
#include "slflc/flc_axis.hpp"
#include "slflc/flc_i_axis.hpp"
#include "slflc/slflc_axis.hpp"

namespace slflc {

using AxisParams = std::variant<FlcParams, FlcIParams, SlflcParams, DobFlcParams>;

class AxisController {
public:
    // On failure the controller keeps its previous law and parameters.
    ConfigCheck configure(const AxisParams& params) noexcept {
        return std::visit([this](const auto& p) { return configure_law(p); }, params);
    }

    AxisOutput step(const AxisMeasurement& m, const AxisReference& r, double dt) noexcept {
        return std::visit([&](auto& axis) { return axis.step(m, r, dt); }, law_);
    }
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
    using Law = std::variant<FlcAxis, FlcIAxis, SlflcAxis, DobFlcAxis>;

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

    Law law_{};
};

}  // namespace slflc
