// Coulomb limit with separate static and dynamic friction.
// A sticking contact slides once |F_t,elastic| > mu_s F_n; while it slides the elastic force is held at
// mu_d F_n (mu_d <= mu_s). It sticks again when the trial elastic force falls to mu_d F_n or below
// (the slip stops or reverses). mu_d = mu_s is the classic single-coefficient model.
// Energy lost while sliding, from the balance of the step (midpoint work minus change of stored energy):
//   D = [ (F_old + F_cap)/2 . (F_trial - F_old) - (|F_cap|^2 - |F_old|^2)/2 ] / S_t,
// with F_trial - F_old = -S_t v_t dt. Steady sliding gives D = mu_d F_n |v_t| dt, the release from mu_s
// to mu_d is included, sticking gives D = 0 (the elastic work is stored, not lost).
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

YE_HD inline FrictionResult coulomb_limit(const FrictionParams& p, const Vec3& trial, const Vec3& old_force,
                                          double normal_force, bool was_sliding, double tangential_stiffness) {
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
    if (tangential_stiffness > 0.0) {
        const Vec3 mid = 0.5 * (old_force + r.elastic_force);
        r.dissipated = (dot(mid, trial - old_force) - 0.5 * (slide * slide - norm2(old_force))) / tangential_stiffness;
    }
    return r;
}

}  // namespace yadeext::contact
