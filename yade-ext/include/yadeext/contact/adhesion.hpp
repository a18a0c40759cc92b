// Adhesive normal contact models: JKR (hysteretic), DMT (as YADE's Mindlin law), and the two
// adhesive-distance models of Rocky DEM (constant, linear). Plain parameter struct, pure YE_HD
// functions, the one bit of history (JKR "attached") passed explicitly. No engine dependency.
//
// Units SI. Notation: delta = overlap (> 0 in contact, < 0 is a surface gap g = -delta), R = R*
// (effective radius), E = E* (effective modulus, HertzParams::effective_modulus), w = work of
// adhesion (J/m^2; energy per unit area needed to separate the two surfaces). Forces are signed
// with the engine's convention: > 0 repulsive, < 0 attractive (acting along n on body i).
//
// Models (AdhesionModel):
//   None     : Hertz alone (hertz.hpp).
//   Jkr      : Johnson, Kendall & Roberts (1971), Proc. R. Soc. A 324:301, on its stable branch,
//              hysteretic as in LAMMPS `pair granular jkr` / EDEM JKR v2: no force until delta >= 0,
//              then the JKR branch until delta < delta_break (displacement or force control).
//   Dmt      : F = (4/3) E sqrt(R) delta^1.5 - 2 pi w R for delta >= 0, 0 for delta < 0, as YADE
//              2023.02a Law2_ScGeom_MindlinPhys_Mindlin(includeAdhesion=True) (adhesionForce = 4 pi R gamma
//              with YADE's per-surface gamma = w/2).
//   Constant : Rocky "constant adhesion": an attraction F_a = force_fraction m_ref |g| whenever the gap is
//              below the adhesive distance d_a (-delta < d_a), touching or not.
//   Linear   : Rocky "linear adhesion" (its equation is not public). Implemented as MercuryDPM's
//              reversible adhesion with f_max = k_c d_a: F_a = k_c (d_a + delta) for -d_a < delta < 0,
//              F_a = k_c d_a for delta >= 0, k_c = stiffness_fraction k_ref, k_ref = (4/3) E sqrt(R d_a).
//   For Constant and Linear the attraction is added to the Hertz repulsion: F = F_hertz - F_a.
//
// The models live in adhesion/ (common.hpp: parameters, AdhesiveNormal; jkr.hpp; dmt.hpp;
// adhesive_distance.hpp); this header includes them all and adds the dispatcher, the Coulomb load and the
// interaction range for any model.
#pragma once
#include <cmath>

#include "adhesion/adhesive_distance.hpp"
#include "adhesion/common.hpp"
#include "adhesion/dmt.hpp"
#include "adhesion/jkr.hpp"
#include "hertz.hpp"
#include "vec3.hpp"

namespace yadeext::contact {

// ---------------------------------------------------------------------------------------------------------
// Dispatcher and the Coulomb load.

// Normal force for any model. Pass: the pair's AdhesionParams and HertzParams, R* and the overlap as for
// hertz_normal, m_ref = adhesion_reference_mass(m_i, m_j) and |g| (Constant only; otherwise ignored), and the
// JKR history flag (left false by the other models).
YE_HD inline AdhesiveNormal adhesive_normal(const AdhesionParams& p, const HertzParams& h, double R, double overlap,
                                            double reference_mass, double gravity_magnitude, bool& attached) {
    switch (p.model) {
        case AdhesionModel::Jkr: return jkr_normal(p, h, R, overlap, attached);
        case AdhesionModel::Dmt: attached = false; return dmt_normal(p, h, R, overlap);
        case AdhesionModel::Constant:
        case AdhesionModel::Linear:
            attached = false;
            return distance_adhesion_normal(p, h, R, overlap, reference_mass, gravity_magnitude);
        case AdhesionModel::None: break;
    }
    attached = false;
    return plain_hertz_normal(h, R, overlap);
}

// The normal load to use in mu N (friction.hpp's coulomb_limit) for any model:
//   None: max(F_total, 0) (as now); Jkr: jkr_coulomb_load(force, pulloff_force) while touching;
//   Dmt: dmt_coulomb_load_yade(pulloff_force, F_total) while touching; Constant/Linear: distance_coulomb_load.
// F_total = r.force + damping force (what the engine applies), N.
YE_HD inline double adhesive_coulomb_load(const AdhesionParams& p, const AdhesiveNormal& r, double total_normal_force) {
    switch (p.model) {
        case AdhesionModel::Jkr:
            if (!(p.work_of_adhesion > 0.0)) break;
            return r.touching ? jkr_coulomb_load(r.force, r.pulloff_force) : 0.0;
        case AdhesionModel::Dmt: return r.touching ? dmt_coulomb_load_yade(r.pulloff_force, total_normal_force) : 0.0;
        case AdhesionModel::Constant:
        case AdhesionModel::Linear: return distance_coulomb_load(r.repulsive_force);
        case AdhesionModel::None: break;
    }
    return total_normal_force > 0.0 ? total_normal_force : 0.0;
}

// How far beyond contact [m, >= 0] a pair must be tracked (kept in the neighbour / interaction list):
//   Jkr: |jkr_break_overlap| for p.break_control (grows like R^(1/3) w^(2/3) E^(-2/3): use the largest R* of
//        the scene for a global margin); Constant/Linear: d_a; None/Dmt: 0.
YE_HD inline double max_interaction_gap(const AdhesionParams& p, double R, double E) {
    switch (p.model) {
        case AdhesionModel::Jkr: return -jkr_break_overlap(p.work_of_adhesion, R, E, p.break_control);
        case AdhesionModel::Constant:
        case AdhesionModel::Linear: return p.adhesive_distance > 0.0 ? p.adhesive_distance : 0.0;
        case AdhesionModel::Dmt:
        case AdhesionModel::None: break;
    }
    return 0.0;
}

}  // namespace yadeext::contact
