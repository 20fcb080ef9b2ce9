// Many flights in one call: simulate_flight() for each configuration, on a small pool of
// std::threads that take the next flight from a shared counter. Each flight is independent (its
// own vehicle, controller and random streams from its config's seed), so a flight's log is the
// same whichever thread flies it and however many there are. A configuration that check()
// refuses gives a log with ExitStatus::invalid_configuration and the reason, never a throw; an
// exception inside a flight (out of memory) is carried out of the pool and rethrown after all
// threads have joined.
#pragma once

#include <algorithm>
#include <atomic>
#include <chrono>
#include <exception>
#include <mutex>
#include <system_error>
#include <thread>
#include <vector>

#include "slflc/sim/flight.hpp"

namespace slflc::sim {

// One flight of a batch: its log and its own wall time (s), for the engine's accounting.
struct BatchFlight {
    FlightLog log;
    double wall_s = 0.0;
};

// The flight of `cfg` recording the fields `columns` keeps, or the reason check() refuses it.
inline FlightLog checked_flight(const FlightConfig& cfg, const RecordSelection& columns = RecordSelection::every()) {
    if (const ConfigCheck c = check(cfg); !c) {
        FlightLog log;
        log.status = ExitStatus::invalid_configuration;
        log.exit_status = c.message;
        return log;
    }
    return simulate_flight(cfg, columns);
}

// The threads to use for `flights` flights when `threads` are asked for (0: every core).
inline int batch_threads(int threads, std::size_t flights) noexcept {
    int n = threads > 0 ? threads : static_cast<int>(std::thread::hardware_concurrency());
    n = std::max(1, n);
    return static_cast<int>(std::min<std::size_t>(static_cast<std::size_t>(n), std::max<std::size_t>(flights, 1)));
}

// Each flight records the fields `columns` keeps (none: summary-only flights).
inline std::vector<BatchFlight> simulate_many(const std::vector<FlightConfig>& configs, int threads,
                                              const RecordSelection& columns) {
    std::vector<BatchFlight> flights(configs.size());
    std::atomic<std::size_t> next{0};
    std::exception_ptr failure;
    std::mutex failure_mutex;
    const auto work = [&] {
        for (std::size_t i; (i = next.fetch_add(1)) < configs.size();) {
            try {
                const auto start = std::chrono::steady_clock::now();
                flights[i].log = checked_flight(configs[i], columns);
                flights[i].wall_s =
                    std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
            } catch (...) {
                const std::lock_guard<std::mutex> lock(failure_mutex);
                if (!failure) failure = std::current_exception();
                next = configs.size();  // the others stop at their next flight
            }
        }
    };
    const int n = batch_threads(threads, configs.size());
    if (n == 1) {
        work();
    } else {
        std::vector<std::thread> pool;
        pool.reserve(static_cast<std::size_t>(n - 1));
        try {
            for (int t = 1; t < n; ++t) pool.emplace_back(work);
        } catch (const std::system_error&) {
            // no more threads to be had: the ones started and this one fly the rest
        }
        work();
        for (std::thread& t : pool) t.join();
    }
    if (failure) std::rethrow_exception(failure);
    return flights;
}

// `record` false: summary-only flights (simulate_flight()'s).
inline std::vector<BatchFlight> simulate_many(const std::vector<FlightConfig>& configs, int threads = 0,
                                              bool record = true) {
    return simulate_many(configs, threads, record ? RecordSelection::every() : RecordSelection::none());
}

}  // namespace slflc::sim
