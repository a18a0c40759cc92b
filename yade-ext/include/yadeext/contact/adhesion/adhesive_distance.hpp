// Adhesive-distance models of Rocky DEM (constant, linear): an attraction whenever the gap is below
// the adhesive distance, touching or not; part of the adhesion models (umbrella: ../adhesion.hpp).
#pragma once
#include <cfloat>
#include <cmath>
#include <stdexcept>

#include "common.hpp"

namespace yadeext::contact {

// AdhesionParams from Rocky's per-interaction inputs: adhesive distance [mm] (the seed's Table 5/6 column)
// and Rocky's "Adhesive Fraction" [-]. For Constant the fraction is force_fraction (multiple of the
// reference weight m_ref |g|), for Linear it is stiffness_fraction (k_c / k_ref). The seed gives neither
// the model nor the fraction (docs/seed_data.md, conflict 7): both must be assumed or calibrated.
inline AdhesionParams rocky_distance_adhesion(AdhesionModel model, double adhesive_distance_mm,
                                              double adhesive_fraction) {
    if (model != AdhesionModel::Constant && model != AdhesionModel::Linear)
        throw std::invalid_argument("Rocky adhesive distance applies to the constant and linear models only");
    if (!(adhesive_distance_mm >= 0.0) || !std::isfinite(adhesive_distance_mm))
        throw std::invalid_argument("adhesive distance must be finite and >= 0");
    if (!(adhesive_fraction >= 0.0) || !std::isfinite(adhesive_fraction))
        throw std::invalid_argument("adhesive fraction must be finite and >= 0");
    AdhesionParams p;
    p.model = model;
    p.adhesive_distance = 1e-3 * adhesive_distance_mm;
    if (model == AdhesionModel::Constant) p.force_fraction = adhesive_fraction;
    else p.stiffness_fraction = adhesive_fraction;
    return p;
}

// ---------------------------------------------------------------------------------------------------------
// Adhesive-distance models (Rocky semantics: adhesion whenever the gap g = -delta < d_a, touching or not).

// Reference mass for the constant model [kg]: the smaller of the two masses for a particle pair, so that
// force_fraction = 1 holds the lighter particle against its own weight (Rocky: "fraction 1: adhesion equals
// weight"); for a wall (or any body without mass: m_j <= 0 or infinite) the particle's mass m_i.
YE_HD inline double adhesion_reference_mass(double m_i, double m_j) {
    if (!(m_j > 0.0) || !(m_j < INFINITY)) return m_i;
    return m_i < m_j ? m_i : m_j;
}

// Constant model, attraction magnitude [N]: F_a = force_fraction m_ref |g| for -delta < d_a (strict: off at
// a gap of exactly d_a), 0 beyond. m_ref [kg] from adhesion_reference_mass, |g| [m/s^2] the scene's gravity
// magnitude (Rocky scales with the particle's gravity force; a zero-g scene must pass a nominal 9.81).
YE_HD inline double constant_adhesion_force(const AdhesionParams& p, double overlap, double reference_mass,
                                            double gravity_magnitude) {
    if (!(-overlap < p.adhesive_distance)) return 0.0;
    return p.force_fraction * reference_mass * gravity_magnitude;
}

// Reference loading stiffness of the pair for the linear model [N/m]: k_ref = (4/3) E sqrt(R d_a), the
// secant stiffness F_hertz(d_a)/d_a of the pair's Hertz law at an overlap equal to the adhesive distance.
// (This choice is ours: Rocky's linear-model equation is not public.) With it the maximum attraction is
// k_c d_a = stiffness_fraction x F_hertz(delta = d_a).
YE_HD inline double linear_adhesion_reference_stiffness(double E, double R, double adhesive_distance) {
    return (4.0 / 3.0) * E * std::sqrt(R * adhesive_distance);
}

// Linear model, attraction magnitude [N] (MercuryDPM ReversibleAdhesiveInteraction with f_max = k_c d_a):
//   F_a = k_c d_a             delta >= 0
//   F_a = k_c (d_a + delta)   -d_a < delta < 0   (vanishes continuously at the gap d_a)
//   F_a = 0                   delta <= -d_a
// k_c = stiffness_fraction x k_ref [N/m], k_ref from linear_adhesion_reference_stiffness (or the caller's own).
YE_HD inline double linear_adhesion_force(const AdhesionParams& p, double overlap, double reference_stiffness) {
    const double da = p.adhesive_distance;
    if (!(-overlap < da)) return 0.0;
    const double kc = p.stiffness_fraction * reference_stiffness;
    return overlap >= 0.0 ? kc * da : kc * (da + overlap);
}

// Potential of the linear attraction [J] (zero at the gap d_a): -k_c (d_a + delta)^2 / 2 in the gap,
// -k_c d_a^2/2 - k_c d_a delta in contact.
YE_HD inline double linear_adhesion_energy(const AdhesionParams& p, double overlap, double reference_stiffness) {
    const double da = p.adhesive_distance;
    if (!(-overlap < da)) return 0.0;
    const double kc = p.stiffness_fraction * reference_stiffness;
    if (overlap >= 0.0) return -0.5 * kc * da * da - kc * da * overlap;
    const double s = da + overlap;
    return -0.5 * kc * s * s;
}

// Hertz plus an adhesive-distance attraction F_a (Constant or Linear): force = F_hertz - F_a.
// touching for delta > 0 (damping stiffness = Hertz S_n; no damping across a gap), interacting while
// -delta < d_a. energy = Hertz energy + potential of F_a (constant: -F_a (d_a + delta)).
YE_HD inline AdhesiveNormal distance_adhesion_normal(const AdhesionParams& p, const HertzParams& h, double R,
                                                     double overlap, double reference_mass,
                                                     double gravity_magnitude) {
    AdhesiveNormal r = plain_hertz_normal(h, R, overlap);
    if (!(-overlap < p.adhesive_distance)) return r;
    double fa = 0.0, ua = 0.0;
    if (p.model == AdhesionModel::Constant) {
        fa = constant_adhesion_force(p, overlap, reference_mass, gravity_magnitude);
        ua = -fa * (p.adhesive_distance + overlap);
    } else {
        const double kref = linear_adhesion_reference_stiffness(h.effective_modulus, R, p.adhesive_distance);
        fa = linear_adhesion_force(p, overlap, kref);
        ua = linear_adhesion_energy(p, overlap, kref);
    }
    r.adhesive_force = fa;
    r.force = r.repulsive_force - fa;
    r.energy += ua;
    r.interacting = true;
    return r;
}

// The attraction F_a [N] of an adhesive-distance pair (Constant or Linear) across a gap (overlap <= 0): what
// distance_adhesion_normal gives there (force = -F_a, no Hertz part, no damping, no tangential force), with the
// same operations. E = E*, R = R*, m_ref and |g| as for distance_adhesion_normal; `energy`, when given,
// receives the potential (its `energy`). For the engine's cheap path of pairs that are not touching.
YE_HD inline double distance_gap_attraction(const AdhesionParams& p, double E, double R, double overlap,
                                            double reference_mass, double gravity_magnitude, double* energy) {
    if (p.model == AdhesionModel::Constant) {
        const double fa = constant_adhesion_force(p, overlap, reference_mass, gravity_magnitude);
        if (energy) *energy = -fa * (p.adhesive_distance + overlap);
        return fa;
    }
    const double kref = linear_adhesion_reference_stiffness(E, R, p.adhesive_distance);
    if (energy) *energy = linear_adhesion_energy(p, overlap, kref);
    return linear_adhesion_force(p, overlap, kref);
}

YE_HD inline bool is_distance_model(AdhesionModel m) { return m == AdhesionModel::Constant || m == AdhesionModel::Linear; }

// Adhesive-distance Coulomb load [N]: the repulsive elastic (Hertz) part alone, N = F_hertz >= 0. The
// attraction is a separate body force between the surfaces that does not press them together here (our
// choice; Rocky does not publish it), so friction vanishes across a gap and does not grow with the pull;
// damping is left out like LAMMPS's F_ne.
YE_HD inline double distance_coulomb_load(double repulsive_force) { return repulsive_force > 0.0 ? repulsive_force : 0.0; }

}  // namespace yadeext::contact
