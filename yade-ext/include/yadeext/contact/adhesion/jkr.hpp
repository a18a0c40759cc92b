// JKR adhesion (Johnson, Kendall & Roberts 1971), hysteretic, on its stable branch; part of the
// adhesion models (umbrella: ../adhesion.hpp). Pure YE_HD functions, no engine dependency.
//
// JKR on the stable branch, in the scaled variable u = sqrt(a / a_c) >= 1 (v = u - 1 >= 0):
//   a_c^3 = pi w R^2 / (8 E)         contact radius where d(delta)/da = 0 (end of the stable branch)
//   delta_s = a_c^2 / R = (pi^2 w^2 R / (64 E^2))^(1/3)
//   a = a_c u^2,  delta = delta_s (u^4 - 4u),  P = pi w R (u^6/6 - u^3)
//   [ P(a) = 4Ea^3/(3R) - sqrt(8 pi w E a^3) and delta(a) = a^2/R - sqrt(2 pi w a / E) rewritten ]
//   Landmarks: u = 1       : delta_c = -3 delta_s = -(3/4)(pi^2 w^2 R/E^2)^(1/3), P = -(5/6) pi w R
//                            (displacement-controlled break, a^3 = a0^3/36)
//              u^3 = 3     : delta_f = -3^(1/3) delta_s, P = -(3/2) pi w R (minimum of P: force-controlled
//                            pull-off, a^3 = a0^3/4)
//              u^3 = 4     : delta = 0, P = -(4/3) pi w R = -(8/9) x pull-off (the jump on first contact)
//              u^3 = 6     : P = 0, a0^3 = 9 pi w R^2 / (2E) (zero-load radius)
//   Greenwood (1997), Proc. R. Soc. A 453:1277; Thornton & Ning (1998), Powder Technol. 99:154.
#pragma once
#include <cfloat>
#include <cmath>

#include "common.hpp"

namespace yadeext::contact {

// ---------------------------------------------------------------------------------------------------------
// JKR primitives. All take (w, R, E) explicitly; w > 0, R > 0, E > 0 unless stated.

struct JkrScales {
    double contact_radius = 0.0;  // a_c = (pi w R^2 / (8E))^(1/3), m
    double overlap = 0.0;         // delta_s = a_c^2 / R, m (delta_c = -3 delta_s)
    double force = 0.0;           // pi w R, N (pull-off under force control is 1.5 of it)
};

// The scales above (Johnson et al. 1971; Greenwood 1997).
YE_HD inline JkrScales jkr_scales(double w, double R, double E) {
    JkrScales s;
    s.force = M_PI * w * R;
    s.contact_radius = std::cbrt(s.force * R / (8.0 * E));
    s.overlap = s.contact_radius * s.contact_radius / R;  // a few ulp; delta_c itself is refined in jkr_delta_c
    return s;
}

// JKR force from the contact radius a [m]: P = 4 E a^3 / (3R) - sqrt(8 pi w E a^3) [N] (JKR 1971, eq. as
// in Johnson 1985 sec. 5.5). Valid on both branches; the engine uses the stable branch a >= a_c only.
YE_HD inline double jkr_force_from_radius(double w, double R, double E, double a) {
    return 4.0 * E * a * a * a / (3.0 * R) - std::sqrt(8.0 * M_PI * w * E * a * a * a);
}

// JKR overlap from the contact radius a [m]: delta = a^2/R - sqrt(2 pi w a / E) [m] (JKR 1971).
YE_HD inline double jkr_overlap_from_radius(double w, double R, double E, double a) {
    return a * a / R - std::sqrt(2.0 * M_PI * w * a / E);
}

// Dimensionless core solver. Solves g(v) = v^2 (6 + 4v + v^2) = e for v >= 0, where
//   e = (delta - delta_c) / delta_s >= 0   and   u = 1 + v = sqrt(a / a_c)
// (delta = delta_s (u^4 - 4u) rewritten about u = 1, so the root is well conditioned right down to
// delta_c: relative condition number of v in e is 1/(v g'/g), between 1/4 and 1/2).
// Method: Halley's iteration v -= 2 g g' / (2 g'^2 - g g'') (cubic convergence) inside a bracket.
// Start at the upper bound min(sqrt(e/6), sqrt(1 + sqrt e) - 1) (from g >= 6v^2 and g >= (v^2+2v)^2), at
// most 13.5% above the root for every e (and the root is above 2 sqrt(e)/(sqrt6 + sqrt(6 + 4 sqrt e)), from
// g <= (sqrt6 v + v^2)^2, so [start/2, 2 start] brackets it even after rounding). Two steps bring the
// relative error below 1e-10 and the third to rounding, where the loop stops (a step below 1e-6 v leaves
// an error below (1e-6)^3, so no extra step is spent to confirm it). A step that leaves the bracket is
// replaced by bisection and the loop is capped at 80 steps: convergence is guaranteed whatever the
// rounding. The test counts the steps over e in [1e-300, 1e300] (at most 3) and checks v to 4 eps.
// e <= 0 (i.e. delta <= delta_c) returns 0; e = +inf returns +inf; NaN propagates.
// `iterations`, when given, receives the number of steps taken.
YE_HD inline double jkr_solve_excess(double e, int* iterations = nullptr) {
    if (iterations) *iterations = 0;
    if (e != e || e == INFINITY) return e;
    if (!(e > 0.0)) return 0.0;
    const double r = std::sqrt(e);
    // g = (v^2 + 2v)^2 + 2v^2: for huge e, v = sqrt(1 + sqrt e) - 1 to relative 1/(2 v^2); avoids overflow
    if (e > 1e300) return r / (std::sqrt(1.0 + r) + 1.0);
    const double v6 = 0.40824829046386302 * r, vq = r / (std::sqrt(1.0 + r) + 1.0);  // 0.408.. = 1/sqrt(6)
    double v = vq < v6 ? vq : v6;  // fmin (both finite and > 0 here), without the libm call
    double lo = 0.5 * v, hi = 2.0 * v;  // a bracket with room for the rounding of the start
    int it = 0;
    while (it < 80) {
        ++it;
        const double g = v * v * (6.0 + v * (4.0 + v)) - e;
        if (g == 0.0) break;
        if (g > 0.0) hi = v; else lo = v;
        const double d1 = v * (12.0 + v * (12.0 + 4.0 * v));  // g'
        const double d2 = 12.0 + v * (24.0 + 12.0 * v);       // g''
        const double inv = 1.0 / d1;
        const double q = g * inv;                             // Newton step
        const double step = q / (1.0 - 0.5 * q * d2 * inv);  // Halley, without overflow for huge e
        const double vn = v - step;
        if (!(vn >= lo && vn <= hi)) { v = 0.5 * (lo + hi); continue; }  // safeguard: bisection
        v = vn;
        if (std::fabs(step) <= 1e-6 * v) break;  // the error left is ~ (1e-6)^3: at rounding
    }
    if (iterations) *iterations = it;
    return v;
}

// jkr_solve_excess started from a previous root v0 (the same contact one step earlier): unsafeguarded Halley
// steps from v0, accepted by the rule of jkr_solve_excess applied to the Newton part q = g/g' of the step
// (|q| below 1e-6 v: the error left is ~(1e-6)^3, at rounding; the relative condition number of v in e is
// at most 1/2 and g''/g' <= 3/v, so a small q means a small error), at most 3 steps; a start that does
// not converge by then, or a step
// that leaves (0, 1e75), falls back to jkr_solve_excess from scratch. So the result is always within
// rounding of the root (tested for any start: the root, near it, far off, 0, negative, NaN, inf), only
// its last bits may depend on v0. A contact that moved little since the last step needs 1 or 2 steps
// instead of 2 or 3 plus the start (two square roots and a division). `iterations` counts all steps.
YE_HD inline double jkr_solve_excess_warm(double e, double v0, int* iterations = nullptr) {
    if (iterations) *iterations = 0;
    if (!(e > 0.0) || !(e < 1e300) || !(v0 > 0.0) || !(v0 < 1e75)) return jkr_solve_excess(e, iterations);
    double v = v0;
    for (int it = 1; it <= 3; ++it) {
        const double g = v * v * (6.0 + v * (4.0 + v)) - e;
        if (g == 0.0) {
            if (iterations) *iterations = it;
            return v;
        }
        const double d1 = v * (12.0 + v * (12.0 + 4.0 * v));
        const double d2 = 12.0 + v * (24.0 + 12.0 * v);
        const double inv = 1.0 / d1;
        const double q = g * inv;
        const double step = q / (1.0 - 0.5 * q * d2 * inv);
        const double vn = v - step;
        if (!(vn > 0.0 && vn < 1e75)) break;
        v = vn;
        // the Newton part q, not the step: a start far below the root can make Halley's denominator huge
        // (and the step tiny) while q is large; |q| <= 1e-6 v also bounds q g''/g' by 3e-6 (step ~ q)
        if (std::fabs(q) <= 1e-6 * v) {
            if (iterations) *iterations = it;
            return v;
        }
    }
    int cold = 0;
    const double r = jkr_solve_excess(e, &cold);
    if (iterations) *iterations = 3 + cold;
    return r;
}

namespace detail {
// Error-free product a b = p + e (fma), and a double-double product (ah + al)(bh + bl) to ~1e-32 relative.
YE_HD inline void two_prod(double a, double b, double& p, double& e) {
    p = a * b;
    e = std::fma(a, b, -p);
}
YE_HD inline void dd_mul(double ah, double al, double bh, double bl, double& ph, double& pl) {
    double p, e;
    two_prod(ah, bh, p, e);
    e += ah * bl + al * bh;
    ph = p + e;
    pl = e - (ph - p);
}
constexpr double kPiLo = 1.2246467991473532e-16;  // pi - M_PI
}  // namespace detail

// delta_c = -3 delta_s [m], rounded correctly (to ~0.5 ulp) although the double delta_s = y = s.overlap is a
// few ulp off: one Newton correction of 64 E^2 delta_s^3 = pi^2 w^2 R, whose residual is evaluated in
// double-double (fma), gives delta_s = y (1 + t) to ~1e-30, and -3 y (1 + t) is then rounded once.
// This is the model's break overlap (jkr_break_overlap) and the anchor of the branch (jkr_excess): the
// force there is exactly -(5/6) pi w R, and the branch differs from the exact one by a shift of delta of
// at most ~0.5 ulp of delta_c.
YE_HD inline double jkr_delta_c(double w, double R, double E, const JkrScales& s) {
    using detail::dd_mul;
    const double y = s.overlap;
    double e2h, e2l, y2h, y2l, y3h, y3l, ah, al, ph, pl, p2h, p2l, bh, bl;
    detail::two_prod(E, E, e2h, e2l);
    detail::two_prod(y, y, y2h, y2l);
    dd_mul(y2h, y2l, y, 0.0, y3h, y3l);
    dd_mul(e2h, e2l, y3h, y3l, ah, al);  // E^2 y^3 (x 64 below, exact)
    dd_mul(M_PI, detail::kPiLo, w, 0.0, ph, pl);
    dd_mul(ph, pl, ph, pl, p2h, p2l);
    dd_mul(p2h, p2l, R, 0.0, bh, bl);    // pi^2 w^2 R
    const double resid = (64.0 * ah - bh) + (64.0 * al - bl);
    const double t = -resid / (192.0 * e2h * y2h * y);  // delta_s = y (1 + t)
    const double p3 = -3.0 * y;
    return p3 + (std::fma(-3.0, y, -p3) - 3.0 * y * t);
}

// Scaled excess e = (delta - delta_c)/delta_s [-], the input of jkr_solve_excess. Near the break (e < 1)
// delta - delta_c is formed exactly against the correctly rounded delta_c (jkr_delta_c): e = 0 exactly at
// the model's break overlap and e >= 0 exactly when delta >= delta_c. Elsewhere e = delta/delta_s + 3
// (relative error ~1e-16, harmless there).
YE_HD inline double jkr_excess(double w, double R, double E, double overlap, const JkrScales& s) {
    const double y = s.overlap;
    const double e0 = (overlap + 3.0 * y) / y;
    if (!(e0 < 1.0)) return e0;
    return (overlap - jkr_delta_c(w, R, E, s)) / y;
}

// A point of the stable branch, from the overlap.
struct JkrPoint {
    double contact_radius = 0.0;  // a, m
    double u = 1.0;               // sqrt(a / a_c)
    double v = 0.0;               // u - 1
    JkrScales scales;
};

// Branch point from the scales and the excess e (jkr_excess); e < 0 (below delta_c) is clamped to the
// end of the branch, a = a_c.
YE_HD inline JkrPoint jkr_point_from_excess(const JkrScales& s, double e) {
    JkrPoint p;
    p.scales = s;
    p.v = jkr_solve_excess(e < 0.0 ? 0.0 : e);
    p.u = 1.0 + p.v;
    p.contact_radius = s.contact_radius * p.u * p.u;
    return p;
}

// Stable-branch point for overlap delta [m]: solves delta = a^2/R - sqrt(2 pi w a/E) for a >= a_c with
// jkr_solve_excess. Valid for delta_c <= delta < inf; delta < delta_c is clamped to delta_c (a = a_c).
YE_HD inline JkrPoint jkr_point(double w, double R, double E, double overlap) {
    const JkrScales s = jkr_scales(w, R, E);
    return jkr_point_from_excess(s, jkr_excess(w, R, E, overlap, s));
}

// Contact radius a [m] on the stable branch (a >= a_c) for overlap delta [m], delta_c <= delta < inf.
// w <= 0 gives the Hertz radius sqrt(R delta) (0 for delta <= 0).
YE_HD inline double jkr_contact_radius(double w, double R, double E, double overlap) {
    if (!(w > 0.0)) return overlap > 0.0 ? std::sqrt(R * overlap) : 0.0;
    return jkr_point(w, R, E, overlap).contact_radius;
}

// JKR force [N] of a branch point: P = pi w R (u^6/6 - u^3) (= jkr_force_from_radius(a)).
YE_HD inline double jkr_force_at(const JkrPoint& p) {
    const double u3 = p.u * p.u * p.u;
    return p.scales.force * u3 * (u3 / 6.0 - 1.0);
}

// JKR force [N] on the stable branch for overlap delta [m] (delta >= delta_c; no hysteresis logic here).
YE_HD inline double jkr_force(double w, double R, double E, double overlap) {
    if (!(w > 0.0)) return hertz_normal(HertzParams{E}, R, overlap).force;
    return jkr_force_at(jkr_point(w, R, E, overlap));
}

// Tangent stiffness dP/d(delta) [N/m] on the stable branch:
//   dP/d(delta) = 2 E a (u^3 - 3)/(u^3 - 1)   [ (dP/du)/(d delta/du) = 8 E a_c u^2 (u^3-3)/(4(u^3-1)) ]
// -> 2 E a (Hertz) for large overlap, 0 at the force minimum (u^3 = 3), negative between delta_c and
// delta_f, -inf at delta_c. Not usable for damping or time steps; see jkr_damping_stiffness.
YE_HD inline double jkr_tangent_stiffness(double w, double R, double E, double overlap) {
    if (!(w > 0.0)) return hertz_normal(HertzParams{E}, R, overlap).stiffness;
    const JkrPoint p = jkr_point(w, R, E, overlap);
    const double u3m1 = p.v * (3.0 + p.v * (3.0 + p.v));  // u^3 - 1 without cancellation
    return 2.0 * E * p.contact_radius * (u3m1 - 2.0) / u3m1;
}

// Stiffness to use for viscous damping (c = f sqrt(S m*), damping.hpp) and for the Mindlin tangential
// stiffness (S_t = (4G*/E*) S = 8 G* a): S = 2 E a [N/m], the Hertz S_n = 2E sqrt(R delta) with the JKR
// contact radius. Positive and finite along the whole attached branch, continuous with Hertz as w -> 0.
// LAMMPS `pair granular` with cohesive models allows only damping models proportional to m* a
// (viscoelastic) or constant (velocity, mass_velocity), never the Tsuji form sqrt(m* F/delta).
YE_HD inline double jkr_damping_stiffness(double E, double contact_radius) { return 2.0 * E * contact_radius; }

// Overlap [m] at which an attached JKR contact breaks on retreat (negative: a gap):
//   Displacement: delta_c = -(3/4) (pi^2 w^2 R / E^2)^(1/3) = -3 delta_s
//   Force       : delta_f = -3^(1/3) delta_s = -(3 pi^2 w^2 R / (64 E^2))^(1/3)
// 0 for w <= 0.
YE_HD inline double jkr_break_overlap(double w, double R, double E, JkrBreak control) {
    if (!(w > 0.0)) return 0.0;
    const JkrScales s = jkr_scales(w, R, E);
    return control == JkrBreak::Displacement ? jkr_delta_c(w, R, E, s) : -std::cbrt(3.0) * s.overlap;
}

// Pull-off force magnitude F_c = (3/2) pi w R [N] (force-controlled, JKR 1971).
YE_HD inline double jkr_pulloff_force(double w, double R) { return 1.5 * M_PI * w * R; }

// Force [N] at the break point (signed, tensile): -(5/6) pi w R (displacement), -(3/2) pi w R (force).
YE_HD inline double jkr_break_force(double w, double R, JkrBreak control) {
    return (control == JkrBreak::Displacement ? -5.0 / 6.0 : -1.5) * M_PI * w * R;
}

// h(u) = u^10/15 - 2u^7/3 + u^4 - 2/5, the scaled integral of P d(delta) from u = 1; in powers of v = u - 1
// for v <= 1/2 (h = -5v^2 - ..., no cancellation near delta_c), in u otherwise.
YE_HD inline double jkr_energy_poly(double v) {
    if (v <= 0.5) {
        return v * v * (-5.0 + v * (-34.0 / 3.0 + v * (-25.0 / 3.0 + v * (14.0 / 5.0 + v * (28.0 / 3.0 +
               v * (22.0 / 3.0 + v * (3.0 + v * (2.0 / 3.0 + v / 15.0))))))));
    }
    const double u = 1.0 + v, u3 = u * u * u, u4 = u3 * u;
    return u4 * (1.0 + u3 * (-2.0 / 3.0 + u3 / 15.0)) - 0.4;
}

// Work of the JKR force along the stable branch from delta_c [J]:
//   U(delta) = integral_{delta_c}^{delta} P d(delta') = pi w R delta_s h(u),
// from P = pi w R (u^6/6 - u^3), d(delta) = delta_s (4u^3 - 4) du (closed form, exact).
// U(delta_c) = 0; U decreases until P = 0 (u^3 = 6), then grows like the Hertz energy.
YE_HD inline double jkr_energy(double w, double R, double E, double overlap) {
    if (!(w > 0.0)) return hertz_normal(HertzParams{E}, R, overlap).energy;
    const JkrPoint p = jkr_point(w, R, E, overlap);
    return p.scales.force * p.scales.overlap * jkr_energy_poly(p.v);
}

// Energy lost per approach-retreat cycle [J] (area of the hysteresis loop): the contact forms at
// delta = 0 and breaks at delta_break, and the force is path-independent in between, so
//   Delta E = integral_{delta_break}^{0} (-P) d(delta) = U(delta_break) - U(0)
//           = pi w R delta_s [h(u_break) - h(4^(1/3))],  u_break = 1 (displacement) or 3^(1/3) (force)
//           = 4.2098 pi w R delta_s (displacement), 2.0791 pi w R delta_s (force).
YE_HD inline double jkr_loop_energy(const JkrScales& s, JkrBreak control) {
    const double vb = control == JkrBreak::Displacement ? 0.0 : std::cbrt(3.0) - 1.0;
    return s.force * s.overlap * (jkr_energy_poly(vb) - jkr_energy_poly(std::cbrt(4.0) - 1.0));
}
YE_HD inline double jkr_hysteresis_energy(double w, double R, double E, JkrBreak control) {
    if (!(w > 0.0)) return 0.0;
    return jkr_loop_energy(jkr_scales(w, R, E), control);
}

// JKR with hysteresis (the state machine). `attached` is the history flag (kAdhesionAttached), updated:
//   not attached: no force while delta < 0; at delta >= 0 it attaches and the force jumps onto the
//                 branch (P(0) = -(4/3) pi w R = -(8/9) x 1.5 pi w R).
//   attached    : force = JKR branch (jkr_force) while delta >= delta_break (jkr_break_overlap for
//                 p.break_control); at delta < delta_break it detaches, no force, and
//                 released = jkr_hysteresis_energy is returned once.
// energy = U(delta) - U(0) (potential with its zero at the formation point, delta = 0): 0 at formation,
// jkr_hysteresis_energy at the break, so energy + cumulative released = work done on the contact.
// damping_stiffness = 2 E a (jkr_damping_stiffness). Equation refs as above (JKR 1971; LAMMPS jkr).
YE_HD inline AdhesiveNormal jkr_normal(const AdhesionParams& p, const HertzParams& h, double R, double overlap,
                                       bool& attached) {
    const double w = p.work_of_adhesion;
    if (!(w > 0.0)) {
        attached = overlap > 0.0;
        return plain_hertz_normal(h, R, overlap);
    }
    AdhesiveNormal r;
    if (!attached && !(overlap >= 0.0)) return r;  // approaching: nothing before physical contact
    const double E = h.effective_modulus;
    const JkrScales s = jkr_scales(w, R, E);
    const double e = jkr_excess(w, R, E, overlap, s);
    if (attached) {
        // e < 0 exactly when overlap < jkr_break_overlap(Displacement) (see jkr_excess)
        const bool broken = p.break_control == JkrBreak::Displacement ? e < 0.0 : overlap < -std::cbrt(3.0) * s.overlap;
        if (broken) {
            attached = false;
            r.released = jkr_loop_energy(s, p.break_control);
            return r;
        }
    }
    attached = true;
    const JkrPoint q = jkr_point_from_excess(s, e);
    const double a = q.contact_radius;
    const double u3 = q.u * q.u * q.u;
    r.repulsive_force = q.scales.force * u3 * u3 / 6.0;  // 4 E a^3 / (3R)
    r.adhesive_force = q.scales.force * u3;              // sqrt(8 pi w E a^3)
    r.force = jkr_force_at(q);
    r.pulloff_force = jkr_pulloff_force(w, R);
    r.damping_stiffness = jkr_damping_stiffness(E, a);
    r.contact_radius = a;
    r.energy = q.scales.force * q.scales.overlap * (jkr_energy_poly(q.v) - jkr_energy_poly(std::cbrt(4.0) - 1.0));
    r.touching = r.interacting = true;
    return r;
}

// Everything of jkr_normal that depends only on the pair (w, E, the break control) and R*: computed once per
// pair (the engine: per neighbour-list entry, when the list is built) instead of at every step; w > 0.
struct JkrConstants {
    JkrScales scales;            // jkr_scales(w, R, E)
    double delta_c = 0.0;        // jkr_delta_c (correctly rounded), m
    double break_overlap = 0.0;  // jkr_break_overlap for the control, m (< 0)
    double loop_energy = 0.0;    // jkr_loop_energy for the control, J
    double pulloff_force = 0.0;  // jkr_pulloff_force, N
};

YE_HD inline JkrConstants jkr_constants(double w, double R, double E, JkrBreak control) {
    JkrConstants c;
    c.scales = jkr_scales(w, R, E);
    c.delta_c = jkr_delta_c(w, R, E, c.scales);
    c.break_overlap = control == JkrBreak::Displacement ? c.delta_c : -std::cbrt(3.0) * c.scales.overlap;
    c.loop_energy = jkr_loop_energy(c.scales, control);
    c.pulloff_force = jkr_pulloff_force(w, R);
    return c;
}

// jkr_normal with the pair's JkrConstants (w > 0; the same operations on the same values, so the same
// result) and the a(delta) solve warm-started from `root`, the v = sqrt(a/a_c) - 1 of the contact's last
// call (0: none), which it updates (0 when the contact is not attached). Only the last bits of a may
// depend on the start (jkr_solve_excess_warm). with_energy = false leaves r.energy at 0.
YE_HD inline AdhesiveNormal jkr_normal_cached(const AdhesionParams& p, const JkrConstants& c, double E, double overlap,
                                              bool& attached, float& root, bool with_energy = true) {
    AdhesiveNormal r;
    if (!attached && !(overlap >= 0.0)) {
        root = 0.0f;
        return r;
    }
    const JkrScales& s = c.scales;
    const double y = s.overlap;
    const double e0 = (overlap + 3.0 * y) / y;
    const double e = !(e0 < 1.0) ? e0 : (overlap - c.delta_c) / y;  // jkr_excess
    if (attached) {
        const bool broken = p.break_control == JkrBreak::Displacement ? e < 0.0 : overlap < c.break_overlap;
        if (broken) {
            attached = false;
            root = 0.0f;
            r.released = c.loop_energy;
            return r;
        }
    }
    attached = true;
    const double v = jkr_solve_excess_warm(e < 0.0 ? 0.0 : e, static_cast<double>(root));
    root = static_cast<float>(v);
    const double u = 1.0 + v;
    const double a = s.contact_radius * u * u;
    const double u3 = u * u * u;
    r.repulsive_force = s.force * u3 * u3 / 6.0;
    r.adhesive_force = s.force * u3;
    r.force = s.force * u3 * (u3 / 6.0 - 1.0);  // jkr_force_at
    r.pulloff_force = c.pulloff_force;
    r.damping_stiffness = jkr_damping_stiffness(E, a);
    r.contact_radius = a;
    if (with_energy) r.energy = s.force * s.overlap * (jkr_energy_poly(v) - jkr_energy_poly(std::cbrt(4.0) - 1.0));
    r.touching = r.interacting = true;
    return r;
}

// JKR Coulomb load [N]: N = |F_ne + 2 F_c|, F_ne the elastic JKR force (no damping), F_c = 1.5 pi w R
// (Thornton 1991, J. Phys. D 24:1942; LAMMPS gran_normal_fncrit_cohesive). Equals F_c at force-controlled
// pull-off, (5/3) pi w R at delta = 0, F_ne + 2F_c > 0 along the whole branch.
YE_HD inline double jkr_coulomb_load(double elastic_force, double pulloff_force) {
    return std::fabs(elastic_force + 2.0 * pulloff_force);
}

}  // namespace yadeext::contact
