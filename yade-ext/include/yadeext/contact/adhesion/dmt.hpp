// DMT adhesion as YADE 2023.02a's Mindlin law (includeAdhesion=True); part of the adhesion models
// (umbrella: ../adhesion.hpp). Pure YE_HD functions, no engine dependency.
#pragma once
#include <cmath>

#include "common.hpp"

namespace yadeext::contact {

// ---------------------------------------------------------------------------------------------------------
// DMT, YADE parity (Law2_ScGeom_MindlinPhys_Mindlin with includeAdhesion, 2023.02a).

// DMT adhesion force F_ad = 2 pi w R [N] (YADE: adhesionForce = 4 pi R gamma, gamma = w/2; LAMMPS dmt:
// 4 pi gamma R with its per-surface `cohesion`).
YE_HD inline double dmt_adhesion_force(double w, double R) { return 2.0 * M_PI * w * R; }

// F = (4/3) E sqrt(R) delta^1.5 - 2 pi w R for delta >= 0 (YADE keeps the interaction at uN = 0 and erases
// it at uN < 0), nothing for delta < 0. Damping stiffness = Hertz S_n = 2 E sqrt(R delta) (YADE: kn =
// 1.5 kno uN^0.5): only the elastic part sets the damping (LIGGGHTS; LAMMPS issue 4180 for the NaN
// otherwise). energy = (8/15) E sqrt(R) delta^2.5 - F_ad delta (YADE normElastEnergy with adhesion).
// Conservative: no hysteresis, no history.
YE_HD inline AdhesiveNormal dmt_normal(const AdhesionParams& p, const HertzParams& h, double R, double overlap) {
    AdhesiveNormal r;
    if (!(overlap >= 0.0)) return r;
    const HertzResult el = hertz_normal(h, R, overlap);
    const double fad = dmt_adhesion_force(p.work_of_adhesion, R);
    r.repulsive_force = el.force;
    r.adhesive_force = fad;
    r.force = el.force - fad;
    r.pulloff_force = fad;
    r.damping_stiffness = el.stiffness;
    r.contact_radius = std::sqrt(R * overlap);
    r.energy = el.energy - fad * overlap;
    r.touching = r.interacting = true;
    return r;
}

// YADE's damped DMT normal force: total = elastic + viscous (elastic = Hertz - F_ad, viscous = damping force,
// both signed > 0 repulsive), except that when the total is tensile the viscous part is capped in
// magnitude at F_ad (YADE: "limit viscous component to the max adhesive force"). [N]
YE_HD inline double dmt_damped_normal_yade(double elastic, double viscous, double adhesion_force) {
    if (elastic + viscous < 0.0 && std::fabs(viscous) > adhesion_force)
        viscous = viscous > 0.0 ? adhesion_force : -adhesion_force;
    return elastic + viscous;
}

// DMT Coulomb load as YADE [N]: N = F_ad + |F_n|, F_n the total normal force after damping (YADE:
// maxFs = tan(phi) (adhesionForce + |normalForce|)). In compression it is the Hertz part plus the damping,
// in net tension it becomes 2 F_ad - F_hertz - damping.
YE_HD inline double dmt_coulomb_load_yade(double adhesion_force, double total_normal_force) {
    return adhesion_force + std::fabs(total_normal_force);
}

}  // namespace yadeext::contact
