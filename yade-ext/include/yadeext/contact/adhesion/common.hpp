// Adhesion: what every adhesive model shares (umbrella: ../adhesion.hpp, which describes the models).
// The model enum and parameter struct, the JKR history bit, the surface-energy conventions, and the
// normal-force result AdhesiveNormal that every model returns (with plain_hertz_normal for None).
#pragma once
#include <cmath>
#include <stdexcept>

#include "../hertz.hpp"

namespace yadeext::contact {

enum class AdhesionModel : int { None = 0, Jkr = 1, Dmt = 2, Constant = 3, Linear = 4 };

// Where a JKR contact breaks on retreat.
//   Displacement: at the end of the stable branch, delta_c (dP/d(delta) -> -inf there), force -(5/6) pi w R.
//                 What a DEM contact does when its overlap is driven by the motion (Thornton & Ning 1998).
//   Force       : at the minimum of P, delta_f = -3^(1/3) delta_s, force -(3/2) pi w R (LAMMPS
//                 `pair granular jkr`: pull-off distance (3 pi^2 gamma^2 R / (16 E^2))^(1/3), gamma = w/2).
enum class JkrBreak : int { Displacement = 0, Force = 1 };

// History bit for the JKR "attached" flag, meant for ContactHistory::flags (next to kSliding = 1 and
// kRollingAtLimit = 2 in contact_law.hpp).
constexpr unsigned kAdhesionAttached = 4u;

struct AdhesionParams {
    AdhesionModel model = AdhesionModel::None;
    double work_of_adhesion = 0.0;   // w, J/m^2 (Jkr, Dmt); from a per-surface energy use work_of_adhesion()
    JkrBreak break_control = JkrBreak::Displacement;  // Jkr only
    double adhesive_distance = 0.0;  // d_a, m (Constant, Linear): adhesion acts while the gap -delta < d_a
    double force_fraction = 0.0;     // Constant: F_a = force_fraction m_ref |g|, dimensionless
    double stiffness_fraction = 0.0; // Linear: k_c = stiffness_fraction k_ref, dimensionless
};

// ---------------------------------------------------------------------------------------------------------
// Host helpers: surface-energy conventions and the Rocky inputs.

// How a tabulated surface energy is meant.
//   PerSurface    : gamma, the energy of ONE free surface; w = 2 gamma (Dupre, like surfaces). EDEM's JKR
//                   "surface energy", LAMMPS's jkr/dmt `cohesion` (pull-off 3 pi gamma R) and YADE's
//                   `gamma` (adhesionForce = 4 pi R gamma) are all this.
//   WorkOfAdhesion: the value is already w (= 2 gamma), as in Johnson, Kendall & Roberts (1971).
enum class SurfaceEnergyConvention : int { PerSurface = 0, WorkOfAdhesion = 1 };

// w [J/m^2] from a surface energy [J/m^2] given in `convention`.
inline double work_of_adhesion(double surface_energy, SurfaceEnergyConvention convention) {
    if (!(surface_energy >= 0.0) || !std::isfinite(surface_energy))
        throw std::invalid_argument("surface energy must be finite and >= 0");
    return convention == SurfaceEnergyConvention::PerSurface ? 2.0 * surface_energy : surface_energy;
}

// w [J/m^2] between two different materials from their per-surface energies gamma_1, gamma_2 [J/m^2]:
// w = 2 sqrt(gamma_1 gamma_2) (Girifalco-Good / Berthelot geometric mean; LAMMPS mixes `cohesion`
// geometrically). Equals 2 gamma for like materials.
inline double pair_work_of_adhesion(double gamma_1, double gamma_2) {
    if (!(gamma_1 >= 0.0) || !(gamma_2 >= 0.0) || !std::isfinite(gamma_1) || !std::isfinite(gamma_2))
        throw std::invalid_argument("surface energies must be finite and >= 0");
    return 2.0 * std::sqrt(gamma_1 * gamma_2);
}

// ---------------------------------------------------------------------------------------------------------
// Normal-force result shared by all models.

struct AdhesiveNormal {
    double force = 0.0;              // elastic normal force incl. adhesion, N (> 0 repulsive)
    double repulsive_force = 0.0;    // elastic repulsion alone, N: Hertz (Dmt, distance models), 4Ea^3/(3R) (Jkr)
    double adhesive_force = 0.0;     // attraction magnitude, N (>= 0): force = repulsive_force - adhesive_force
    double pulloff_force = 0.0;      // F_c for the Coulomb load, N: 1.5 pi w R (Jkr), 2 pi w R (Dmt), else 0
    double damping_stiffness = 0.0;  // S [N/m] for c = f sqrt(S m*) and S_t = (4G*/E*) S; 0 when not touching
    double contact_radius = 0.0;     // a, m (0 when not touching)
    double energy = 0.0;             // potential of the normal force, J (0 when not interacting; may be < 0)
    double released = 0.0;           // energy freed this call (JKR break), J: book it as dissipated
    bool touching = false;           // a contact area exists: tangential and rolling springs act; else reset them
    bool interacting = false;        // some normal force acts (or may: JKR attached); false: the pair is inert
};

// Hertz alone (AdhesionModel::None), as hertz.hpp: touching for delta > 0.
YE_HD inline AdhesiveNormal plain_hertz_normal(const HertzParams& h, double R, double overlap) {
    AdhesiveNormal r;
    if (overlap <= 0.0) return r;
    const HertzResult el = hertz_normal(h, R, overlap);
    r.force = r.repulsive_force = el.force;
    r.damping_stiffness = el.stiffness;
    r.contact_radius = std::sqrt(R * overlap);
    r.energy = el.energy;
    r.touching = r.interacting = true;
    return r;
}

}  // namespace yadeext::contact
