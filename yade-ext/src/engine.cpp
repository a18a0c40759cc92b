#include "yadeext/engine/engine.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <sstream>

#include "yadeext/engine/geometry.hpp"
#include "yadeext/util/crmath.hpp"

#ifdef _OPENMP
#include <omp.h>
#endif

namespace yadeext::engine {

#pragma omp declare reduction(+ : EnergyTally : omp_out += omp_in)

namespace {
// the two largest values seen (NaN ignored, as by std::max)
inline void top2_add(Top2& t, double v) {
    if (v > t.a) {
        t.b = t.a;
        t.a = v;
    } else if (v > t.b) {
        t.b = v;
    }
}
inline Top2 top2_merge(Top2 x, const Top2& y) {
    top2_add(x, y.a);
    top2_add(x, y.b);
    return x;
}
}  // namespace
#pragma omp declare reduction(top2 : Top2 : omp_out = top2_merge(omp_out, omp_in)) initializer(omp_priv = Top2{})

namespace {

inline double now_s() {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::string fmt_step(long step, double time) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "step %ld (t = %.6g s)", step, time);
    return buf;
}

Vec3 unit(const Vec3& v, const char* what) {
    const double n = norm(v);
    if (!(n > 0.0) || !std::isfinite(n)) throw std::invalid_argument(std::string(what) + " must be a non-zero finite vector");
    return (1.0 / n) * v;
}

bool finite(const Vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

inline double comp(const Vec3& v, int k) { return k == 0 ? v.x : (k == 1 ? v.y : v.z); }
inline void set_comp(Vec3& v, int k, double x) { (k == 0 ? v.x : (k == 1 ? v.y : v.z)) = x; }

inline uint64_t cell_hash(int64_t ix, int64_t iy, int64_t iz, uint64_t mask) {
    const uint64_t h = (static_cast<uint64_t>(ix) * 73856093ULL) ^ (static_cast<uint64_t>(iy) * 19349663ULL) ^
                       (static_cast<uint64_t>(iz) * 83492791ULL);
    return (h ^ (h >> 29)) & mask;
}

}  // namespace

// ---------------------------------------------------------------- set-up

int Engine::add_sphere(const Vec3& x, double r, int mat, const Vec3& v, const Vec3& w) {
    if (!(r > 0.0) || !std::isfinite(r)) throw std::invalid_argument("sphere radius must be > 0 and finite");
    if (!finite(x) || !finite(v) || !finite(w)) throw std::invalid_argument("sphere position/velocity must be finite");
    const contact::Material& m = pairs.material(mat);
    const double mass_i = m.density * 4.0 / 3.0 * M_PI * r * r * r;
    pos.push_back(x);
    vel.push_back(v);
    angvel.push_back(w);
    force.push_back({});
    torque.push_back({});
    orientation.push_back({1.0, 0.0, 0.0, 0.0});
    radius.push_back(r);
    mass.push_back(mass_i);
    inv_mass.push_back(1.0 / mass_i);
    inv_inertia.push_back(1.0 / (0.4 * mass_i * r * r));
    material.push_back(mat);
    blocked.push_back(0u);
    if (energy_initialised_)  // a sphere inserted mid-run brings its own energy into the balance
        energy.initial_total += 0.5 * mass_i * norm2(v) + 0.5 * 0.4 * mass_i * r * r * norm2(w) - mass_i * dot(gravity, x);
    mark_dirty();
    validated_ = false;
    return static_cast<int>(pos.size()) - 1;
}

int Engine::add_plane(const Vec3& point, const Vec3& normal, int mat) {
    pairs.material(mat);
    if (!finite(point)) throw std::invalid_argument("plane point must be finite");
    Wall w;
    w.type = Wall::Type::Plane;
    w.material = mat;
    w.point0 = w.point = point;
    w.normal0 = w.normal = unit(normal, "plane normal");
    walls.push_back(w);
    mark_dirty();
    validated_ = false;
    return static_cast<int>(walls.size()) - 1;
}

int Engine::add_mesh(const std::vector<Vec3>& vertices, const std::vector<std::array<int, 3>>& tris, int mat) {
    pairs.material(mat);
    if (tris.empty()) throw std::invalid_argument("mesh has no triangles");
    for (const Vec3& v : vertices)
        if (!finite(v)) throw std::invalid_argument("mesh vertex coordinates must be finite");
    for (size_t t = 0; t < tris.size(); ++t) {
        for (int k = 0; k < 3; ++k)
            if (tris[t][k] < 0 || tris[t][k] >= static_cast<int>(vertices.size()))
                throw std::invalid_argument("mesh triangle " + std::to_string(t) + " has a vertex index out of range [0, " +
                                            std::to_string(vertices.size()) + ")");
        const Vec3 n = cross(vertices[tris[t][1]] - vertices[tris[t][0]], vertices[tris[t][2]] - vertices[tris[t][0]]);
        if (!(norm(n) > 0.0)) throw std::invalid_argument("mesh triangle " + std::to_string(t) + " is degenerate (zero area)");
    }
    Wall w;
    w.type = Wall::Type::Mesh;
    w.material = mat;
    w.vertices0 = w.vertices = vertices;
    w.triangles = tris;
    walls.push_back(w);
    mark_dirty();
    validated_ = false;
    return static_cast<int>(walls.size()) - 1;
}

static Wall& wall_ref(std::vector<Wall>& walls, int w) {
    if (w < 0 || w >= static_cast<int>(walls.size())) throw std::out_of_range("wall id " + std::to_string(w) + " out of range");
    return walls[w];
}

static void check_window(double t0, double t1) {
    if (!std::isfinite(t0) || !(t1 > t0)) throw std::invalid_argument("motion window needs finite t_start < t_stop");
}

void Engine::set_translation(int wi, const Vec3& v, double t0, double t1) {
    Wall& w = wall_ref(walls, wi);
    if (!finite(v)) throw std::invalid_argument("translation velocity must be finite");
    check_window(t0, t1);
    w.motion.translating = true;
    w.motion.velocity = v;
    w.motion.translation_window = {t0, t1};
}

void Engine::set_rotation(int wi, const Vec3& c, const Vec3& axis, double speed, double t0, double t1) {
    Wall& w = wall_ref(walls, wi);
    if (!finite(c) || !std::isfinite(speed)) throw std::invalid_argument("rotation centre and speed must be finite");
    check_window(t0, t1);
    w.motion.rotating = true;
    w.motion.center = c;
    w.motion.axis = unit(axis, "rotation axis");
    w.motion.angular_speed = speed;
    w.motion.rotation_window = {t0, t1};
}

void Engine::set_drive(int wi, const Vec3& c, const Vec3& axis, double inertia, double stall_torque, double no_load_speed,
                       double initial_speed, double stall_fraction) {
    Wall& w = wall_ref(walls, wi);
    if (!finite(c)) throw std::invalid_argument("drive centre must be finite");
    if (!(inertia > 0.0) || !std::isfinite(inertia)) throw std::invalid_argument("drive inertia must be finite and > 0 kg m^2");
    if (!(stall_torque > 0.0) || !std::isfinite(stall_torque)) throw std::invalid_argument("drive stall_torque must be finite and > 0 N m");
    if (!(no_load_speed > 0.0) || !std::isfinite(no_load_speed)) throw std::invalid_argument("drive no_load_speed must be finite and > 0 rad/s");
    if (!(initial_speed >= 0.0) || !(initial_speed <= no_load_speed)) throw std::invalid_argument("drive initial_speed must be in [0, no_load_speed]");
    if (!(stall_fraction > 0.0) || !(stall_fraction < 0.5)) throw std::invalid_argument("drive stall_speed_fraction must be in (0, 0.5)");
    WallMotion& m = w.motion;
    m.rotating = true;
    m.center = c;
    m.axis = unit(axis, "drive axis");
    m.rotation_window = {0.0, kInf};
    m.driven = true;
    m.inertia = inertia;
    m.stall_torque = stall_torque;
    m.no_load_speed = no_load_speed;
    m.stall_speed_fraction = stall_fraction;
    m.omega = initial_speed;
    m.angular_speed = initial_speed;
    m.drive_angle = 0.0;
    m.stalled = initial_speed < stall_fraction * no_load_speed;
    any_drive_ = true;
}

// One step of every driven wall's shaft (symplectic Euler on the load of the force pass just made).
void Engine::advance_drives(double h) {
    for (size_t k = 0; k < walls.size(); ++k) {
        WallMotion& m = walls[k].motion;
        if (!m.driven) continue;
        m.load_torque = dot(walls[k].torque, m.axis);
        const double tm = m.omega > 0.0 ? m.stall_torque * (1.0 - m.omega / m.no_load_speed) : m.stall_torque;
        m.omega += h * (tm + m.load_torque) / m.inertia;
        if (m.omega < 0.0) m.omega = 0.0;  // not back-drivable
        m.drive_angle += h * m.omega;
        m.angular_speed = m.omega;
        const double lo = m.stall_speed_fraction * m.no_load_speed;
        if (!m.stalled && m.omega < lo) {
            m.stalled = true;
            drive_events.push_back({static_cast<int>(k), time + h, true, m.omega, m.load_torque});
        } else if (m.stalled && m.omega > 2.0 * lo) {
            m.stalled = false;
            drive_events.push_back({static_cast<int>(k), time + h, false, m.omega, m.load_torque});
        }
    }
}

void Engine::set_wall_loads(bool on) {
    if (on) {
        for (Wall& w : walls) w.loads.assign(w.type == Wall::Type::Mesh ? w.triangles.size() : 1, TriangleLoads{});
        wall_loads_time = 0.0;
    }
    wall_loads_on_ = on;
}

// Serial, after the step's force pass: each active wall contact adds its loads to its triangle. The sliding
// speed is the contact point's tangential relative speed from the spheres' velocities after the step's kick.
// The wear of a mesh with set_wear accrues here too (loads on or not), with the same sliding speed.
void Engine::accumulate_wall_loads(double h) {
    const bool loads_on = wall_loads_on_;
    for (int i = 0, n = static_cast<int>(pos.size()); i < n && static_cast<int>(ws_offset_.size()) == n + 1; ++i)
        for (int q = ws_offset_[i]; q < ws_offset_[i + 1]; ++q) {
            const WallContactSlot& sl = ws_[q];
            if (!sl.active) continue;
            Wall& w = walls[sl.wall];
            const bool wear = w.wear_form != WearForm::Off && sl.triangle >= 0;
            if (!wear && (!loads_on || w.loads.empty())) continue;
            const Vec3 f = sl.force_on_sphere;
            const double fn = dot(f, sl.normal);
            const Vec3 ft = f - fn * sl.normal;
            const Vec3 vr = vel[i] + cross(angvel[i], (-(radius[i] - sl.overlap)) * sl.normal) - wall_velocity_at(w, sl.point);
            const double vn = dot(vr, sl.normal);
            const double vt = norm(vr - vn * sl.normal);
            const double fnc = fn > 0.0 ? fn : 0.0;
            if (wear) {
                const auto& tr = w.triangles[sl.triangle];
                const Vec3 nt = cross(w.vertices[tr[1]] - w.vertices[tr[0]], w.vertices[tr[2]] - w.vertices[tr[0]]);
                const double dv = w.wear_coefficient * (w.wear_form == WearForm::Edem ? fnc * vt * h : norm(ft) * vt * h);
                w.wear_volume[sl.triangle] += dv;
                w.wear_pending[sl.triangle] += dot(sl.normal, nt) >= 0.0 ? dv : -dv;
            }
            if (!loads_on || w.loads.empty()) continue;
            TriangleLoads& L = w.loads[sl.triangle >= 0 ? static_cast<size_t>(sl.triangle) : 0];
            L.normal_impulse += fnc * h;
            L.shear_impulse += norm(ft) * h;
            L.normal_sliding += fnc * vt * h;
            L.shear_work += norm(ft) * vt * h;
            if (sl.fresh) {
                L.impact_energy += 0.5 * mass[i] * vn * vn;
                ++L.impacts;
            }
        }
    if (loads_on) wall_loads_time += h;
}

void Engine::set_wear(int wi, WearForm form, double coefficient, long interval) {
    Wall& w = wall_ref(walls, wi);
    if (form != WearForm::Off) {
        if (w.type != Wall::Type::Mesh)
            throw std::invalid_argument("wear geometry update needs a mesh wall (wall " + std::to_string(wi) + " is a plane)");
        if (!(coefficient > 0.0) || !std::isfinite(coefficient))
            throw std::invalid_argument("wear coefficient must be finite and > 0 (K/H in 1/Pa, or C in m^3/J)");
        if (interval < 1) throw std::invalid_argument("wear update interval must be >= 1 step");
        if (w.wear_volume.size() != w.triangles.size()) {
            w.wear_volume.assign(w.triangles.size(), 0.0);
            w.wear_pending.assign(w.triangles.size(), 0.0);
        }
    } else if (!w.wear_pending.empty()) {
        apply_wear(w);  // what has accrued is moved into the shape before it stops
    }
    w.wear_form = form;
    w.wear_coefficient = form == WearForm::Off ? 0.0 : coefficient;
    w.wear_interval = form == WearForm::Off ? 0 : interval;
    any_wear_ = false;
    for (const Wall& x : walls) any_wear_ = any_wear_ || x.wear_form != WearForm::Off;
}

// Each vertex of the reference pose moves by -sum_t P_t n_t / sum_t A_t over its triangles t (P_t the signed
// pending volume, n_t the unit normal, A_t the area): a flat patch loses exactly the pending volume; one
// triangle with vertices of its own sinks by P_t / A_t. The wall's current pose follows (a still wall here, a
// moving one at its next update_walls), and the shift bounds the next neighbour rebuild.
void Engine::apply_wear(Wall& w) {
    const size_t nv = w.vertices0.size();
    std::vector<Vec3> push(nv, Vec3{});
    std::vector<double> area(nv, 0.0);
    bool any = false;
    for (size_t t = 0; t < w.triangles.size(); ++t) {
        const auto& tr = w.triangles[t];
        const Vec3 n = cross(w.vertices0[tr[1]] - w.vertices0[tr[0]], w.vertices0[tr[2]] - w.vertices0[tr[0]]);
        const double n2 = norm(n);
        const Vec3 nh = (1.0 / n2) * n;
        for (int k = 0; k < 3; ++k) {
            push[tr[k]] += w.wear_pending[t] * nh;
            area[tr[k]] += 0.5 * n2;
        }
        any = any || w.wear_pending[t] != 0.0;
        w.wear_pending[t] = 0.0;
    }
    if (!any) return;
    double shift = 0.0;
    for (size_t v = 0; v < nv; ++v) {
        if (!(area[v] > 0.0)) continue;
        const Vec3 d = (-1.0 / area[v]) * push[v];
        w.vertices0[v] += d;
        shift = std::max(shift, norm(d));
    }
    const WallMotion& m = w.motion;
    if (!(m.translating || m.oscillating || m.rotating)) w.vertices = w.vertices0;
    w.wear_shift_since_build += shift;
}

void Engine::restore_drive(int wi, double omega, double angle, double load_torque, bool stalled) {
    WallMotion& m = wall_ref(walls, wi).motion;
    if (!m.driven) throw std::invalid_argument("wall " + std::to_string(wi) + " has no drive (set_drive) to restore");
    if (!(omega >= 0.0) || !std::isfinite(angle) || !std::isfinite(load_torque))
        throw std::invalid_argument("drive state must be finite with omega >= 0");
    m.omega = m.angular_speed = omega;
    m.drive_angle = angle;
    m.load_torque = load_torque;
    m.stalled = stalled;
}

void Engine::restore_wall_build_state(int wi, double angle_at_build, double wear_shift) {
    wall_ref(walls, wi);
    if (pending_wall_build_.size() != walls.size()) pending_wall_build_.assign(walls.size(), {kInf, 0.0});
    pending_wall_build_[wi] = {angle_at_build, wear_shift};
}

void Engine::restore_wall_resultant(int wi, const Vec3& f, const Vec3& t) {
    Wall& w = wall_ref(walls, wi);
    w.force = f;
    w.torque = t;
}

void Engine::restore_wall_impulse(int wi, const Vec3& fi, const Vec3& ti) {
    Wall& w = wall_ref(walls, wi);
    w.force_impulse = fi;
    w.torque_impulse = ti;
}

void Engine::restore_wear(int wi, const std::vector<Vec3>& v0, const std::vector<double>& vol, const std::vector<double>& pend) {
    Wall& w = wall_ref(walls, wi);
    if (w.type != Wall::Type::Mesh || v0.size() != w.vertices0.size() || vol.size() != w.triangles.size() ||
        pend.size() != w.triangles.size())
        throw std::invalid_argument("restore_wear: wall " + std::to_string(wi) + " needs one reference vertex per vertex and one "
                                    "volume per triangle");
    w.vertices0 = v0;
    w.wear_volume = vol;
    w.wear_pending = pend;
    const WallMotion& m = w.motion;
    if (!(m.translating || m.oscillating || m.rotating)) w.vertices = w.vertices0;
    mark_dirty();
}

void Engine::set_surface_velocity(int wi, const Vec3& v) {
    Wall& w = wall_ref(walls, wi);
    if (!finite(v)) throw std::invalid_argument("surface velocity must be finite");
    if (w.type == Wall::Type::Plane && std::fabs(dot(v, w.normal0)) > 1e-9 * std::sqrt(norm2(v)))
        throw std::invalid_argument("a plane's surface velocity must be tangent to it (perpendicular to its normal)");
    w.surface_velocity = v;
}

void Engine::set_surface_rotation(int wi, const Vec3& c, const Vec3& axis, double omega) {
    Wall& w = wall_ref(walls, wi);
    if (!finite(c) || !finite(axis) || !(norm2(axis) > 0.0) || !std::isfinite(omega))
        throw std::invalid_argument("surface rotation needs a finite centre, a non-zero axis and a finite speed");
    if (w.type == Wall::Type::Plane) throw std::invalid_argument("surface rotation is for meshes (bodies of revolution)");
    if (w.motion.rotating || w.motion.translating || w.motion.oscillating)
        throw std::invalid_argument("surface rotation is for a wall that stays in place (this one has a motion)");
    w.surface_angular_velocity = (omega / std::sqrt(norm2(axis))) * axis;
    w.surface_center = c;
    w.surface_rotating = true;
}

void Engine::set_oscillation(int wi, const Vec3& a, double f, double phase, double t0, double t1) {
    Wall& w = wall_ref(walls, wi);
    if (!finite(a) || !(f > 0.0) || !std::isfinite(f) || !std::isfinite(phase))
        throw std::invalid_argument("oscillation needs finite amplitude, frequency > 0 and finite phase");
    check_window(t0, t1);
    w.motion.oscillating = true;
    w.motion.amplitude = a;
    w.motion.frequency_hz = f;
    w.motion.phase = phase;
    w.motion.oscillation_window = {t0, t1};
}

void Engine::set_blocked(int s, unsigned mask) {
    if (s < 0 || s >= static_cast<int>(pos.size())) throw std::out_of_range("sphere id out of range");
    if (mask > 63u) throw std::invalid_argument("blocked DOF mask must be in [0, 63]");
    blocked[s] = mask;
    forces_valid_ = false;
    hot_dirty_ = true;
}

double Engine::max_radius() const {
    double r = 0.0;
    for (double x : radius) r = std::max(r, x);
    return r;
}

double Engine::rayleigh_time() const {
    double t = kInf;
    for (size_t i = 0; i < pos.size(); ++i) {
        const contact::Material& m = pairs.material(material[i]);
        const double tr = M_PI * radius[i] * std::sqrt(m.density / m.shear_modulus()) / (0.1631 * m.poisson_ratio + 0.8766);
        t = std::min(t, tr);
    }
    return t;
}

void Engine::validate() {
    if (!(dt > 0.0) || !std::isfinite(dt)) throw std::invalid_argument("time step dt must be set (> 0)");
    if (!pos.empty()) {
        const double tr = rayleigh_time();
        if (dt > tr) {
            std::ostringstream os;
            os << "time step too large: dt = " << dt << " s exceeds the smallest Rayleigh time " << tr
               << " s (choose dt = safety * rayleigh_time with safety < 1, typically 0.1-0.3)";
            throw PhysicsError(os.str());
        }
    }
    if (threads < 1) throw std::invalid_argument("threads must be >= 1");
    if (!(max_overlap_fraction > 0.0)) throw std::invalid_argument("max_overlap_fraction must be > 0");
    if (!(wall_radius_factor > 0.0)) throw std::invalid_argument("wall_radius_factor must be > 0");
    // every material pair that can meet must have interaction parameters
    std::vector<int> used(pairs.size(), 0);
    for (int m : material) ++used[m];
    for (int a = 0; a < pairs.size(); ++a) {
        if (!used[a]) continue;
        for (int b = a; b < pairs.size(); ++b)
            if (used[b] && (b != a || used[a] > 1) && !pairs.is_set(a, b))
                throw std::invalid_argument("no interaction set for materials '" + pairs.material(a).name + "' and '" +
                                            pairs.material(b).name + "'");
        for (const Wall& w : walls)
            if (!pairs.is_set(a, w.material))
                throw std::invalid_argument("no interaction set for materials '" + pairs.material(a).name + "' and '" +
                                            pairs.material(w.material).name + "' (wall)");
    }
    // the default skin is set from the first spheres there are: a scene validated before any sphere exists (a
    // flow scene whose inflow has not fed yet) keeps it unset (the builds take 0 meanwhile) instead of fixing
    // it at 0, which rebuilt the lists every step for the rest of the run (seen: a transfer chute 6x slower)
    if (skin < 0.0 && !pos.empty()) {
        double rmin = kInf;
        for (double r : radius) rmin = std::min(rmin, r);
        skin = 0.25 * rmin;
    }
    max_gap_ = pairs.max_interaction_gap(max_radius());
    // per material pair: how far beyond contact it is tracked, and whether it may use the far list
    {
        const int nm = pairs.size();
        const double rmax = max_radius();
        pair_gap_.assign(static_cast<size_t>(nm) * nm, 0.0);
        pair_far_.assign(static_cast<size_t>(nm) * nm, 0);
        any_far_ = false;
        for (int a = 0; a < nm; ++a)
            for (int b = 0; b < nm; ++b) {
                if (!pairs.is_set(a, b)) continue;
                const contact::PairParams& pp = pairs.get(a, b);
                const double g = contact::max_interaction_gap(pp.adhesion, rmax, pp.hertz.effective_modulus);
                pair_gap_[a * nm + b] = g;
                const bool far = (pp.adhesion.model == contact::AdhesionModel::Constant ||
                                  pp.adhesion.model == contact::AdhesionModel::Linear) && g > 0.0;
                pair_far_[a * nm + b] = far ? 1 : 0;
                any_far_ = any_far_ || far;
            }
    }
    // energy of lifting every sphere by 1/1000 of its radius: noise floor of the runaway check
    energy_floor_ = 0.0;
    // (|g| = 9.81 in a zero-g scene: the constant adhesion model still pulls with that weight)
    const double gref = norm(gravity) > 0.0 ? norm(gravity) : 9.81;
    for (size_t i = 0; i < pos.size(); ++i) energy_floor_ += mass[i] * (gref * radius[i] * 1e-3 + 1e-12);
    validated_ = true;
}

// ---------------------------------------------------------------- walls

void Engine::update_walls(double t) {
    for (Wall& w : walls) {
        const WallMotion& m = w.motion;
        Vec3 d{}, v{};
        if (m.translating) {
            d += m.translation_window.elapsed(t) * m.velocity;
            if (m.translation_window.active(t)) v += m.velocity;
        }
        if (m.oscillating) {
            const double om = 2.0 * M_PI * m.frequency_hz;
            const double tau = m.oscillation_window.elapsed(t);
            // crmath: the same bits on every machine (libm's sin and cos differ in the last bit by CPU)
            d += (crmath::sin(om * tau + m.phase) - crmath::sin(m.phase)) * m.amplitude;
            if (m.oscillation_window.active(t)) v += (om * crmath::cos(om * tau + m.phase)) * m.amplitude;
        }
        w.displacement = d;
        w.linear_velocity = v;
        if (m.driven) {  // the shaft's state (advance_drives), not a prescribed speed
            w.angle = m.drive_angle;
            w.angular_velocity = m.omega * m.axis;
        } else {
            w.angle = m.rotating ? m.angular_speed * m.rotation_window.elapsed(t) : 0.0;
            w.angular_velocity = (m.rotating && m.rotation_window.active(t)) ? m.angular_speed * m.axis : Vec3{};
        }
        const bool rot = m.rotating && w.angle != 0.0;
        const double c = rot ? crmath::cos(w.angle) : 1.0, s = rot ? crmath::sin(w.angle) : 0.0;
        if (w.type == Wall::Type::Plane) {
            w.point = (rot ? rotate_about_axis(w.point0 - m.center, m.axis, c, s) + m.center : w.point0) + d;
            w.normal = rot ? rotate_about_axis(w.normal0, m.axis, c, s) : w.normal0;
        } else if (m.translating || m.oscillating || m.rotating) {
            for (size_t k = 0; k < w.vertices0.size(); ++k)
                w.vertices[k] = (rot ? rotate_about_axis(w.vertices0[k] - m.center, m.axis, c, s) + m.center : w.vertices0[k]) + d;
        }
    }
}

Vec3 Engine::wall_velocity_at(const Wall& w, const Vec3& p) const {
    Vec3 v = w.linear_velocity + w.surface_velocity;
    if (w.motion.rotating) v += cross(w.angular_velocity, p - (w.motion.center + w.displacement));
    if (w.surface_rotating) v += cross(w.surface_angular_velocity, p - w.surface_center);
    return v;
}

// ---------------------------------------------------------------- neighbour lists

bool Engine::needs_rebuild() const {
    if (need_rebuild_) return true;
    if (pos_at_build_.size() != pos.size()) return true;
    const double max_d = std::sqrt(max_displacement2_);
    // a pair's distance has changed by at most the sum of its two spheres' displacements, so by at most the
    // two largest displacements together. With a far list (adhesive distance) the far/near split depends on the
    // build times, so there the former rule (twice the largest) is kept and the results stay those of it.
    const double pair_move = any_far_ ? 2.0 * max_d : max_d + std::sqrt(second_displacement2_);
    if (pair_move > build_skin_) return true;
    double wall_d = 0.0;
    for (const Wall& w : walls) {
        double dw = norm(w.displacement - w.displacement_at_build) + w.wear_shift_since_build;
        if (w.motion.rotating && w.angle != w.angle_at_build) {
            if (w.type == Wall::Type::Plane) return true;
            double rmax = 0.0;
            for (const Vec3& v : w.vertices0) rmax = std::max(rmax, norm(v - w.motion.center));
            dw += std::fabs(w.angle - w.angle_at_build) * rmax;
        }
        wall_d = std::max(wall_d, dw);
    }
    return max_d + wall_d > build_skin_;
}

// The hashed cell grid of a build: cell size 2 r_max + skin + gap, (ix, iy, iz) of every sphere, buckets
// (cell_start, sorted: the spheres of bucket h are sorted[cell_start[h] .. cell_start[h + 1]) in index order).
struct Engine::CellGrid {
    double rmax = 0.0, gap = 0.0, cell = 0.0, inv_cell = 0.0;
    uint64_t tsize = 1, mask = 0;
    std::vector<int64_t> cx, cy, cz;
    std::vector<int> cell_start, sorted;
};

// A checkpoint's last build replayed: spheres and walls as they were then, then back to now, with the
// displacement since that build as the drift would have tracked it (exact: a max of norm2). False if there
// is nothing (valid) to replay.
bool Engine::replay_checkpoint_build() {
    const int n = static_cast<int>(pos.size());
    if (pending_build_pos_.empty()) return false;
    std::vector<Vec3> x_build;
    x_build.swap(pending_build_pos_);
    if (static_cast<int>(x_build.size()) != n) return false;
    const double t_now = time;
    // a driven wall's angle is a state, not a function of time: it is put back at its angle of that build
    std::vector<std::array<double, 2>> wb;
    wb.swap(pending_wall_build_);
    const bool have_walls = wb.size() == walls.size();
    std::vector<double> angle_now(walls.size(), 0.0);
    if (have_walls)
        for (size_t k = 0; k < walls.size(); ++k)
            if (walls[k].motion.driven && std::isfinite(wb[k][0])) {
                angle_now[k] = walls[k].motion.drive_angle;
                walls[k].motion.drive_angle = wb[k][0];
            }
    pos.swap(x_build);
    time = pending_build_time_;
    update_walls(time);
    rebuild();
    pos.swap(x_build);
    time = t_now;
    if (have_walls)
        for (size_t k = 0; k < walls.size(); ++k) {
            if (walls[k].motion.driven && std::isfinite(wb[k][0])) walls[k].motion.drive_angle = angle_now[k];
            walls[k].wear_shift_since_build = wb[k][1];
        }
    update_walls(time);
    Top2 max_d2;
    for (int i = 0; i < n; ++i) top2_add(max_d2, norm2(pos[i] - pos_at_build_[i]));
    max_displacement2_ = max_d2.a;
    second_displacement2_ = max_d2.b;
    return true;
}

void Engine::build_cells(CellGrid& g) const {
    const int n = static_cast<int>(pos.size());
    g.rmax = max_radius();
    g.gap = max_gap_;  // adhesion acting across a gap: detection reaches that far too
    g.cell = std::max(2.0 * g.rmax + std::max(skin, 0.0) + g.gap, 1e-12);
    g.inv_cell = 1.0 / g.cell;
    g.tsize = 1;
    while (g.tsize < 2ull * static_cast<uint64_t>(std::max(n, 1))) g.tsize <<= 1;
    g.mask = g.tsize - 1;
    g.cx.assign(n, 0);
    g.cy.assign(n, 0);
    g.cz.assign(n, 0);
    std::vector<uint64_t> key(n);
    g.cell_start.assign(g.tsize + 1, 0);
    g.sorted.assign(n, 0);
    for (int i = 0; i < n; ++i) {
        g.cx[i] = static_cast<int64_t>(std::floor(pos[i].x * g.inv_cell));
        g.cy[i] = static_cast<int64_t>(std::floor(pos[i].y * g.inv_cell));
        g.cz[i] = static_cast<int64_t>(std::floor(pos[i].z * g.inv_cell));
        key[i] = cell_hash(g.cx[i], g.cy[i], g.cz[i], g.mask);
        ++g.cell_start[key[i] + 1];
    }
    for (uint64_t k = 0; k < g.tsize; ++k) g.cell_start[k + 1] += g.cell_start[k];
    std::vector<int> fill(g.cell_start.begin(), g.cell_start.end() - 1);
    for (int i = 0; i < n; ++i) g.sorted[fill[key[i]]++] = i;
}

void Engine::rebuild() {
    if (replay_checkpoint_build()) return;
    slot_state_ = false;  // new entries: every one "live" (pair_live_), the histories carried over below
    ++neighbour_builds;
    build_skin_ = std::max(skin, 0.0);
    build_time_ = time;
    CellGrid grid;
    build_cells(grid);
    build_pair_lists(grid);
    build_wall_candidates(grid);
    pos_at_build_ = pos;
    max_displacement2_ = second_displacement2_ = 0.0;
    need_rebuild_ = false;
    pair_const_dirty_ = true;
}

// Near list (CSR by i, j > i, with its reverse index and the histories carried over) and far list.
void Engine::build_pair_lists(const CellGrid& g) {
    const int n = static_cast<int>(pos.size());
    const std::vector<int64_t>& cx = g.cx;
    const std::vector<int64_t>& cy = g.cy;
    const std::vector<int64_t>& cz = g.cz;
    const std::vector<int>& cell_start = g.cell_start;
    const std::vector<int>& sorted = g.sorted;

    // Deterministic per sphere (see the blocks below). A pair is listed within its own
    // material pair's reach (r_i + r_j + skin + its interaction gap). An adhesive-distance pair whose gap
    // is at least the skin cannot touch before the next rebuild (that comes before any pair distance has
    // changed by more than the skin): it goes to the far list, in the rows of both spheres, the others
    // to the near list (row i, j > i). The far bound has a margin far above the rounding of the distances.
    const int nm = pairs.size();
    const double* const pgap = pair_gap_.data();
    const unsigned char* const pfar = pair_far_.data();
    const bool use_far = any_far_ && far_pair_list_;
    // One search per sphere: each thread takes a contiguous block of rows (in order) and appends them to its
    // own buffers; the blocks joined in thread order are the CSR rows (the same lists, in the same order, as
    // a count pass followed by a fill pass, at half the searching).
    std::vector<int> new_offset(n + 1, 0), new_far_offset(n + 1, 0);
    std::vector<int> new_j, new_far_j;
    const int nthreads = std::max(1, threads);
    std::vector<std::vector<int>> block_j(nthreads), block_far_j(nthreads);  // a thread not started: empty buffers
#pragma omp parallel num_threads(nthreads)
    {
#ifdef _OPENMP
        const int tid = omp_get_thread_num(), nt = omp_get_num_threads();
#else
        const int tid = 0, nt = 1;
#endif
        const int lo = static_cast<int>(static_cast<int64_t>(n) * tid / nt);
        const int hi = static_cast<int>(static_cast<int64_t>(n) * (tid + 1) / nt);
        std::vector<int>& out = block_j[tid];
        std::vector<int>& fout = block_far_j[tid];
        for (int i = lo; i < hi; ++i) {
            const size_t c0 = out.size(), f0 = fout.size();
            const int mi = material[i] * nm;
            // the 27 cells around i's, each by its own coordinates: a bucket shared by several cells (a hash
            // collision) is read once per cell and yields only that cell's spheres, so nothing is met twice
            for (int64_t dx = -1; dx <= 1; ++dx)
                for (int64_t dy = -1; dy <= 1; ++dy)
                    for (int64_t dz = -1; dz <= 1; ++dz) {
                        const int64_t kx = cx[i] + dx, ky = cy[i] + dy, kz = cz[i] + dz;
                        const uint64_t h = cell_hash(kx, ky, kz, g.mask);
                        for (int s = cell_start[h]; s < cell_start[h + 1]; ++s) {
                            const int j = sorted[s];
                            if (j <= i || cx[j] != kx || cy[j] != ky || cz[j] != kz) continue;
                            const int mp = mi + material[j];
                            const double rs = radius[i] + radius[j];
                            const double reach = rs + skin + pgap[mp];
                            const double d2 = norm2(pos[i] - pos[j]);
                            if (!(d2 < reach * reach)) continue;
                            if (use_far && pfar[mp]) {
                                const double near = rs + skin * (1.0 + 1e-6) + 1e-9 * rs;
                                if (d2 >= near * near) {
                                    fout.push_back(j);
                                    continue;
                                }
                            }
                            out.push_back(j);
                        }
                    }
            std::sort(out.begin() + c0, out.end());
            std::sort(fout.begin() + f0, fout.end());
            new_offset[i + 1] = static_cast<int>(out.size() - c0);
            new_far_offset[i + 1] = static_cast<int>(fout.size() - f0);
        }
    }
    for (int i = 0; i < n; ++i) {
        new_offset[i + 1] += new_offset[i];
        new_far_offset[i + 1] += new_far_offset[i];
    }
    new_j.reserve(new_offset[n]);
    new_far_j.reserve(new_far_offset[n]);
    for (int t = 0; t < nthreads; ++t) {
        new_j.insert(new_j.end(), block_j[t].begin(), block_j[t].end());
        new_far_j.insert(new_far_j.end(), block_far_j[t].begin(), block_far_j[t].end());
    }
    // far list: CSR by i (j > i), its reverse index (entries where a sphere is j, by i), per-row material
    far_offset_.swap(new_far_offset);
    far_j_.swap(new_far_j);
    const size_t mf = far_j_.size();
    far_row_mat_.assign(n, -1);
    for (int i = 0; i < n; ++i) {
        const int* const row = far_j_.data() + far_offset_[i];
        const int len = far_offset_[i + 1] - far_offset_[i];
        int m = len > 0 ? material[row[0]] : -1;
        for (int q = 1; q < len && m >= 0; ++q)
            if (material[row[q]] != m) m = -1;
        far_row_mat_[i] = m;
    }
    far_rev_offset_.assign(n + 1, 0);
    for (size_t k = 0; k < mf; ++k) ++far_rev_offset_[far_j_[k] + 1];
    for (int i = 0; i < n; ++i) far_rev_offset_[i + 1] += far_rev_offset_[i];
    far_rev_.assign(mf, 0);  // entry k's slot in its j's reverse list: the pair force is stored there
    {
        std::vector<int> fill(far_rev_offset_.begin(), far_rev_offset_.end() - 1);
        for (int i = 0; i < n; ++i)
            for (int k = far_offset_[i]; k < far_offset_[i + 1]; ++k) far_rev_[k] = fill[far_j_[k]]++;
    }
    far_aux_.assign(mf, FarAux{});
    far_pair_force_.assign(mf, Vec3{});
    far_force_.assign(mf ? n : 0, Vec3{});
    // carry contact histories over
    std::vector<ContactHistory> new_hist(new_j.size());
    if (!nl_offset_.empty() && static_cast<int>(nl_offset_.size()) == n + 1) {
#pragma omp parallel for num_threads(threads) schedule(static)
        for (int i = 0; i < n; ++i) {
            int o = nl_offset_[i];
            const int oe = nl_offset_[i + 1];
            for (int k = new_offset[i]; k < new_offset[i + 1]; ++k) {
                while (o < oe && nl_j_[o] < new_j[k]) ++o;
                if (o < oe && nl_j_[o] == new_j[k]) new_hist[k] = nl_hist_[o];
            }
        }
    }
    nl_offset_.swap(new_offset);
    nl_j_.swap(new_j);
    nl_hist_.swap(new_hist);
    for (const PendingPair& pp : pending_pairs_) {
        const int i = std::min(pp.i, pp.j), j = std::max(pp.i, pp.j);
        if (i < 0 || j >= n) continue;
        // the history is on pp.i; a renumbering that put it second (spatial_sort) turns the pair round: the
        // springs on the entry's first sphere are the opposite ones (flags, JKR root, S_t,prev are symmetric)
        ContactHistory h = pp.h;
        if (pp.i > pp.j) {
            h.tangential_force = -1.0 * h.tangential_force;
            h.rolling_torque = -1.0 * h.rolling_torque;
        }
        for (int k = nl_offset_[i]; k < nl_offset_[i + 1]; ++k)
            if (nl_j_[k] == j) nl_hist_[k] = h;
    }
    pending_pairs_.clear();
    // reverse index
    const size_t m = nl_j_.size();
    rev_offset_.assign(n + 1, 0);
    for (size_t k = 0; k < m; ++k) ++rev_offset_[nl_j_[k] + 1];
    for (int i = 0; i < n; ++i) rev_offset_[i + 1] += rev_offset_[i];
    rev_pair_.assign(m, 0);
    {
        std::vector<int> fill(rev_offset_.begin(), rev_offset_.end() - 1);
        for (int i = 0; i < n; ++i)
            for (int k = nl_offset_[i]; k < nl_offset_[i + 1]; ++k) rev_pair_[fill[nl_j_[k]]++] = k;
    }
    pair_out_.assign(m, PairOut{});
    pair_aux_.assign(m, PairAux{});
    pair_live_.assign(m, 1);  // carried / restored histories of non-touching pairs are cleared on the next pass
}

// Wall candidates (spheres within reach of a plane or a mesh triangle, sorted by sphere, wall, triangle) and
// the wall contact slots, with the active slots' histories kept.
void Engine::build_wall_candidates(const CellGrid& g) {
    const int n = static_cast<int>(pos.size());
    const double rmax = g.rmax, gap = g.gap, inv_cell = g.inv_cell;
    const uint64_t mask = g.mask;
    const std::vector<int64_t>& cx = g.cx;
    const std::vector<int64_t>& cy = g.cy;
    const std::vector<int64_t>& cz = g.cz;
    const std::vector<int>& cell_start = g.cell_start;
    const std::vector<int>& sorted = g.sorted;
    std::vector<WallCandidate> cand;
    for (int wi = 0; wi < static_cast<int>(walls.size()); ++wi) {
        Wall& w = walls[wi];
        w.displacement_at_build = w.displacement;
        w.angle_at_build = w.angle;
        w.wear_shift_since_build = 0.0;
        if (w.type == Wall::Type::Plane) {
            for (int i = 0; i < n; ++i)
                if (dot(pos[i] - w.point, w.normal) < radius[i] + skin + gap) cand.push_back({i, wi, -1});
            continue;
        }
        const int nt = static_cast<int>(w.triangles.size());
        std::vector<std::vector<WallCandidate>> per_tri(nt);
#pragma omp parallel for num_threads(threads) schedule(dynamic, 16)
        for (int t = 0; t < nt; ++t) {
            const Vec3& a = w.vertices[w.triangles[t][0]];
            const Vec3& b = w.vertices[w.triangles[t][1]];
            const Vec3& c = w.vertices[w.triangles[t][2]];
            const double inflate = rmax + skin + gap;
            const Vec3 lo{std::min({a.x, b.x, c.x}) - inflate, std::min({a.y, b.y, c.y}) - inflate, std::min({a.z, b.z, c.z}) - inflate};
            const Vec3 hi{std::max({a.x, b.x, c.x}) + inflate, std::max({a.y, b.y, c.y}) + inflate, std::max({a.z, b.z, c.z}) + inflate};
            const int64_t x0 = static_cast<int64_t>(std::floor(lo.x * inv_cell)), x1 = static_cast<int64_t>(std::floor(hi.x * inv_cell));
            const int64_t y0 = static_cast<int64_t>(std::floor(lo.y * inv_cell)), y1 = static_cast<int64_t>(std::floor(hi.y * inv_cell));
            const int64_t z0 = static_cast<int64_t>(std::floor(lo.z * inv_cell)), z1 = static_cast<int64_t>(std::floor(hi.z * inv_cell));
            const double ncells = double(x1 - x0 + 1) * double(y1 - y0 + 1) * double(z1 - z0 + 1);
            auto test = [&](int i) {
                int feature;
                const Vec3 p = closest_point_on_triangle(pos[i], a, b, c, feature);
                const double reach = radius[i] + skin + gap;
                if (norm2(pos[i] - p) < reach * reach) per_tri[t].push_back({i, wi, t});
            };
            if (ncells > n) {
                for (int i = 0; i < n; ++i) test(i);
            } else {
                // a hash bucket can hold spheres of other cells: test each sphere's own cell once
                for (int64_t ix = x0; ix <= x1; ++ix)
                    for (int64_t iy = y0; iy <= y1; ++iy)
                        for (int64_t iz = z0; iz <= z1; ++iz) {
                            const uint64_t h = cell_hash(ix, iy, iz, mask);
                            for (int s = cell_start[h]; s < cell_start[h + 1]; ++s) {
                                const int i = sorted[s];
                                if (cx[i] == ix && cy[i] == iy && cz[i] == iz) test(i);
                            }
                        }
            }
        }
        for (auto& v : per_tri) cand.insert(cand.end(), v.begin(), v.end());
    }
    std::sort(cand.begin(), cand.end(), [](const WallCandidate& x, const WallCandidate& y) {
        if (x.sphere != y.sphere) return x.sphere < y.sphere;
        if (x.wall != y.wall) return x.wall < y.wall;
        return x.tri < y.tri;
    });
    wc_.swap(cand);
    wc_offset_.assign(n + 1, 0);
    for (const WallCandidate& c : wc_) ++wc_offset_[c.sphere + 1];
    for (int i = 0; i < n; ++i) wc_offset_[i + 1] += wc_offset_[i];
    // wall contact slots: capacity per sphere = min(candidates, kMaxWallContacts); keep old histories
    std::vector<int> new_ws_offset(n + 1, 0);
    for (int i = 0; i < n; ++i)
        new_ws_offset[i + 1] = new_ws_offset[i] + std::min(wc_offset_[i + 1] - wc_offset_[i], kMaxWallContacts);
    std::vector<WallContactSlot> new_ws(new_ws_offset[n]);
    if (static_cast<int>(ws_offset_.size()) == n + 1) {
        for (int i = 0; i < n; ++i) {
            int k = new_ws_offset[i];
            for (int s = ws_offset_[i]; s < ws_offset_[i + 1] && k < new_ws_offset[i + 1]; ++s)
                if (ws_[s].active) new_ws[k++] = ws_[s];
        }
    }
    for (const PendingWall& pw : pending_walls_) {
        if (pw.sphere < 0 || pw.sphere >= n) continue;
        for (int k = new_ws_offset[pw.sphere]; k < new_ws_offset[pw.sphere + 1]; ++k)
            if (!new_ws[k].active) { new_ws[k] = pw.s; new_ws[k].active = 1; break; }
    }
    pending_walls_.clear();
    ws_offset_.swap(new_ws_offset);
    ws_.swap(new_ws);
}

// ---------------------------------------------------------------- forces

// The accepted wall contacts of sphere i written into its slots ws_[s0 .. s0 + na) (wall, normal, point,
// overlap, the history of the best-matching old slot), the other slots cleared; returns na. Throws PhysicsError
// before touching a slot (too many wall features, overlap limit).
int Engine::wall_slots(int i) {
    struct Found { int wall; Vec3 p, n; double overlap, dist; int tri; };
    // every touching feature is collected (a fine mesh can put dozens under one sphere) before the
    // shadow rule picks the real contacts; the buffer is reused per thread
    static thread_local std::vector<Found> found;
    found.clear();
    const Vec3 x = pos[i];
    const double r = radius[i];
    const WallPairConst* const wpc = wall_const_.empty() ? nullptr : wall_const_.data() + static_cast<size_t>(i) * n_wall_mats_;
    for (int c = wc_offset_[i]; c < wc_offset_[i + 1]; ++c) {
        const WallCandidate& wc = wc_[c];
        const Wall& w = walls[wc.wall];
        Vec3 p, nrm;
        double d;
        const contact::PairParams& pw = pairs.get(material[i], w.material);
        // adhesive pairs interact across a gap up to their interaction distance
        const double reach = pw.adhesion.model == contact::AdhesionModel::None || !wpc
                                 ? r
                                 : r + wpc[wall_mat_index_[wc.wall]].gap;  // max_interaction_gap, cached
        if (wc.tri < 0) {
            d = dot(x - w.point, w.normal);
            if (d >= reach) continue;
            nrm = w.normal;
            p = x - d * nrm;
        } else {
            int feature;
            const auto& tr = w.triangles[wc.tri];
            p = closest_point_on_triangle(x, w.vertices[tr[0]], w.vertices[tr[1]], w.vertices[tr[2]], feature);
            const Vec3 dv = x - p;
            const double d2 = norm2(dv);
            if (d2 >= reach * reach) continue;
            d = std::sqrt(d2);
            if (d > 0.0) {
                nrm = (1.0 / d) * dv;
            } else {  // centre exactly on the triangle: use its face normal
                const Vec3 fnrm = cross(w.vertices[tr[1]] - w.vertices[tr[0]], w.vertices[tr[2]] - w.vertices[tr[0]]);
                nrm = (1.0 / norm(fnrm)) * fnrm;
            }
        }
        found.push_back({wc.wall, p, nrm, r - d, d, wc.tri});
    }
    const int nf = static_cast<int>(found.size());
    // deepest first; a further contact whose point lies on or behind the tangent plane of an accepted
    // one is the same surface seen through a neighbouring triangle (shared edge/vertex, coplanar patch)
    // (nf <= 16: a stable insertion sort without the library call)
    if (nf > 16) {
        std::stable_sort(found.begin(), found.end(), [](const Found& a, const Found& b) { return a.dist < b.dist; });
    } else {
        for (int k = 1; k < nf; ++k) {
            if (!(found[k].dist < found[k - 1].dist)) continue;
            const Found v = found[k];
            int q = k;
            for (; q > 0 && v.dist < found[q - 1].dist; --q) found[q] = found[q - 1];
            found[q] = v;
        }
    }
    Found acc[kMaxWallContacts];
    int na = 0;
    const double tol = 1e-9 * r;
    const bool per_triangle = wall_contact_per_triangle;
    for (int k = 0; k < nf; ++k) {
        bool shadowed = false;
        for (int a = 0; a < na && !shadowed && !per_triangle; ++a)
            if (dot(found[k].p - acc[a].p, acc[a].n) <= tol) shadowed = true;
        if (shadowed) continue;
        if (na == kMaxWallContacts || ws_offset_[i] + na >= ws_offset_[i + 1])
            throw PhysicsError("sphere " + std::to_string(i) + " touches more wall features than its contact slots hold (" +
                               std::to_string(kMaxWallContacts) + ") at " + fmt_step(steps_done, time));
        acc[na++] = found[k];
    }
    // overlap limit first, so that an error leaves this sphere's slots untouched
    for (int a = 0; a < na; ++a)
        if (acc[a].overlap > max_overlap_fraction * r)
            throw PhysicsError("overlap of sphere " + std::to_string(i) + " with wall " + std::to_string(acc[a].wall) + " is " +
                               std::to_string(acc[a].overlap / r) + " of its radius (limit max_overlap_fraction = " +
                               std::to_string(max_overlap_fraction) + ") at " + fmt_step(steps_done, time) +
                               ": time step too large, walls too fast, or material too soft");
    // match with the previous step's slots (same wall, most aligned normal) to keep histories
    const int s0 = ws_offset_[i], s1 = ws_offset_[i + 1];
    // histories are copied out before the slots are rewritten in place (a match may come from any slot);
    // a union keeps the buffer uninitialised (ContactHistory zero-initialises its members)
    union HistBuf { ContactHistory h; HistBuf() {} };
    HistBuf hist[kMaxWallContacts];
    bool used[kMaxWallContacts] = {false};
    bool is_new[kMaxWallContacts] = {false};
    for (int a = 0; a < na; ++a) {
        int best = -1;
        double best_dot = 0.7;
        for (int s = s0; s < s1; ++s) {
            if (!ws_[s].active || used[s - s0] || ws_[s].wall != acc[a].wall) continue;
            if (per_triangle && ws_[s].triangle != acc[a].tri) continue;  // YADE: one interaction per facet
            const double dd2 = dot(ws_[s].normal, acc[a].n);
            if (dd2 > best_dot) { best_dot = dd2; best = s; }
        }
        if (best >= 0) { hist[a].h = ws_[best].history; used[best - s0] = true; }
        else hist[a].h = ContactHistory{};
        is_new[a] = best < 0;
    }
    for (int a = 0; a < na; ++a) {
        WallContactSlot& sl = ws_[s0 + a];
        sl.wall = acc[a].wall;
        sl.active = 1;
        sl.normal = acc[a].n;
        sl.point = acc[a].p;
        sl.overlap = acc[a].overlap;
        sl.history = hist[a].h;
        sl.triangle = acc[a].tri;
        sl.fresh = is_new[a] ? 1 : 0;
    }
    // inactive slots are kept all-zero
    for (int s = s0 + na; s < s1; ++s)
        if (ws_[s].active) ws_[s] = WallContactSlot{};
    return na;
}

// A wall slot of an adhesive-distance pair across the gap: the attraction alone, as evaluate_contact gives it,
// no springs; the slot's outputs written. Returns the potential (want_energy).
double Engine::wall_gap(int i, WallContactSlot& sl, const contact::PairParams& pp, bool want_energy) {
    double ua = 0.0;
    const double fa = contact::distance_gap_attraction(pp.adhesion, pp.hertz.effective_modulus, radius[i] * wall_radius_factor,
                                                       sl.overlap, mass[i], gravity_magnitude_, want_energy ? &ua : nullptr);
    const double fn = 0.0 - fa;
    const Vec3 f = fn * sl.normal;
    sl.history = ContactHistory{};
    sl.normal_force = fn;
    sl.force_on_sphere = f;
    sl.torque_on_sphere = Vec3{};
    return ua;
}

// The contact state of wall slot sl of sphere i (the input of the wall law) and the wall's velocity there.
void Engine::wall_state(int i, const WallContactSlot& sl, const contact::PairParams& pp, bool want_energy,
                        contact::ContactState& cs, Vec3& vw) const {
    const double r = radius[i];
    const bool rot_free = (blocked[i] & 56u) != 56u;
    const Vec3 vi = vel[i], wi = angvel[i];
    const double mi = mass[i];
    const double iii = rot_free ? inv_inertia[i] : 0.0;
    const WallPairConst* const wpc = wall_const_.empty() ? nullptr : wall_const_.data() + static_cast<size_t>(i) * n_wall_mats_;
    const Wall& w = walls[sl.wall];
    cs.normal = sl.normal;
    cs.overlap = sl.overlap;
    cs.lever_i = r - sl.overlap;
    cs.lever_j = 0.0;
    const Vec3 branch = (-cs.lever_i) * sl.normal;
    vw = wall_velocity_at(w, sl.point);
    cs.rel_velocity = vi + cross(wi, branch) - vw;
    cs.omega_i = wi;
    cs.omega_j = w.angular_velocity;
    cs.effective_radius = r * wall_radius_factor;
    cs.effective_mass = mi;  // the wall is a fixed body: m* = m (as YADE's m-bar)
    cs.inv_inertia_i = iii;
    cs.inv_inertia_j = 0.0;
    cs.rolling_inertia = pp.rolling.model != contact::RollingModel::None ? 1.4 * mi * r * r : 0.0;
    cs.mean_radius = 0.5 * (contact::kYadeFacetRadiusFactor * r + r);  // YADE's hertzian facet (rolling.hpp)
    cs.dt = dt;
    cs.want_energy = want_energy;
    cs.reference_mass = mi;  // constant adhesive-distance model: the particle's weight against a wall
    cs.gravity_magnitude = gravity_magnitude_;
    cs.jkr = wpc ? &wpc[wall_mat_index_[sl.wall]].jkr : nullptr;
}

// The wall contacts of sphere i, scalar: slots, then each contact's law, energies booked in contact order.
void Engine::sphere_wall_contacts(int i, bool want_energy, EnergyTally& t) {
    const int na = wall_slots(i);
    const int s0 = ws_offset_[i];
    for (int a = 0; a < na; ++a) {
        WallContactSlot& sl = ws_[s0 + a];
        const Wall& w = walls[sl.wall];
        const contact::PairParams& pp = pairs.get(material[i], w.material);
        if (!(sl.overlap > 0.0) && contact::is_distance_model(pp.adhesion.model)) {
            t.wall_elastic += wall_gap(i, sl, pp, want_energy);
            t.wall_work += dot(sl.force_on_sphere, wall_velocity_at(w, sl.point)) * dt;
            continue;
        }
        contact::ContactState cs;
        Vec3 vw;
        wall_state(i, sl, pp, want_energy, cs, vw);
        const contact::ContactOutput o = contact::evaluate_contact(pp, cs, sl.history);
        t.wall_elastic += o.elastic_energy;
        t.wall_damping += o.damping_dissipated;
        t.adhesion += o.adhesion_dissipated;
        t.wall_friction += o.friction_dissipated;
        t.wall_rolling += o.rolling_dissipated;
        t.wall_work += dot(o.force_i, vw) * dt;
        sl.normal_force = o.normal_force;
        sl.force_on_sphere = o.force_i;
        sl.torque_on_sphere = o.torque_i;
    }
}

// q <- exp(w dt/2) q to second order, renormalised: |w| dt is ~1e-3 rad or less in DEM, where the
// error (~(|w| dt)^3) is far below the round-off that the renormalisation removes; avoids sin/cos.
static inline void rotate_quaternion(std::array<double, 4>& q, const Vec3& w, double dt) {
    const double hx = 0.5 * dt * w.x, hy = 0.5 * dt * w.y, hz = 0.5 * dt * w.z;
    const double h2 = hx * hx + hy * hy + hz * hz;
    if (h2 == 0.0) return;
    const double dw = 1.0 - 0.5 * h2;
    const std::array<double, 4> o = q;
    // a = dw o0 - hx o1 - hy o2 - hz o3, b = dw o1 + hx o0 + hy o3 - hz o2,
    // c = dw o2 - hx o3 + hy o0 + hz o1, d = dw o3 + hx o2 - hy o1 + hz o0,
    // as (a, b) and (c, d) pairs: x - y*z == x + y*(-z) exactly, and the sums keep their left-to-right order
    typedef double v2d __attribute__((vector_size(16)));
    const v2d ab = (v2d{dw, dw} * v2d{o[0], o[1]} + v2d{hx, hx} * v2d{-o[1], o[0]}) + v2d{hy, hy} * v2d{-o[2], o[3]} +
                   v2d{hz, hz} * v2d{-o[3], -o[2]};
    const v2d cd = (v2d{dw, dw} * v2d{o[2], o[3]} + v2d{hx, hx} * v2d{-o[3], o[2]}) + v2d{hy, hy} * v2d{o[0], -o[1]} +
                   v2d{hz, hz} * v2d{o[1], o[0]};
    const v2d ab2 = ab * ab, cd2 = cd * cd;
    const double inv = 1.0 / std::sqrt(ab2[0] + ab2[1] + cd2[0] + cd2[1]);
    const v2d vi = v2d{inv, inv};
    const v2d qab = ab * vi, qcd = cd * vi;
    q = {qab[0], qab[1], qcd[0], qcd[1]};
}

// v += a h on free DOFs; blocked DOFs keep their velocity and the constraint's work is booked.
#define kick_one(i, F, T, h, cw)                                                               \
    do {                                                                                       \
        const unsigned bm = blocked[i];                                                        \
        const Vec3 acc = inv_mass[i] * (F) + gravity;                                          \
        const Vec3 alpha = inv_inertia[i] * (T);                                               \
        if (bm == 0u) {                                                                        \
            vel[i] += (h) * acc;                                                               \
            angvel[i] += (h) * alpha;                                                          \
            break;                                                                             \
        }                                                                                      \
        for (int k = 0; k < 3; ++k) {                                                          \
            if (bm & (1u << k)) cw -= mass[i] * comp(acc, k) * comp(vel[i], k) * (h);          \
            else set_comp(vel[i], k, comp(vel[i], k) + comp(acc, k) * (h));                    \
            if (bm & (8u << k)) cw -= comp((T), k) * comp(angvel[i], k) * (h);                 \
            else set_comp(angvel[i], k, comp(angvel[i], k) + comp(alpha, k) * (h));            \
        }                                                                                      \
    } while (0)
// kick_one for the vectorised sweep: the same operations; the constraint work's terms recorded per sphere
// (subtracted later in sphere order, as kick_one subtracts them).
inline void Engine::kick_terms(int i, const Vec3& F, const Vec3& T, double h, std::vector<std::pair<int, double>>& cw_terms) {
    const unsigned bm = blocked[i];
    const Vec3 acc = inv_mass[i] * F + gravity;
    const Vec3 alpha = inv_inertia[i] * T;
    if (bm == 0u) {
        vel[i] += h * acc;
        angvel[i] += h * alpha;
        return;
    }
    for (int k = 0; k < 3; ++k) {
        if (bm & (1u << k)) cw_terms.emplace_back(i, mass[i] * comp(acc, k) * comp(vel[i], k) * h);
        else set_comp(vel[i], k, comp(vel[i], k) + comp(acc, k) * h);
        if (bm & (8u << k)) cw_terms.emplace_back(i, comp(T, k) * comp(angvel[i], k) * h);
        else set_comp(angvel[i], k, comp(angvel[i], k) + comp(alpha, k) * h);
    }
}

// drift_and_diagnose for the vectorised sweep: the kinetic and potential energy terms kept per sphere (summed
// later in sphere order); the displacement maximum and the non-finite check do not depend on the order.
inline void Engine::drift_terms(int i, bool diag, bool have_build, Top2& max_d2, int& bad) {
    pos[i] += dt * vel[i];
    rotate_quaternion(orientation[i], angvel[i], dt);
    if (have_build) top2_add(max_d2, norm2(pos[i] - pos_at_build_[i]));
    if (diag) {
        ke_term_[i] = 0.5 * mass[i] * norm2(vel[i]) + 0.5 / inv_inertia[i] * norm2(angvel[i]);
        pe_term_[i] = mass[i] * dot(gravity, pos[i]);
        const double sum = pos[i].x + pos[i].y + pos[i].z + vel[i].x + vel[i].y + vel[i].z + angvel[i].x + angvel[i].y + angvel[i].z;
        if (!std::isfinite(sum)) bad = std::max(bad, i);
    }
}

void Engine::refresh_hot() {
    const size_t n = pos.size();
    hot_.resize(n);
    for (size_t i = 0; i < n; ++i) {
        SphereHot& h = hot_[i];
        h.radius = radius[i];
        h.mass = mass[i];
        h.inv_mass = (blocked[i] & 7u) == 7u ? 0.0 : inv_mass[i];
        h.inv_inertia = (blocked[i] & 56u) == 56u ? 0.0 : inv_inertia[i];
        h.roll2 = 1.4 * mass[i] * radius[i] * radius[i];
        h.material = material[i];
    }
    hot_dirty_ = false;
    pair_const_dirty_ = true;
    wall_const_dirty_ = true;
}

void Engine::refresh_wall_const() {
    const int n = static_cast<int>(pos.size());
    std::vector<int> mats;
    wall_mat_index_.assign(walls.size(), 0);
    for (size_t w = 0; w < walls.size(); ++w) {
        const auto it = std::find(mats.begin(), mats.end(), walls[w].material);
        wall_mat_index_[w] = static_cast<int>(it - mats.begin());
        if (it == mats.end()) mats.push_back(walls[w].material);
    }
    n_wall_mats_ = static_cast<int>(mats.size());
    bool any = false;
    for (int a = 0; a < pairs.size() && !any; ++a)
        for (int m : mats)
            if (pairs.is_set(a, m) && pairs.get(a, m).adhesion.model != contact::AdhesionModel::None) any = true;
    wall_const_.clear();
    if (any) {
        wall_const_.assign(static_cast<size_t>(n) * n_wall_mats_, WallPairConst{});
#pragma omp parallel for num_threads(threads) schedule(static)
        for (int i = 0; i < n; ++i)
            for (int q = 0; q < n_wall_mats_; ++q) {
                if (!pairs.is_set(material[i], mats[q])) continue;
                const contact::PairParams& pp = pairs.get(material[i], mats[q]);
                const double R = radius[i] * wall_radius_factor, E = pp.hertz.effective_modulus;
                WallPairConst& c = wall_const_[static_cast<size_t>(i) * n_wall_mats_ + q];
                if (pp.adhesion.model == contact::AdhesionModel::Jkr && pp.adhesion.work_of_adhesion > 0.0) {
                    c.jkr = contact::jkr_constants(pp.adhesion.work_of_adhesion, R, E, pp.adhesion.break_control);
                    c.gap = -c.jkr.break_overlap;  // = max_interaction_gap
                } else {
                    c.gap = contact::max_interaction_gap(pp.adhesion, R, E);
                }
            }
    }
    wall_const_factor_ = wall_radius_factor;
    wall_const_dirty_ = false;
}

void Engine::refresh_pair_const() {
    const int n = static_cast<int>(pos.size());
    pair_const_.resize(nl_j_.size());
    const SphereHot* const H = hot_.data();
    bool any_jkr = false;
    for (int a = 0; a < pairs.size(); ++a)
        for (int b = 0; b < pairs.size(); ++b)
            if (pairs.is_set(a, b) && pairs.get(a, b).adhesion.model == contact::AdhesionModel::Jkr &&
                pairs.get(a, b).adhesion.work_of_adhesion > 0.0)
                any_jkr = true;
    if (any_jkr) jkr_const_.assign(nl_j_.size(), contact::JkrConstants{});
    else jkr_const_.clear();
    contact::JkrConstants* const JC = any_jkr ? jkr_const_.data() : nullptr;
#pragma omp parallel for num_threads(threads) schedule(static)
    for (int i = 0; i < n; ++i)
        for (int k = nl_offset_[i]; k < nl_offset_[i + 1]; ++k) {
            const SphereHot& hi = H[i];
            const SphereHot& hj = H[nl_j_[k]];
            const double rs = hi.radius + hj.radius;
            const double ims = hi.inv_mass + hj.inv_mass;
            pair_const_[k].radius = hi.radius * hj.radius / rs;
            pair_const_[k].mass = ims > 0.0 ? 1.0 / ims : 0.5 * (hi.mass + hj.mass);
            // interaction cut-off: contact, or the adhesion range of an adhesive pair
            const contact::PairParams& pp = pairs.get(hi.material, hj.material);
            double cut = rs;
            if (JC && pp.adhesion.model == contact::AdhesionModel::Jkr && pp.adhesion.work_of_adhesion > 0.0) {
                // the JKR scales of this pair, once per build instead of per step (max_interaction_gap's value)
                JC[k] = contact::jkr_constants(pp.adhesion.work_of_adhesion, pair_const_[k].radius,
                                               pp.hertz.effective_modulus, pp.adhesion.break_control);
                cut += -JC[k].break_overlap;
            } else if (pp.adhesion.model != contact::AdhesionModel::None) {
                cut += contact::max_interaction_gap(pp.adhesion, pair_const_[k].radius, pp.hertz.effective_modulus);
            }
            pair_const_[k].cut2 = cut * cut;
            pair_const_[k].reference_mass = contact::adhesion_reference_mass(hi.mass, hj.mass);
        }
    // the vectorised pass: entry keys, contiguous cut-offs, material-pair types
    const size_t m = nl_j_.size();
    const int nm = pairs.size();
    nl_ij_.resize(m);
    nl_cut2_.resize(m);
    nl_type_.resize(m);
    std::vector<int> type_of(static_cast<size_t>(nm) * nm, -1);
    type_pair_.clear();
    type_kind_.clear();
    for (int i = 0; i < n; ++i)
        for (int k = nl_offset_[i]; k < nl_offset_[i + 1]; ++k) {
            const int j = nl_j_[k];
            nl_ij_[k] = static_cast<uint64_t>(static_cast<uint32_t>(i)) | (static_cast<uint64_t>(static_cast<uint32_t>(j)) << 32);
            nl_cut2_[k] = pair_const_[k].cut2;
            const int a = std::min(material[i], material[j]), b = std::max(material[i], material[j]);
            int& t = type_of[static_cast<size_t>(a) * nm + b];
            if (t < 0) {
                t = static_cast<int>(type_pair_.size());
                type_pair_.push_back(a * nm + b);
                type_kind_.push_back(simd::law_kind(pairs.get(a, b), JC != nullptr));
            }
            nl_type_[k] = static_cast<uint16_t>(t);
        }
    first_rev_owner_.assign(n, n);
    for (int j = 0; j < n; ++j)
        if (rev_offset_[j] < rev_offset_[j + 1]) first_rev_owner_[j] = static_cast<int>(nl_ij_[rev_pair_[rev_offset_[j]]] & 0xffffffffu);
    any_jkr_type_ = any_adhesive_type_ = false;
    for (int tp : type_pair_) {
        const contact::AdhesionModel am = pairs.get(tp / nm, tp % nm).adhesion.model;
        if (am == contact::AdhesionModel::Jkr) any_jkr_type_ = true;
        if (am != contact::AdhesionModel::None) any_adhesive_type_ = true;
    }
    pair_const_dirty_ = false;
}

// After a sphere's kick (shared by the fused leapfrog pass and kick_drift): drift it, track its
// displacement since the last neighbour build, and add its diagnostics.
inline void Engine::drift_and_diagnose(int i, bool drift, bool diag, bool have_build, Top2& max_d2, double& ke,
                                       double& pe, int& bad) {
    if (drift) {
        pos[i] += dt * vel[i];
        rotate_quaternion(orientation[i], angvel[i], dt);
    }
    if (have_build) top2_add(max_d2, norm2(pos[i] - pos_at_build_[i]));
    if (diag) {
        ke += 0.5 * mass[i] * norm2(vel[i]) + 0.5 / inv_inertia[i] * norm2(angvel[i]);
        pe -= mass[i] * dot(gravity, pos[i]);
        // NaN and inf propagate through the sum: one test covers all nine components
        const double sum = pos[i].x + pos[i].y + pos[i].z + vel[i].x + vel[i].y + vel[i].z + angvel[i].x + angvel[i].y + angvel[i].z;
        if (!std::isfinite(sum)) bad = std::max(bad, i);
    }
}

// ---------------------------------------------------------------- far pairs
// Far pairs (adhesive-distance pairs that were at least a skin apart at the last build) get the force that
// evaluate_contact gives across a gap, F = -F_a n on i (n from j to i), no torque, no history, with the same
// kernels and operations, so each pair's force is the same bits as on the full path. Both spheres of a pair
// evaluate it (symmetric rows): d_ji = -d_ij exactly, so the two forces are exact opposites.

namespace {

struct FarPass {
    const int *off, *fj, *rowmat, *mat;
    const double *x, *y, *z, *r, *m;  // structure-of-arrays copy of the spheres (far_soa_)
    const contact::PairParams* table;
    int nmat;
    double g;
    Vec3* ffar;  // per sphere: sum over its row (the forces on i)
    Vec3* pf;    // per entry: the pair's force on i, stored at the entry's slot in its j's reverse list, so
                 // that j's gather reads its far forces in one contiguous run (slot: F.slot[k])
    const int* slot;
    FarAux* faux;
};

// One far pair, scalar: the attraction fa (>= 0, 0 beyond range), normal and overlap. The operations the
// vector lanes below repeat (they must stay the same, lane by lane).
inline bool far_pair(const FarPass& F, int i, int j, const contact::PairParams& pp, double& fa, Vec3& nrm,
                     double& overlap, double* ua) {
    const Vec3 d = Vec3{F.x[i], F.y[i], F.z[i]} - Vec3{F.x[j], F.y[j], F.z[j]};
    const double dist2 = norm2(d);
    const double rs = F.r[i] + F.r[j];
    const double cut = rs + pp.adhesion.adhesive_distance;
    if (!(dist2 < cut * cut)) return false;
    const double dist = std::sqrt(dist2);
    overlap = rs - dist;
    fa = contact::distance_gap_attraction(pp.adhesion, pp.hertz.effective_modulus, F.r[i] * F.r[j] / rs, overlap,
                                          contact::adhesion_reference_mass(F.m[i], F.m[j]), F.g, ua);
    nrm = (1.0 / dist) * d;
    return true;
}

// Row i, one pair at a time (rows whose partners have different materials).
__attribute__((noinline)) Vec3 far_row_scalar(const FarPass& F, int i) {
    const contact::PairParams* const row = F.table + F.mat[i] * F.nmat;
    Vec3 ff{};
    for (int k = F.off[i]; k < F.off[i + 1]; ++k) {
        const int j = F.fj[k];
        double fa, overlap;
        Vec3 nrm;
        Vec3 f{};
        if (far_pair(F, i, j, row[F.mat[j]], fa, nrm, overlap, nullptr)) {
            f = (0.0 - fa) * nrm;
            ff += f;
        }
        F.pf[F.slot[k]] = f;
    }
    return ff;
}

// Energy and export records of row i (energy passes only; the forces are not touched); omax: largest
// overlap seen (a far pair cannot touch with the build margin; checked here, on the energy passes).
void far_export_row(const FarPass& F, int i, double& el, double& omax) {
    const contact::PairParams* const row = F.table + F.mat[i] * F.nmat;
    for (int k = F.off[i]; k < F.off[i + 1]; ++k) {
        const int j = F.fj[k];
        double fa, overlap, ua = 0.0;
        Vec3 nrm;
        if (!far_pair(F, i, j, row[F.mat[j]], fa, nrm, overlap, &ua)) {
            F.faux[k] = FarAux{};
            continue;
        }
        el += ua;
        omax = overlap > omax ? overlap : omax;
        F.faux[k] = FarAux{nrm, overlap, 0.0 - fa};
    }
}

// Row i when every partner has one material (one PairParams): four entries at a time, lanes 0..3 = entries
// k..k+3, each lane with exactly far_pair's operations (so each pair's force is the same bits); the lanes are
// summed apart and combined at the end as (l0 + l1) + (l2 + l3): a fixed order, so the result does not depend
// on the thread count. The vector type is 4 doubles on any machine: the AVX2 clone (chosen at run time where
// the CPU has it) and the SSE2 default compute the same lanes with the same IEEE operations (no FMA is
// enabled), so they give the same bits. Each pair's force is also stored for its j (subtracted in the gather).
typedef double v4d __attribute__((vector_size(32)));

struct FarLaneConst {
    v4d X, Y, Z, RI, MI, DA, FRAC, G, E43;
};

// Entries k .. k + nl - 1 (nl <= 4; lanes >= nl are masked off and not stored) of row i. kExport (energy
// passes): also the export records and the potential (eu, per lane) and the largest overlap (om); the
// forces are the same operations either way.
template <bool kConstant, bool kFull, bool kExport>
__attribute__((always_inline)) inline void far_lanes(const FarPass& F, const FarLaneConst& C, int k, int nl, v4d& ax,
                                                     v4d& ay, v4d& az, v4d& eu, v4d& om) {
    const v4d ZERO = {0.0, 0.0, 0.0, 0.0}, ONE = {1.0, 1.0, 1.0, 1.0};
    int j[4];
    if (kFull) {
        for (int l = 0; l < 4; ++l) j[l] = F.fj[k + l];
    } else {
        for (int l = 0; l < 4; ++l) j[l] = F.fj[l < nl ? k + l : k];
    }
    const v4d dx = C.X - v4d{F.x[j[0]], F.x[j[1]], F.x[j[2]], F.x[j[3]]};
    const v4d dy = C.Y - v4d{F.y[j[0]], F.y[j[1]], F.y[j[2]], F.y[j[3]]};
    const v4d dz = C.Z - v4d{F.z[j[0]], F.z[j[1]], F.z[j[2]], F.z[j[3]]};
    const v4d d2 = dx * dx + dy * dy + dz * dz;  // norm2's order
    const v4d rj = {F.r[j[0]], F.r[j[1]], F.r[j[2]], F.r[j[3]]};
    const v4d rs = C.RI + rj;
    const v4d cut = rs + C.DA;
    const v4d dist = {std::sqrt(d2[0]), std::sqrt(d2[1]), std::sqrt(d2[2]), std::sqrt(d2[3])};
    const v4d ov = rs - dist;
    auto in = (d2 < cut * cut) & (-ov < C.DA);  // the cut-off, then constant/linear_adhesion_force's own test
    if (!kFull)
        for (int l = nl; l < 4; ++l) in[l] = 0;
    v4d fa, kc = ZERO;
    if (kConstant) {
        const v4d mj = {F.m[j[0]], F.m[j[1]], F.m[j[2]], F.m[j[3]]};
        fa = (C.FRAC * (C.MI < mj ? C.MI : mj)) * C.G;  // (f m_ref) |g|, m_ref = adhesion_reference_mass
    } else {
        const v4d rr = (C.RI * rj) / rs * C.DA;  // R* d_a
        kc = C.FRAC * (C.E43 * v4d{std::sqrt(rr[0]), std::sqrt(rr[1]), std::sqrt(rr[2]), std::sqrt(rr[3])});
        fa = ov >= ZERO ? kc * C.DA : kc * (C.DA + ov);
    }
    const v4d inv = ONE / dist;
    const v4d fn = ZERO - fa;
    const v4d nx = inv * dx, ny = inv * dy, nz = inv * dz;
    const v4d fx = in ? fn * nx : ZERO, fy = in ? fn * ny : ZERO, fz = in ? fn * nz : ZERO;
    ax += fx;
    ay += fy;
    az += fz;
    for (int l = 0; l < (kFull ? 4 : nl); ++l) F.pf[F.slot[k + l]] = Vec3{fx[l], fy[l], fz[l]};
    if (kExport) {
        // potential: constant -F_a (d_a + delta); linear (in the gap) -k_c (d_a + delta)^2 / 2
        const v4d s = C.DA + ov;
        const v4d HALF = {0.5, 0.5, 0.5, 0.5};
        const v4d u = kConstant ? (ZERO - fa) * s
                                : (ov >= ZERO ? (ZERO - HALF * kc * C.DA * C.DA) - kc * C.DA * ov : (ZERO - HALF * kc) * s * s);
        eu += in ? u : ZERO;
        om = in ? (ov > om ? ov : om) : om;
        for (int l = 0; l < (kFull ? 4 : nl); ++l)
            F.faux[k + l] = in[l] ? FarAux{Vec3{nx[l], ny[l], nz[l]}, ov[l], fn[l]} : FarAux{};
    }
}

template <bool kConstant, bool kExport>
__attribute__((always_inline)) inline Vec3 far_row_lanes(const FarPass& F, int i, const contact::PairParams& pp,
                                                         double& el, double& omax) {
    const double xi = F.x[i], yi = F.y[i], zi = F.z[i], ri = F.r[i], mi = F.m[i];
    const double da = pp.adhesion.adhesive_distance, g = F.g;
    const double frac = kConstant ? pp.adhesion.force_fraction : pp.adhesion.stiffness_fraction;
    const double e43 = (4.0 / 3.0) * pp.hertz.effective_modulus;  // linear_adhesion_reference_stiffness
    const FarLaneConst C{v4d{xi, xi, xi, xi},         v4d{yi, yi, yi, yi}, v4d{zi, zi, zi, zi},
                         v4d{ri, ri, ri, ri},         v4d{mi, mi, mi, mi}, v4d{da, da, da, da},
                         v4d{frac, frac, frac, frac}, v4d{g, g, g, g},     v4d{e43, e43, e43, e43}};
    v4d ax = {0.0, 0.0, 0.0, 0.0}, ay = ax, az = ax, eu = ax, om = {omax, omax, omax, omax};
    const int k1 = F.off[i + 1];
    int k = F.off[i];
    for (; k + 4 <= k1; k += 4) far_lanes<kConstant, true, kExport>(F, C, k, 4, ax, ay, az, eu, om);
    if (k < k1) far_lanes<kConstant, false, kExport>(F, C, k, k1 - k, ax, ay, az, eu, om);
    if (kExport) {
        el += (eu[0] + eu[1]) + (eu[2] + eu[3]);
        const double o01 = om[0] > om[1] ? om[0] : om[1], o23 = om[2] > om[3] ? om[2] : om[3];
        omax = o01 > o23 ? o01 : o23;
    }
    return Vec3{(ax[0] + ax[1]) + (ax[2] + ax[3]), (ay[0] + ay[1]) + (ay[2] + ay[3]), (az[0] + az[1]) + (az[2] + az[3])};
}

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(__AVX2__) && !defined(YADEEXT_FAR_NO_CLONES)
#define YE_FAR_CLONES __attribute__((target_clones("avx2", "default"), noinline))
#else
#define YE_FAR_CLONES __attribute__((noinline))
#endif
// Far forces of the rows [i0, i1) into F.ffar and the per-entry arrays; with `exp` (energy passes) also the
// potential (el), the export records and the largest overlap (omax).
YE_FAR_CLONES void far_forces(const FarPass& F, int i0, int i1, bool exp, double& el, double& omax) {
    for (int i = i0; i < i1; ++i) {
        const int rm = F.rowmat[i];
        if (rm < 0) {
            F.ffar[i] = far_row_scalar(F, i);
            if (exp) far_export_row(F, i, el, omax);
            continue;
        }
        const contact::PairParams& pp = F.table[F.mat[i] * F.nmat + rm];
        const bool c = pp.adhesion.model == contact::AdhesionModel::Constant;
        F.ffar[i] = exp ? (c ? far_row_lanes<true, true>(F, i, pp, el, omax) : far_row_lanes<false, true>(F, i, pp, el, omax))
                        : (c ? far_row_lanes<true, false>(F, i, pp, el, omax) : far_row_lanes<false, false>(F, i, pp, el, omax));
    }
}

}  // namespace

void Engine::far_block(int i0, int i1, bool want_energy, double& el, double& max_overlap) {
    const size_t n = pos.size();
    FarPass F;
    F.off = far_offset_.data();
    F.fj = far_j_.data();
    F.rowmat = far_row_mat_.data();
    F.mat = material.data();
    F.x = far_soa_.data();
    F.y = F.x + n;
    F.z = F.y + n;
    F.r = F.z + n;
    F.m = F.r + n;
    F.table = pairs.data();
    F.nmat = pairs.size();
    F.g = gravity_magnitude_;
    F.ffar = far_force_.data();
    F.pf = far_pair_force_.data();
    F.slot = far_rev_.data();
    F.faux = far_aux_.data();
    far_forces(F, i0, i1, want_energy, el, max_overlap);
}

// The far pairs' part of the pair phase, called by every thread of force_pass's parallel region (its loops
// are orphaned worksharing loops of that region; out of line, to keep the contact loop's registers): the
// structure-of-arrays copy (then a barrier), then the far rows in blocks of spheres (one call each: the
// vector loop and its set-up are per block; no barrier). Returns this thread's count of far pairs found
// touching (impossible with the build margin; then the list is rebuilt).
__attribute__((noinline)) long Engine::far_phase(bool want_energy, double& el) {
    const int n = static_cast<int>(pos.size());
    double* const soa = far_soa_.data();
    const Vec3* const P = pos.data();
    const SphereHot* const H = hot_.data();
#pragma omp for schedule(static)
    for (int i = 0; i < n; ++i) {
        soa[i] = P[i].x;
        soa[n + i] = P[i].y;
        soa[2 * n + i] = P[i].z;
        soa[3 * n + i] = H[i].radius;
        soa[4 * n + i] = H[i].mass;
    }
    constexpr int kFarBlock = 64;
    const int nblocks = (n + kFarBlock - 1) / kFarBlock;
    long touch = 0;
#pragma omp for schedule(static) nowait
    for (int b = 0; b < nblocks; ++b) {
        double omax = -kInf;
        far_block(b * kFarBlock, std::min(n, (b + 1) * kFarBlock), want_energy, el, omax);
        if (omax > 0.0) ++touch;
    }
    return touch;
}

// A near-list pair of an adhesive-distance model that is not touching: the attraction alone, as
// evaluate_contact gives it across a gap (same kernels and operations), no springs (the history is cleared).
// Out of line, to keep the contact loop's registers for the contact law. Returns the potential (want_energy).
__attribute__((noinline)) double Engine::near_gap_pair(const contact::PairParams& pg, int k, const Vec3& d, double dist,
                                                       double rs, bool want_energy) {
    double ua = 0.0;
    const PairConst& pc = pair_const_[k];
    const double fa = contact::distance_gap_attraction(pg.adhesion, pg.hertz.effective_modulus, pc.radius, rs - dist,
                                                       pc.reference_mass, gravity_magnitude_, want_energy ? &ua : nullptr);
    const Vec3 nrm = (1.0 / dist) * d;
    const double fn = 0.0 - fa;
    if (pair_live_[k]) nl_hist_[k] = ContactHistory{};
    pair_out_[k] = PairOut{fn * nrm, Vec3{}, Vec3{}};
    pair_aux_[k] = PairAux{nrm, rs - dist, fn};
    pair_live_[k] = 1;
    return ua;
}

// One parallel region: (1) sphere-sphere contacts per neighbour-list row and wall contacts per sphere,
// (2) after a barrier, the fixed-order gather per sphere, fused with kick + drift when integrating.
void Engine::force_pass(bool integrate, double h_kick, bool diag, bool want_energy) {
    const double t_start = profile_stages ? now_s() : 0.0;
    if (needs_rebuild()) {
        const bool replay = !pending_build_pos_.empty();
        rebuild();
        if (replay && needs_rebuild()) rebuild();  // the replayed build was due for renewal by now
    }
    if (hot_dirty_ || hot_.size() != pos.size()) refresh_hot();
    if (pair_const_dirty_ || pair_const_.size() != nl_j_.size()) refresh_pair_const();
    if (wall_const_dirty_ || wall_const_factor_ != wall_radius_factor || wall_mat_index_.size() != walls.size())
        refresh_wall_const();
    if (profile_stages) {
        stage_times.rebuild += now_s() - t_start;
        ++stage_times.passes;
    }
    struct TotalTimer {  // the whole pass, on every exit
        Engine& e;
        double t0;
        ~TotalTimer() { if (e.profile_stages) e.stage_times.total += now_s() - t0; }
    } total_timer{*this, t_start};
    // the pair loop with the adhesion fast paths (far list, gap path, cached JKR constants) only where a pair
    // needs them: without, the plain contact loop has not a test more than before they existed
    if (vectorized) {
        force_pass_vec(integrate, h_kick, diag, want_energy);
        return;
    }
    materialize_outputs();  // after a vectorised pass: its outputs per entry
    if (any_far_) force_pass_impl<true, true>(integrate, h_kick, diag, want_energy);
    else if (!jkr_const_.empty()) force_pass_impl<true, false>(integrate, h_kick, diag, want_energy);
    else force_pass_impl<false, false>(integrate, h_kick, diag, want_energy);
}

template <bool kAdh, bool kDist>
void Engine::force_pass_impl(bool integrate, double h_kick, bool diag, bool want_energy) {
    const PairConst* const PC = pair_const_.data();
    const contact::JkrConstants* const JC = !kAdh || jkr_const_.empty() ? nullptr : jkr_const_.data();
    const bool gap_path = kDist;  // some pair has an adhesive-distance model (any_far_)
    const int n = static_cast<int>(pos.size());
    const contact::PairParams* const table = pairs.data();
    const int nmat = pairs.size();
    const Vec3* const P = pos.data();
    const Vec3* const V = vel.data();
    const Vec3* const W = angvel.data();
    const SphereHot* const H = hot_.data();
    const int* const off = nl_offset_.data();
    const int* const nj = nl_j_.data();
    const int* const roff = rev_offset_.data();
    const int* const rpair = rev_pair_.data();
    const int* const wcoff = wc_offset_.data();
    const int* const wsoff = ws_offset_.data();
    ContactHistory* const hist = nl_hist_.data();
    PairOut* const out = pair_out_.data();
    PairAux* const aux = pair_aux_.data();
    unsigned char* const live = pair_live_.data();
    const double step_dt = dt, lim = max_overlap_fraction;
    const bool have_build = pos_at_build_.size() == pos.size();
    EnergyTally et;
    double ke = 0, pe = 0, cw = 0;
    Top2 max_d2;
    gravity_magnitude_ = norm(gravity) > 0.0 ? norm(gravity) : 9.81;  // constant adhesion in a zero-g scene
    int bad = -1, bad_pair = -1;
    std::string wall_error;
    // far list (adhesive-distance pairs beyond the skin at the last build)
    const bool has_far = kDist && !far_j_.empty();
    const Vec3* const ffar = far_force_.data();
    const int* const froff = far_rev_offset_.data();
    const Vec3* const pf = far_pair_force_.data();
    long far_touch = 0;
    if (has_far) far_soa_.resize(5 * static_cast<size_t>(n));
    double t_pairs = 0.0, t_gather = 0.0;  // thread 0 (profile_stages)
#pragma omp parallel num_threads(threads) reduction(+ : et, ke, pe, cw, far_touch) reduction(max : bad) reduction(top2 : max_d2)
    {
#ifdef _OPENMP
        const bool prof = profile_stages && omp_get_thread_num() == 0;
#else
        const bool prof = profile_stages;
#endif
        const double t0 = prof ? now_s() : 0.0;
        int my_bad = -1;
        long my_far_touch = 0;
        if (has_far) my_far_touch = far_phase(want_energy, et.elastic);  // (orphaned worksharing loops, out of line)
#pragma omp for schedule(static) nowait
        for (int i = 0; i < n; ++i) {
            const Vec3 xi = P[i], vi = V[i], wi = W[i];
            const SphereHot hi = H[i];
            const contact::PairParams* const row = table + hi.material * nmat;
            const int k1 = off[i + 1];
            for (int k = off[i]; k < k1; ++k) {
                const int j = nj[k];
                const Vec3 d = xi - P[j];
                const double dist2 = norm2(d);
                const SphereHot& hj = H[j];
                const double rs = hi.radius + hj.radius;
                // an attached JKR neck beyond the cut-off is evaluated once more: it breaks and books its loop energy
                if (dist2 >= PC[k].cut2 && !(hist[k].flags & contact::kAdhesionAttached)) {
                    if (live[k]) {  // left contact: clear once, then the entry stays all-zero
                        hist[k] = ContactHistory{};
                        out[k] = PairOut{};
                        aux[k] = PairAux{};
                        live[k] = 0;
                    }
                    continue;
                }
                const double dist = std::sqrt(dist2);
                if (gap_path && !(rs - dist > 0.0) && contact::is_distance_model(row[hj.material].adhesion.model)) {
                    // adhesive distance across a gap: the attraction alone (as evaluate_contact), no springs
                    et.elastic += near_gap_pair(row[hj.material], k, d, dist, rs, want_energy);
                    continue;
                }
                contact::ContactState cs;
                cs.normal = (1.0 / dist) * d;
                cs.overlap = rs - dist;
                cs.lever_i = hi.radius - 0.5 * cs.overlap;
                cs.lever_j = hj.radius - 0.5 * cs.overlap;
                const Vec3 wj = W[j];
                const Vec3 ci = vi + cross(wi, (-cs.lever_i) * cs.normal);
                const Vec3 cj = V[j] + cross(wj, cs.lever_j * cs.normal);
                cs.rel_velocity = ci - cj;
                cs.omega_i = wi;
                cs.omega_j = wj;
                cs.effective_radius = PC[k].radius;
                cs.effective_mass = PC[k].mass;
                cs.inv_inertia_i = hi.inv_inertia;
                cs.inv_inertia_j = hj.inv_inertia;
                const contact::PairParams& pp = row[hj.material];
                cs.rolling_inertia = pp.rolling.model != contact::RollingModel::None ? hi.roll2 * hj.roll2 / (hi.roll2 + hj.roll2) : 0.0;
                cs.mean_radius = 0.5 * (hi.radius + hj.radius);
                cs.dt = step_dt;
                cs.want_energy = want_energy;
                cs.reference_mass = PC[k].reference_mass;
                cs.gravity_magnitude = gravity_magnitude_;
                if (JC) cs.jkr = JC + k;
                const contact::ContactOutput o = kDist ? contact::evaluate_contact_distance_fast(pp, cs, hist[k])
                                                       : contact::evaluate_contact(pp, cs, hist[k]);
                out[k].f = o.force_i;
                out[k].ti = o.torque_i;
                out[k].tj = o.torque_j;
                aux[k].normal = cs.normal;
                aux[k].overlap = cs.overlap;
                aux[k].fn = o.normal_force;
                live[k] = 1;
                et.elastic += o.elastic_energy;
                et.damping += o.damping_dissipated;
                et.friction += o.friction_dissipated;
                et.rolling += o.rolling_dissipated;
                et.adhesion += o.adhesion_dissipated;
                if (cs.overlap > lim * std::min(hi.radius, hj.radius) && my_bad < 0) my_bad = k;
            }
            if (wcoff[i] != wcoff[i + 1]) {
                try {
                    sphere_wall_contacts(i, want_energy, et);
                } catch (const std::exception& e) {
#pragma omp critical
                    if (wall_error.empty()) wall_error = e.what();
                }
            }
        }
        far_touch += my_far_touch;
        if (my_bad >= 0) {
#pragma omp critical
            if (bad_pair < 0 || my_bad < bad_pair) bad_pair = my_bad;
        }
        const double t1 = prof ? now_s() : 0.0;
#pragma omp barrier
        if (bad_pair < 0 && wall_error.empty()) {
            const WallContactSlot* const slots = ws_.data();
#pragma omp for schedule(static) nowait
            for (int i = 0; i < n; ++i) {
                Vec3 f{}, t{};
                const int k1 = off[i + 1];
                for (int k = off[i]; k < k1; ++k) {
                    f += out[k].f;
                    t += out[k].ti;
                }
                const int q1 = roff[i + 1];
                for (int q = roff[i]; q < q1; ++q) {
                    const int k = rpair[q];
                    f -= out[k].f;
                    t += out[k].tj;
                }
                if (has_far) {  // far pairs: the row's sum (forces on i), then those where i is j
                    f += ffar[i];
                    const int r1 = froff[i + 1];
                    for (int q = froff[i]; q < r1; ++q) f -= pf[q];  // in i order (the reverse list's)
                }
                const int s1 = wsoff[i + 1];
                for (int s = wsoff[i]; s < s1 && slots[s].active; ++s) {  // active slots come first, in contact order
                    f += slots[s].force_on_sphere;
                    t += slots[s].torque_on_sphere;
                }
                force[i] = f;
                torque[i] = t;
                if (!integrate) continue;
                kick_one(i, f, t, h_kick, cw);
                drift_and_diagnose(i, true, diag, have_build, max_d2, ke, pe, bad);
            }
        }
        if (prof) {
            t_pairs = t1 - t0;
            t_gather = now_s() - t1;
        }
    }
    const double t_serial = profile_stages ? now_s() : 0.0;
    if (profile_stages) {
        stage_times.pairs += t_pairs;
        stage_times.gather_integrate += t_gather;
    }
    struct SerialTimer {
        Engine& e;
        double t0;
        ~SerialTimer() { if (e.profile_stages) e.stage_times.serial += now_s() - t0; }
    } serial_timer{*this, t_serial};
    if (bad_pair >= 0) {
        const int j = nl_j_[bad_pair];
        const int i = static_cast<int>(std::upper_bound(nl_offset_.begin(), nl_offset_.end(), bad_pair) - nl_offset_.begin()) - 1;
        throw PhysicsError("overlap of spheres " + std::to_string(i) + " and " + std::to_string(j) + " is " +
                           std::to_string(pair_aux_[bad_pair].overlap / std::min(radius[i], radius[j])) +
                           " of the smaller radius (limit max_overlap_fraction = " + std::to_string(max_overlap_fraction) +
                           ") at " + fmt_step(steps_done, time) + ": time step too large or impact too fast for this stiffness");
    }
    if (!wall_error.empty()) throw PhysicsError(wall_error);
    finish_pass(et, far_touch, want_energy, integrate, diag, cw, max_d2, ke, pe, bad);
}

// The serial end of a force pass (scalar or vectorised): far-list renewal, wall resultants, the energy books.
void Engine::finish_pass(const EnergyTally& et, long far_touch, bool want_energy, bool integrate, bool diag, double cw,
                         const Top2& max_d2, double ke, double pe, int bad) {
    if (far_touch > 0) {  // a far pair touched (rounding at the skin bound): it goes to the near list
        far_touch_ += far_touch;
        need_rebuild_ = true;
    }
    // wall resultants (serial, fixed order: slots are stored by sphere). The moment on the wall is minus the
    // contact's moment on the sphere: the force at the contact point and the pure couple the sphere gets
    // beside its friction moment, i.e. the rolling resistance's M_r = torque_on_sphere - (p - x_i) x F with
    // p - x_i = -(r - overlap) n (a shaft's drive feels the rolling couples of what rolls on it)
    for (Wall& w : walls) { w.force = {}; w.torque = {}; }
    const int n_sph = static_cast<int>(pos.size());
    for (int i = 0; i < n_sph && !ws_offset_.empty(); ++i) {
        for (int s = ws_offset_[i]; s < ws_offset_[i + 1]; ++s) {
            const WallContactSlot& sl = ws_[s];
            if (!sl.active) continue;
            Wall& w = walls[sl.wall];
            w.force -= sl.force_on_sphere;
            const Vec3 couple = sl.torque_on_sphere + (radius[i] - sl.overlap) * cross(sl.normal, sl.force_on_sphere);
            w.torque -= cross(sl.point - (w.surface_rotating ? w.surface_center : w.motion.center + w.displacement),
                              sl.force_on_sphere) + couple;
        }
    }
    // pair and wall sums apart, then added (as the pass has always booked them)
    const double el = et.elastic + et.wall_elastic, dd = et.damping + et.wall_damping;
    const double fd = et.friction + et.wall_friction, rd = et.rolling + et.wall_rolling;
    if (want_energy) energy.elastic = el;
    energy.damping_dissipated += dd;
    energy.friction_dissipated += fd;
    energy.rolling_dissipated += rd;
    energy.adhesion_dissipated += et.adhesion;
    energy.wall_work += et.wall_work;
    last_step_external_work_ = std::fabs(et.wall_work);
    forces_valid_ = true;
    if (integrate) {
        energy.constraint_work += cw;
        last_step_external_work_ += std::fabs(cw);
        max_displacement2_ = max_d2.a;
        second_displacement2_ = max_d2.b;
        if (diag) {
            energy.kinetic = ke;
            energy.potential = pe;
            nonfinite_sphere_ = bad;
        }
    }
}

// ---------------------------------------------------------------- the vectorised pass
// force_pass_impl with the sphere-sphere contacts on SIMD lanes (simd_contacts.hpp). Per thread the same
// spheres as the scalar loop (its static schedule), in blocks of consecutive spheres: the block's entries
// are tested on the lanes (narrow phase), the evaluated ones compacted into slots and their law evaluated
// on the lanes, grouped by material pair; then, sphere by sphere in the scalar loop's order, the energies
// of its pairs are booked and its wall contacts evaluated (so every energy sum has the scalar loop's order),
// and after the barrier the same fixed-order gather reads the pair forces through the slots.

// The last vectorised pass's outputs into the per-entry arrays of the scalar pass (before a scalar pass
// after a vectorised one): out/aux by entry, "live" = evaluated. The histories are shared (nl_hist_).
void Engine::materialize_outputs() {
    if (!slot_state_) return;
    const size_t m = nl_j_.size();
    for (size_t k = 0; k < m; ++k) {
        const int32_t s = slot_cur_[k];
        pair_out_[k] = PairOut{slot_f_[s], slot_ti_[s], slot_tj_[s]};
        pair_aux_[k] = PairAux{slot_normal_[s], slot_overlap_[s], slot_fn_[s]};
        pair_live_[k] = s != 0 ? 1 : 0;
    }
    slot_state_ = false;
}

namespace {
constexpr uint64_t kKeyMask = 0xffffffffu;
inline int key_k(uint64_t key) { return static_cast<int>(key & kKeyMask); }
}  // namespace

void Engine::VecScratch::reserve(size_t n) {
    if (keys.size() >= n) return;
    for (std::vector<uint64_t>* v : {&keys, &touch, &gap, &grouped}) v->resize(n);
    for (std::vector<double>* v : {&el, &dd, &fd, &rd, &ad}) v->resize(n);
    group_of.resize(n);
}

void Engine::VecScratch::wall_reserve(size_t n) {
    if (wcap >= n) return;
    wcap = std::max(n, 2 * wcap);
    ws.assign(kWallCols * wcap, 0.0);
    wjkr.resize(wcap);
}

// One wall slot's law inputs (state and history) into lane job nj's column entries.
void Engine::vec_wall_job(VecScratch& sc, int i, WallContactSlot& sl, const contact::PairParams& pp, bool want_energy,
                          size_t nj, VecScratch::WallJob& job) const {
    contact::ContactState cs;
    wall_state(i, sl, pp, want_energy, cs, job.vw);
    // column by column (a pointer stepped by the column length: no staging array)
    const size_t c = sc.wcap;
    double* w = sc.ws.data() + nj;
    auto put = [&w, c](double v) {
        *w = v;
        w += c;
    };
    put(cs.normal.x); put(cs.normal.y); put(cs.normal.z); put(cs.overlap);
    put(cs.rel_velocity.x); put(cs.rel_velocity.y); put(cs.rel_velocity.z);
    put(cs.omega_i.x); put(cs.omega_i.y); put(cs.omega_i.z); put(cs.omega_j.x); put(cs.omega_j.y); put(cs.omega_j.z);
    put(cs.lever_i); put(cs.lever_j); put(cs.effective_radius); put(cs.effective_mass);
    put(cs.inv_inertia_i); put(cs.inv_inertia_j); put(cs.rolling_inertia); put(cs.mean_radius); put(cs.reference_mass);
    const ContactHistory& h = sl.history;
    put(h.tangential_force.x); put(h.tangential_force.y); put(h.tangential_force.z);
    put(h.rolling_torque.x); put(h.rolling_torque.y); put(h.rolling_torque.z);
    const uint64_t fl = h.flags;
    std::memcpy(w, &fl, sizeof fl);  // column 28
    w[c] = static_cast<double>(h.jkr_root);
    sc.ws[45 * c + nj] = h.tangential_stiffness_prev;
    if (cs.jkr) sc.wjkr[nj] = *cs.jkr;
    else job.type = -1 - job.type;  // no JKR constants (a different batch from one with them)
}

// The wall contacts of spheres [i0, i1) for the vectorised pass: each sphere's slots (the scalar geometry,
// wall_slots), then the contact laws on the lanes (simd::evaluate_soa, one call per run of jobs of one
// material pair), the slots' outputs written. A sphere whose geometry fails (PhysicsError) keeps its slots
// and has no jobs; the first error is kept.
void Engine::vec_walls(VecScratch& sc, int i0, int i1, bool want_energy, std::string& wall_error) {
    sc.wjobs.clear();
    const int* const wcoff = wc_offset_.data();
    const int nm = pairs.size();
    // at most one job a slot: the columns are sized once (they are not grown while filled)
    sc.wall_reserve(static_cast<size_t>(ws_offset_[i1] - ws_offset_[i0]) + 1);
    size_t nj = 0;
    for (int i = i0; i < i1; ++i) {
        if (wcoff[i] == wcoff[i + 1]) continue;
        int na = 0;
        try {
            na = wall_slots(i);
        } catch (const std::exception& ex) {
            if (wall_error.empty()) wall_error = ex.what();
            continue;
        }
        const int s0 = ws_offset_[i];
        for (int a = 0; a < na; ++a) {
            WallContactSlot& sl = ws_[s0 + a];
            const Wall& w = walls[sl.wall];
            const contact::PairParams& pp = pairs.get(material[i], w.material);
            VecScratch::WallJob job{i, s0 + a, material[i] * nm + w.material, false, Vec3{}, 0.0, 0};
            if (!(sl.overlap > 0.0) && contact::is_distance_model(pp.adhesion.model)) {
                job.gap = true;
                job.el = wall_gap(i, sl, pp, want_energy);
                job.vw = wall_velocity_at(w, sl.point);
                sc.wjobs.push_back(job);
                continue;
            }
            vec_wall_job(sc, i, sl, pp, want_energy, nj, job);
            sc.wjobs.push_back(job);
            ++nj;
        }
    }
    vec_wall_laws(sc, want_energy);
    vec_wall_outputs(sc);
}

// The laws of the block's lane jobs: runs of consecutive jobs of one material pair.
void Engine::vec_wall_laws(VecScratch& sc, bool want_energy) {
    const int nm = pairs.size();
    simd::LawUniform u;
    u.dt = dt;
    u.gravity_magnitude = gravity_magnitude_;
    u.want_energy = want_energy;
    size_t b = 0;  // lane-job index
    for (size_t q = 0; q < sc.wjobs.size();) {
        if (sc.wjobs[q].gap) {
            ++q;
            continue;
        }
        const int type = sc.wjobs[q].type;
        size_t q1 = q, n = 0;
        while (q1 < sc.wjobs.size() && (sc.wjobs[q1].gap || sc.wjobs[q1].type == type)) {
            if (!sc.wjobs[q1].gap) ++n;
            ++q1;
        }
        const int tp = type >= 0 ? type : -1 - type;
        u.pp = &pairs.get(tp / nm, tp % nm);
        double* f[kWallCols];
        for (size_t k = 0; k < kWallCols; ++k) f[k] = sc.col(k) + b;
        simd::StateSoA S{f[0], f[1], f[2], f[3], f[4], f[5], f[6], f[7], f[8], f[9], f[10], f[11], f[12], f[13],
                         f[14], f[15], f[16], f[17], f[18], f[19], f[20], f[21],
                         type >= 0 ? sc.wjkr.data() + b : nullptr};
        simd::HistSoA H{f[22], f[23], f[24], f[25], f[26], f[27], reinterpret_cast<uint64_t*>(f[28]), f[29], f[45]};
        simd::OutSoA O{f[30], f[31], f[32], f[33], f[34], f[35], f[36], f[37], f[38], f[39], f[40], f[41], f[42],
                       f[43], f[44]};
        simd::evaluate_soa(u, n, S, H, H, O);
        b += n;
        q = q1;
    }
}

// The lane jobs' outputs and histories into their slots.
void Engine::vec_wall_outputs(VecScratch& sc) {
    const size_t c = sc.wcap;
    size_t b = 0;
    for (VecScratch::WallJob& job : sc.wjobs) {
        if (job.gap) continue;
        const double* const w = sc.ws.data() + b;
        WallContactSlot& sl = ws_[job.slot];
        sl.normal_force = w[39 * c];
        sl.force_on_sphere = Vec3{w[30 * c], w[31 * c], w[32 * c]};
        sl.torque_on_sphere = Vec3{w[33 * c], w[34 * c], w[35 * c]};
        ContactHistory& h = sl.history;
        h.tangential_force = Vec3{w[22 * c], w[23 * c], w[24 * c]};
        h.rolling_torque = Vec3{w[25 * c], w[26 * c], w[27 * c]};
        uint64_t fl;
        std::memcpy(&fl, &w[28 * c], sizeof fl);
        h.flags = static_cast<unsigned>(fl);
        h.jkr_root = static_cast<float>(w[29 * c]);
        h.tangential_stiffness_prev = w[45 * c];
        job.lane = b;
        ++b;
    }
}

// The wall energies of jobs [j, ...) up to the first of another sphere than i when i >= 0, else all (j advanced
// past them), in contact order, as sphere_wall_contacts books them.
void Engine::vec_wall_energies(const VecScratch& sc, size_t& j, int i, EnergyTally& t) const {
    const size_t nj = sc.wjobs.size();
    const double* const el = sc.col(40);
    const double* const dd = sc.col(41);
    const double* const fd = sc.col(42);
    const double* const rd = sc.col(43);
    const double* const ad = sc.col(44);
    for (; j < nj && (i < 0 || sc.wjobs[j].sphere == i); ++j) {
        const VecScratch::WallJob& job = sc.wjobs[j];
        const WallContactSlot& sl = ws_[job.slot];
        if (job.gap) {
            t.wall_elastic += job.el;
            t.wall_work += dot(sl.force_on_sphere, job.vw) * dt;
            continue;
        }
        const size_t b = job.lane;
        t.wall_elastic += el[b];
        t.wall_damping += dd[b];
        t.adhesion += ad[b];
        t.wall_friction += fd[b];
        t.wall_rolling += rd[b];
        t.wall_work += dot(sl.force_on_sphere, job.vw) * dt;
    }
}

// Evaluated entries that the lanes do not take, through the scalar law (evaluate_contact, or the engine's
// distance fast path), exactly as force_pass_impl builds their state.
void Engine::vec_scalar_group(VecScratch& sc, const uint64_t* keys, size_t n, int32_t slot0, int32_t first_slot,
                              bool want_energy, bool distance_fast, long& bad) {
    const contact::PairParams* const table = pairs.data();
    const int nmat = pairs.size();
    const SphereHot* const H = hot_.data();
    const contact::JkrConstants* const JC = jkr_const_.empty() ? nullptr : jkr_const_.data();
    for (size_t b = 0; b < n; ++b) {
        const int k = key_k(keys[b]);
        const int i = static_cast<int>(nl_ij_[k] & kKeyMask), j = static_cast<int>(nl_ij_[k] >> 32);
        const Vec3 d = pos[i] - pos[j];
        const double dist2 = norm2(d);
        const SphereHot& hi = H[i];
        const SphereHot& hj = H[j];
        const double rs = hi.radius + hj.radius;
        const double dist = std::sqrt(dist2);
        const contact::PairParams& pp = table[hi.material * nmat + hj.material];
        contact::ContactState cs;
        cs.normal = (1.0 / dist) * d;
        cs.overlap = rs - dist;
        cs.lever_i = hi.radius - 0.5 * cs.overlap;
        cs.lever_j = hj.radius - 0.5 * cs.overlap;
        const Vec3 ci = vel[i] + cross(angvel[i], (-cs.lever_i) * cs.normal);
        const Vec3 cj = vel[j] + cross(angvel[j], cs.lever_j * cs.normal);
        cs.rel_velocity = ci - cj;
        cs.omega_i = angvel[i];
        cs.omega_j = angvel[j];
        cs.effective_radius = pair_const_[k].radius;
        cs.effective_mass = pair_const_[k].mass;
        cs.inv_inertia_i = hi.inv_inertia;
        cs.inv_inertia_j = hj.inv_inertia;
        cs.rolling_inertia = pp.rolling.model != contact::RollingModel::None ? hi.roll2 * hj.roll2 / (hi.roll2 + hj.roll2) : 0.0;
        cs.mean_radius = 0.5 * (hi.radius + hj.radius);
        cs.dt = dt;
        cs.want_energy = want_energy;
        cs.reference_mass = pair_const_[k].reference_mass;
        cs.gravity_magnitude = gravity_magnitude_;
        if (JC) cs.jkr = JC + k;
        ContactHistory& h = nl_hist_[k];
        const contact::ContactOutput o =
            distance_fast ? contact::evaluate_contact_distance_fast(pp, cs, h) : contact::evaluate_contact(pp, cs, h);
        const int32_t s = first_slot + static_cast<int32_t>(b);
        slot_f_[s] = o.force_i;
        slot_ti_[s] = o.torque_i;
        slot_tj_[s] = o.torque_j;
        slot_normal_[s] = cs.normal;
        slot_overlap_[s] = cs.overlap;
        slot_fn_[s] = o.normal_force;
        const size_t e = static_cast<size_t>(s - slot0);
        sc.el[e] = o.elastic_energy;
        sc.dd[e] = o.damping_dissipated;
        sc.fd[e] = o.friction_dissipated;
        sc.rd[e] = o.rolling_dissipated;
        sc.ad[e] = o.adhesion_dissipated;
        if (cs.overlap > max_overlap_fraction * std::min(hi.radius, hj.radius) && (bad < 0 || k < bad)) bad = k;
    }
}

// One block of spheres [i0, i1): narrow phase, law, then per sphere its pair energies and wall contacts.
// Returns the lowest entry whose overlap exceeds the limit, or -1.
long Engine::vec_block(VecScratch& sc, int i0, int i1, bool want_energy, bool with_attached, EnergyTally& t,
                       std::string& wall_error, double* wall_time) {
    const int* const off = nl_offset_.data();
    const size_t k0 = static_cast<size_t>(off[i0]), k1 = static_cast<size_t>(off[i1]);
    const int32_t slot0 = static_cast<int32_t>(k0 + 1);
    const size_t L = simd::lanes();
    sc.reserve(k1 - k0 + L + 1);
    std::fill(slot_cur_.begin() + static_cast<long>(k0), slot_cur_.begin() + static_cast<long>(k1), 0);
    long bad = -1;
    size_t ne = 0;
    const int T = static_cast<int>(type_pair_.size());
    const bool kdist = any_far_;
    const bool jkr = any_jkr_type_;
    simd::LawUniform u;
    u.dt = dt;
    u.gravity_magnitude = gravity_magnitude_;
    u.want_energy = want_energy;
    const double lim = max_overlap_fraction;
    const simd::BlockEnergy E{sc.el.data(), sc.dd.data(), sc.fd.data(), sc.rd.data(), sc.ad.data()};
    const int nm = pairs.size();
    bool contiguous = false;  // slot = slot0 + position in keys (one group in key order)
    bool law_clock = false;
    if (k1 > k0 && T > 0) {
        const simd::LawKind k_0 = type_kind_[0];
        const bool single = T == 1 && k_0 != simd::LawKind::Scalar && (k_0 != simd::LawKind::Distance || kdist);
        const bool split = single && k_0 == simd::LawKind::Distance;
        size_t ngap = 0;
        const double tn = wall_time ? now_s() : 0.0;
        ne = simd::narrow(pass_, k0, k1, with_attached, sc.keys.data(), split, sc.touch.data(), sc.gap.data(), &ngap);
        if (wall_time) {
            const double t2 = now_s();
            stage_times.narrow += t2 - tn;
            stage_times.law -= t2;  // (the law's clock runs until the groups are done)
            law_clock = true;
        }
        if (jkr) std::fill(sc.ad.begin(), sc.ad.begin() + static_cast<long>(ne), 0.0);
        if (single) {
            u.pp = &pairs.get(type_pair_[0] / nm, type_pair_[0] % nm);
            if (split) {
                const size_t nt = ne - ngap;
                const long b0 = simd::law_pairs(u, k_0, false, pass_, sc.touch.data(), nt, slot0, E, lim);
                const simd::BlockEnergy Eg{E.el + nt, E.dd + nt, E.fd + nt, E.rd + nt, E.ad + nt};
                simd::law_pairs(u, k_0, true, pass_, sc.gap.data(), ngap, slot0 + static_cast<int32_t>(nt), Eg, lim);
                for (size_t b = 0; b < nt; ++b) slot_cur_[key_k(sc.touch[b])] = slot0 + static_cast<int32_t>(b);
                for (size_t b = 0; b < ngap; ++b) slot_cur_[key_k(sc.gap[b])] = slot0 + static_cast<int32_t>(nt + b);
                bad = b0;
            } else {
                bad = simd::law_pairs(u, k_0, false, pass_, sc.keys.data(), ne, slot0, E, lim);
                if (jkr)  // (else written in the energy walk below)
                    for (size_t b = 0; b < ne; ++b) slot_cur_[key_k(sc.keys[b])] = slot0 + static_cast<int32_t>(b);
                contiguous = true;
            }
        } else {
            // groups 3 t + {0: the lanes, 1: distance across the gap (near_gap_pair), 2: the scalar law}
            const int G = 3 * T;
            sc.count.assign(G + 1, 0);
            for (size_t b = 0; b < ne; ++b) {
                const int k = key_k(sc.keys[b]);
                const int ty = nl_type_[k];
                const simd::LawKind kd = type_kind_[ty];
                int g = 3 * ty + (kd == simd::LawKind::Scalar ? 2 : 0);
                if (kd == simd::LawKind::Distance) {
                    const int i = static_cast<int>(nl_ij_[k] & kKeyMask), j = static_cast<int>(nl_ij_[k] >> 32);
                    const double dist = std::sqrt(norm2(pos[i] - pos[j]));
                    const double rs = hot_[i].radius + hot_[j].radius;
                    if (!(rs - dist > 0.0)) g = 3 * ty + (kdist ? 1 : 2);
                }
                sc.group_of[b] = g;
                ++sc.count[g + 1];
            }
            for (int g = 0; g < G; ++g) sc.count[g + 1] += sc.count[g];
            sc.fill.assign(sc.count.begin(), sc.count.end() - 1);
            for (size_t b = 0; b < ne; ++b) sc.grouped[sc.fill[sc.group_of[b]]++] = sc.keys[b];
            for (int g = 0; g < G; ++g) {
                const size_t g0 = static_cast<size_t>(sc.count[g]), gn = static_cast<size_t>(sc.count[g + 1]) - g0;
                if (gn == 0) continue;
                const int ty = g / 3, part = g % 3;
                u.pp = &pairs.get(type_pair_[ty] / nm, type_pair_[ty] % nm);
                const int32_t s0 = slot0 + static_cast<int32_t>(g0);
                const simd::BlockEnergy Eg{E.el + g0, E.dd + g0, E.fd + g0, E.rd + g0, E.ad + g0};
                long gb = -1;
                if (part == 2) vec_scalar_group(sc, sc.grouped.data() + g0, gn, slot0, s0, want_energy, kdist, gb);
                else gb = simd::law_pairs(u, type_kind_[ty], part == 1, pass_, sc.grouped.data() + g0, gn, s0, Eg, lim);
                if (gb >= 0 && (bad < 0 || gb < bad)) bad = gb;
                for (size_t b = 0; b < gn; ++b) slot_cur_[key_k(sc.grouped[g0 + b])] = s0 + static_cast<int32_t>(b);
            }
        }
    }
    // the energies in the scalar loop's order: per sphere its pairs' (entry order), then its wall contacts'.
    // Only the adhesion energy (JKR) is summed by pairs and walls into one total: without JKR pairs the pair
    // sums come first and the walls after, which changes no sum.
    const double tw = wall_time ? now_s() : 0.0;
    if (law_clock) stage_times.law += tw;
    vec_walls(sc, i0, i1, want_energy, wall_error);
    if (wall_time) *wall_time += now_s() - tw;
    size_t wj = 0;  // the block's wall jobs, sphere by sphere
    size_t b = 0;
    if (contiguous && !jkr) {
        // one group in key order (slot = slot0 + position): per sphere its run of slots, and the pair energies
        // in key order, in one walk
        size_t q = 0;
        for (int i = i0; i < i1; ++i) {
            const int kend = off[i + 1];
            const size_t first = q;
            for (; q < ne && key_k(sc.keys[q]) < kend; ++q) {
                slot_cur_[key_k(sc.keys[q])] = slot0 + static_cast<int32_t>(q);
                t.elastic += sc.el[q];
                t.damping += sc.dd[q];
                t.friction += sc.fd[q];
                t.rolling += sc.rd[q];
            }
            row_first_[i] = slot0 + static_cast<int32_t>(first);
            row_count_[i] = static_cast<int32_t>(q - first);
        }
        vec_wall_energies(sc, wj, -1, t);
        return bad;
    }
    // each sphere's evaluated row entries: a contiguous run of slots when the slots follow the keys
    for (int i = i0, q = 0; i < i1; ++i) {
        const int kend = off[i + 1], first = q;
        while (q < static_cast<int>(ne) && key_k(sc.keys[q]) < kend) ++q;
        row_first_[i] = slot0 + first;
        row_count_[i] = contiguous ? q - first : -1;
    }
    if (jkr) {
        for (int i = i0; i < i1; ++i) {
            const int kend = off[i + 1];
            for (; b < ne && key_k(sc.keys[b]) < kend; ++b) {
                const size_t e = static_cast<size_t>(slot_cur_[key_k(sc.keys[b])] - slot0);
                t.elastic += sc.el[e];
                t.damping += sc.dd[e];
                t.friction += sc.fd[e];
                t.rolling += sc.rd[e];
                t.adhesion += sc.ad[e];
            }
            vec_wall_energies(sc, wj, i, t);
        }
        return bad;
    }
    if (contiguous) {
        for (; b < ne; ++b) {
            t.elastic += sc.el[b];
            t.damping += sc.dd[b];
            t.friction += sc.fd[b];
            t.rolling += sc.rd[b];
        }
    } else {
        for (; b < ne; ++b) {
            const size_t e = static_cast<size_t>(slot_cur_[key_k(sc.keys[b])] - slot0);
            t.elastic += sc.el[e];
            t.damping += sc.dd[e];
            t.friction += sc.fd[e];
            t.rolling += sc.rd[e];
        }
    }
    vec_wall_energies(sc, wj, -1, t);
    return bad;
}

void Engine::force_pass_vec(bool integrate, double h_kick, bool diag, bool want_energy) {
    const int n = static_cast<int>(pos.size());
    const size_t m = nl_j_.size();
    // the last pass's slots: which entries were evaluated (their histories are cleared when they leave)
    if (slot_state_) {
        slot_prev_.swap(slot_cur_);
    } else {  // after a rebuild or a scalar pass: its "live" flags
        slot_prev_.resize(m);
        attached_in_list_ = false;
        for (size_t k = 0; k < m; ++k) {
            slot_prev_[k] = pair_live_[k] ? 1 : 0;
            attached_in_list_ = attached_in_list_ || (nl_hist_[k].flags & contact::kAdhesionAttached) != 0u;
        }
    }
    slot_cur_.resize(m);
    sph_.resize(static_cast<size_t>(simd::kSphStride) * n + 4);
    for (std::vector<Vec3>* v : {&slot_f_, &slot_ti_, &slot_tj_, &slot_normal_}) {
        v->resize(m + 1);
        (*v)[0] = Vec3{0.0, 0.0, 0.0};
    }
    for (std::vector<double>* v : {&slot_overlap_, &slot_fn_}) {
        v->resize(m + 1);
        (*v)[0] = 0.0;
    }
    gravity_magnitude_ = norm(gravity) > 0.0 ? norm(gravity) : 9.81;  // constant adhesion in a zero-g scene
    pass_.sph = sph_.data();
    pass_.ij = nl_ij_.data();
    pass_.cut2 = any_adhesive_type_ ? nl_cut2_.data() : nullptr;
    row_first_.resize(n);
    row_count_.resize(n);
    if (diag) {
        ke_term_.resize(n);
        pe_term_.resize(n);
    }
    scratch_.resize(static_cast<size_t>(std::max(threads, 1)));
    pass_.pc = reinterpret_cast<const double*>(pair_const_.data());
    pass_.jkr = jkr_const_.empty() ? nullptr : jkr_const_.data();
    pass_.hist = nl_hist_.data();
    pass_.slot_prev = slot_prev_.data();
    pass_.f = slot_f_.data();
    pass_.ti = slot_ti_.data();
    pass_.tj = slot_tj_.data();
    pass_.normal = slot_normal_.data();
    pass_.overlap = slot_overlap_.data();
    pass_.fn = slot_fn_.data();
    const int* const off = nl_offset_.data();
    const int* const roff = rev_offset_.data();
    const int* const rpair = rev_pair_.data();
    const int* const wsoff = ws_offset_.data();
    const int32_t* const sl = slot_cur_.data();
    const Vec3* const SF = slot_f_.data();
    const Vec3* const STI = slot_ti_.data();
    const Vec3* const STJ = slot_tj_.data();
    const bool have_build = pos_at_build_.size() == pos.size();
    const bool with_attached = any_jkr_type_ || attached_in_list_;
    EnergyTally et;
    double ke = 0, pe = 0, cw = 0;
    Top2 max_d2;
    int bad = -1;
    long bad_pair = -1;
    std::string wall_error;
    const bool has_far = any_far_ && !far_j_.empty();
    const Vec3* const ffar = far_force_.data();
    const int* const froff = far_rev_offset_.data();
    const Vec3* const pf = far_pair_force_.data();
    long far_touch = 0;
    if (has_far) far_soa_.resize(5 * static_cast<size_t>(n));
    constexpr int kBlockSpheres = 64, kBlockEntries = 384;
    double* const sph = sph_.data();
    const SphereHot* const H = hot_.data();
    double t_pairs = 0.0, t_walls = 0.0, t_gather = 0.0, t_fused = 0.0;  // thread 0 (profile_stages)
#pragma omp parallel num_threads(threads) reduction(+ : et, ke, pe, cw, far_touch) reduction(max : bad) reduction(top2 : max_d2)
    {
#ifdef _OPENMP
        const bool prof = profile_stages && omp_get_thread_num() == 0;
#else
        const bool prof = profile_stages;
#endif
        const double t0 = prof ? now_s() : 0.0;
        // the packed sphere rows the lanes read (then the implicit barrier)
#pragma omp for schedule(static)
        for (int i = 0; i < n; ++i) {
            double* r = sph + static_cast<size_t>(simd::kSphStride) * i;
            r[0] = pos[i].x; r[1] = pos[i].y; r[2] = pos[i].z; r[3] = H[i].radius;
            r[4] = vel[i].x; r[5] = vel[i].y; r[6] = vel[i].z; r[7] = H[i].inv_inertia;
            r[8] = angvel[i].x; r[9] = angvel[i].y; r[10] = angvel[i].z; r[11] = H[i].roll2;
        }
        long my_far_touch = 0;
        if (has_far) {
            my_far_touch = far_phase(want_energy, et.elastic);  // (orphaned worksharing loops, out of line)
#pragma omp barrier
            // (every row's far forces are in before any sphere is gathered in the sweep below)
        }
        // this thread's spheres: those of the scalar loop's static schedule
        int lo = n, hi = 0;
#pragma omp for schedule(static) nowait
        for (int i = 0; i < n; ++i) {
            lo = std::min(lo, i);
            hi = i + 1;
        }
        long my_bad = -1;
        std::string my_wall_error;
#ifdef _OPENMP
        VecScratch& sc = scratch_[static_cast<size_t>(omp_get_thread_num())];
#else
        VecScratch& sc = scratch_[0];
#endif
        // The sweep: block by block, the pairs and walls, then every sphere of the block whose contacts are now
        // all evaluated is gathered and advanced at once (its reverse pairs come from rows i < it: done, on this
        // thread, unless a row of an earlier thread's spheres refers to it; those wait for the barrier). The
        // lanes read the packed rows (a snapshot), so advancing a sphere early changes no later pair.
        std::vector<int>& deferred = sc.deferred;
        deferred.clear();
        sc.cw_terms.clear();
        const WallContactSlot* const slots = ws_.data();
        const int* const fro = first_rev_owner_.data();
        const simd::AdvanceArrays adv{force.data(), torque.data(), pos.data(), vel.data(), angvel.data(),
                                      reinterpret_cast<double*>(orientation.data()), inv_mass.data(), inv_inertia.data(),
                                      have_build ? pos_at_build_.data() : nullptr, gravity, h_kick, dt};
        double d2buf[kBlockSpheres];
        auto gather_one = [&](int i) {
            Vec3 f{}, t{};
            // the row's pairs in entry order; entries not evaluated hold zero, and adding +0 to a sum that
            // started at +0 changes no bit (such a sum is never -0), so only the evaluated ones are read
            const int32_t rc = row_count_[i];
            if (rc >= 0) {
                const int32_t r0 = row_first_[i], r1 = r0 + rc;
                for (int32_t s = r0; s < r1; ++s) {
                    f += SF[s];
                    t += STI[s];
                }
            } else {
                const int k1 = off[i + 1];
                for (int k = off[i]; k < k1; ++k) {
                    const int32_t s = sl[k];
                    f += SF[s];
                    t += STI[s];
                }
            }
            const int q1 = roff[i + 1];
            for (int q = roff[i]; q < q1; ++q) {
                const int32_t s = sl[rpair[q]];
                f -= SF[s];
                t += STJ[s];
            }
            if (has_far) {  // far pairs: the row's sum (forces on i), then those where i is j
                f += ffar[i];
                const int r1 = froff[i + 1];
                for (int q = froff[i]; q < r1; ++q) f -= pf[q];  // in i order (the reverse list's)
            }
            const int s1 = wsoff[i + 1];
            for (int s = wsoff[i]; s < s1 && slots[s].active; ++s) {  // active slots come first, in contact order
                f += slots[s].force_on_sphere;
                t += slots[s].torque_on_sphere;
            }
            force[i] = f;
            torque[i] = t;
        };
        auto advance_one = [&](int i) {
            if (!integrate) return;
            kick_terms(i, force[i], torque[i], h_kick, sc.cw_terms);
            drift_terms(i, diag, have_build, max_d2, bad);
        };
        // kick and drift of the gathered spheres [a, b): on the lanes (runs without blocked DOFs), except on
        // diagnostic steps (their per-sphere terms and checks stay in drift_terms)
        auto advance_run = [&](int a, int b) {
            if (!integrate) return;
            if (diag) {
                for (int i = a; i < b; ++i) advance_one(i);
                return;
            }
            for (int i = a; i < b;) {
                if (blocked[i] != 0u) {
                    advance_one(i++);
                    continue;
                }
                int e = i + 1;
                while (e < b && blocked[e] == 0u) ++e;
                simd::advance(adv, static_cast<size_t>(i), static_cast<size_t>(e - i), d2buf);
                if (have_build)
                    for (int q = 0; q < e - i; ++q) top2_add(max_d2, d2buf[q]);
                i = e;
            }
        };
        for (int i0 = lo; i0 < hi;) {
            int i1 = i0 + 1;
            while (i1 < hi && i1 - i0 < kBlockSpheres && off[i1 + 1] - off[i0] <= kBlockEntries) ++i1;
            const long b = vec_block(sc, i0, i1, want_energy, with_attached, et, my_wall_error, prof ? &t_walls : nullptr);
            if (b >= 0 && my_bad < 0) my_bad = b;
            if (my_bad < 0 && my_wall_error.empty()) {
                const double tg = prof ? now_s() : 0.0;
                int run = i0;  // the gathered spheres since the last deferred one
                for (int i = i0; i < i1; ++i) {
                    if (fro[i] >= lo) {
                        gather_one(i);
                        continue;
                    }
                    advance_run(run, i);
                    run = i + 1;
                    deferred.push_back(i);
                }
                advance_run(run, i1);
                if (prof) t_fused += now_s() - tg;
            }
            i0 = i1;
        }
        far_touch += my_far_touch;
        if (my_bad >= 0) {
#pragma omp critical
            if (bad_pair < 0 || my_bad < bad_pair) bad_pair = my_bad;
        }
        if (!my_wall_error.empty()) {
#pragma omp critical
            if (wall_error.empty()) wall_error = my_wall_error;
        }
        const double t1 = prof ? now_s() : 0.0;
#pragma omp barrier
        if (bad_pair < 0 && wall_error.empty()) {
            for (int i : deferred) {
                gather_one(i);
                advance_one(i);
            }
            if (integrate) {
                // the sums of the scalar loop, in its order (its spheres in index order): the constraint work of
                // the blocked spheres, then (diagnostic steps) kinetic and potential energy
                if (!sc.cw_terms.empty()) {
                    std::stable_sort(sc.cw_terms.begin(), sc.cw_terms.end(),
                                     [](const std::pair<int, double>& x, const std::pair<int, double>& y) { return x.first < y.first; });
                    for (const std::pair<int, double>& ct : sc.cw_terms) cw -= ct.second;
                }
                if (diag)
                    for (int i = lo; i < hi; ++i) {
                        ke += ke_term_[i];
                        pe -= pe_term_[i];
                    }
            }
        }
        if (prof) {
            t_pairs = t1 - t0;
            t_gather = now_s() - t1;
        }
    }
    slot_state_ = true;
    const double t_serial = profile_stages ? now_s() : 0.0;
    if (profile_stages) {
        stage_times.pairs += t_pairs - t_walls - t_fused;
        stage_times.walls += t_walls;
        stage_times.gather_integrate += t_gather + t_fused;
    }
    struct SerialTimer {
        Engine& e;
        double t0;
        ~SerialTimer() { if (e.profile_stages) e.stage_times.serial += now_s() - t0; }
    } serial_timer{*this, t_serial};
    if (bad_pair >= 0) {
        const int k = static_cast<int>(bad_pair);
        const int j = nl_j_[k];
        const int i = static_cast<int>(std::upper_bound(nl_offset_.begin(), nl_offset_.end(), k) - nl_offset_.begin()) - 1;
        const double ov = hot_[i].radius + hot_[j].radius - std::sqrt(norm2(pos[i] - pos[j]));  // as the pass had it
        throw PhysicsError("overlap of spheres " + std::to_string(i) + " and " + std::to_string(j) + " is " +
                           std::to_string(ov / std::min(radius[i], radius[j])) +
                           " of the smaller radius (limit max_overlap_fraction = " + std::to_string(max_overlap_fraction) +
                           ") at " + fmt_step(steps_done, time) + ": time step too large or impact too fast for this stiffness");
    }
    if (!wall_error.empty()) throw PhysicsError(wall_error);
    finish_pass(et, far_touch, want_energy, integrate, diag, cw, max_d2, ke, pe, bad);
}

// ---------------------------------------------------------------- integration

double Engine::potential_energy() const {
    double pe = 0.0;
    for (size_t i = 0; i < pos.size(); ++i) pe -= mass[i] * dot(gravity, pos[i]);
    return pe;
}

// One pass over the spheres: kick (h_kick), optionally drift, and the per-step diagnostics.
void Engine::kick_drift(double h_kick, bool drift, bool diagnostics) {
    const int n = static_cast<int>(pos.size());
    double ke = 0.0, pe = 0.0, cw = 0.0;
    Top2 max_d2;
    int bad = -1;
    const bool have_build = pos_at_build_.size() == pos.size();
#pragma omp parallel for num_threads(threads) schedule(static) reduction(+ : ke, pe, cw) reduction(max : bad) reduction(top2 : max_d2)
    for (int i = 0; i < n; ++i) {
        kick_one(i, force[i], torque[i], h_kick, cw);
        drift_and_diagnose(i, drift, diagnostics, have_build, max_d2, ke, pe, bad);
    }
    energy.constraint_work += cw;
    last_step_external_work_ += std::fabs(cw);
    max_displacement2_ = max_d2.a;
    second_displacement2_ = max_d2.b;
    if (diagnostics) {
        energy.kinetic = ke;
        energy.potential = pe;
        nonfinite_sphere_ = bad;
    }
}

void Engine::check_state(const char* where) {
    if (nonfinite_sphere_ >= 0)
        throw PhysicsError(std::string("non-finite position or velocity of sphere ") + std::to_string(nonfinite_sphere_) +
                           " after " + where + " at " + fmt_step(steps_done, time) +
                           ": the simulation diverged (time step too large?)");
    // what the kinetic energy may be at most: initial + external work - potential - (negative) stored
    // energy; an adhesive potential is negative near contact and can feed the kinetic energy
    const double available = energy.initial_total + energy.wall_work + energy.constraint_work - energy.potential -
                             std::min(energy.elastic, 0.0);
    // the books are sampled at slightly different instants (leapfrog: kinetic at the half step), so allow
    // 1e-3 of the energies in play on top of the floor; a real runaway outgrows both
    const double in_play = energy.kinetic + std::fabs(energy.elastic) + std::fabs(energy.wall_work) +
                           std::fabs(energy.constraint_work) + std::fabs(energy.potential - initial_potential_) +
                           std::fabs(energy.initial_total - initial_potential_);
    // the external work is booked with start-of-step forces: allow one step of it as timing slack
    const double slack = energy_floor_ + 1e-3 * in_play + 2.0 * last_step_external_work_;
    if (energy.kinetic > energy_runaway_factor * std::max(available, 0.0) + slack) {
        std::ostringstream os;
        os << "energy runaway at " << fmt_step(steps_done, time) << ": kinetic energy " << energy.kinetic
           << " J exceeds " << energy_runaway_factor << " x the energy available (" << available
           << " J: initial + work of walls and constraints - potential - adhesive potential); the time step is too large or a contact is unstable";
        throw PhysicsError(os.str());
    }
}

void Engine::refresh_contacts() {
    if (!validated_) validate();
    update_walls(time);
    need_rebuild_ = true;
    compute_forces();
}

// the wear of every mesh whose update falls on this step (counted from step 0, so a restart keeps the phase)
void Engine::wear_due(long step_number) {
    for (Wall& w : walls)
        if (w.wear_form != WearForm::Off && step_number % w.wear_interval == 0) apply_wear(w);
}

void Engine::step(long nsteps) {
    if (nsteps < 0) throw std::invalid_argument("number of steps must be >= 0");
    if (!validated_) validate();
    if (!energy_initialised_) {
        update_walls(time);
        compute_forces();
        double ke = 0.0;
        for (size_t i = 0; i < pos.size(); ++i) ke += 0.5 * mass[i] * norm2(vel[i]) + 0.5 / inv_inertia[i] * norm2(angvel[i]);
        energy.kinetic = ke;
        energy.potential = potential_energy();
        energy.initial_total = ke + energy.potential + energy.elastic;
        initial_potential_ = energy.potential;
        energy_initialised_ = true;
    }
    // A restored checkpoint with valid forces (velocity Verlet): its build is replayed now, not at the step's
    // end, so that the wall slots hold the saved evaluation when the first step books the wall loads and the
    // wear from them (the lists are the same either way: the replay starts from the saved build).
    if (forces_valid_ && !pending_build_pos_.empty()) {
        update_walls(time);
        rebuild();
    }
    for (long s = 0; s < nsteps; ++s) {
        // energy sums and the NaN/runaway checks every kDiagnosticInterval steps and on the last step
        const bool diag = ((steps_done + 1) % kDiagnosticInterval == 0) || s + 1 == nsteps;
        if (integrator == Integrator::Leapfrog) {
            if (!forces_valid_) {
                update_walls(time);
                force_pass(true, dt, diag, diag);
            } else {
                kick_drift(dt, true, diag);
            }
            if (any_drive_) advance_drives(dt);
            for (Wall& w : walls) { w.force_impulse += dt * w.force; w.torque_impulse += dt * w.torque; }
            if (wall_loads_on_ || any_wear_) accumulate_wall_loads(dt);
            if (any_wear_) wear_due(steps_done + 1);
            time += dt;
            forces_valid_ = false;
        } else {
            if (!forces_valid_) {
                update_walls(time);
                compute_forces();
            }
            kick_drift(0.5 * dt, true, false);
            if (any_drive_) advance_drives(dt);
            for (Wall& w : walls) { w.force_impulse += dt * w.force; w.torque_impulse += dt * w.torque; }
            if (wall_loads_on_ || any_wear_) accumulate_wall_loads(dt);
            if (any_wear_) wear_due(steps_done + 1);  // before the end-of-step forces, which see the new shape
            time += dt;
            update_walls(time);
            compute_forces(diag);
            kick_drift(0.5 * dt, false, diag);
        }
        ++steps_done;
        if (diag) check_state(integrator == Integrator::Leapfrog ? "leapfrog step" : "velocity-Verlet step");
    }
    update_walls(time);  // report walls at the same time as the spheres (idempotent for the next step)
}

// ---------------------------------------------------------------- spatial re-ordering

namespace {
// the 21 low bits of x spread to every third bit (Morton / Z-order)
inline uint64_t spread3(uint64_t x) {
    x &= 0x1fffffULL;
    x = (x | x << 32) & 0x1f00000000ffffULL;
    x = (x | x << 16) & 0x1f0000ff0000ffULL;
    x = (x | x << 8) & 0x100f00f00f00f00fULL;
    x = (x | x << 4) & 0x10c30c30c30c30c3ULL;
    x = (x | x << 2) & 0x1249249249249249ULL;
    return x;
}
// rows `order` (old indices, increasing) of a per-sphere array of n rows; other sizes are left alone
template <class T>
void select_rows(std::vector<T>& v, const std::vector<int>& order, int n) {
    if (static_cast<int>(v.size()) != n) return;
    std::vector<T> w(order.size());
    for (size_t q = 0; q < order.size(); ++q) w[q] = v[order[q]];
    v.swap(w);
}
}  // namespace

std::vector<int> Engine::spatial_sort() {
    const int n = static_cast<int>(pos.size());
    std::vector<int> order(n);
    for (int i = 0; i < n; ++i) order[i] = i;
    if (n < 2) return order;
    // Morton key of the sphere's cell (the neighbour grid's cell size)
    Vec3 lo = pos[0];
    for (const Vec3& x : pos) lo = Vec3{std::min(lo.x, x.x), std::min(lo.y, x.y), std::min(lo.z, x.z)};
    const double cell = std::max(2.0 * max_radius() + std::max(skin, 0.0) + max_gap_, 1e-12);
    std::vector<uint64_t> key(n);
    for (int i = 0; i < n; ++i) {
        const uint64_t cx = static_cast<uint64_t>((pos[i].x - lo.x) / cell), cy = static_cast<uint64_t>((pos[i].y - lo.y) / cell),
                       cz = static_cast<uint64_t>((pos[i].z - lo.z) / cell);
        key[i] = spread3(cx) | spread3(cy) << 1 | spread3(cz) << 2;
    }
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return key[a] < key[b]; });
    std::vector<int> new_of(n);
    for (int q = 0; q < n; ++q) new_of[order[q]] = q;
    // histories to carry: sphere pairs and wall slots, renumbered, matched again after the next build (histories
    // still pending from a restored checkpoint are renumbered too)
    for (PendingPair& pp : pending_pairs_)
        if (pp.i >= 0 && pp.i < n && pp.j >= 0 && pp.j < n) {
            pp.i = new_of[pp.i];
            pp.j = new_of[pp.j];
        }
    for (PendingWall& pw : pending_walls_)
        if (pw.sphere >= 0 && pw.sphere < n) pw.sphere = new_of[pw.sphere];
    renumber_spheres(order, new_of);
    return order;
}

std::vector<int> Engine::remove_spheres(const std::vector<unsigned char>& remove) {
    const int n = static_cast<int>(pos.size());
    if (static_cast<int>(remove.size()) != n) throw std::invalid_argument("remove_spheres: one flag per sphere");
    std::vector<int> new_of(n, -1), order;
    order.reserve(n);
    for (int i = 0; i < n; ++i)
        if (!remove[i]) {
            new_of[i] = static_cast<int>(order.size());
            order.push_back(i);
        }
    if (static_cast<int>(order.size()) == n) return new_of;
    if (energy_initialised_)
        for (int i = 0; i < n; ++i)
            if (remove[i])
                energy.initial_total -= 0.5 * mass[i] * norm2(vel[i]) +
                                        0.5 * 0.4 * mass[i] * radius[i] * radius[i] * norm2(angvel[i]) -
                                        mass[i] * dot(gravity, pos[i]);
    // histories between kept spheres, renumbered (pending ones from a restored checkpoint too)
    std::vector<PendingPair> pp_keep;
    for (const PendingPair& pp : pending_pairs_)
        if (pp.i >= 0 && pp.i < n && pp.j >= 0 && pp.j < n && new_of[pp.i] >= 0 && new_of[pp.j] >= 0)
            pp_keep.push_back({new_of[pp.i], new_of[pp.j], pp.h});
    std::vector<PendingWall> pw_keep;
    for (const PendingWall& pw : pending_walls_)
        if (pw.sphere >= 0 && pw.sphere < n && new_of[pw.sphere] >= 0) pw_keep.push_back({new_of[pw.sphere], pw.s});
    pending_pairs_.swap(pp_keep);
    pending_walls_.swap(pw_keep);
    renumber_spheres(order, new_of);
    forces_valid_ = false;
    validated_ = false;
    return new_of;
}

// The common part of spatial_sort and remove_spheres: the histories of the live pairs and wall contacts between
// kept spheres queued in the new numbering (matched again by the next build), every per-sphere array reduced to
// the rows `order` (old indices in their new order), and the lists and slots dropped for a rebuild.
// new_of[old] = new index, -1 for a sphere that is gone.
void Engine::renumber_spheres(const std::vector<int>& order, const std::vector<int>& new_of) {
    const int n = static_cast<int>(new_of.size());
    materialize_outputs();
    if (static_cast<int>(nl_offset_.size()) == n + 1)
        for (int i = 0; i < n; ++i)
            for (int k = nl_offset_[i]; k < nl_offset_[i + 1]; ++k) {
                const ContactHistory& h = nl_hist_[k];
                if (new_of[i] < 0 || new_of[nl_j_[k]] < 0) continue;
                if (h.flags == 0u && norm2(h.tangential_force) == 0.0 && norm2(h.rolling_torque) == 0.0 && h.jkr_root == 0.0f &&
                    h.tangential_stiffness_prev == 0.0)
                    continue;
                pending_pairs_.push_back({new_of[i], new_of[nl_j_[k]], h});
            }
    if (static_cast<int>(ws_offset_.size()) == n + 1)
        for (int i = 0; i < n; ++i)
            if (new_of[i] >= 0)
                for (int q = ws_offset_[i]; q < ws_offset_[i + 1]; ++q)
                    if (ws_[q].active) pending_walls_.push_back({new_of[i], ws_[q]});
    for (std::vector<Vec3>* v : {&pos, &vel, &angvel, &force, &torque}) select_rows(*v, order, n);
    select_rows(orientation, order, n);
    for (std::vector<double>* v : {&radius, &mass, &inv_mass, &inv_inertia}) select_rows(*v, order, n);
    select_rows(material, order, n);
    select_rows(blocked, order, n);
    if (static_cast<int>(pending_build_pos_.size()) == n) select_rows(pending_build_pos_, order, n);
    // the lists and slots are rebuilt in the new numbering (nothing carried over by index)
    nl_offset_.clear();
    nl_j_.clear();
    nl_hist_.clear();
    ws_offset_.clear();
    ws_.clear();
    far_offset_.clear();
    far_j_.clear();
    pos_at_build_.clear();
    slot_state_ = false;
    need_rebuild_ = true;
    hot_dirty_ = true;
    wall_const_dirty_ = true;
    pair_const_dirty_ = true;
}

// ---------------------------------------------------------------- export

std::vector<Engine::PairView> Engine::sphere_contacts() const {
    std::vector<PairView> out;
    const int n = static_cast<int>(pos.size());
    if (static_cast<int>(nl_offset_.size()) != n + 1) return out;
    const bool far = static_cast<int>(far_offset_.size()) == n + 1 && far_aux_.size() == far_j_.size();
    for (int i = 0; i < n; ++i) {
        // near entries and the far entries (as of the last energy pass), merged by j
        int q = far ? far_offset_[i] : 0;
        const int q1 = far ? far_offset_[i + 1] : 0;
        auto far_until = [&](int jmax) {
            for (; q < q1 && far_j_[q] < jmax; ++q) {
                const FarAux& a = far_aux_[q];
                if (a.fn != 0.0) out.push_back({i, far_j_[q], a.normal, a.overlap, a.fn, a.fn * a.normal, ContactHistory{}});
            }
        };
        for (int k = nl_offset_[i]; k < nl_offset_[i + 1]; ++k) {
            far_until(nl_j_[k]);
            // the last pass's record: per entry (scalar pass) or by slot (vectorised pass)
            PairAux a;
            Vec3 f;
            ContactHistory h;
            if (slot_state_) {
                const int32_t s = slot_cur_[k];
                a = PairAux{slot_normal_[s], slot_overlap_[s], slot_fn_[s]};
                f = slot_f_[s];
            } else {
                a = pair_aux_[k];
                f = pair_out_[k].f;
            }
            h = nl_hist_[k];
            // touching, or an adhesive pair acting across a gap (JKR neck in tension, adhesive distance)
            if (a.overlap > 0.0 || norm2(f) > 0.0 || (h.flags & contact::kAdhesionAttached))
                out.push_back({i, nl_j_[k], a.normal, a.overlap, a.fn, f, h});
        }
        far_until(n);
    }
    return out;
}

std::vector<std::pair<int, WallContactSlot>> Engine::wall_contacts() const {
    std::vector<std::pair<int, WallContactSlot>> out;
    const int n = static_cast<int>(pos.size());
    if (static_cast<int>(ws_offset_.size()) != n + 1) return out;
    for (int i = 0; i < n; ++i)
        for (int s = ws_offset_[i]; s < ws_offset_[i + 1]; ++s)
            if (ws_[s].active) out.emplace_back(i, ws_[s]);
    return out;
}

}  // namespace yadeext::engine
