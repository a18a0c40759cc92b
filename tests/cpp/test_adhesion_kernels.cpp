// Unit tests of the adhesive normal models in adhesion.hpp (JKR, DMT, Rocky-style adhesive distance).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <vector>

#include "yadeext/contact/adhesion.hpp"
#include "yadeext/contact/pair_table.hpp"  // contact_law.hpp, make_pair_params

using namespace yadeext;
using namespace yadeext::contact;

namespace {

using LD = long double;
const LD kPiL = 3.141592653589793238462643383279502884L;
const double kEps = std::numeric_limits<double>::epsilon();

struct Case {
    double w, R, E;  // J/m^2, m, Pa
};
// micro powder, the seed's hematite pair (25 mm, E* of 0.24 GPa / nu 0.3 spheres), soft sticky mm grains
const Case kCases[] = {{0.1, 1e-5, 1e9}, {0.05, 6.25e-3, 1.3187e8}, {2.0, 1e-3, 1e7}};

// Brute-force stable-branch root of delta = a^2/R - sqrt(2 pi w a/E), a >= a_c, in long double by
// bisection on the original equation (independent of the kernel's scaled form). If delta is at or below
// the long-double delta_c there is no root on the branch and a_c is returned.
LD ref_radius(LD w, LD R, LD E, LD delta) {
    const LD ac = cbrtl(kPiL * w * R * R / (8 * E));
    auto f = [&](LD a) { return a * a / R - sqrtl(2 * kPiL * w * a / E) - delta; };
    LD lo = ac, hi = 2 * ac;
    if (f(lo) >= 0) return lo;
    while (f(hi) < 0) hi *= 2;
    for (int i = 0; i < 400; ++i) {
        const LD m = 0.5L * (lo + hi);
        if (m <= lo || m >= hi) break;
        (f(m) < 0 ? lo : hi) = m;
    }
    return 0.5L * (lo + hi);
}

// Reference root of v^2 (6 + 4v + v^2) = e in long double (bisection on a wide bracket).
LD ref_excess_root(LD e) {
    LD lo = 0, hi = std::fmax(1.0L, sqrtl(sqrtl(e)));
    while (hi * hi * (6 + hi * (4 + hi)) < e) hi *= 2;
    for (int i = 0; i < 20000; ++i) {
        const LD m = 0.5L * (lo + hi);
        if (m <= lo || m >= hi) break;
        (m * m * (6 + m * (4 + m)) < e ? lo : hi) = m;
    }
    return 0.5L * (lo + hi);
}

// Composite 10-point Gauss-Legendre of f over [a, b] with n panels.
template <class F>
double gauss_legendre(F f, double a, double b, int n) {
    static const double x[5] = {0.1488743389816312, 0.4333953941292472, 0.6794095682990244, 0.8650633666889845,
                                0.9739065285171717};
    static const double wt[5] = {0.2955242247147529, 0.2692667193099963, 0.2190863625159820, 0.1494513491505806,
                                 0.0666713443086881};
    const double h = (b - a) / n;
    double s = 0.0;
    for (int k = 0; k < n; ++k) {
        const double c = a + (k + 0.5) * h, r = 0.5 * h;
        for (int i = 0; i < 5; ++i) s += wt[i] * r * (f(c - r * x[i]) + f(c + r * x[i]));
    }
    return s;
}

// integral of the branch force P over [d0, d1] (d0 >= delta_c) with d = delta_c + L s^2, which removes the
// square-root behaviour of a(delta) at delta_c.
double quad_force(const Case& c, double d0, double d1) {
    const double dc = jkr_break_overlap(c.w, c.R, c.E, JkrBreak::Displacement);
    const double L = std::fabs(dc);
    const double s0 = std::sqrt((d0 - dc) / L), s1 = std::sqrt((d1 - dc) / L);
    auto g = [&](double s) { return jkr_force(c.w, c.R, c.E, dc + L * s * s) * 2.0 * L * s; };
    return gauss_legendre(g, s0, s1, 400);
}

AdhesionParams jkr_params(double w, JkrBreak control) {
    AdhesionParams p;
    p.model = AdhesionModel::Jkr;
    p.work_of_adhesion = w;
    p.break_control = control;
    return p;
}

}  // namespace

// ---------------------------------------------------------------------------------------------------------
// Conventions

TEST(AdhesionConvention, WorkOfAdhesionFromSurfaceEnergy) {
    EXPECT_EQ(work_of_adhesion(0.035, SurfaceEnergyConvention::PerSurface), 0.07);
    EXPECT_EQ(work_of_adhesion(0.07, SurfaceEnergyConvention::WorkOfAdhesion), 0.07);
    EXPECT_EQ(work_of_adhesion(0.0, SurfaceEnergyConvention::PerSurface), 0.0);
    EXPECT_THROW(work_of_adhesion(-1e-3, SurfaceEnergyConvention::PerSurface), std::invalid_argument);
    EXPECT_THROW(work_of_adhesion(NAN, SurfaceEnergyConvention::WorkOfAdhesion), std::invalid_argument);
    EXPECT_DOUBLE_EQ(pair_work_of_adhesion(0.04, 0.04), 0.08);
    EXPECT_DOUBLE_EQ(pair_work_of_adhesion(0.01, 0.04), 2.0 * 0.02);
    EXPECT_THROW(pair_work_of_adhesion(-0.01, 0.04), std::invalid_argument);
}

TEST(AdhesionConvention, PeerFormulasInPerSurfaceGamma) {
    // With w = 2 gamma our JKR is EDEM's JKR curve, LAMMPS's pull-off force and distance, YADE's DMT force.
    const double gamma = 0.03, R = 2e-3, E = 5e7;
    const double w = work_of_adhesion(gamma, SurfaceEnergyConvention::PerSurface);
    for (double a : {1e-6, 1e-5, 3e-5, 1e-4}) {
        const double f_edem = -4.0 * std::sqrt(M_PI * gamma * E) * std::pow(a, 1.5) + 4.0 * E * a * a * a / (3.0 * R);
        const double d_edem = a * a / R - std::sqrt(4.0 * M_PI * gamma * a / E);
        EXPECT_NEAR(jkr_force_from_radius(w, R, E, a), f_edem, 1e-12 * std::fabs(f_edem));
        EXPECT_NEAR(jkr_overlap_from_radius(w, R, E, a), d_edem, 1e-12 * std::fabs(d_edem) + 1e-24);
    }
    EXPECT_NEAR(jkr_pulloff_force(w, R), 3.0 * M_PI * gamma * R, 1e-15);  // LAMMPS F_pulloff = 3 pi coh R
    const double lammps_gap = std::cbrt(3.0 * M_PI * M_PI / 16.0) * std::cbrt(R * gamma * gamma / (E * E));
    EXPECT_NEAR(-jkr_break_overlap(w, R, E, JkrBreak::Force), lammps_gap, 1e-13 * lammps_gap);
    EXPECT_NEAR(dmt_adhesion_force(w, R), 4.0 * M_PI * R * gamma, 1e-15);  // YADE adhesionForce = 4 pi R gamma
}

// ---------------------------------------------------------------------------------------------------------
// JKR landmarks

TEST(Jkr, DisplacementControlledBreak) {
    for (const Case& c : kCases) {
        const double dc = jkr_break_overlap(c.w, c.R, c.E, JkrBreak::Displacement);
        const double expect = -0.75 * std::cbrt(M_PI * M_PI * c.w * c.w * c.R / (c.E * c.E));
        EXPECT_NEAR(dc, expect, 1e-9 * std::fabs(expect));
        const double fc = jkr_force(c.w, c.R, c.E, dc);
        EXPECT_NEAR(fc, -5.0 / 6.0 * M_PI * c.w * c.R, 1e-9 * M_PI * c.w * c.R);
        EXPECT_NEAR(jkr_break_force(c.w, c.R, JkrBreak::Displacement), -5.0 / 6.0 * M_PI * c.w * c.R, 1e-15);
        // a^3 = a0^3/36 there, and d(delta)/da = 0: the overlap from the radius is stationary
        const double a = jkr_contact_radius(c.w, c.R, c.E, dc);
        const double a0_3 = 4.5 * M_PI * c.w * c.R * c.R / c.E;
        EXPECT_NEAR(a * a * a, a0_3 / 36.0, 1e-12 * a0_3 / 36.0);
        const double h = 1e-4 * a;
        EXPECT_NEAR(jkr_overlap_from_radius(c.w, c.R, c.E, a + h) - jkr_overlap_from_radius(c.w, c.R, c.E, a - h),
                    0.0, 1e-6 * std::fabs(dc));
    }
}

TEST(Jkr, ForceControlledPullOff) {
    for (const Case& c : kCases) {
        const double F = 1.5 * M_PI * c.w * c.R;
        EXPECT_NEAR(jkr_pulloff_force(c.w, c.R), F, 1e-15 * F);
        const double df = jkr_break_overlap(c.w, c.R, c.E, JkrBreak::Force);
        EXPECT_NEAR(jkr_force(c.w, c.R, c.E, df), -F, 1e-9 * F);
        EXPECT_EQ(jkr_break_force(c.w, c.R, JkrBreak::Force), -F);
        const double a = jkr_contact_radius(c.w, c.R, c.E, df);
        const double a0_3 = 4.5 * M_PI * c.w * c.R * c.R / c.E;
        EXPECT_NEAR(a * a * a, a0_3 / 4.0, 1e-7 * a0_3);
        // the pull-off is the minimum of P along the branch: golden-section search over [delta_c, 0]
        double lo = jkr_break_overlap(c.w, c.R, c.E, JkrBreak::Displacement), hi = 0.0;
        const double g = 0.5 * (std::sqrt(5.0) - 1.0);
        double x1 = hi - g * (hi - lo), x2 = lo + g * (hi - lo);
        double f1 = jkr_force(c.w, c.R, c.E, x1), f2 = jkr_force(c.w, c.R, c.E, x2);
        for (int i = 0; i < 200; ++i) {
            if (f1 < f2) { hi = x2; x2 = x1; f2 = f1; x1 = hi - g * (hi - lo); f1 = jkr_force(c.w, c.R, c.E, x1); }
            else { lo = x1; x1 = x2; f1 = f2; x2 = lo + g * (hi - lo); f2 = jkr_force(c.w, c.R, c.E, x2); }
        }
        EXPECT_NEAR(std::fmin(f1, f2), -F, 1e-9 * F);
        EXPECT_NEAR(0.5 * (lo + hi), df, 1e-6 * std::fabs(df));
    }
}

TEST(Jkr, FirstContactAndZeroLoad) {
    for (const Case& c : kCases) {
        const double F = 1.5 * M_PI * c.w * c.R;
        EXPECT_NEAR(jkr_force(c.w, c.R, c.E, 0.0), -8.0 / 9.0 * F, 1e-12 * F);
        const double a0 = std::cbrt(4.5 * M_PI * c.w * c.R * c.R / c.E);
        const double d0 = jkr_overlap_from_radius(c.w, c.R, c.E, a0);
        EXPECT_GT(d0, 0.0);
        EXPECT_NEAR(jkr_force(c.w, c.R, c.E, d0), 0.0, 1e-12 * F);
        EXPECT_NEAR(jkr_contact_radius(c.w, c.R, c.E, d0), a0, 1e-12 * a0);
    }
}

TEST(Jkr, RadiusMatchesJohnsonForceInversion) {
    // a^3 = (3R/4E) [P + 3 pi w R + sqrt(6 pi w R P + (3 pi w R)^2)] (JKR 1971) on the branch above pull-off
    for (const Case& c : kCases) {
        const double dc = std::fabs(jkr_break_overlap(c.w, c.R, c.E, JkrBreak::Displacement));
        for (double x : {0.0, 0.3, 1.0, 10.0, 1e3}) {
            const double d = x * dc;
            const double P = jkr_force(c.w, c.R, c.E, d);
            const double t = 3.0 * M_PI * c.w * c.R;
            const double a3 = 0.75 * c.R / c.E * (P + t + std::sqrt(2.0 * t * P + t * t));
            const double a = jkr_contact_radius(c.w, c.R, c.E, d);
            EXPECT_NEAR(a * a * a, a3, 1e-11 * a3) << "delta/|delta_c| = " << x;
        }
    }
}

// ---------------------------------------------------------------------------------------------------------
// The a(delta) solver

TEST(JkrSolver, DimensionlessCoreIsExactOverAllDecades) {
    int max_it = 0;
    double max_err = 0.0;
    for (int k = -1200; k <= 1200; ++k) {
        const double e = std::pow(10.0, 0.25 * k);
        int it = 0;
        const double v = jkr_solve_excess(e, &it);
        const LD vr = ref_excess_root(static_cast<LD>(e));
        const double err = static_cast<double>(fabsl(static_cast<LD>(v) - vr) / vr);
        max_err = std::fmax(max_err, err);
        if (it > max_it) max_it = it;
        // the contact radius a = a_c (1 + v)^2 inherits at most twice the error of v
        EXPECT_LT(err, 4.0 * kEps) << "e = " << e;
    }
    std::printf("[ jkr core ] max relative error of v over e = 1e-300..1e300: %.2e, max Halley steps: %d\n",
                max_err, max_it);
    EXPECT_LE(max_it, 3);
    EXPECT_EQ(jkr_solve_excess(0.0), 0.0);
    EXPECT_EQ(jkr_solve_excess(-1.0), 0.0);
    EXPECT_TRUE(std::isinf(jkr_solve_excess(INFINITY)));
    EXPECT_TRUE(std::isnan(jkr_solve_excess(NAN)));
    EXPECT_TRUE(std::isfinite(jkr_solve_excess(std::numeric_limits<double>::max())));
    EXPECT_TRUE(std::isfinite(jkr_solve_excess(std::numeric_limits<double>::denorm_min())));
}

TEST(JkrSolver, WarmStartConvergesFromAnyStart) {
    // jkr_solve_excess_warm from the root, from near it (a contact that moved a little since the last step),
    // from far off and from invalid starts: always within 4 eps of the root (as the cold solver), at most
    // 3 warm steps plus a cold solve; starts within 1e-7 (a float of the root) take 1 step, within 1e-3 at
    // most 2, within 5 %
    // at most 3 without falling back.
    const double rel[] = {0.0, 1e-15, -1e-15, 1e-9, -1e-9, 1e-6, -1e-6, 1e-4, -1e-4, 1e-3, -1e-3, 0.05, -0.05,
                          0.5, -0.5, 1.0, 9.0, 99.0, -0.99};
    const double bad[] = {0.0, -1.0, NAN, INFINITY, -INFINITY, 1e300, 1e80, std::numeric_limits<double>::denorm_min(),
                          std::numeric_limits<double>::min()};
    int worst_near = 0, worst_far = 0;
    double max_err = 0.0;
    for (int k = -1200; k <= 1200; k += 3) {
        const double e = std::pow(10.0, 0.25 * k);
        const LD vr = ref_excess_root(static_cast<LD>(e));
        auto check = [&](double v0, int max_it) {
            int it = 0;
            const double v = jkr_solve_excess_warm(e, v0, &it);
            const double err = static_cast<double>(fabsl(static_cast<LD>(v) - vr) / vr);
            max_err = std::fmax(max_err, err);
            EXPECT_LT(err, 4.0 * kEps) << "e = " << e << " start " << v0;
            EXPECT_LE(it, max_it) << "e = " << e << " start " << v0;
            return it;
        };
        const double root = static_cast<double>(vr);
        for (double r : rel) {
            const double v0 = root * (1.0 + r);
            const double a = std::fabs(r);
            const int it = check(v0, a <= 1e-7 ? 1 : a <= 1e-3 ? 2 : a <= 0.05 ? 3 : 6);
            (a <= 1e-3 ? worst_near : worst_far) = std::max(a <= 1e-3 ? worst_near : worst_far, it);
        }
        for (double v0 : bad) check(v0, 6);
    }
    std::printf("[ jkr warm ] max relative error %.2e; steps: <= %d from within 1e-3, <= %d from anywhere\n", max_err,
                worst_near, worst_far);
    EXPECT_EQ(jkr_solve_excess_warm(0.0, 1.0), 0.0);
    EXPECT_EQ(jkr_solve_excess_warm(-1.0, 1.0), 0.0);
    EXPECT_TRUE(std::isinf(jkr_solve_excess_warm(INFINITY, 1.0)));
    EXPECT_TRUE(std::isnan(jkr_solve_excess_warm(NAN, 1.0)));
}

TEST(JkrSolver, MatchesBruteForceFromDeltaCToLargeOverlap) {
    // delta = delta_c + |delta_c| x with x from 1e-8 to 1e12 (the required range delta_c .. 1e4 |delta_c|
    // and beyond): relative error < 1e-12 against a long-double bisection of the original JKR equation.
    for (const Case& c : kCases) {
        const double dc = jkr_break_overlap(c.w, c.R, c.E, JkrBreak::Displacement);
        const double L = std::fabs(dc);
        double worst = 0.0;
        for (int k = -80; k <= 120; ++k) {
            const double x = std::pow(10.0, 0.1 * k);  // 1e-8 .. 1e12
            const double d = dc + L * x;
            const double a = jkr_contact_radius(c.w, c.R, c.E, d);
            const LD ar = ref_radius(c.w, c.R, c.E, d);
            const double err = static_cast<double>(fabsl(static_cast<LD>(a) - ar) / ar);
            worst = std::fmax(worst, err);
            EXPECT_LT(err, 1e-12) << "w " << c.w << " (delta - delta_c)/|delta_c| = " << x;
        }
        // delta/|delta_c| over decades on both sides of contact (the approach and retreat region)
        for (int k = -60; k <= 40; ++k) {
            for (double sgn : {-1.0, 1.0}) {
                const double d = sgn * L * std::pow(10.0, 0.1 * k);  // |delta| from 1e-6 to 1e4 |delta_c|
                if (d < dc * (1.0 - 1e-8)) continue;                  // within 1e-8 of delta_c: next test
                const double a = jkr_contact_radius(c.w, c.R, c.E, d);
                const LD ar = ref_radius(c.w, c.R, c.E, d);
                const double err = static_cast<double>(fabsl(static_cast<LD>(a) - ar) / ar);
                worst = std::fmax(worst, err);
                EXPECT_LT(err, 1e-12) << "delta/|delta_c| = " << d / L;
            }
        }
        std::printf("[ jkr a(delta) ] w=%g R=%g E=%g: max relative error %.2e for delta - delta_c >= 1e-8 |delta_c|\n",
                    c.w, c.R, c.E, worst);
    }
}

TEST(JkrSolver, RandomParametersAcrossDecades) {
    // w 1e-3..10 J/m^2, R 1e-7..1 m, E 1e5..1e12 Pa (log-uniform, fixed seed); delta - delta_c from
    // 1e-8 |delta_c| to 1e6 |delta_c|
    unsigned long long st = 0x9E3779B97F4A7C15ull;
    auto uni = [&]() { st = st * 6364136223846793005ull + 1442695040888963407ull; return static_cast<double>(st >> 11) * 0x1.0p-53; };
    double worst = 0.0;
    for (int n = 0; n < 300; ++n) {
        const double w = std::pow(10.0, -3.0 + 4.0 * uni()), R = std::pow(10.0, -7.0 + 7.0 * uni());
        const double E = std::pow(10.0, 5.0 + 7.0 * uni());
        const double dc = jkr_break_overlap(w, R, E, JkrBreak::Displacement);
        for (int k = 0; k < 15; ++k) {
            const double x = std::pow(10.0, -8.0 + 14.0 * uni());
            const double d = dc + std::fabs(dc) * x;
            const double a = jkr_contact_radius(w, R, E, d);
            const LD ar = ref_radius(w, R, E, d);
            const double err = static_cast<double>(fabsl(static_cast<LD>(a) - ar) / ar);
            worst = std::fmax(worst, err);
            EXPECT_LT(err, 1e-12) << "w " << w << " R " << R << " E " << E << " x " << x;
        }
    }
    std::printf("[ jkr random ] 4500 points, max relative error of a: %.2e\n", worst);
}

TEST(JkrSolver, RightAtDeltaC) {
    // Within 1e-8 |delta_c| of delta_c, a(delta) ~ a_c (1 + 2 sqrt(e/6)) has an infinite slope. The model's
    // delta_c is the double nearest the exact one (jkr_delta_c), i.e. the branch is anchored at a point up to
    // half an ulp of delta_c away from the exact root, and that shift alone moves a by up to
    // ~(ulp(delta_c)/delta_s)/sqrt(6e), 1.5e-8 at delta_c itself. The kernel stays inside that bound, its
    // backward error |delta(a) - delta| is below one ulp of delta_c, and delta <= delta_c gives a_c.
    for (const Case& c : kCases) {
        const double dc = jkr_break_overlap(c.w, c.R, c.E, JkrBreak::Displacement);
        const double L = std::fabs(dc), ds = L / 3.0;
        double worst_fwd = 0.0, worst_bwd = 0.0;
        std::vector<double> pts{dc, std::nextafter(dc, 0.0), std::nextafter(std::nextafter(dc, 0.0), 0.0)};
        for (int k = -160; k <= -80; ++k) pts.push_back(dc + L * std::pow(10.0, 0.1 * k));
        const double ulp = std::nextafter(L, INFINITY) - L;
        for (double d : pts) {
            const double a = jkr_contact_radius(c.w, c.R, c.E, d);
            const LD ar = ref_radius(c.w, c.R, c.E, d);
            const double err = static_cast<double>(fabsl(static_cast<LD>(a) - ar) / ar);
            const double e = std::fmax((d - dc) / ds, ulp / ds);
            EXPECT_LT(err, 1e-12 + 2.0 * (ulp / ds) / std::sqrt(6.0 * e)) << "(delta-delta_c)/|delta_c| = " << (d - dc) / L;
            worst_fwd = std::fmax(worst_fwd, err);
            const LD back = static_cast<LD>(a) * a / c.R - sqrtl(2 * kPiL * c.w * static_cast<LD>(a) / c.E) - d;
            const double bwd = static_cast<double>(fabsl(back)) / L;
            EXPECT_LT(bwd, kEps);
            worst_bwd = std::fmax(worst_bwd, bwd);
        }
        std::printf("[ jkr at delta_c ] w=%g: max forward error %.2e, max backward error %.2e |delta_c|\n", c.w,
                    worst_fwd, worst_bwd);
        const double ac = jkr_scales(c.w, c.R, c.E).contact_radius;
        EXPECT_EQ(jkr_contact_radius(c.w, c.R, c.E, 2.0 * dc), ac);
        EXPECT_EQ(jkr_contact_radius(c.w, c.R, c.E, -INFINITY), ac);
        EXPECT_EQ(jkr_contact_radius(c.w, c.R, c.E, dc), ac);  // the anchor: e = 0 exactly
    }
}

// ---------------------------------------------------------------------------------------------------------
// Stiffness and energy

TEST(Jkr, TangentAndDampingStiffness) {
    for (const Case& c : kCases) {
        const double L = std::fabs(jkr_break_overlap(c.w, c.R, c.E, JkrBreak::Displacement));
        for (double x : {-0.9, -0.6, -0.2, 0.0, 0.5, 3.0, 100.0}) {
            const double d = x * L, h = 1e-6 * L;
            const double fd = (jkr_force(c.w, c.R, c.E, d + h) - jkr_force(c.w, c.R, c.E, d - h)) / (2.0 * h);
            const double k = jkr_tangent_stiffness(c.w, c.R, c.E, d);
            const double a = jkr_contact_radius(c.w, c.R, c.E, d);
            EXPECT_NEAR(k, fd, 1e-5 * 2.0 * c.E * a) << "delta/|delta_c| = " << x;
        }
        const double df = jkr_break_overlap(c.w, c.R, c.E, JkrBreak::Force);
        const double af = jkr_contact_radius(c.w, c.R, c.E, df);
        EXPECT_NEAR(jkr_tangent_stiffness(c.w, c.R, c.E, df), 0.0, 1e-7 * 2.0 * c.E * af);
        EXPECT_LT(jkr_tangent_stiffness(c.w, c.R, c.E, -0.9 * L), 0.0);
        EXPECT_TRUE(std::isinf(jkr_tangent_stiffness(c.w, c.R, c.E, -L)));
        // far into compression JKR tends to Hertz: dP/d(delta) -> 2 E a
        const double dbig = 1e8 * L;
        const double abig = jkr_contact_radius(c.w, c.R, c.E, dbig);
        EXPECT_NEAR(jkr_tangent_stiffness(c.w, c.R, c.E, dbig), 2.0 * c.E * abig, 1e-3 * 2.0 * c.E * abig);
        EXPECT_NEAR(abig, std::sqrt(c.R * dbig), 1e-3 * abig);
        EXPECT_EQ(jkr_damping_stiffness(c.E, abig), 2.0 * c.E * abig);
    }
}

TEST(Jkr, BranchEnergyIsTheIntegralOfTheForce) {
    for (const Case& c : kCases) {
        const double dc = jkr_break_overlap(c.w, c.R, c.E, JkrBreak::Displacement);
        const double L = std::fabs(dc);
        EXPECT_EQ(jkr_energy(c.w, c.R, c.E, dc), 0.0);
        for (double x : {-0.99, -0.5, 0.0, 1.0, 30.0, 1e3}) {
            const double d = x * L;
            const double q = quad_force(c, dc, d);
            const double u = jkr_energy(c.w, c.R, c.E, d);
            EXPECT_NEAR(u, q, 1e-9 * std::fabs(q)) << "delta/|delta_c| = " << x;
            // and dU/d(delta) = P
            const double h = 1e-6 * L;
            const double fd = (jkr_energy(c.w, c.R, c.E, d + h) - jkr_energy(c.w, c.R, c.E, d - h)) / (2.0 * h);
            EXPECT_NEAR(fd, jkr_force(c.w, c.R, c.E, d), 1e-6 * std::fabs(jkr_force(c.w, c.R, c.E, d)) + 1e-8 * M_PI * c.w * c.R);
        }
    }
}

TEST(Jkr, HysteresisLoopEnergyMatchesQuadrature) {
    for (const Case& c : kCases) {
        const JkrScales s = jkr_scales(c.w, c.R, c.E);
        for (JkrBreak ctl : {JkrBreak::Displacement, JkrBreak::Force}) {
            const double db = jkr_break_overlap(c.w, c.R, c.E, ctl);
            // work done against the contact from the approach jump (delta = 0) to the break
            const double q = -quad_force(c, db, 0.0);
            const double loop = jkr_hysteresis_energy(c.w, c.R, c.E, ctl);
            EXPECT_GT(loop, 0.0);
            EXPECT_NEAR(loop, q, 1e-6 * q);
            EXPECT_NEAR(loop, jkr_energy(c.w, c.R, c.E, db) - jkr_energy(c.w, c.R, c.E, 0.0), 1e-12 * loop);
            const double unit = s.force * s.overlap;  // pi w R delta_s
            EXPECT_NEAR(loop / unit, ctl == JkrBreak::Displacement ? 4.2097625247236787 : 2.0790630403547887, 1e-12);
            std::printf("[ jkr loop ] w=%g %s: %.12e J, quadrature %.12e J (rel diff %.1e)\n", c.w,
                        ctl == JkrBreak::Displacement ? "displacement" : "force", loop, q, std::fabs(loop - q) / q);
        }
    }
}

// ---------------------------------------------------------------------------------------------------------
// The hysteretic state machine

TEST(JkrStateMachine, ScriptedApproachRetreat) {
    const Case c = kCases[1];
    const HertzParams h{c.E};
    for (JkrBreak ctl : {JkrBreak::Displacement, JkrBreak::Force}) {
        const AdhesionParams p = jkr_params(c.w, ctl);
        const double dc = jkr_break_overlap(c.w, c.R, c.E, JkrBreak::Displacement);
        const double db = jkr_break_overlap(c.w, c.R, c.E, ctl);
        const double L = std::fabs(dc), Fc = 1.5 * M_PI * c.w * c.R;
        bool att = false;
        AdhesiveNormal r;
        // approach through the adhesive range: nothing before contact
        for (double x : {-2.0, -0.9, -0.5, -1e-9}) {
            r = jkr_normal(p, h, c.R, x * L, att);
            EXPECT_FALSE(att);
            EXPECT_EQ(r.force, 0.0);
            EXPECT_FALSE(r.interacting);
            EXPECT_FALSE(r.touching);
        }
        // contact at delta = 0: the force jumps to -(8/9) of the pull-off
        r = jkr_normal(p, h, c.R, 0.0, att);
        EXPECT_TRUE(att);
        EXPECT_TRUE(r.touching);
        EXPECT_NEAR(r.force, -8.0 / 9.0 * Fc, 1e-12 * Fc);
        EXPECT_NEAR(r.energy, 0.0, 1e-12 * jkr_hysteresis_energy(c.w, c.R, c.E, ctl));
        // load: follows the branch, with the split repulsion - attraction of JKR's two terms
        r = jkr_normal(p, h, c.R, 5.0 * L, att);
        const double a = jkr_contact_radius(c.w, c.R, c.E, 5.0 * L);
        EXPECT_NEAR(r.force, jkr_force(c.w, c.R, c.E, 5.0 * L), 1e-15 * Fc);
        EXPECT_GT(r.force, 0.0);
        EXPECT_NEAR(r.repulsive_force, 4.0 * c.E * a * a * a / (3.0 * c.R), 1e-12 * r.repulsive_force);
        EXPECT_NEAR(r.adhesive_force, std::sqrt(8.0 * M_PI * c.w * c.E * a * a * a), 1e-12 * r.adhesive_force);
        EXPECT_NEAR(r.damping_stiffness, 2.0 * c.E * a, 1e-12 * r.damping_stiffness);
        EXPECT_EQ(r.contact_radius, a);
        EXPECT_EQ(r.pulloff_force, Fc);
        // retreat into tension: stays attached down to the break point
        for (double d : {0.0, -0.3 * L, 0.5 * db, db}) {
            r = jkr_normal(p, h, c.R, d, att);
            EXPECT_TRUE(att) << d;
            EXPECT_LT(r.force, 0.0);
            EXPECT_NEAR(r.force, jkr_force(c.w, c.R, c.E, d), 1e-15 * Fc);
            EXPECT_EQ(r.released, 0.0);
            EXPECT_TRUE(r.touching);
        }
        EXPECT_NEAR(r.force, ctl == JkrBreak::Displacement ? -5.0 / 6.0 * M_PI * c.w * c.R : -Fc, 1e-9 * Fc);
        // one ulp beyond: breaks, releases the loop energy once
        r = jkr_normal(p, h, c.R, std::nextafter(db, -INFINITY), att);
        EXPECT_FALSE(att);
        EXPECT_EQ(r.force, 0.0);
        EXPECT_FALSE(r.interacting);
        EXPECT_EQ(r.released, jkr_hysteresis_energy(c.w, c.R, c.E, ctl));
        // and no force when coming back until physical contact again
        for (double d : {2.0 * dc, db, 0.5 * db, -1e-300}) {
            r = jkr_normal(p, h, c.R, d, att);
            EXPECT_FALSE(att);
            EXPECT_EQ(r.force, 0.0);
            EXPECT_EQ(r.released, 0.0);
        }
        r = jkr_normal(p, h, c.R, 0.0, att);
        EXPECT_TRUE(att);
        EXPECT_NEAR(r.force, -8.0 / 9.0 * Fc, 1e-12 * Fc);
        // force control breaks earlier than displacement control: between delta_c and delta_f
        if (ctl == JkrBreak::Force) {
            r = jkr_normal(p, h, c.R, 0.5 * (dc + db), att);
            EXPECT_FALSE(att);
        }
    }
    // a contact created already overlapping attaches at once; w = 0 reduces to Hertz
    bool att = false;
    const AdhesionParams p = jkr_params(c.w, JkrBreak::Displacement);
    EXPECT_GT(jkr_normal(p, h, c.R, 1e-4, att).force, 0.0);
    EXPECT_TRUE(att);
    att = false;
    const AdhesiveNormal r0 = jkr_normal(jkr_params(0.0, JkrBreak::Displacement), h, c.R, 1e-4, att);
    EXPECT_EQ(r0.force, hertz_normal(h, c.R, 1e-4).force);
    EXPECT_EQ(jkr_normal(jkr_params(0.0, JkrBreak::Displacement), h, c.R, -1e-9, att).force, 0.0);
}

TEST(JkrStateMachine, CachedConstantsAndWarmStartGiveTheSameContact) {
    // jkr_constants holds exactly the values jkr_normal computes per call; jkr_normal_cached with a cold start
    // (root 0 every call) is bitwise jkr_normal; warm-started along a path it follows the same state machine
    // (attach, break, release) with forces and radii within the solver's accuracy, and keeps root = v of the
    // last call.
    for (const Case& c : kCases) {
        const HertzParams h{c.E};
        for (JkrBreak ctl : {JkrBreak::Displacement, JkrBreak::Force}) {
            const AdhesionParams p = jkr_params(c.w, ctl);
            const JkrConstants k = jkr_constants(c.w, c.R, c.E, ctl);
            const JkrScales s = jkr_scales(c.w, c.R, c.E);
            EXPECT_EQ(k.scales.contact_radius, s.contact_radius);
            EXPECT_EQ(k.scales.overlap, s.overlap);
            EXPECT_EQ(k.scales.force, s.force);
            EXPECT_EQ(k.delta_c, jkr_break_overlap(c.w, c.R, c.E, JkrBreak::Displacement));
            EXPECT_EQ(k.break_overlap, jkr_break_overlap(c.w, c.R, c.E, ctl));
            EXPECT_EQ(-k.break_overlap, max_interaction_gap(p, c.R, c.E));
            EXPECT_EQ(k.loop_energy, jkr_hysteresis_energy(c.w, c.R, c.E, ctl));
            EXPECT_EQ(k.pulloff_force, jkr_pulloff_force(c.w, c.R));
            const double L = std::fabs(k.delta_c);
            std::vector<double> path;
            for (int i = 0; i <= 400; ++i) path.push_back(-2.0 * L + 8.0 * L * i / 400);   // approach, attach, load
            for (int i = 1; i <= 800; ++i) path.push_back(6.0 * L - 9.0 * L * i / 800);    // unload through the break
            for (int i = 1; i <= 400; ++i) path.push_back(-3.0 * L + 5.0 * L * i / 400);   // back into contact
            bool a0 = false, a1 = false, a2 = false;
            float cold = 0.0f, warm = 0.0f;
            int breaks = 0;
            for (double d : path) {
                const AdhesiveNormal r0 = jkr_normal(p, h, c.R, d, a0);
                cold = 0.0f;
                const AdhesiveNormal r1 = jkr_normal_cached(p, k, c.E, d, a1, cold);
                const AdhesiveNormal r2 = jkr_normal_cached(p, k, c.E, d, a2, warm);
                EXPECT_EQ(a0, a1);
                EXPECT_EQ(a0, a2);
                EXPECT_EQ(r0.force, r1.force);
                EXPECT_EQ(r0.energy, r1.energy);
                EXPECT_EQ(r0.contact_radius, r1.contact_radius);
                EXPECT_EQ(r0.damping_stiffness, r1.damping_stiffness);
                EXPECT_EQ(r0.repulsive_force, r1.repulsive_force);
                EXPECT_EQ(r0.adhesive_force, r1.adhesive_force);
                EXPECT_EQ(r0.pulloff_force, r1.pulloff_force);
                EXPECT_EQ(r0.released, r1.released);
                EXPECT_EQ(r0.touching, r1.touching);
                EXPECT_EQ(r0.interacting, r1.interacting);
                EXPECT_EQ(r0.released, r2.released);
                EXPECT_EQ(r0.touching, r2.touching);
                // both roots are within 4 eps of the exact v (JkrSolver tests): they differ by <= 8 eps, a = a_c (1+v)^2
                // by <= 16 eps (+ rounding), P = F u^3 (u^3/6 - 1) by <= 6 (F u^6/6 + F u^3) x 8 eps
                EXPECT_NEAR(r2.contact_radius, r0.contact_radius, 20.0 * kEps * r0.contact_radius);
                EXPECT_NEAR(r2.force, r0.force, 64.0 * kEps * (std::fabs(r0.repulsive_force) + r0.adhesive_force));
                EXPECT_NEAR(r2.energy, r0.energy, 1e-12 * k.loop_energy + 64.0 * kEps * std::fabs(r0.energy));
                if (a2) {
                    const double e = jkr_excess(c.w, c.R, c.E, d, s);
                    const double v = jkr_solve_excess(e < 0.0 ? 0.0 : e);
                    EXPECT_NEAR(static_cast<double>(warm), v, 1e-7 * v) << d;  // v of this call, as a float
                } else {
                    EXPECT_EQ(warm, 0.0f);
                }
                breaks += r0.released > 0.0;
            }
            EXPECT_EQ(breaks, 1);
            EXPECT_TRUE(a0);
            bool a3 = true;
            float w3 = 0.5f;
            EXPECT_EQ(jkr_normal_cached(p, k, c.E, 0.5 * L, a3, w3, false).energy, 0.0);  // energy only when asked
        }
    }
}

TEST(JkrStateMachine, CycleWorkEqualsLoopEnergyAndBookkeepingCloses) {
    // Drive delta along 0 -> 3|delta_c| -> break -> 2 delta_c -> 0 in fine steps, integrate the work done
    // on the contact (trapezoid over segments without a state change), and compare with the closed form.
    // At every point: work so far = stored energy + released energy.
    const Case c = kCases[0];
    const HertzParams h{c.E};
    for (JkrBreak ctl : {JkrBreak::Displacement, JkrBreak::Force}) {
        const AdhesionParams p = jkr_params(c.w, ctl);
        const double dc = jkr_break_overlap(c.w, c.R, c.E, JkrBreak::Displacement);
        const double db = jkr_break_overlap(c.w, c.R, c.E, ctl);
        const double L = std::fabs(dc);
        std::vector<double> path;
        const int n = 200000;
        for (int k = 0; k <= n; ++k) path.push_back(-2.0 * L + 2.0 * L * k / n);           // approach to 0
        for (int k = 1; k <= n; ++k) path.push_back(3.0 * L * k / n);                      // load
        for (int k = 1; k <= 2 * n; ++k) path.push_back(3.0 * L + (db - 3.0 * L) * k / (2 * n));  // unload to db
        for (int k = 1; k <= n; ++k) path.push_back(db + (2.0 * dc - db) * k / n);         // break and beyond
        for (int k = 1; k <= n; ++k) path.push_back(2.0 * dc - 2.0 * dc * k / n);          // back to 0
        bool att = false;
        AdhesiveNormal prev = jkr_normal(p, h, c.R, path[0], att);
        bool prev_att = att;
        double work = 0.0, released = 0.0, worst = 0.0;
        const double loop = jkr_hysteresis_energy(c.w, c.R, c.E, ctl);
        for (size_t k = 1; k < path.size(); ++k) {
            const AdhesiveNormal r = jkr_normal(p, h, c.R, path[k], att);
            if (att == prev_att) work += 0.5 * (prev.force + r.force) * (path[k] - path[k - 1]);
            released += r.released;
            worst = std::fmax(worst, std::fabs(work - (r.energy + released)));
            prev = r;
            prev_att = att;
        }
        EXPECT_TRUE(att);  // re-attached at the final delta = 0
        EXPECT_NEAR(released, loop, 1e-15 * loop);
        EXPECT_NEAR(work, loop, 1e-6 * loop);  // closed cycle 0 -> ... -> 0: the loop area
        EXPECT_LT(worst, 1e-6 * loop);
        std::printf("[ jkr cycle ] %s: work %.10e J, loop %.10e J, rel diff %.1e, bookkeeping max gap %.1e of loop\n",
                    ctl == JkrBreak::Displacement ? "displacement" : "force", work, loop, std::fabs(work - loop) / loop,
                    worst / loop);
    }
}

// ---------------------------------------------------------------------------------------------------------
// DMT (YADE parity)

TEST(Dmt, ForceEnergyAndYadeConventions) {
    const double gamma = 0.02, R = 5e-3, E = 1e8;  // YADE's per-surface gamma
    AdhesionParams p;
    p.model = AdhesionModel::Dmt;
    p.work_of_adhesion = work_of_adhesion(gamma, SurfaceEnergyConvention::PerSurface);
    const HertzParams h{E};
    const double fad = 4.0 * M_PI * R * gamma;  // YADE adhesionForce
    const double kno = 4.0 / 3.0 * E * std::sqrt(R);
    for (double d : {0.0, 1e-7, 1e-5, 1e-4}) {
        const AdhesiveNormal r = dmt_normal(p, h, R, d);
        EXPECT_NEAR(r.force, kno * std::pow(d, 1.5) - fad, 1e-12 * (fad + kno * std::pow(d, 1.5)));
        EXPECT_NEAR(r.energy, 0.4 * kno * std::pow(d, 2.5) - fad * d, 1e-12 * fad * 1e-4);  // YADE normElastEnergy
        EXPECT_NEAR(r.damping_stiffness, 1.5 * kno * std::sqrt(d), 1e-12 * kno * 1e-2);      // YADE kn
        EXPECT_EQ(r.pulloff_force, r.adhesive_force);
        EXPECT_TRUE(r.touching);
    }
    const AdhesiveNormal gap = dmt_normal(p, h, R, -1e-12);
    EXPECT_EQ(gap.force, 0.0);
    EXPECT_FALSE(gap.interacting);
    bool att = true;
    EXPECT_EQ(adhesive_normal(p, h, R, 1e-5, 0.0, 0.0, att).force, dmt_normal(p, h, R, 1e-5).force);
    EXPECT_FALSE(att);
    EXPECT_EQ(max_interaction_gap(p, R, E), 0.0);
    // damping cap in tension: |viscous| <= F_ad (YADE); not in compression or when small
    EXPECT_EQ(dmt_damped_normal_yade(-1.0, -5.0, 2.0), -3.0);
    EXPECT_EQ(dmt_damped_normal_yade(-1.0, -0.5, 2.0), -1.5);
    EXPECT_EQ(dmt_damped_normal_yade(4.0, -3.0, 2.0), 1.0);
    EXPECT_EQ(dmt_damped_normal_yade(-4.0, 3.0, 2.0), -2.0);  // tensile total, viscous 3 > 2 capped
}

// ---------------------------------------------------------------------------------------------------------
// Adhesive distance models

TEST(AdhesiveDistance, ConstantSwitchesOnExactlyAtTheAdhesiveDistance) {
    const AdhesionParams p = rocky_distance_adhesion(AdhesionModel::Constant, 1.0, 0.3);  // Table 5 H-H: 1 mm
    EXPECT_EQ(p.adhesive_distance, 1e-3);
    EXPECT_EQ(p.force_fraction, 0.3);
    const double m = 0.0213, g = 9.81, F = 0.3 * m * g;
    const double da = p.adhesive_distance;
    EXPECT_EQ(constant_adhesion_force(p, -da, m, g), 0.0);                              // gap = d_a: off
    EXPECT_EQ(constant_adhesion_force(p, std::nextafter(-da, 0.0), m, g), F);           // one ulp closer: on
    EXPECT_EQ(constant_adhesion_force(p, std::nextafter(-da, -INFINITY), m, g), 0.0);
    EXPECT_EQ(constant_adhesion_force(p, -0.5 * da, m, g), F);
    EXPECT_EQ(constant_adhesion_force(p, 1e-5, m, g), F);                               // and in contact
    // combined with Hertz
    const HertzParams h{1.3e8};
    const double R = 6.25e-3;
    AdhesiveNormal r = distance_adhesion_normal(p, h, R, -0.5 * da, m, g);
    EXPECT_EQ(r.force, -F);
    EXPECT_TRUE(r.interacting);
    EXPECT_FALSE(r.touching);
    EXPECT_EQ(r.damping_stiffness, 0.0);
    EXPECT_NEAR(r.energy, -F * 0.5 * da, 1e-18);
    r = distance_adhesion_normal(p, h, R, 1e-5, m, g);
    const HertzResult el = hertz_normal(h, R, 1e-5);
    EXPECT_EQ(r.force, el.force - F);
    EXPECT_EQ(r.repulsive_force, el.force);
    EXPECT_EQ(r.damping_stiffness, el.stiffness);
    EXPECT_TRUE(r.touching);
    EXPECT_NEAR(r.energy, el.energy - F * (da + 1e-5), 1e-15);
    r = distance_adhesion_normal(p, h, R, -da, m, g);
    EXPECT_FALSE(r.interacting);
    EXPECT_EQ(r.force, 0.0);
    // reference mass
    EXPECT_EQ(adhesion_reference_mass(0.2, 0.1), 0.1);
    EXPECT_EQ(adhesion_reference_mass(0.2, 0.0), 0.2);
    EXPECT_EQ(adhesion_reference_mass(0.2, INFINITY), 0.2);
    EXPECT_EQ(max_interaction_gap(p, R, h.effective_modulus), da);
}

TEST(AdhesiveDistance, LinearVanishesAtTheAdhesiveDistanceAndGrowsWithStiffness) {
    const AdhesionParams p = rocky_distance_adhesion(AdhesionModel::Linear, 10.0, 0.2);  // Table 5 H-steel: 10 mm
    EXPECT_EQ(p.adhesive_distance, 1e-2);
    EXPECT_EQ(p.stiffness_fraction, 0.2);
    const double E = 1.3e8, R = 6.25e-3, da = p.adhesive_distance;
    const double kref = linear_adhesion_reference_stiffness(E, R, da);
    EXPECT_NEAR(kref, hertz_normal(HertzParams{E}, R, da).force / da, 1e-12 * kref);  // Hertz secant at d_a
    const double kc = 0.2 * kref;
    EXPECT_EQ(linear_adhesion_force(p, -da, kref), 0.0);
    const double d1 = std::nextafter(-da, 0.0);
    EXPECT_GT(linear_adhesion_force(p, d1, kref), 0.0);
    EXPECT_NEAR(linear_adhesion_force(p, d1, kref), kc * (da + d1), 1e-30);
    EXPECT_EQ(linear_adhesion_force(p, -1.5 * da, kref), 0.0);
    EXPECT_NEAR(linear_adhesion_force(p, -0.25 * da, kref), 0.75 * kc * da, 1e-12 * kc * da);
    EXPECT_NEAR(linear_adhesion_force(p, 0.0, kref), kc * da, 1e-12 * kc * da);
    EXPECT_NEAR(linear_adhesion_force(p, 1e-4, kref), kc * da, 1e-12 * kc * da);
    // the maximum attraction is the fraction of the Hertz force at an overlap of d_a
    EXPECT_NEAR(linear_adhesion_force(p, 0.0, kref), 0.2 * hertz_normal(HertzParams{E}, R, da).force, 1e-9 * kc * da);
    // proportional to the stiffness: doubling E doubles it
    EXPECT_NEAR(linear_adhesion_force(p, -0.5 * da, linear_adhesion_reference_stiffness(2 * E, R, da)),
                2.0 * linear_adhesion_force(p, -0.5 * da, kref), 1e-9 * kc * da);
    // energy: continuous, zero at d_a, derivative -F_a (force on the pair is -F_a)
    EXPECT_EQ(linear_adhesion_energy(p, -da, kref), 0.0);
    for (double d : {-0.9 * da, -0.3 * da, 0.2 * da}) {
        const double hh = 1e-6 * da;
        const double fd = (linear_adhesion_energy(p, d + hh, kref) - linear_adhesion_energy(p, d - hh, kref)) / (2 * hh);
        EXPECT_NEAR(fd, -linear_adhesion_force(p, d, kref), 1e-6 * kc * da);
    }
    EXPECT_NEAR(linear_adhesion_energy(p, 1e-12, kref), linear_adhesion_energy(p, -1e-12, kref), 1e-9 * kc * da * da);
    // in the dispatcher
    bool att = false;
    const HertzParams h{E};
    const AdhesiveNormal r = adhesive_normal(p, h, R, -0.5 * da, 0.0, 0.0, att);
    EXPECT_NEAR(r.force, -0.5 * kc * da, 1e-12 * kc * da);
    EXPECT_FALSE(r.touching);
    EXPECT_TRUE(r.interacting);
    EXPECT_FALSE(adhesive_normal(p, h, R, -da, 0.0, 0.0, att).interacting);
    EXPECT_EQ(max_interaction_gap(p, R, E), da);
    EXPECT_THROW(rocky_distance_adhesion(AdhesionModel::Jkr, 1.0, 0.1), std::invalid_argument);
    EXPECT_THROW(rocky_distance_adhesion(AdhesionModel::Linear, -1.0, 0.1), std::invalid_argument);
}

// ---------------------------------------------------------------------------------------------------------
// Coulomb load and interaction range

TEST(AdhesionCoulomb, NormalLoadPerModel) {
    const Case c = kCases[1];
    const HertzParams h{c.E};
    const double Fc = 1.5 * M_PI * c.w * c.R;
    // JKR: Thornton |F_ne + 2 F_c|
    AdhesionParams pj = jkr_params(c.w, JkrBreak::Force);
    bool att = false;
    AdhesiveNormal r = adhesive_normal(pj, h, c.R, 0.0, 0.0, 0.0, att);
    EXPECT_NEAR(adhesive_coulomb_load(pj, r, r.force - 123.0), 5.0 / 3.0 * M_PI * c.w * c.R, 1e-12 * Fc);  // damping ignored
    r = adhesive_normal(pj, h, c.R, jkr_break_overlap(c.w, c.R, c.E, JkrBreak::Force), 0.0, 0.0, att);
    EXPECT_NEAR(adhesive_coulomb_load(pj, r, r.force), Fc, 1e-9 * Fc);  // at pull-off: F_c
    const double dc = jkr_break_overlap(c.w, c.R, c.E, JkrBreak::Displacement);
    EXPECT_NEAR(jkr_coulomb_load(jkr_force(c.w, c.R, c.E, dc), Fc), 13.0 / 6.0 * M_PI * c.w * c.R, 1e-9 * Fc);
    r = adhesive_normal(pj, h, c.R, 1e-3, 0.0, 0.0, att);
    EXPECT_NEAR(adhesive_coulomb_load(pj, r, r.force), r.force + 2.0 * Fc, 1e-12 * r.force);
    att = false;
    r = adhesive_normal(pj, h, c.R, -1e-9, 0.0, 0.0, att);  // not attached: no friction
    EXPECT_EQ(adhesive_coulomb_load(pj, r, 0.0), 0.0);
    // DMT: YADE tan(phi) (F_ad + |F_n|), F_n after damping
    AdhesionParams pd;
    pd.model = AdhesionModel::Dmt;
    pd.work_of_adhesion = c.w;
    const double fad = dmt_adhesion_force(c.w, c.R);
    r = dmt_normal(pd, h, c.R, 1e-4);
    EXPECT_NEAR(adhesive_coulomb_load(pd, r, r.force + 0.5), fad + std::fabs(r.force + 0.5), 1e-12 * fad);
    const AdhesiveNormal rt = dmt_normal(pd, h, c.R, 1e-9);  // net tension
    ASSERT_LT(rt.force, 0.0);
    EXPECT_NEAR(adhesive_coulomb_load(pd, rt, rt.force), 2.0 * fad - rt.repulsive_force, 1e-12 * fad);
    EXPECT_EQ(dmt_coulomb_load_yade(2.0, -0.5), 2.5);
    EXPECT_EQ(dmt_coulomb_load_yade(2.0, 3.0), 5.0);
    // distance models: the Hertz repulsion only
    AdhesionParams pc = rocky_distance_adhesion(AdhesionModel::Constant, 1.0, 1.0);
    r = distance_adhesion_normal(pc, h, c.R, 1e-5, 0.02, 9.81);
    EXPECT_EQ(adhesive_coulomb_load(pc, r, r.force - 7.0), hertz_normal(h, c.R, 1e-5).force);
    r = distance_adhesion_normal(pc, h, c.R, -1e-4, 0.02, 9.81);
    EXPECT_EQ(adhesive_coulomb_load(pc, r, r.force), 0.0);
    EXPECT_EQ(distance_coulomb_load(-1.0), 0.0);
    // none: the total, clipped
    AdhesionParams pn;
    r = adhesive_normal(pn, h, c.R, 1e-5, 0.0, 0.0, att);
    EXPECT_EQ(r.force, hertz_normal(h, c.R, 1e-5).force);
    EXPECT_EQ(r.damping_stiffness, hertz_normal(h, c.R, 1e-5).stiffness);
    EXPECT_EQ(adhesive_coulomb_load(pn, r, 2.5), 2.5);
    EXPECT_EQ(adhesive_coulomb_load(pn, r, -2.5), 0.0);
}

TEST(AdhesionRange, MaxInteractionGapPerModel) {
    const Case c = kCases[2];
    const HertzParams h{c.E};
    for (JkrBreak ctl : {JkrBreak::Displacement, JkrBreak::Force}) {
        const AdhesionParams p = jkr_params(c.w, ctl);
        const double gap = max_interaction_gap(p, c.R, c.E);
        EXPECT_EQ(gap, -jkr_break_overlap(c.w, c.R, c.E, ctl));
        // attached pair just inside the range still pulls, just outside it has let go
        bool att = false;
        adhesive_normal(p, h, c.R, 0.0, 0.0, 0.0, att);
        EXPECT_LT(adhesive_normal(p, h, c.R, -gap, 0.0, 0.0, att).force, 0.0);
        EXPECT_TRUE(att);
        adhesive_normal(p, h, c.R, std::nextafter(-gap, -INFINITY), 0.0, 0.0, att);
        EXPECT_FALSE(att);
    }
    EXPECT_GT(max_interaction_gap(jkr_params(c.w, JkrBreak::Displacement), c.R, c.E),
              max_interaction_gap(jkr_params(c.w, JkrBreak::Force), c.R, c.E));
    // grows like R^(1/3)
    EXPECT_NEAR(max_interaction_gap(jkr_params(c.w, JkrBreak::Force), 8.0 * c.R, c.E),
                2.0 * max_interaction_gap(jkr_params(c.w, JkrBreak::Force), c.R, c.E), 1e-15);
    EXPECT_EQ(max_interaction_gap(jkr_params(0.0, JkrBreak::Force), c.R, c.E), 0.0);
    AdhesionParams none;
    EXPECT_EQ(max_interaction_gap(none, c.R, c.E), 0.0);
}

// ---------------------------------------------------------------------------------------------------------
// The written-out contact path of touching adhesive-distance pairs (contact_law.hpp) is the generic one

TEST(AdhesiveDistance, WrittenOutContactPathIsTheAdhesivePath) {
    // evaluate_distance_contact against evaluate_adhesive_contact over random touching states, both models,
    // with and without rolling (model C) and tangential damping: every output and the history, bitwise.
    unsigned long long st = 0x2545F4914F6CDD1Dull;
    auto uni = [&]() { st = st * 6364136223846793005ull + 1442695040888963407ull; return static_cast<double>(st >> 11) * 0x1.0p-53; };
    Material m{"m", 2600.0, 1e7, 0.3};
    int checked = 0;
    for (AdhesionModel model : {AdhesionModel::Constant, AdhesionModel::Linear})
        for (RollingModel rm : {RollingModel::None, RollingModel::ModelC})
            for (bool tdamp : {true, false}) {
                PairSpec sp;
                sp.restitution = 0.3;
                sp.friction_static = 0.5;
                sp.friction_dynamic = 0.4;
                sp.damping_model = DampingModel::Exact;
                sp.tangential_damping = tdamp;
                sp.rolling_model = rm;
                sp.rolling_friction = 0.1;
                sp.rolling_damping = 0.3;
                sp.adhesion = rocky_distance_adhesion(model, 10.0, model == AdhesionModel::Constant ? 0.5 : 1e-3);
                const PairParams p = make_pair_params(m, m, sp);
                for (int n = 0; n < 400; ++n) {
                    ContactState s;
                    const double th = 2.0 * M_PI * uni(), ph = std::acos(2.0 * uni() - 1.0);
                    s.normal = Vec3{std::sin(ph) * std::cos(th), std::sin(ph) * std::sin(th), std::cos(ph)};
                    s.overlap = 1e-4 * uni() * uni() + 1e-12;
                    s.rel_velocity = Vec3{uni() - 0.5, uni() - 0.5, uni() - 0.5};
                    s.omega_i = Vec3{10.0 * uni() - 5.0, 10.0 * uni() - 5.0, 10.0 * uni() - 5.0};
                    s.omega_j = Vec3{10.0 * uni() - 5.0, 10.0 * uni() - 5.0, 10.0 * uni() - 5.0};
                    s.lever_i = s.lever_j = 0.005;
                    s.effective_radius = 0.0025;
                    s.effective_mass = 7e-4;
                    s.inv_inertia_i = s.inv_inertia_j = 1.0 / (0.4 * 1.4e-3 * 2.5e-5);
                    s.rolling_inertia = 1e-8;
                    s.dt = 1e-5;
                    s.reference_mass = 1.4e-3;
                    s.gravity_magnitude = 9.81;
                    s.want_energy = (n % 2) == 0;
                    ContactHistory h0;
                    h0.tangential_force = Vec3{1e-3 * (uni() - 0.5), 1e-3 * (uni() - 0.5), 1e-3 * (uni() - 0.5)};
                    h0.rolling_torque = Vec3{1e-6 * (uni() - 0.5), 1e-6 * (uni() - 0.5), 1e-6 * (uni() - 0.5)};
                    h0.flags = static_cast<unsigned>(n % 8);
                    ContactHistory h1 = h0, h2 = h0;
                    const ContactOutput a = evaluate_adhesive_contact(p, s, h1);
                    const ContactOutput b = evaluate_distance_contact(p, s, h2);
                    const ContactOutput c = evaluate_contact_distance_fast(p, s, h0);
                    for (const ContactOutput* o : {&b, &c}) {
                        EXPECT_EQ(std::memcmp(&a.force_i, &o->force_i, sizeof(Vec3)), 0);
                        EXPECT_EQ(std::memcmp(&a.torque_i, &o->torque_i, sizeof(Vec3)), 0);
                        EXPECT_EQ(std::memcmp(&a.torque_j, &o->torque_j, sizeof(Vec3)), 0);
                        EXPECT_EQ(a.normal_force, o->normal_force);
                        EXPECT_EQ(a.elastic_energy, o->elastic_energy);
                        EXPECT_EQ(a.damping_dissipated, o->damping_dissipated);
                        EXPECT_EQ(a.friction_dissipated, o->friction_dissipated);
                        EXPECT_EQ(a.rolling_dissipated, o->rolling_dissipated);
                        EXPECT_EQ(a.adhesion_dissipated, o->adhesion_dissipated);
                    }
                    for (const ContactHistory* h : {&h2, &h0}) {
                        EXPECT_EQ(std::memcmp(&h1.tangential_force, &h->tangential_force, sizeof(Vec3)), 0);
                        EXPECT_EQ(std::memcmp(&h1.rolling_torque, &h->rolling_torque, sizeof(Vec3)), 0);
                        EXPECT_EQ(h1.flags, h->flags);
                    }
                    ++checked;
                }
            }
    EXPECT_EQ(checked, 3200);
}
