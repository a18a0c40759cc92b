// Material-pair table: bulk materials and, per unordered pair of materials, the contact law's
// parameters (host side; the time loop reads only the flat PairParams array).
#pragma once
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "contact_law.hpp"
#include "registry.hpp"
#include "restitution.hpp"

namespace yadeext::contact {

struct Material {
    std::string name;
    double density = 0.0;        // kg/m^3
    double young_modulus = 0.0;  // Pa
    double poisson_ratio = 0.0;  // -
    double shear_modulus() const { return young_modulus / (2.0 * (1.0 + poisson_ratio)); }
};

struct PairSpec {
    double restitution = 0.5;
    double friction_static = 0.0;
    double friction_dynamic = 0.0;
    RollingModel rolling_model = RollingModel::None;
    double rolling_friction = 0.0;
    double rolling_damping = 0.0;
    double rolling_stiffness = 0.0;  // k_r, N m/rad (rolling model yade)
    DampingModel damping_model = DampingModel::Edem;
    bool tangential_damping = true;
    TangentialModel tangential_model = TangentialModel::Mindlin;  // registry kTangentialModels
    AdhesionParams adhesion;
};

inline double effective_modulus(const Material& a, const Material& b) {
    return 1.0 / ((1.0 - a.poisson_ratio * a.poisson_ratio) / a.young_modulus +
                  (1.0 - b.poisson_ratio * b.poisson_ratio) / b.young_modulus);
}

inline double effective_shear_modulus(const Material& a, const Material& b) {
    return 1.0 / ((2.0 - a.poisson_ratio) / a.shear_modulus() + (2.0 - b.poisson_ratio) / b.shear_modulus());
}

inline PairParams make_pair_params(const Material& a, const Material& b, const PairSpec& s) {
    PairParams p;
    p.hertz.effective_modulus = effective_modulus(a, b);
    p.mindlin.effective_shear_modulus = effective_shear_modulus(a, b);
    p.mindlin.model = s.tangential_model;
    const registry::DampingEntry& damping = registry::damping(s.damping_model);  // the mapping is registered there
    const double factor = damping.factor(s.restitution);
    p.normal_damping.factor = factor;
    p.normal_damping.clip_attraction = damping.clips_attraction;
    p.normal_damping.yade_style = damping.yade_style;
    p.adhesion = s.adhesion;
    p.tangential_damping.factor = s.tangential_damping ? factor : 0.0;
    p.tangential_stiffness_ratio = 4.0 * p.mindlin.effective_shear_modulus / p.hertz.effective_modulus;
    p.tangential_damping_ratio =
        factor > 0.0 ? (p.tangential_damping.factor / factor) * std::sqrt(p.tangential_stiffness_ratio) : 0.0;
    p.friction.static_coefficient = s.friction_static;
    p.friction.dynamic_coefficient = s.friction_dynamic;
    p.rolling.model = s.rolling_model;
    p.rolling.coefficient = s.rolling_friction;
    p.rolling.damping = s.rolling_damping;
    p.rolling.stiffness = s.rolling_stiffness;
    return p;
}

class PairTable {
public:
    int add_material(const Material& m) {
        materials_.push_back(m);
        const size_t n = materials_.size();
        std::vector<PairParams> params(n * n);
        std::vector<char> set(n * n, 0);
        for (size_t i = 0; i + 1 < n; ++i)
            for (size_t j = 0; j + 1 < n; ++j) {
                params[i * n + j] = params_[i * (n - 1) + j];
                set[i * n + j] = set_[i * (n - 1) + j];
            }
        params_.swap(params);
        set_.swap(set);
        return static_cast<int>(n - 1);
    }
    void set_pair(int a, int b, const PairSpec& s) {
        check(a); check(b);
        const PairParams p = make_pair_params(materials_[a], materials_[b], s);
        const size_t n = materials_.size();
        params_[a * n + b] = p; params_[b * n + a] = p;
        set_[a * n + b] = 1; set_[b * n + a] = 1;
        specs_.push_back({a, b, s});
    }
    // largest gap beyond contact at which any pair may still interact, for radii up to r_max (m)
    double max_interaction_gap(double r_max) const {
        double g = 0.0;
        const size_t n = materials_.size();
        for (size_t k = 0; k < n * n; ++k) {
            if (!set_[k]) continue;
            const PairParams& p = params_[k];
            // a wall pair has R* = r; a sphere pair at most r_max/2; the gap grows with R* (JKR ~ R*^(1/3))
            const double gap = contact::max_interaction_gap(p.adhesion, r_max, p.hertz.effective_modulus);
            if (gap > g) g = gap;
        }
        return g;
    }
    bool is_set(int a, int b) const { return set_[a * materials_.size() + b] != 0; }
    const PairParams& get(int a, int b) const { return params_[a * materials_.size() + b]; }
    const PairParams* data() const { return params_.data(); }
    int size() const { return static_cast<int>(materials_.size()); }
    const Material& material(int i) const { check(i); return materials_[i]; }
    const std::vector<Material>& materials() const { return materials_; }

private:
    struct Entry { int a, b; PairSpec spec; };
    void check(int i) const {
        if (i < 0 || i >= static_cast<int>(materials_.size()))
            throw std::out_of_range("material id " + std::to_string(i) + " out of range [0, " +
                                    std::to_string(materials_.size()) + ")");
    }
    std::vector<Material> materials_;
    std::vector<PairParams> params_;
    std::vector<char> set_;
    std::vector<Entry> specs_;
};

}  // namespace yadeext::contact
