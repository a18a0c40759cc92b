// Coulomb limit with separate static and dynamic friction.
// A sticking contact slides once |F_t,elastic| > mu_s F_n; while it slides the elastic force is held at
// mu_d F_n (mu_d <= mu_s). It sticks again when the trial elastic force falls to mu_d F_n or below
// (the slip stops or reverses). mu_d = mu_s is the classic single-coefficient model.
// Energy lost by the cap: (|F_trial|^2 - |F_capped|^2) / (2 S_t) -- the spring energy that the slip removed.
#pragma once
#include "vec3.hpp"

namespace yadeext::contact {

struct FrictionParams {
    double static_coefficient = 0.0;   // mu_s
    double dynamic_coefficient = 0.0;  // mu_d
};

struct FrictionResult {
    Vec3 elastic_force{};     // capped elastic tangential force
    bool sliding = false;
    double dissipated = 0.0;  // J, this step
};

YE_HD inline FrictionResult coulomb_limit(const FrictionParams& p, const Vec3& trial, double normal_force,
                                          bool was_sliding, double tangential_stiffness) {
    FrictionResult r;
    const double fn = normal_force > 0.0 ? normal_force : 0.0;
    const double limit = (was_sliding ? p.dynamic_coefficient : p.static_coefficient) * fn;
    const double t2 = norm2(trial);
    if (t2 <= limit * limit) {
        r.elastic_force = trial;
        r.sliding = false;
        return r;
    }
    const double t = std::sqrt(t2);
    const double slide = p.dynamic_coefficient * fn;
    r.elastic_force = (slide / t) * trial;
    r.sliding = true;
    if (tangential_stiffness > 0.0) r.dissipated = (t2 - slide * slide) / (2.0 * tangential_stiffness);
    return r;
}

}  // namespace yadeext::contact
