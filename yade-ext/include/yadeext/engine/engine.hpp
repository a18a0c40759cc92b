// Native DEM engine: polydisperse spheres, infinite planes and triangle-mesh walls with prescribed
// motion, cell-grid + Verlet-skin neighbour lists, leapfrog or velocity-Verlet integration, OpenMP
// force loop. Contact physics comes from the header-only kernels in ../contact/.
//
// Determinism: pair forces are computed per pair and gathered per sphere in a fixed order (CSR by
// sphere), so positions and velocities are bitwise identical for any thread count. Energy
// diagnostics are reduced per thread and may differ in the last bits between thread counts.
#pragma once
#include <array>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "../contact/contact_law.hpp"
#include "../contact/pair_table.hpp"
#include "../contact/vec3.hpp"
#include "simd_contacts.hpp"

namespace yadeext::engine {

using contact::ContactHistory;

// The two largest of some values (the engine: squared sphere displacements since the last neighbour build).
struct Top2 {
    double a = 0.0, b = 0.0;
};

class PhysicsError : public std::runtime_error {
public:
    explicit PhysicsError(const std::string& what) : std::runtime_error(what) {}
};

enum class Integrator : int { Leapfrog = 0, VelocityVerlet = 1 };

constexpr double kInf = std::numeric_limits<double>::infinity();

struct TimeWindow {
    double start = 0.0, stop = kInf;
    double elapsed(double t) const {  // time spent inside the window up to t
        if (t <= start) return 0.0;
        return (t < stop ? t : stop) - start;
    }
    bool active(double t) const { return t >= start && t < stop; }
};

// Rigid prescribed motion: x(t) = R(axis, w tau_r)(x0 - c) + c + v tau_t + A_s (sin(2 pi f tau_o + phi) - sin phi)
struct WallMotion {
    bool translating = false;
    Vec3 velocity{};
    TimeWindow translation_window;
    bool rotating = false;
    Vec3 center{}, axis{};  // axis unit
    double angular_speed = 0.0;
    TimeWindow rotation_window;
    bool oscillating = false;
    Vec3 amplitude{};
    double frequency_hz = 0.0, phase = 0.0;
    TimeWindow oscillation_window;
    // Torque-limited drive (replaces an imposed rotation speed about center/axis): the shaft's speed is a state,
    // I domega/dt = T_motor(omega) + T_load, T_motor = stall_torque (1 - omega / no_load_speed) (a linear
    // torque-speed curve, omega >= 0; stall_torque at omega <= 0), T_load = the spheres' moment on the wall about
    // the axis (negative when they resist). Not back-drivable: omega stays >= 0 (a locked shaft, as a jammed
    // gear drive); below stall_speed_fraction x no_load_speed the drive is stalled (an event).
    bool driven = false;
    double inertia = 0.0, stall_torque = 0.0, no_load_speed = 0.0, stall_speed_fraction = 0.05;
    double omega = 0.0, drive_angle = 0.0, load_torque = 0.0;
    bool stalled = false;
};

// Time integrals of the contact loads on one wall triangle (Engine::accumulate_wall_loads): mean pressure =
// normal_impulse / (area x time), Archard wear volume = (K / H) x normal_sliding (EDEM's form), Rocky's
// shear-work form = C x shear_work; impact energy = sum of 1/2 m v_n^2 over the contacts begun on it.
struct TriangleLoads {
    double normal_impulse = 0.0;   // int F_n dt, N s (compressive part)
    double shear_impulse = 0.0;    // int |F_t| dt, N s
    double normal_sliding = 0.0;   // int F_n |v_t| dt, N m (F_n times sliding distance)
    double shear_work = 0.0;       // int |F_t| |v_t| dt, J
    double impact_energy = 0.0;    // J
    long impacts = 0;
};

// Archard wear forms: EDEM's Q = (K/H) F_n s (sliding distance under load), Rocky's dV = C dW_t (shear work)
enum class WearForm : int { Off = 0, Edem = 1, Rocky = 2 };

struct Wall {
    enum class Type { Plane, Mesh } type = Type::Plane;
    int material = 0;
    Vec3 point0{}, normal0{};                       // plane, reference pose
    std::vector<Vec3> vertices0;                // mesh, reference pose
    std::vector<std::array<int, 3>> triangles;  // mesh
    WallMotion motion;
    // current pose
    Vec3 point{}, normal{};
    std::vector<Vec3> vertices;
    Vec3 displacement{}, linear_velocity{}, angular_velocity{};
    // conveyor belt: the surface moves along itself at this velocity while the wall stays in place (added to
    // the wall's velocity at every contact point, so friction drags the particles; no displacement)
    Vec3 surface_velocity{};
    // a turning surface of revolution (a pulley, a roll): the surface moves at surface_angular_velocity x
    // (p - surface_center) while the mesh stays still -- exact for a body of revolution about that axis,
    // and its vertices never move, so it costs no neighbour rebuilds; torque is then taken about
    // surface_center
    Vec3 surface_angular_velocity{}, surface_center{};
    bool surface_rotating = false;
    double angle = 0.0;
    // at the last neighbour-list build
    Vec3 displacement_at_build{};
    double angle_at_build = 0.0;
    // resultant contact load the spheres put on the wall at the last step (about motion.center)
    Vec3 force{}, torque{};
    // their integrals over every step since the scene began (N s, N m s; checkpointed): a time mean over any
    // window is the difference of two readings over its length, however seldom they are read
    Vec3 force_impulse{}, torque_impulse{};
    // per-triangle loads accumulated over the steps since Engine::set_wall_loads (a plane: one entry)
    std::vector<TriangleLoads> loads;
    // Archard wear with geometry update (Engine::set_wear, a mesh only): every wear_interval steps each vertex
    // of the reference pose moves against the normals of its triangles by their pending wear volume over their
    // area (volume-conserving for a flat patch). wear_volume: m^3 per triangle since set_wear (moved into the
    // geometry or pending); wear_pending: signed (+: worn from the side its normal points to), not yet moved.
    WearForm wear_form = WearForm::Off;
    double wear_coefficient = 0.0;  // EDEM: K/H [1/Pa = m^3 per N m]; Rocky: C [m^3/J]
    long wear_interval = 0;         // steps between geometry updates
    std::vector<double> wear_volume, wear_pending;
    // upper bound of the vertex displacement by wear since the last neighbour build (m): in the rebuild rule
    double wear_shift_since_build = 0.0;
};

struct WallContactSlot {
    int wall = -1;
    int active = 0;
    int triangle = -1;  // the mesh triangle of the contact (-1: a plane)
    int fresh = 0;      // the contact began this step (no slot of the previous step matched it)
    Vec3 normal{}, point{};
    double overlap = 0.0, normal_force = 0.0;
    Vec3 force_on_sphere{}, torque_on_sphere{};
    ContactHistory history;
};

struct EnergyTotals {
    double kinetic = 0.0, potential = 0.0, elastic = 0.0;
    double damping_dissipated = 0.0, friction_dissipated = 0.0, rolling_dissipated = 0.0, adhesion_dissipated = 0.0;
    double wall_work = 0.0, constraint_work = 0.0;
    double initial_total = 0.0;
    double balance_error() const {
        return kinetic + potential + elastic + damping_dissipated + friction_dissipated + rolling_dissipated +
               adhesion_dissipated -
               (initial_total + wall_work + constraint_work);
    }
};

// Energies booked by one force pass (per thread, then reduced): sphere-sphere pairs (and far pairs) and
// sphere-wall contacts apart, as the pass has always summed them; the adhesion energy freed by broken JKR
// necks in contact order (pairs of a sphere, then its walls) and the work of the walls on the spheres.
struct EnergyTally {
    double elastic = 0.0, damping = 0.0, friction = 0.0, rolling = 0.0;                     // pairs
    double wall_elastic = 0.0, wall_damping = 0.0, wall_friction = 0.0, wall_rolling = 0.0;  // wall contacts
    double adhesion = 0.0, wall_work = 0.0;
    EnergyTally& operator+=(const EnergyTally& o) {
        elastic += o.elastic; damping += o.damping; friction += o.friction; rolling += o.rolling;
        wall_elastic += o.wall_elastic; wall_damping += o.wall_damping; wall_friction += o.wall_friction;
        wall_rolling += o.wall_rolling; adhesion += o.adhesion; wall_work += o.wall_work;
        return *this;
    }
};

// export record of a far pair (Engine's far list): normal (j to i), overlap (< 0), normal force (< 0)
struct FarAux { Vec3 normal{}; double overlap = 0.0, fn = 0.0; };

class Engine {
public:
    // --- set-up ---
    contact::PairTable pairs;
    int add_material(const contact::Material& m) { return pairs.add_material(m); }
    int add_sphere(const Vec3& x, double r, int material, const Vec3& v, const Vec3& w);
    int add_plane(const Vec3& point, const Vec3& normal, int material);
    int add_mesh(const std::vector<Vec3>& vertices, const std::vector<std::array<int, 3>>& triangles, int material);
    void set_translation(int wall, const Vec3& velocity, double t0, double t1);
    void set_rotation(int wall, const Vec3& center, const Vec3& axis, double angular_speed, double t0, double t1);
    void set_oscillation(int wall, const Vec3& amplitude, double frequency_hz, double phase, double t0, double t1);
    void set_surface_velocity(int wall, const Vec3& velocity);  // a belt; a plane's must be tangent to it
    void set_surface_rotation(int wall, const Vec3& center, const Vec3& axis, double angular_speed);  // a pulley
    // per-triangle load accumulation on every wall (on: zeroed and started; off: stopped, kept)
    void set_wall_loads(bool on);
    double wall_loads_time = 0.0;  // seconds accumulated
    void set_drive(int wall, const Vec3& center, const Vec3& axis, double inertia, double stall_torque,
                   double no_load_speed, double initial_speed, double stall_speed_fraction);
    // a driven wall stalling (speed falls below its stall fraction) or recovering (back above twice that)
    struct DriveEvent { int wall; double time; bool stall; double omega, load_torque; };
    std::vector<DriveEvent> drive_events;
    void set_blocked(int sphere, unsigned mask);  // bits 0-2: x y z translation, 3-5: rotations
    // Archard wear geometry update on a mesh wall (Wall::wear_*): Off stops it (the worn shape is kept)
    void set_wear(int wall, WearForm form, double coefficient, long interval_steps);
    bool wall_loads_on() const { return wall_loads_on_; }
    // checkpoint restore of a drive (its shaft state; the set-up comes from set_drive) and of the wall's build
    // state (the drive's angle at the last neighbour build, the wear shift since): replayed with that build
    void restore_drive(int wall, double omega, double angle, double load_torque, bool stalled);
    void restore_wall_build_state(int wall, double angle_at_build, double wear_shift_since_build);
    void restore_wall_resultant(int wall, const Vec3& f, const Vec3& t);
    void restore_wall_impulse(int wall, const Vec3& force_impulse, const Vec3& torque_impulse);
    void restore_wall_loads(bool on, double time_s) { wall_loads_on_ = on; wall_loads_time = time_s; }
    // a worn mesh's reference pose and wear books (checkpoint restore); the current pose follows
    void restore_wear(int wall, const std::vector<Vec3>& vertices0, const std::vector<double>& volume,
                      const std::vector<double>& pending);

    // --- parameters ---
    Vec3 gravity{0.0, 0.0, -9.81};
    double dt = 0.0;
    double skin = -1.0;  // < 0: 0.25 * smallest radius at the first step
    int threads = 1;
    Integrator integrator = Integrator::Leapfrog;
    double max_overlap_fraction = 0.05;   // of the smaller radius
    double energy_runaway_factor = 1.5;   // kinetic energy may not exceed this x the energy available
    double wall_radius_factor = 1.0;      // YADE parity: its facets use 2r/3 unless hertzian=True
    // YADE parity: one contact per triangle within reach (YADE's Ig2_Facet_Sphere_ScGeom gives one per facet,
    // so a sphere on a shared edge or vertex has several), histories matched by triangle; false (the
    // default): the shadow rule merges the contacts of one surface seen through neighbouring triangles
    bool wall_contact_per_triangle = false;
    static constexpr int kMaxWallContacts = 8;
    static constexpr long kDiagnosticInterval = 16;  // steps between NaN / energy-runaway checks

    // --- running ---
    void step(long n);
    double rayleigh_time() const;  // smallest Rayleigh time over all spheres, s
    void refresh_contacts();       // rebuild neighbour lists and evaluate forces at the current state

    // --- state (SoA) ---
    std::vector<Vec3> pos, vel, angvel, force, torque;
    std::vector<std::array<double, 4>> orientation;  // unit quaternion (w, x, y, z)
    std::vector<double> radius, mass, inv_mass, inv_inertia;
    std::vector<int> material;
    std::vector<unsigned> blocked;
    std::vector<Wall> walls;
    double time = 0.0;
    long steps_done = 0;
    long neighbour_builds = 0;
    EnergyTotals energy;
    double max_radius() const;

    // --- contacts (read-only views for export) ---
    struct PairView { int i, j; Vec3 normal; double overlap, normal_force; Vec3 force_on_i; ContactHistory history; };
    std::vector<PairView> sphere_contacts() const;
    std::vector<std::pair<int, WallContactSlot>> wall_contacts() const;
    // restoring a checkpoint: histories matched after the next rebuild
    void restore_pair_history(int i, int j, const ContactHistory& h) { pending_pairs_.push_back({i, j, h}); }
    void restore_wall_history(int sphere, const WallContactSlot& s) { pending_walls_.push_back({sphere, s}); }
    // the last neighbour build (time and sphere positions), for checkpoints: a restored run first replays
    // that build (same lists, same near/far split, same later rebuild steps), so it continues bitwise
    double build_time() const { return build_time_; }
    const std::vector<Vec3>& build_positions() const { return pos_at_build_; }
    bool build_current() const { return !need_rebuild_ && pos_at_build_.size() == pos.size(); }  // no set-up change since
    void restore_build_state(double t, const std::vector<Vec3>& x) {
        pending_build_time_ = t;
        pending_build_pos_ = x;
        need_rebuild_ = true;
    }
    void mark_dirty() { need_rebuild_ = true; forces_valid_ = false; hot_dirty_ = true; }
    // after pair parameters change: re-validate (interaction ranges) and refresh per-pair constants
    void pairs_changed() { mark_dirty(); validated_ = false; }
    // checkpoint restore: the forces of the last evaluation (velocity Verlet kicks with them first),
    // and the energy books (so the first step does not re-initialise them)
    void restore_forces(const std::vector<Vec3>& f, const std::vector<Vec3>& t, bool valid) {
        force = f; torque = t; forces_valid_ = valid;
    }
    void restore_energy(const EnergyTotals& e) {
        energy = e;
        initial_potential_ = e.potential;
        energy_initialised_ = true;
    }
    bool forces_valid() const { return forces_valid_; }
    // adhesive-distance pairs that cannot touch before the next rebuild go to a separate far list
    // (adhesive force only, no history); off: every pair takes the full contact path (for tests)
    void set_far_pair_list(bool on) { far_pair_list_ = on; mark_dirty(); }
    bool far_pair_list() const { return far_pair_list_; }
    // Spatial re-ordering (opt-in): the spheres renumbered in Morton (Z-curve) order of their neighbour-grid
    // cells, every per-sphere array, contact history and wall-contact history carried along (matched again by
    // the next neighbour build, as a restored checkpoint's). Returns the new order: result[new] = old index.
    // It changes sphere indices (Scene does not call it) and the order of every per-sphere sum, so a sorted
    // run differs from the unsorted one in the last bits; it does not change the physics.
    std::vector<int> spatial_sort();
    // Remove the spheres with remove[i] != 0 (an outflow sink, spheres that left the domain): every per-sphere
    // array compacted in the old order, the histories of the pairs and wall contacts between kept spheres carried
    // along (renumbered, matched again by the next build, as spatial_sort does). A removed sphere takes its kinetic
    // and potential energy out of the balance (initial_total, as add_sphere puts a new one's in); the elastic
    // energy of its contacts leaves with it (remove spheres out of contact, e.g. in free fall below an outlet, or
    // expect that much balance error). Returns old index -> new index (-1: removed).
    std::vector<int> remove_spheres(const std::vector<unsigned char>& remove);
    // sphere-sphere contacts on SIMD lanes (simd_contacts.hpp; the default) or through the scalar kernels one
    // at a time (the reference): the same bits either way. Can be switched between steps.
    bool vectorized = true;
    // Optional wall-clock accounting of the force passes by stage (thread 0's view, seconds, summed over
    // passes): neighbour rebuilds (with the per-entry constants), the sphere-sphere pass (packing, far pairs,
    // narrow phase, law, energy bookkeeping), the wall contacts, the gather with kick/drift/diagnostics (with
    // thread 0's wait at the barrier before it), and the serial end (wall resultants, energy books). The
    // scalar pass evaluates walls sphere by sphere inside its pair loop: there `walls` stays 0 and `pairs`
    // holds both. Off by default (a few clock reads per block when on).
    struct StageTimes {
        double rebuild = 0.0, pairs = 0.0, walls = 0.0, gather_integrate = 0.0, serial = 0.0, total = 0.0;
        double narrow = 0.0, law = 0.0;  // vectorised pass: the parts of `pairs` in the SIMD module
        long passes = 0;
    };
    bool profile_stages = false;
    StageTimes stage_times;

private:
    void validate();
    void update_walls(double t);
    bool needs_rebuild() const;
    void rebuild();
    // rebuild() in its parts: a checkpoint's build replayed; the cell grid; the near/far pair lists (with the
    // histories carried over); the wall candidates and contact slots
    struct CellGrid;
    bool replay_checkpoint_build();
    void build_cells(CellGrid& g) const;
    void build_pair_lists(const CellGrid& g);
    void build_wall_candidates(const CellGrid& g);
    void compute_forces(bool want_energy = true) { force_pass(false, 0.0, false, want_energy); }
    // forces at the current state; with integrate, fused with kick (h_kick) + drift + diagnostics per sphere.
    // The stored elastic energy (energy.elastic) is only evaluated with want_energy.
    void force_pass(bool integrate, double h_kick, bool diag, bool want_energy);
    template <bool kAdh, bool kDist>
    void force_pass_impl(bool integrate, double h_kick, bool diag, bool want_energy);
    // the vectorised pass (same results as force_pass_impl)
    struct VecScratch;
    void force_pass_vec(bool integrate, double h_kick, bool diag, bool want_energy);
    long vec_block(VecScratch& sc, int i0, int i1, bool want_energy, bool with_attached, EnergyTally& t,
                   std::string& wall_error, double* wall_time);
    void vec_scalar_group(VecScratch& sc, const uint64_t* keys, size_t n, int32_t slot0, int32_t first_slot,
                          bool want_energy, bool distance_fast, long& bad);
    void finish_pass(const EnergyTally& et, long far_touch, bool want_energy, bool integrate, bool diag, double cw,
                     const Top2& max_d2, double ke, double pe, int bad);
    void materialize_outputs();
    void refresh_hot();
    long far_phase(bool want_energy, double& el);
    double near_gap_pair(const contact::PairParams& pg, int k, const Vec3& d, double dist, double rs, bool want_energy);
    // far pairs of spheres [i0, i1): far_force_[i] = sum of their adhesive forces on i; with want_energy also
    // their potential (entries j > i) into el and the export records; max_overlap: largest overlap seen
    void far_block(int i0, int i1, bool want_energy, double& el, double& max_overlap);
    void refresh_pair_const();
    void sphere_wall_contacts(int i, bool want_energy, EnergyTally& t);
    int wall_slots(int i);
    double wall_gap(int i, WallContactSlot& sl, const contact::PairParams& pp, bool want_energy);
    void wall_state(int i, const WallContactSlot& sl, const contact::PairParams& pp, bool want_energy,
                    contact::ContactState& cs, Vec3& vw) const;
    void vec_walls(VecScratch& sc, int i0, int i1, bool want_energy, std::string& wall_error);
    void vec_wall_energies(const VecScratch& sc, size_t& j, int i, EnergyTally& t) const;
    void vec_wall_laws(VecScratch& sc, bool want_energy);
    void vec_wall_outputs(VecScratch& sc);
    static constexpr size_t kWallCols = 46;
    void kick_drift(double h_kick, bool drift, bool diagnostics);
    void drift_and_diagnose(int i, bool drift, bool diag, bool have_build, Top2& max_d2, double& ke, double& pe,
                            int& bad);
    void check_state(const char* where);
    double potential_energy() const;
    Vec3 wall_velocity_at(const Wall& w, const Vec3& p) const;

    bool validated_ = false, need_rebuild_ = true, forces_valid_ = false, energy_initialised_ = false;
    double max_displacement2_ = 0.0, energy_floor_ = 0.0;
    double second_displacement2_ = 0.0;  // the second largest squared displacement since the build
    int nonfinite_sphere_ = -1;
    // neighbour list, CSR by i (j > i)
    std::vector<int> nl_offset_, nl_j_;
    std::vector<ContactHistory> nl_hist_;
    std::vector<int> rev_offset_, rev_pair_;  // pairs where a sphere is j
    struct PairOut { Vec3 f{}, ti{}, tj{}; };                       // read by the gather
    struct PairAux { Vec3 normal{}; double overlap = 0.0, fn = 0.0; };  // export / error reports only
    std::vector<PairOut> pair_out_;
    std::vector<PairAux> pair_aux_;
    std::vector<unsigned char> pair_live_;  // entry not all-zero (in contact last pass, or fresh from a rebuild)
    // per-sphere constants of the pair loop (refreshed when spheres or blocked masks change)
    struct SphereHot { double radius, mass, inv_mass, inv_inertia, roll2; int material; };
    std::vector<SphereHot> hot_;
    bool hot_dirty_ = true;
    // per neighbour-list entry constants: effective radius and mass (refreshed after rebuilds and hot_ refreshes)
    struct PairConst { double radius, mass, cut2, reference_mass; };
    std::vector<PairConst> pair_const_;
    // the vectorised pass: per entry i | j << 32, the squared cut-off, the material-pair type; per type its
    // material pair (a * n + b) and how its law runs on the lanes
    std::vector<uint64_t> nl_ij_;
    std::vector<double> nl_cut2_;
    std::vector<uint16_t> nl_type_;
    std::vector<int> type_pair_;
    std::vector<simd::LawKind> type_kind_;
    bool any_jkr_type_ = false;
    bool any_adhesive_type_ = false;  // some listed pair has an adhesion model (cut-offs beyond r_i + r_j)
    // outputs of the vectorised pass by slot (the evaluated entries of a block, compacted; slot 0 is all-zero);
    // slot_cur_[k]: the slot of entry k in the last pass, slot_prev_ the pass before (its "live" flag)
    std::vector<double> sph_;  // packed sphere rows of the vectorised pass (simd::kSphStride per sphere)
    // per sphere: the slots of its row's evaluated entries, when contiguous (row_count_ < 0: look them up)
    std::vector<int32_t> row_first_, row_count_;
    std::vector<int> first_rev_owner_;  // per sphere: the first row with a pair where it is j (n: none)
    std::vector<double> ke_term_, pe_term_;  // per sphere, diagnostic steps of the sweep
    void kick_terms(int i, const Vec3& F, const Vec3& T, double h, std::vector<std::pair<int, double>>& cw_terms);
    void drift_terms(int i, bool diag, bool have_build, Top2& max_d2, int& bad);
    // per-thread scratch of the vectorised pass (grows, never shrinks)
    struct VecScratch {  // (declared above)
        std::vector<uint64_t> keys, touch, gap, grouped;
        std::vector<double> el, dd, fd, rd, ad;
        std::vector<int> group_of, count, fill, deferred;
        std::vector<std::pair<int, double>> cw_terms;
        void reserve(size_t n);
        // the block's wall contacts: one job per accepted slot (sphere order, contact order), the law's inputs
        // and outputs in structure-of-arrays form for simd::evaluate_soa
        struct WallJob {
            int sphere, slot, type;
            bool gap;       // adhesive distance across the gap: done at once (ua in el)
            Vec3 vw;        // the wall's velocity at the contact point
            double el;      // gap: the potential
            size_t lane = 0;  // not gap: its index in the structure-of-arrays batch
        };
        std::vector<WallJob> wjobs;
        // kWallCols columns of wcap doubles: state 0..21, history 22..29 (flags at 28 as bits), outputs 30..44,
        // history tangential_stiffness_prev 45
        std::vector<double> ws;
        size_t wcap = 0;
        double* col(size_t f) { return ws.data() + f * wcap; }
        const double* col(size_t f) const { return ws.data() + f * wcap; }
        std::vector<contact::JkrConstants> wjkr;
        void wall_reserve(size_t n);  // columns for n jobs (their contents are not kept)
    };
    std::vector<VecScratch> scratch_;
    void vec_wall_job(VecScratch& sc, int i, WallContactSlot& sl, const contact::PairParams& pp, bool want_energy,
                      size_t nj, VecScratch::WallJob& job) const;
    std::vector<int32_t> slot_prev_, slot_cur_;
    std::vector<Vec3> slot_f_, slot_ti_, slot_tj_, slot_normal_;
    std::vector<double> slot_overlap_, slot_fn_;
    simd::PairPass pass_{};       // the engine's arrays as the vectorised pass reads them (set per pass)
    bool slot_state_ = false;      // the last pass was vectorised: its outputs are in the slot arrays
    bool attached_in_list_ = false;  // some entry of nl_hist_ carries the JKR attached flag
    std::vector<contact::JkrConstants> jkr_const_;  // per entry, when any pair is JKR (else empty)
    // per sphere and wall material (adhesive sphere-wall pairs only): interaction gap and JKR constants
    // for R* = r * wall_radius_factor (refreshed with the sphere constants or when the factor changes)
    struct WallPairConst { double gap = 0.0; contact::JkrConstants jkr; };
    std::vector<WallPairConst> wall_const_;  // [sphere * n_wall_mats + wall_mat_index_[wall]]; empty: none adhesive
    std::vector<int> wall_mat_index_;
    int n_wall_mats_ = 0;
    bool wall_const_dirty_ = true;
    double wall_const_factor_ = 0.0;
    void refresh_wall_const();
    bool pair_const_dirty_ = true;
    std::vector<Vec3> pos_at_build_;
    // far list: adhesive-distance (constant/linear) pairs whose gap at the last build was at least the
    // skin, so they cannot touch before the next rebuild: the adhesive force alone, no history. CSR by i
    // (j > i) like the near list; a row's forces on i are summed in the pair loop (far_force_), each pair's
    // force is kept for its j, which subtracts it in the gather (reverse index, in i order).
    std::vector<int> far_offset_, far_j_;
    std::vector<int> far_rev_offset_;  // per sphere: its slots as j (in i order)
    std::vector<int> far_rev_;         // per entry: its slot (where far_pair_force_ holds it)
    std::vector<int> far_row_mat_;     // per sphere: the material of all its far partners, -1 if mixed
    std::vector<FarAux> far_aux_;      // per entry, export only: written on energy passes
    std::vector<Vec3> far_pair_force_;  // per slot: the entry's force on i
    std::vector<Vec3> far_force_;  // per sphere: sum of its row's far forces (pair loop -> gather)
    std::vector<double> far_soa_;  // 5 n: x, y, z (copied at each force pass), radius, mass of every sphere
    std::vector<double> pair_gap_;       // per material pair: interaction gap bound (max_interaction_gap at r_max)
    std::vector<unsigned char> pair_far_;  // per material pair: adhesive-distance model (far list allowed)
    bool any_far_ = false, far_pair_list_ = true;
    long far_touch_ = 0;  // far pairs found touching (rounding at the skin bound): forces a rebuild
    // wall candidates and contact slots, CSR by sphere
    struct WallCandidate { int sphere, wall, tri; };
    std::vector<int> wc_offset_;
    std::vector<WallCandidate> wc_;
    std::vector<int> ws_offset_;
    std::vector<WallContactSlot> ws_;
    // error reporting from parallel loops
    struct PendingPair { int i, j; ContactHistory h; };
    struct PendingWall { int sphere; WallContactSlot s; };
    std::vector<PendingPair> pending_pairs_;
    void renumber_spheres(const std::vector<int>& order, const std::vector<int>& new_of);
    bool any_drive_ = false;
    void advance_drives(double h);
    bool wall_loads_on_ = false;
    bool any_wear_ = false;
    void accumulate_wall_loads(double h);
    void apply_wear(Wall& w);  // the pending wear volume of a mesh moved into its reference pose
    void wear_due(long step_number);
    // checkpoint replay of a build: per wall, the drive's angle at that build and the wear shift since
    std::vector<std::array<double, 2>> pending_wall_build_;
    std::vector<PendingWall> pending_walls_;
    double build_skin_ = 0.0;
    double build_time_ = 0.0;  // engine time of the last neighbour build
    double pending_build_time_ = 0.0;
    std::vector<Vec3> pending_build_pos_;  // restore_build_state: replayed by the next rebuild
    double last_step_external_work_ = 0.0;  // |wall + constraint work| of the last step (J)
    double initial_potential_ = 0.0;  // potential energy when the books were opened (J)
    double max_gap_ = 0.0;             // largest adhesive interaction gap of any pair (m), set by validate()
    double gravity_magnitude_ = 9.81;  // |g| (9.81 in a zero-g scene) for the constant adhesion model
};

}  // namespace yadeext::engine
