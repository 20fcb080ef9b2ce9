// A small, fast, seeded random source for the simulations: xoshiro256++ (Blackman & Vigna) with
// standard normals by the ziggurat method (Marsaglia & Tsang 2000, 128 layers): a table lookup
// and one multiply for 98.8 % of draws, exact tails by their exponential-rejection step.
#pragma once

#include <cmath>
#include <cstdint>

namespace slflc::sim {

class Random {
public:
    explicit Random(std::uint64_t seed) noexcept {
        for (auto& word : s_) word = splitmix(seed);
    }

    std::uint64_t next() noexcept {
        const std::uint64_t result = rotl(s_[0] + s_[3], 23) + s_[0];
        const std::uint64_t t = s_[1] << 17;
        s_[2] ^= s_[0];
        s_[3] ^= s_[1];
        s_[1] ^= s_[2];
        s_[0] ^= s_[3];
        s_[2] ^= t;
        s_[3] = rotl(s_[3], 45);
        return result;
    }

    // uniform in [0, 1)
    double uniform() noexcept { return static_cast<double>(next() >> 11) * 0x1.0p-53; }

    // The fast path (a layer's rectangle) inline; the tail and the wedges, 1.2 % of draws, out
    // of line, so that a draw costs a generator step, a multiply and a compare.
    double normal() noexcept {
        const std::uint64_t bits = next();
        const int layer = static_cast<int>(bits & 127);
        // a uniform in (-1, 1) from the upper 53 bits
        const double u = 2.0 * (static_cast<double>(bits >> 11) * 0x1.0p-53) - 1.0;
        if (std::fabs(u) < z_->ratio[layer]) return u * z_->x[layer];  // inside the rectangle
        return normal_outside(u, layer);
    }

private:
    // The rest of a draw that fell outside its layer's rectangle: the tail beyond r (layer 0) or
    // the layer's wedge, accepted under the density; a rejected draw starts afresh.
    [[gnu::noinline]] double normal_outside(double u, int layer) noexcept {
        const Ziggurat& z = *z_;
        for (;;) {
            const double x = u * z.x[layer];
            if (layer == 0) {  // the tail beyond r
                double a, b;
                do {
                    a = -std::log(1.0 - uniform()) / Ziggurat::r;
                    b = -std::log(1.0 - uniform());
                } while (b + b < a * a);
                return u > 0 ? Ziggurat::r + a : -(Ziggurat::r + a);
            }
            // the wedge of layer i, heights f(x_i) to f(x_{i+1}): accept under the density
            const double y = z.f[layer] + uniform() * (z.f[layer + 1] - z.f[layer]);
            if (y < std::exp(-0.5 * x * x)) return x;
            const std::uint64_t bits = next();
            layer = static_cast<int>(bits & 127);
            u = 2.0 * (static_cast<double>(bits >> 11) * 0x1.0p-53) - 1.0;
            if (std::fabs(u) < z.ratio[layer]) return u * z.x[layer];
        }
    }

    // Boundaries x[1] = r > x[2] > ... > x[128] = 0; layer i >= 1 is the rectangle |x| < x[i],
    // heights f(x[i]) to f(x[i+1]), all of area v; layer 0 is the base strip (width x[0] = v / f(r))
    // with the tail. ratio[i] = x[i+1] / x[i] bounds the part wholly under the density.
    struct Ziggurat {
        static constexpr double r = 3.442619855899;            // edge of the base layer
        static constexpr double v = 9.91256303526217e-3;       // area of each layer
        double x[129], ratio[128], f[129];
        Ziggurat() noexcept {
            const double fr = std::exp(-0.5 * r * r);
            x[0] = v / fr;
            x[1] = r;
            for (int i = 1; i < 128; ++i) {
                x[i + 1] = std::sqrt(-2.0 * std::log(v / x[i] + std::exp(-0.5 * x[i] * x[i])));
            }
            x[128] = 0.0;
            for (int i = 0; i < 129; ++i) f[i] = std::exp(-0.5 * x[i] * x[i]);
            for (int i = 0; i < 128; ++i) ratio[i] = x[i + 1] / x[i];
        }
    };
    static const Ziggurat& ziggurat() noexcept {
        static const Ziggurat table;
        return table;
    }

    static std::uint64_t rotl(std::uint64_t x, int k) noexcept { return (x << k) | (x >> (64 - k)); }
    static std::uint64_t splitmix(std::uint64_t& x) noexcept {
        std::uint64_t z = (x += 0x9E3779B97F4A7C15ull);
        z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
        z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
        return z ^ (z >> 31);
    }

    std::uint64_t s_[4];
    const Ziggurat* z_ = &ziggurat();  // the shared table, looked up once per generator
};

}  // namespace slflc::sim
