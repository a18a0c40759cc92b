// Viscous contact damping, c = factor * sqrt(S * m*), where S is the contact's tangent stiffness
// (S_n normal, S_t tangential) and m* the effective mass. The dimensionless factor is fixed per
// material pair from the coefficient of restitution e by one of three mappings:
//   edem : factor = -2 sqrt(5/6) beta, beta = ln e / sqrt(ln^2 e + pi^2)  (Tsuji 1992 / EDEM help).
//          The total normal force may turn slightly tensile just before separation (as in EDEM);
//          with that, the rebound is exactly e (Antypov & Elliott 2011).
//   yade : factor = 2 beta_n, Thornton et al. (2013) polynomial as in YADE's Ip2_FrictMat_FrictMat_MindlinPhys;
//          total normal force clipped at >= 0 as YADE does.
//   exact: clipped at >= 0 like yade, with the closed-form factor that rebounds with exactly e
//          (restitution.hpp).
#pragma once
#include "vec3.hpp"

namespace yadeext::contact {

enum class DampingModel : int { Edem = 0, Yade = 1, Exact = 2 };

struct DampingParams {
    double factor = 0.0;          // dimensionless, c = factor * sqrt(S m*)
    bool clip_attraction = true;  // total normal force kept >= 0
    bool yade_style = false;      // YADE's Thornton mapping (selects YADE's viscous cap with DMT adhesion)
};

YE_HD inline double damping_coefficient(const DampingParams& p, double stiffness, double effective_mass) {
    return p.factor * std::sqrt(stiffness * effective_mass);
}

}  // namespace yadeext::contact
