// Boost.Python bindings of the native engine. Arrays cross as NumPy float64/int arrays (copies);
// the time loop (Engine::step) runs with the GIL released. The model families are exported from the
// registry (yadeext/registry.hpp), and a pair's contact parameters cross as a PairSpec with named fields.
// restore_wall_slots takes 15 arrays (+ the engine): above Boost.Python's default limit of 15 arguments
#define BOOST_PYTHON_MAX_ARITY 16
#include <boost/python.hpp>
#include <boost/python/numpy.hpp>

#include <cmath>
#include <string>
#include <vector>

#include "yadeext/contact/restitution.hpp"
#include "yadeext/engine/engine.hpp"
#include "yadeext/registry.hpp"
#include "yadeext/util/crmath.hpp"

namespace bp = boost::python;
namespace np = boost::python::numpy;
using yadeext::Vec3;
using yadeext::engine::Engine;

namespace {

PyObject* g_physics_error = nullptr;

void translate_physics(const yadeext::engine::PhysicsError& e) { PyErr_SetString(g_physics_error, e.what()); }
void translate_invalid(const std::invalid_argument& e) { PyErr_SetString(PyExc_ValueError, e.what()); }
// bad ids are bad input like any other: ValueError, as docs/python_api.md promises
void translate_range(const std::out_of_range& e) { PyErr_SetString(PyExc_ValueError, e.what()); }

np::ndarray as_f64(const bp::object& o) {
    return np::from_object(o, np::dtype::get_builtin<double>(), np::ndarray::CARRAY);
}
np::ndarray as_i64(const bp::object& o) {
    return np::from_object(o, np::dtype::get_builtin<long>(), np::ndarray::CARRAY);
}

Vec3 vec3(const bp::object& o) {
    np::ndarray a = as_f64(o);
    if (a.get_nd() != 1 || a.shape(0) != 3) throw std::invalid_argument("expected a 3-vector");
    const double* p = reinterpret_cast<const double*>(a.get_data());
    return {p[0], p[1], p[2]};
}

std::vector<Vec3> vec3_rows(const bp::object& o, const char* what) {
    np::ndarray a = as_f64(o);
    if (a.get_nd() != 2 || a.shape(1) != 3) throw std::invalid_argument(std::string(what) + " must have shape (N, 3)");
    const double* p = reinterpret_cast<const double*>(a.get_data());
    std::vector<Vec3> out(a.shape(0));
    for (size_t i = 0; i < out.size(); ++i) out[i] = {p[3 * i], p[3 * i + 1], p[3 * i + 2]};
    return out;
}

std::vector<double> f64_vec(const bp::object& o, size_t n, const char* what) {
    np::ndarray a = as_f64(o);
    if (a.get_nd() != 1 || static_cast<size_t>(a.shape(0)) != n)
        throw std::invalid_argument(std::string(what) + " must have " + std::to_string(n) + " entries");
    const double* p = reinterpret_cast<const double*>(a.get_data());
    return std::vector<double>(p, p + n);
}

np::ndarray rows_out(const std::vector<Vec3>& v) {
    np::ndarray a = np::zeros(bp::make_tuple(v.size(), 3), np::dtype::get_builtin<double>());
    double* p = reinterpret_cast<double*>(a.get_data());
    for (size_t i = 0; i < v.size(); ++i) { p[3 * i] = v[i].x; p[3 * i + 1] = v[i].y; p[3 * i + 2] = v[i].z; }
    return a;
}

template <class T>
np::ndarray vec_out(const std::vector<T>& v) {
    np::ndarray a = np::zeros(bp::make_tuple(v.size()), np::dtype::get_builtin<T>());
    T* p = reinterpret_cast<T*>(a.get_data());
    for (size_t i = 0; i < v.size(); ++i) p[i] = v[i];
    return a;
}

np::ndarray vec3_out(const Vec3& v) {
    np::ndarray a = np::zeros(bp::make_tuple(3), np::dtype::get_builtin<double>());
    double* p = reinterpret_cast<double*>(a.get_data());
    p[0] = v.x; p[1] = v.y; p[2] = v.z;
    return a;
}

// ---- engine wrappers
int add_material(Engine& e, const std::string& name, double rho, double E, double nu) {
    yadeext::contact::Material m;
    m.name = name; m.density = rho; m.young_modulus = E; m.poisson_ratio = nu;
    return e.add_material(m);
}

void set_pair(Engine& e, int a, int b, const yadeext::contact::PairSpec& s) {
    e.pairs.set_pair(a, b, s);
    e.pairs_changed();
}

// ---- the registry: model names <-> enum values, the parameters each model reads
namespace reg = yadeext::contact::registry;

template <class Table>
bp::list family_list(const Table& table) {
    bp::list out;
    for (const auto& m : table) {
        bp::dict d;
        d["name"] = std::string(m.name);
        d["value"] = static_cast<int>(m.value);
        bp::list params;
        for (const auto& p : m.parameters)
            if (!p.empty()) params.append(std::string(p));
        d["parameters"] = params;
        d["summary"] = std::string(m.summary);
        out.append(d);
    }
    return out;
}

bp::dict model_registry() {
    bp::dict d;
    d["rolling"] = family_list(reg::kRollingModels);
    d["adhesion"] = family_list(reg::kAdhesionModels);
    d["jkr_break"] = family_list(reg::kJkrBreaks);
    d["tangential"] = family_list(reg::kTangentialModels);
    bp::list damping = family_list(reg::kDampingModels);
    for (size_t k = 0; k < std::size(reg::kDampingModels); ++k) {
        bp::dict m = bp::extract<bp::dict>(damping[k]);
        m["clips_attraction"] = reg::kDampingModels[k].clips_attraction;
        m["yade_style"] = reg::kDampingModels[k].yade_style;
    }
    d["damping"] = damping;
    d["integrator"] = family_list(yadeext::registry::kIntegrators);
    return d;
}

template <class Table>
auto value_of(const Table& table, const std::string& name, const char* family) {
    std::string names;
    for (const auto& m : table) {
        if (m.name == name) return m.value;
        names += (names.empty() ? "'" : ", '") + std::string(m.name) + "'";
    }
    throw std::invalid_argument(std::string(family) + " = '" + name + "'; registered: " + names);
}

template <class Table, class Enum>
std::string name_of(const Table& table, Enum value, const char* family) {
    return std::string(reg::entry_of(table, value, family).name);
}

// a damping model's factor c / sqrt(S m*) for restitution e, through its registry entry
double registry_damping_factor(const std::string& model, double e) {
    return reg::damping(value_of(reg::kDampingModels, model, "damping_model")).factor(e);
}

// ---- PairSpec / AdhesionParams: named fields; the model fields take and give registry names
using yadeext::contact::AdhesionParams;
using yadeext::contact::PairSpec;

std::string spec_rolling(const PairSpec& s) { return name_of(reg::kRollingModels, s.rolling_model, "rolling_model"); }
void set_spec_rolling(PairSpec& s, const std::string& n) { s.rolling_model = value_of(reg::kRollingModels, n, "rolling_model"); }
std::string spec_damping(const PairSpec& s) { return name_of(reg::kDampingModels, s.damping_model, "damping_model"); }
void set_spec_damping(PairSpec& s, const std::string& n) { s.damping_model = value_of(reg::kDampingModels, n, "damping_model"); }
std::string spec_tangential(const PairSpec& s) { return name_of(reg::kTangentialModels, s.tangential_model, "tangential_model"); }
void set_spec_tangential(PairSpec& s, const std::string& n) {
    s.tangential_model = value_of(reg::kTangentialModels, n, "tangential_model");
}
std::string adhesion_model(const AdhesionParams& a) { return name_of(reg::kAdhesionModels, a.model, "adhesion model"); }
void set_adhesion_model(AdhesionParams& a, const std::string& n) { a.model = value_of(reg::kAdhesionModels, n, "adhesion model"); }
std::string adhesion_break(const AdhesionParams& a) { return name_of(reg::kJkrBreaks, a.break_control, "break_control"); }
void set_adhesion_break(AdhesionParams& a, const std::string& n) { a.break_control = value_of(reg::kJkrBreaks, n, "break_control"); }

double pair_damping_factor(Engine& e, int a, int b) { return e.pairs.get(a, b).normal_damping.factor; }
double pair_effective_modulus(Engine& e, int a, int b) { return e.pairs.get(a, b).hertz.effective_modulus; }
double pair_effective_shear_modulus(Engine& e, int a, int b) { return e.pairs.get(a, b).mindlin.effective_shear_modulus; }

int add_spheres(Engine& e, const bp::object& centers, const bp::object& radii, const bp::object& mats,
                const bp::object& vels, const bp::object& omegas) {
    const std::vector<Vec3> x = vec3_rows(centers, "centers");
    const std::vector<Vec3> v = vec3_rows(vels, "velocities");
    const std::vector<Vec3> w = vec3_rows(omegas, "angular_velocities");
    np::ndarray r = as_f64(radii);
    np::ndarray m = as_i64(mats);
    const size_t n = x.size();
    if (r.get_nd() != 1 || static_cast<size_t>(r.shape(0)) != n || m.get_nd() != 1 || static_cast<size_t>(m.shape(0)) != n ||
        v.size() != n || w.size() != n)
        throw std::invalid_argument("centers, radii, materials, velocities and angular_velocities must have the same length");
    const double* rp = reinterpret_cast<const double*>(r.get_data());
    const long* mp = reinterpret_cast<const long*>(m.get_data());
    int first = static_cast<int>(e.pos.size());
    for (size_t i = 0; i < n; ++i) e.add_sphere(x[i], rp[i], static_cast<int>(mp[i]), v[i], w[i]);
    return first;
}

int add_plane(Engine& e, const bp::object& p, const bp::object& n, int mat) { return e.add_plane(vec3(p), vec3(n), mat); }

int add_mesh(Engine& e, const bp::object& verts, const bp::object& tris, int mat) {
    const std::vector<Vec3> v = vec3_rows(verts, "vertices");
    np::ndarray t = as_i64(tris);
    if (t.get_nd() != 2 || t.shape(1) != 3) throw std::invalid_argument("triangles must have shape (T, 3)");
    const long* tp = reinterpret_cast<const long*>(t.get_data());
    std::vector<std::array<int, 3>> tr(t.shape(0));
    for (size_t k = 0; k < tr.size(); ++k) tr[k] = {int(tp[3 * k]), int(tp[3 * k + 1]), int(tp[3 * k + 2])};
    return e.add_mesh(v, tr, mat);
}

void set_translation(Engine& e, int w, const bp::object& v, double t0, double t1) { e.set_translation(w, vec3(v), t0, t1); }
void set_rotation(Engine& e, int w, const bp::object& c, const bp::object& a, double s, double t0, double t1) {
    e.set_rotation(w, vec3(c), vec3(a), s, t0, t1);
}
void set_surface_velocity(Engine& e, int w, const bp::object& v) { e.set_surface_velocity(w, vec3(v)); }
void set_surface_rotation(Engine& e, int w, const bp::object& c, const bp::object& a, double omega) {
    e.set_surface_rotation(w, vec3(c), vec3(a), omega);
}
void set_drive(Engine& e, int w, const bp::object& c, const bp::object& a, double inertia, double stall_torque,
               double no_load_speed, double initial_speed, double stall_fraction) {
    e.set_drive(w, vec3(c), vec3(a), inertia, stall_torque, no_load_speed, initial_speed, stall_fraction);
}
bp::dict drive_state(const Engine& e, int w) {
    const auto& m = e.walls.at(w).motion;
    if (!m.driven) throw std::invalid_argument("wall " + std::to_string(w) + " has no drive (set_drive)");
    bp::dict d;
    d["omega"] = m.omega; d["angle"] = m.drive_angle; d["load_torque"] = m.load_torque; d["stalled"] = m.stalled;
    d["motor_torque"] = m.omega > 0.0 ? m.stall_torque * (1.0 - m.omega / m.no_load_speed) : m.stall_torque;
    return d;
}
// per-triangle load integrals of wall w (Engine::set_wall_loads): dict of (T,) arrays, plus the time
bp::dict wall_loads(const Engine& e, int w) {
    const auto& L = e.walls.at(w).loads;
    std::vector<double> ni(L.size()), si(L.size()), ns(L.size()), sw(L.size()), ie(L.size());
    std::vector<long> im(L.size());
    for (size_t k = 0; k < L.size(); ++k) {
        ni[k] = L[k].normal_impulse; si[k] = L[k].shear_impulse; ns[k] = L[k].normal_sliding;
        sw[k] = L[k].shear_work; ie[k] = L[k].impact_energy; im[k] = L[k].impacts;
    }
    bp::dict d;
    d["normal_impulse_N_s"] = vec_out(ni); d["shear_impulse_N_s"] = vec_out(si); d["normal_sliding_N_m"] = vec_out(ns);
    d["shear_work_J"] = vec_out(sw); d["impact_energy_J"] = vec_out(ie); d["impacts"] = vec_out(im);
    d["time_s"] = e.wall_loads_time;
    return d;
}
bp::list drive_events(const Engine& e) {
    bp::list l;
    for (const auto& ev : e.drive_events) {
        bp::dict d;
        d["wall"] = ev.wall; d["time"] = ev.time; d["kind"] = ev.stall ? "stall" : "recover";
        d["omega"] = ev.omega; d["load_torque"] = ev.load_torque;
        l.append(d);
    }
    return l;
}
// --- checkpoint state of drives, wall loads and wear
void set_drive_events(Engine& e, const bp::object& walls, const bp::object& times, const bp::object& stall,
                      const bp::object& omega, const bp::object& load) {
    np::ndarray wa = as_i64(walls);
    const size_t n = wa.get_nd() == 1 ? static_cast<size_t>(wa.shape(0)) : 0;
    const long* wp = reinterpret_cast<const long*>(wa.get_data());
    const auto t = f64_vec(times, n, "drive event times"), st = f64_vec(stall, n, "drive event kinds");
    const auto om = f64_vec(omega, n, "drive event speeds"), lt = f64_vec(load, n, "drive event load torques");
    std::vector<Engine::DriveEvent> ev(n);
    for (size_t k = 0; k < n; ++k) {
        if (wp[k] < 0 || wp[k] >= static_cast<long>(e.walls.size())) throw std::out_of_range("drive event wall id out of range");
        ev[k] = {static_cast<int>(wp[k]), t[k], st[k] != 0.0, om[k], lt[k]};
    }
    e.drive_events = ev;
}
bp::tuple wall_build_state(const Engine& e, int w) {
    const auto& x = e.walls.at(w);
    return bp::make_tuple(x.angle_at_build, x.wear_shift_since_build);
}
void restore_wall_resultant(Engine& e, int w, const bp::object& f, const bp::object& t) {
    e.restore_wall_resultant(w, vec3(f), vec3(t));
}
void restore_triangle_loads(Engine& e, int w, const bp::object& ni, const bp::object& si, const bp::object& ns,
                            const bp::object& sw, const bp::object& ie, const bp::object& im) {
    auto& wall = e.walls.at(w);
    const size_t n = wall.type == yadeext::engine::Wall::Type::Mesh ? wall.triangles.size() : 1;
    const auto a = f64_vec(ni, n, "normal_impulse_N_s"), b = f64_vec(si, n, "shear_impulse_N_s");
    const auto c = f64_vec(ns, n, "normal_sliding_N_m"), d = f64_vec(sw, n, "shear_work_J");
    const auto g = f64_vec(ie, n, "impact_energy_J"), h = f64_vec(im, n, "impacts");
    wall.loads.assign(n, yadeext::engine::TriangleLoads{});
    for (size_t k = 0; k < n; ++k)
        wall.loads[k] = {a[k], b[k], c[k], d[k], g[k], static_cast<long>(h[k])};
}
void set_wear(Engine& e, int w, int form, double coefficient, long interval) {
    if (form < 0 || form > 2) throw std::invalid_argument("wear form must be 0 (off), 1 (EDEM) or 2 (Rocky)");
    e.set_wear(w, static_cast<yadeext::engine::WearForm>(form), coefficient, interval);
}
bp::dict wear_state(const Engine& e, int w) {
    const auto& x = e.walls.at(w);
    bp::dict d;
    d["form"] = static_cast<int>(x.wear_form);
    d["coefficient"] = x.wear_coefficient;
    d["interval_steps"] = x.wear_interval;
    d["volume_m3"] = vec_out(x.wear_volume);
    d["pending_m3"] = vec_out(x.wear_pending);
    d["reference_vertices"] = rows_out(x.vertices0);
    return d;
}
void restore_wear(Engine& e, int w, const bp::object& v0, const bp::object& vol, const bp::object& pend) {
    const auto& x = e.walls.at(w);
    e.restore_wear(w, vec3_rows(v0, "reference vertices"), f64_vec(vol, x.triangles.size(), "wear volume"),
                   f64_vec(pend, x.triangles.size(), "pending wear volume"));
}

void set_oscillation(Engine& e, int w, const bp::object& a, double f, double ph, double t0, double t1) {
    e.set_oscillation(w, vec3(a), f, ph, t0, t1);
}

void set_blocked(Engine& e, const bp::object& ids, unsigned mask) {
    np::ndarray a = as_i64(ids);
    const long* p = reinterpret_cast<const long*>(a.get_data());
    for (long k = 0; k < a.shape(0); ++k) e.set_blocked(static_cast<int>(p[k]), mask);
}

void step(Engine& e, long n) {
    PyThreadState* st = PyEval_SaveThread();
    try {
        e.step(n);
    } catch (...) {
        PyEval_RestoreThread(st);
        throw;
    }
    PyEval_RestoreThread(st);
}

void set_rows(std::vector<Vec3>& dst, const bp::object& o, const char* what) {
    std::vector<Vec3> v = vec3_rows(o, what);
    if (v.size() != dst.size()) throw std::invalid_argument(std::string(what) + " must have one row per sphere");
    dst = v;
}
void set_positions(Engine& e, const bp::object& o) { set_rows(e.pos, o, "positions"); e.mark_dirty(); }
void set_velocities(Engine& e, const bp::object& o) { set_rows(e.vel, o, "velocities"); e.mark_dirty(); }
void set_angular_velocities(Engine& e, const bp::object& o) { set_rows(e.angvel, o, "angular_velocities"); e.mark_dirty(); }

np::ndarray positions(const Engine& e) { return rows_out(e.pos); }
np::ndarray velocities(const Engine& e) { return rows_out(e.vel); }
np::ndarray angular_velocities(const Engine& e) { return rows_out(e.angvel); }
np::ndarray forces(const Engine& e) { return rows_out(e.force); }
np::ndarray torques(const Engine& e) { return rows_out(e.torque); }
np::ndarray radii(const Engine& e) { return vec_out(e.radius); }
np::ndarray masses(const Engine& e) { return vec_out(e.mass); }
np::ndarray materials(const Engine& e) { return vec_out(e.material); }
np::ndarray blocked_masks(const Engine& e) { return vec_out(e.blocked); }
np::ndarray orientations(const Engine& e) {
    np::ndarray a = np::zeros(bp::make_tuple(e.orientation.size(), 4), np::dtype::get_builtin<double>());
    double* p = reinterpret_cast<double*>(a.get_data());
    for (size_t i = 0; i < e.orientation.size(); ++i)
        for (int k = 0; k < 4; ++k) p[4 * i + k] = e.orientation[i][k];
    return a;
}
void set_orientations(Engine& e, const bp::object& o) {
    np::ndarray a = as_f64(o);
    if (a.get_nd() != 2 || a.shape(1) != 4 || static_cast<size_t>(a.shape(0)) != e.orientation.size())
        throw std::invalid_argument("orientations must have shape (N, 4)");
    const double* p = reinterpret_cast<const double*>(a.get_data());
    for (size_t i = 0; i < e.orientation.size(); ++i)
        for (int k = 0; k < 4; ++k) e.orientation[i][k] = p[4 * i + k];
}

bp::dict energy(const Engine& e) {
    bp::dict d;
    const auto& en = e.energy;
    d["kinetic"] = en.kinetic;
    d["potential"] = en.potential;
    d["elastic"] = en.elastic;
    d["damping_dissipated"] = en.damping_dissipated;
    d["friction_dissipated"] = en.friction_dissipated;
    d["rolling_dissipated"] = en.rolling_dissipated;
    d["adhesion_dissipated"] = en.adhesion_dissipated;
    d["wall_work"] = en.wall_work;
    d["constraint_work"] = en.constraint_work;
    d["initial_total"] = en.initial_total;
    d["balance_error"] = en.balance_error();
    return d;
}

void set_energy_state(Engine& e, const bp::dict& d) {
    yadeext::engine::EnergyTotals en = e.energy;
    en.damping_dissipated = bp::extract<double>(d["damping_dissipated"]);
    en.friction_dissipated = bp::extract<double>(d["friction_dissipated"]);
    en.rolling_dissipated = bp::extract<double>(d["rolling_dissipated"]);
    if (d.has_key("adhesion_dissipated")) en.adhesion_dissipated = bp::extract<double>(d["adhesion_dissipated"]);
    en.wall_work = bp::extract<double>(d["wall_work"]);
    en.constraint_work = bp::extract<double>(d["constraint_work"]);
    en.initial_total = bp::extract<double>(d["initial_total"]);
    en.kinetic = bp::extract<double>(d["kinetic"]);
    en.potential = bp::extract<double>(d["potential"]);
    en.elastic = bp::extract<double>(d["elastic"]);
    e.restore_energy(en);
}

void restore_forces(Engine& e, const bp::object& f, const bp::object& t, bool valid) {
    std::vector<Vec3> fv = vec3_rows(f, "forces"), tv = vec3_rows(t, "torques");
    if (fv.size() != e.pos.size() || tv.size() != e.pos.size())
        throw std::invalid_argument("forces and torques must have one row per sphere");
    e.restore_forces(fv, tv, valid);
}
bool forces_valid(const Engine& e) { return e.forces_valid(); }

bp::dict contacts(const Engine& e) {
    const auto pc = e.sphere_contacts();
    const auto wc = e.wall_contacts();
    const size_t n = pc.size() + wc.size();
    std::vector<long> ii(n), jj(n), sliding(n);
    std::vector<double> overlap(n), fn(n);
    std::vector<Vec3> normal(n), force(n), ft(n), mr(n), point(n);
    std::vector<long> flags(n);
    std::vector<double> jkr_root(n), kprev(n);
    size_t k = 0;
    for (const auto& c : pc) {
        ii[k] = c.i; jj[k] = c.j; normal[k] = c.normal; overlap[k] = c.overlap; fn[k] = c.normal_force;
        force[k] = c.force_on_i; ft[k] = c.history.tangential_force; mr[k] = c.history.rolling_torque;
        flags[k] = c.history.flags; sliding[k] = (c.history.flags & 1u) ? 1 : 0;
        jkr_root[k] = c.history.jkr_root; kprev[k] = c.history.tangential_stiffness_prev; ++k;
    }
    for (const auto& c : wc) {
        ii[k] = c.first; jj[k] = -1 - c.second.wall; normal[k] = c.second.normal; overlap[k] = c.second.overlap;
        fn[k] = c.second.normal_force; force[k] = c.second.force_on_sphere; ft[k] = c.second.history.tangential_force;
        mr[k] = c.second.history.rolling_torque; flags[k] = c.second.history.flags; point[k] = c.second.point;
        sliding[k] = (c.second.history.flags & 1u) ? 1 : 0;
        jkr_root[k] = c.second.history.jkr_root; kprev[k] = c.second.history.tangential_stiffness_prev; ++k;
    }
    bp::dict d;
    d["i"] = vec_out(ii); d["j"] = vec_out(jj); d["normal"] = rows_out(normal); d["overlap"] = vec_out(overlap);
    d["normal_force"] = vec_out(fn); d["force"] = rows_out(force); d["tangential_force"] = rows_out(ft);
    d["rolling_torque"] = rows_out(mr); d["flags"] = vec_out(flags); d["sliding"] = vec_out(sliding);
    d["wall_point"] = rows_out(point);
    d["jkr_root"] = vec_out(jkr_root);  // JKR warm start (history; a float widened to double)
    d["tangential_stiffness_prev"] = vec_out(kprev);  // N/m, mindlin_rescale history (0 under "mindlin")
    return d;
}

void restore_contacts(Engine& e, const bp::object& i, const bp::object& j, const bp::object& normal,
                      const bp::object& ft, const bp::object& mr, const bp::object& flags, const bp::object& jkr_root,
                      const bp::object& kprev) {
    np::ndarray ia = as_i64(i), ja = as_i64(j), fa = as_i64(flags);
    np::ndarray ra = np::from_object(jkr_root, np::dtype::get_builtin<double>(), np::ndarray::C_CONTIGUOUS);
    const auto kp = f64_vec(kprev, static_cast<size_t>(ia.shape(0)), "tangential_stiffness_prev");
    const std::vector<Vec3> nv = vec3_rows(normal, "normal"), fv = vec3_rows(ft, "tangential_force"),
                            mv = vec3_rows(mr, "rolling_torque");
    const long* ip = reinterpret_cast<const long*>(ia.get_data());
    const long* jp = reinterpret_cast<const long*>(ja.get_data());
    const long* fp = reinterpret_cast<const long*>(fa.get_data());
    const bool have_root = ra.get_nd() == 1 && static_cast<size_t>(ra.shape(0)) == nv.size();
    const double* rp = reinterpret_cast<const double*>(ra.get_data());
    for (size_t k = 0; k < nv.size(); ++k) {
        yadeext::contact::ContactHistory h;
        h.tangential_force = fv[k]; h.rolling_torque = mv[k]; h.flags = static_cast<unsigned>(fp[k]);
        h.jkr_root = have_root ? static_cast<float>(rp[k]) : 0.0f;
        h.tangential_stiffness_prev = kp[k];
        if (jp[k] >= 0) {
            e.restore_pair_history(static_cast<int>(ip[k]), static_cast<int>(jp[k]), h);
        } else {
            yadeext::engine::WallContactSlot s;
            s.wall = static_cast<int>(-1 - jp[k]); s.active = 1; s.normal = nv[k]; s.history = h;
            e.restore_wall_history(static_cast<int>(ip[k]), s);
        }
    }
    e.mark_dirty();
}

// The outputs of the last evaluation in each active wall slot (the rows of contacts()' wall contacts, in their
// order): a checkpoint restores them with the histories so that velocity Verlet's first step after a restart,
// which books the wall loads and the wear from the slots before it evaluates again, sees what it would have.
bp::dict wall_slot_outputs(const Engine& e) {
    const auto wc = e.wall_contacts();
    std::vector<long> tri(wc.size()), fresh(wc.size());
    std::vector<double> overlap(wc.size()), fn(wc.size());
    std::vector<Vec3> point(wc.size()), force(wc.size()), torque(wc.size());
    for (size_t k = 0; k < wc.size(); ++k) {
        const auto& sl = wc[k].second;
        tri[k] = sl.triangle; fresh[k] = sl.fresh; overlap[k] = sl.overlap; fn[k] = sl.normal_force;
        point[k] = sl.point; force[k] = sl.force_on_sphere; torque[k] = sl.torque_on_sphere;
    }
    bp::dict d;
    d["triangle"] = vec_out(tri); d["fresh"] = vec_out(fresh); d["overlap"] = vec_out(overlap);
    d["normal_force"] = vec_out(fn); d["point"] = rows_out(point); d["force"] = rows_out(force);
    d["torque"] = rows_out(torque);
    return d;
}
void restore_wall_slots(Engine& e, const bp::object& i, const bp::object& j, const bp::object& normal,
                        const bp::object& ft, const bp::object& mr, const bp::object& flags, const bp::object& jkr_root,
                        const bp::object& kprev, const bp::object& tri, const bp::object& fresh, const bp::object& point, const bp::object& overlap,
                        const bp::object& fn, const bp::object& force, const bp::object& torque) {
    np::ndarray ia = as_i64(i), ja = as_i64(j), fa = as_i64(flags), ta = as_i64(tri), sa = as_i64(fresh);
    const std::vector<Vec3> nv = vec3_rows(normal, "normal"), fv = vec3_rows(ft, "tangential_force"),
                            mv = vec3_rows(mr, "rolling_torque"), pv = vec3_rows(point, "wall_point"),
                            fo = vec3_rows(force, "force"), to = vec3_rows(torque, "torque");
    const size_t n = nv.size();
    const auto root = f64_vec(jkr_root, n, "jkr_root"), ov = f64_vec(overlap, n, "overlap"),
               nf = f64_vec(fn, n, "normal_force"), kp = f64_vec(kprev, n, "tangential_stiffness_prev");
    for (np::ndarray* a : {&ia, &ja, &fa, &ta, &sa})
        if (a->get_nd() != 1 || static_cast<size_t>(a->shape(0)) != n)
            throw std::invalid_argument("restore_wall_slots: every array needs one row per wall contact");
    if (fv.size() != n || mv.size() != n || pv.size() != n || fo.size() != n || to.size() != n)
        throw std::invalid_argument("restore_wall_slots: every array needs one row per wall contact");
    const long *ip = reinterpret_cast<const long*>(ia.get_data()), *jp = reinterpret_cast<const long*>(ja.get_data()),
               *fp = reinterpret_cast<const long*>(fa.get_data()), *tp = reinterpret_cast<const long*>(ta.get_data()),
               *sp = reinterpret_cast<const long*>(sa.get_data());
    for (size_t k = 0; k < n; ++k) {
        if (jp[k] >= 0) throw std::invalid_argument("restore_wall_slots: row " + std::to_string(k) + " is not a wall contact");
        yadeext::engine::WallContactSlot s;
        s.wall = static_cast<int>(-1 - jp[k]); s.active = 1; s.normal = nv[k];
        s.history.tangential_force = fv[k]; s.history.rolling_torque = mv[k];
        s.history.flags = static_cast<unsigned>(fp[k]); s.history.jkr_root = static_cast<float>(root[k]);
        s.history.tangential_stiffness_prev = kp[k];
        s.triangle = static_cast<int>(tp[k]); s.fresh = static_cast<int>(sp[k]); s.point = pv[k]; s.overlap = ov[k];
        s.normal_force = nf[k]; s.force_on_sphere = fo[k]; s.torque_on_sphere = to[k];
        e.restore_wall_history(static_cast<int>(ip[k]), s);
    }
    e.mark_dirty();
}

// the last neighbour build, for checkpoints (Engine::restore_build_state)
np::ndarray build_positions(const Engine& e) {
    return rows_out(e.build_current() ? e.build_positions() : std::vector<Vec3>{});  // stale: nothing to replay
}
void restore_build_state(Engine& e, double t, const bp::object& x) {
    const std::vector<Vec3> xv = vec3_rows(x, "build positions");
    if (xv.size() != e.pos.size()) throw std::invalid_argument("build positions must have one row per sphere");
    e.restore_build_state(t, xv);
}

np::ndarray wall_force(const Engine& e, int w) { return vec3_out(e.walls.at(w).force); }
np::ndarray wall_torque(const Engine& e, int w) { return vec3_out(e.walls.at(w).torque); }
bp::tuple wall_impulse(const Engine& e, int w) {
    const yadeext::engine::Wall& x = e.walls.at(w);
    return bp::make_tuple(vec3_out(x.force_impulse), vec3_out(x.torque_impulse));
}
void restore_wall_impulse(Engine& e, int w, const bp::object& f, const bp::object& t) {
    e.restore_wall_impulse(w, vec3(f), vec3(t));
}
np::ndarray wall_vertices(const Engine& e, int w) { return rows_out(e.walls.at(w).vertices); }
np::ndarray wall_triangles(const Engine& e, int w) {
    const auto& t = e.walls.at(w).triangles;
    np::ndarray a = np::zeros(bp::make_tuple(t.size(), 3), np::dtype::get_builtin<long>());
    long* p = reinterpret_cast<long*>(a.get_data());
    for (size_t k = 0; k < t.size(); ++k) for (int q = 0; q < 3; ++q) p[3 * k + q] = t[k][q];
    return a;
}
bool wall_is_plane(const Engine& e, int w) { return e.walls.at(w).type == yadeext::engine::Wall::Type::Plane; }
np::ndarray wall_plane_point(const Engine& e, int w) { return vec3_out(e.walls.at(w).point); }
np::ndarray wall_plane_normal(const Engine& e, int w) { return vec3_out(e.walls.at(w).normal); }
np::ndarray wall_displacement(const Engine& e, int w) { return vec3_out(e.walls.at(w).displacement); }
np::ndarray wall_velocity(const Engine& e, int w) { return vec3_out(e.walls.at(w).linear_velocity); }
double wall_angle(const Engine& e, int w) { return e.walls.at(w).angle; }
int wall_material(const Engine& e, int w) { return e.walls.at(w).material; }

np::ndarray get_gravity(const Engine& e) { return vec3_out(e.gravity); }
void set_gravity(Engine& e, const bp::object& g) { e.gravity = vec3(g); }
int get_integrator(const Engine& e) { return static_cast<int>(e.integrator); }
void set_integrator(Engine& e, int k) {
    // checked against the registry: a value with no entry is no integrator
    const auto v = static_cast<yadeext::engine::Integrator>(k);
    reg::entry_of(yadeext::registry::kIntegrators, v, "integrator");
    e.integrator = v;
}
int num_spheres(const Engine& e) { return static_cast<int>(e.pos.size()); }
int num_walls(const Engine& e) { return static_cast<int>(e.walls.size()); }

double pair_interaction_gap(Engine& e, int a, int b, double R) {
    const auto& p = e.pairs.get(a, b);
    return yadeext::contact::max_interaction_gap(p.adhesion, R, p.hertz.effective_modulus);
}

double edem_factor(double e) { return yadeext::contact::edem_damping_factor(e); }
double yade_factor(double e) { return yadeext::contact::yade_damping_factor(e); }
double exact_factor(double e) { return yadeext::contact::exact_damping_factor(e); }
double restitution_clipped(double f) { return yadeext::contact::hertz_restitution_clipped(f); }
// vectorised contact pass: the SIMD target chosen at run time (engine/simd_contacts.hpp)
std::string simd_target() { return yadeext::engine::simd::target(); }
bp::list simd_targets() { bp::list l; for (const std::string& t : yadeext::engine::simd::targets()) l.append(t); return l; }
bool set_simd_target(const std::string& t) { return yadeext::engine::simd::set_target(t); }
// per-stage wall-clock accounting of the force passes (Engine::profile_stages)
bp::dict stage_times(Engine& e, bool reset) {
    const auto& t = e.stage_times;
    bp::dict d;
    d["rebuild"] = t.rebuild; d["pairs"] = t.pairs; d["walls"] = t.walls; d["gather_integrate"] = t.gather_integrate;
    d["serial"] = t.serial; d["total"] = t.total; d["passes"] = t.passes; d["narrow"] = t.narrow; d["law"] = t.law;
    if (reset) e.stage_times = Engine::StageTimes{};
    return d;
}

// The normal force of an adhesion model for N pairs at once, from the same kernel the engine uses
// (contact/adhesion.hpp adhesive_normal): what the YADE extension (yadeext/yade/adhesion_extension.py)
// asks for every pair in range at each step. Per pair: R* [m], overlap [m] (> 0 in contact), the JKR
// "attached" flag (history, in) and m_ref [kg] (constant adhesion only). Returns new arrays (force,
// repulsive_force, adhesive_force, pulloff_force, damping_stiffness, released, touching, interacting,
// attached = the flag after this call); the inputs are not changed.
bp::dict adhesive_normal_batch(const AdhesionParams& p, double effective_modulus, const bp::object& R,
                               const bp::object& overlap, const bp::object& attached,
                               const bp::object& reference_mass, double gravity_magnitude) {
    if (!(effective_modulus > 0.0) || !std::isfinite(effective_modulus))
        throw std::invalid_argument("effective_modulus must be finite and > 0 Pa");
    np::ndarray r = as_f64(R), d = as_f64(overlap), m = as_f64(reference_mass), a = as_i64(attached);
    const auto n = static_cast<size_t>(r.shape(0));
    for (const np::ndarray* x : {&d, &m, &a})
        if (x->get_nd() != 1 || static_cast<size_t>(x->shape(0)) != n)
            throw std::invalid_argument("R, overlap, attached and reference_mass must be 1-d arrays of one length");
    if (r.get_nd() != 1) throw std::invalid_argument("R must be a 1-d array");
    const double* rp = reinterpret_cast<const double*>(r.get_data());
    const double* dp = reinterpret_cast<const double*>(d.get_data());
    const double* mp = reinterpret_cast<const double*>(m.get_data());
    const long* ap = reinterpret_cast<const long*>(a.get_data());
    std::vector<double> f(n), rep(n), adh(n), pull(n), damp(n), rel(n);
    std::vector<long> touching(n), interacting(n), att(n);
    yadeext::contact::HertzParams h;
    h.effective_modulus = effective_modulus;
    for (size_t k = 0; k < n; ++k) {
        if (!(rp[k] > 0.0) || !std::isfinite(rp[k]) || !std::isfinite(dp[k]))
            throw std::invalid_argument("R must be finite and > 0 m and overlap finite (pair " + std::to_string(k) + ")");
        bool at = ap[k] != 0;
        const auto res = yadeext::contact::adhesive_normal(p, h, rp[k], dp[k], mp[k], gravity_magnitude, at);
        f[k] = res.force; rep[k] = res.repulsive_force; adh[k] = res.adhesive_force; pull[k] = res.pulloff_force;
        damp[k] = res.damping_stiffness; rel[k] = res.released;
        touching[k] = res.touching; interacting[k] = res.interacting; att[k] = at;
    }
    bp::dict out;
    out["force"] = vec_out(f); out["repulsive_force"] = vec_out(rep); out["adhesive_force"] = vec_out(adh);
    out["pulloff_force"] = vec_out(pull); out["damping_stiffness"] = vec_out(damp); out["released"] = vec_out(rel);
    out["touching"] = vec_out(touching); out["interacting"] = vec_out(interacting); out["attached"] = vec_out(att);
    return out;
}

// Correctly rounded functions over flat float64 arrays (yadeext.core.crmath shapes them): the scene
// set-up's trigonometry and powers, the same bits on every machine.
np::ndarray cr_unary(const std::string& name, const bp::object& x) {
    const auto f = yadeext::crmath::unary(name.c_str());
    np::ndarray a = as_f64(x);
    if (a.get_nd() != 1) throw std::invalid_argument("crmath: expected a flat array");
    const size_t n = a.shape(0);
    const double* p = reinterpret_cast<const double*>(a.get_data());
    std::vector<double> out(n);
    for (size_t i = 0; i < n; ++i) out[i] = f(p[i]);
    return vec_out(out);
}

np::ndarray cr_binary(const std::string& name, const bp::object& x, const bp::object& y) {
    const auto f = yadeext::crmath::binary(name.c_str());
    np::ndarray a = as_f64(x), b = as_f64(y);
    if (a.get_nd() != 1 || b.get_nd() != 1 || a.shape(0) != b.shape(0))
        throw std::invalid_argument("crmath: expected two flat arrays of one length");
    const size_t n = a.shape(0);
    const double* p = reinterpret_cast<const double*>(a.get_data());
    const double* q = reinterpret_cast<const double*>(b.get_data());
    std::vector<double> out(n);
    for (size_t i = 0; i < n; ++i) out[i] = f(p[i], q[i]);
    return vec_out(out);
}

// how far beyond contact [m] a pair of this adhesion must be tracked (contact/adhesion.hpp)
double interaction_gap(const AdhesionParams& p, double R, double E) { return yadeext::contact::max_interaction_gap(p, R, E); }

}  // namespace

BOOST_PYTHON_MODULE(_yadeext) {
    Py_Initialize();
    np::initialize();
    g_physics_error = PyErr_NewException("yadeext._yadeext.PhysicsError", PyExc_RuntimeError, nullptr);
    bp::scope().attr("PhysicsError") = bp::handle<>(bp::borrowed(g_physics_error));
    bp::register_exception_translator<yadeext::engine::PhysicsError>(&translate_physics);
    bp::register_exception_translator<std::invalid_argument>(&translate_invalid);
    bp::register_exception_translator<std::out_of_range>(&translate_range);

    bp::def("cr_unary", &cr_unary, "correctly rounded sin, cos, tan, asin, acos, atan, exp, log, log10, acosh, cbrt of a flat float64 array");
    bp::def("cr_binary", &cr_binary, "correctly rounded pow or atan2 of two flat float64 arrays");
    bp::def("edem_damping_factor", &edem_factor);
    bp::def("yade_damping_factor", &yade_factor);
    bp::def("exact_damping_factor", &exact_factor);
    bp::def("hertz_restitution_clipped", &restitution_clipped);
    bp::def("model_registry", &model_registry,
            "{family: [{name, value, parameters, summary, ...}]} for rolling, adhesion, jkr_break, damping, integrator");
    bp::def("damping_factor", &registry_damping_factor, "damping factor c / sqrt(S m*) of a damping model at restitution e");

    bp::def("adhesive_normal_batch", &adhesive_normal_batch,
            (bp::arg("adhesion"), bp::arg("effective_modulus"), bp::arg("R"), bp::arg("overlap"), bp::arg("attached"),
             bp::arg("reference_mass"), bp::arg("gravity_magnitude")),
            "normal force of the adhesion model for N pairs (the engine's kernel): dict of arrays");
    bp::def("adhesion_interaction_gap", &interaction_gap, (bp::arg("adhesion"), bp::arg("R"), bp::arg("E")),
            "how far beyond contact [m] a pair must be tracked");

    bp::class_<AdhesionParams>("AdhesionParams", "a pair's adhesion model and its parameters (SI)")
        .add_property("model", &adhesion_model, &set_adhesion_model)
        .def_readwrite("work_of_adhesion", &AdhesionParams::work_of_adhesion)
        .add_property("break_control", &adhesion_break, &set_adhesion_break)
        .def_readwrite("adhesive_distance", &AdhesionParams::adhesive_distance)
        .def_readwrite("force_fraction", &AdhesionParams::force_fraction)
        .def_readwrite("stiffness_fraction", &AdhesionParams::stiffness_fraction);

    bp::class_<PairSpec>("PairSpec", "a material pair's contact parameters (SI), as Engine.set_pair takes them")
        .def_readwrite("restitution", &PairSpec::restitution)
        .def_readwrite("friction_static", &PairSpec::friction_static)
        .def_readwrite("friction_dynamic", &PairSpec::friction_dynamic)
        .add_property("rolling_model", &spec_rolling, &set_spec_rolling)
        .def_readwrite("rolling_friction", &PairSpec::rolling_friction)
        .def_readwrite("rolling_damping", &PairSpec::rolling_damping)
        .def_readwrite("rolling_stiffness", &PairSpec::rolling_stiffness)
        .add_property("damping_model", &spec_damping, &set_spec_damping)
        .def_readwrite("tangential_damping", &PairSpec::tangential_damping)
        .add_property("tangential_model", &spec_tangential, &set_spec_tangential)
        .add_property("adhesion", bp::make_getter(&PairSpec::adhesion, bp::return_internal_reference<>()),
                      bp::make_setter(&PairSpec::adhesion));
    bp::def("simd_target", &simd_target);
    bp::def("simd_targets", &simd_targets);
    bp::def("set_simd_target", &set_simd_target);

    bp::class_<Engine, boost::noncopyable>("Engine")
        .def("add_material", &add_material)
        .def("set_pair", &set_pair)
        .def("pair_damping_factor", &pair_damping_factor)
        .def("pair_effective_modulus", &pair_effective_modulus)
        .def("pair_interaction_gap", &pair_interaction_gap)
        .def("pair_effective_shear_modulus", &pair_effective_shear_modulus)
        .def("add_spheres", &add_spheres)
        .def("add_plane", &add_plane)
        .def("add_mesh", &add_mesh)
        .def("set_translation", &set_translation)
        .def("set_rotation", &set_rotation)
        .def("set_surface_velocity", &set_surface_velocity)
        .def("set_surface_rotation", &set_surface_rotation)
        .def("set_drive", &set_drive)
        .def("drive_state", &drive_state)
        .def("drive_events", &drive_events)
        .def("set_wall_loads", +[](Engine& e, bool on) { e.set_wall_loads(on); })
        .def("wall_loads", &wall_loads)
        .def("wall_loads_on", &Engine::wall_loads_on)
        .def("restore_wall_loads", &Engine::restore_wall_loads)
        .def("restore_triangle_loads", &restore_triangle_loads)
        .def("restore_drive", &Engine::restore_drive)
        .def("set_drive_events", &set_drive_events)
        .def("wall_build_state", &wall_build_state)
        .def("restore_wall_build_state", &Engine::restore_wall_build_state)
        .def("restore_wall_resultant", &restore_wall_resultant)
        .def("restore_wall_impulse", &restore_wall_impulse)
        .def("set_wear", &set_wear)
        .def("wear_state", &wear_state)
        .def("restore_wear", &restore_wear)
        .def("set_oscillation", &set_oscillation)
        .def("set_blocked", &set_blocked)
        .def("step", &step)
        .def("refresh_contacts", &Engine::refresh_contacts)
        .def("rayleigh_time", &Engine::rayleigh_time)
        .def("positions", &positions)
        .def("velocities", &velocities)
        .def("angular_velocities", &angular_velocities)
        .def("orientations", &orientations)
        .def("forces", &forces)
        .def("torques", &torques)
        .def("radii", &radii)
        .def("masses", &masses)
        .def("materials", &materials)
        .def("blocked_masks", &blocked_masks)
        .def("set_positions", &set_positions)
        .def("set_velocities", &set_velocities)
        .def("set_angular_velocities", &set_angular_velocities)
        .def("set_orientations", &set_orientations)
        .def("energy", &energy)
        .def("set_energy_state", &set_energy_state)
        .def("restore_forces", &restore_forces)
        .def("forces_valid", &forces_valid)
        .def("contacts", &contacts)
        .def("restore_contacts", &restore_contacts)
        .def("wall_slot_outputs", &wall_slot_outputs)
        .def("restore_wall_slots", &restore_wall_slots)
        .def("build_time", &Engine::build_time)
        .def("build_positions", &build_positions)
        .def("restore_build_state", &restore_build_state)
        .def("wall_force", &wall_force)
        .def("wall_torque", &wall_torque)
        .def("wall_impulse", &wall_impulse)
        .def("wall_vertices", &wall_vertices)
        .def("wall_triangles", &wall_triangles)
        .def("wall_is_plane", &wall_is_plane)
        .def("wall_plane_point", &wall_plane_point)
        .def("wall_plane_normal", &wall_plane_normal)
        .def("wall_displacement", &wall_displacement)
        .def("wall_velocity", &wall_velocity)
        .def("wall_angle", &wall_angle)
        .def("wall_material", &wall_material)
        .def("num_spheres", &num_spheres)
        .def("num_walls", &num_walls)
        .add_property("gravity", &get_gravity, &set_gravity)
        .add_property("integrator", &get_integrator, &set_integrator)
        .add_property("far_pair_list", &Engine::far_pair_list, &Engine::set_far_pair_list)
        .def_readwrite("vectorized", &Engine::vectorized)
        .def_readwrite("profile_stages", &Engine::profile_stages)
        .def("spatial_sort", +[](Engine& e) { return vec_out(e.spatial_sort()); })
        .def("remove_spheres", +[](Engine& e, const bp::object& ids) {
            // ids of the spheres to remove (any order, repeats allowed); returns old -> new index (-1: removed)
            np::ndarray a = as_i64(ids);
            if (a.get_nd() != 1) throw std::invalid_argument("remove_spheres: ids must be a 1-d array");
            const long* p = reinterpret_cast<const long*>(a.get_data());
            std::vector<unsigned char> flag(e.pos.size(), 0);
            for (long k = 0; k < a.shape(0); ++k) {
                if (p[k] < 0 || p[k] >= static_cast<long>(flag.size())) throw std::out_of_range("sphere id out of range");
                flag[static_cast<size_t>(p[k])] = 1;
            }
            return vec_out(e.remove_spheres(flag));
        })
        .def("stage_times", &stage_times)
        .def_readwrite("dt", &Engine::dt)
        .def_readwrite("skin", &Engine::skin)
        .def_readwrite("threads", &Engine::threads)
        .def_readwrite("max_overlap_fraction", &Engine::max_overlap_fraction)
        .def_readwrite("energy_runaway_factor", &Engine::energy_runaway_factor)
        .def_readwrite("wall_radius_factor", &Engine::wall_radius_factor)
        .def_readwrite("wall_contact_per_triangle", &Engine::wall_contact_per_triangle)
        .def_readwrite("time", &Engine::time)
        .def_readwrite("steps_done", &Engine::steps_done)
        .def_readonly("neighbour_builds", &Engine::neighbour_builds);
}
