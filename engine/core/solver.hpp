#pragma once
// The time step of Fig. 3 (Sec. 2.4-2.6), with threads. No I/O, no MPI: the decomposition
// over ranks is reached through the Partition hooks (core/partition.hpp; serial by default),
// and its halo particles follow the images of boundary planes.
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <optional>
#include <string>
#include <vector>

#include <omp.h>

#include "core/boundary.hpp"
#include "core/eos.hpp"
#include "core/integrator.hpp"
#include "core/kernel.hpp"
#include "core/neighbours.hpp"
#include "core/pair_loop.hpp"
#include "core/particles.hpp"
#include "core/partition.hpp"
#include "core/passes.hpp"
#include "core/rheology.hpp"

namespace sph {

struct SolverParameters {
  double dx = 0.01;
  double h = 0.0175;
  double dt = 1e-4;
  double rho0 = 1000.0;
  double sound_speed = 35.0;
  double alpha = 0.04;
  double delta = 0.1;
  bool shifting = true;
  double shifting_threshold = 0.8;
  double shifting_surface = 0.95;
  double shifting_coefficient = 1.0;
  double density_bound = 0.5;
  double density_floor = 0.0;  // rho never below this (tension cut-off; 0 = none)
  int reorder_interval = 25;  // steps between sorts of the material by cell (at a rebuild)
  double skin = 0.15;         // Verlet skin, in units of h: lists reach 2h + skin h
  bool structure_contact = true;  // the FaceContact of structures (solver, "thin structures")
  // Sleep (Solver::settle and Solver::plan_work): material that, with every material neighbour,
  // has stayed slower than sleep_speed x the largest |v| of the run so far for sleep_time is
  // no longer computed until something around it moves.
  bool sleep = false;
  double sleep_speed = 0.01;  // fraction of the run's peak speed
  double sleep_time = 0.05;   // s
};

// Why a run had to stop (the watchdog).
struct Failure {
  std::int64_t particle = -1;
  std::int64_t step = 0;
  std::string cause;
};

// What a step reads from the steps before it, besides the material's integrator state in
// Particles (x_n, v_n, rho_n, dv, drho, unwrap, mass, id) and the positions of the last list
// build: the whole of a checkpoint's solver part.
struct SolverState {
  std::int64_t step = 0;
  double v_max = 0.0;  // the largest |v_n| of the last step: the next shifting scale (Eq. 28)
  std::int64_t removed = 0;
  double removed_mass = 0.0;
  double removed_energy = 0.0;  // what the removed particles carried out (removed_energy())
  double max_penetration = 0.0;
  std::int64_t last_sort = 0;  // the step of the last sort by cell
  bool rebuild = false;        // the next step rebuilds the lists (a wrap or a removal)
  double peak_speed = 0.0;     // the largest v_max so far (the sleep speed's scale)
};

// Wall time of each stage, accumulated (for `make bench`).
struct StageTimes {
  double neighbours = 0, gradients = 0, walls = 0, forces = 0, update = 0;
};

template <int D, class Rheology>
class Solver {
 public:
  Solver(Particles<D> particles, SolverParameters params, Rheology rheology, Vec<D> gravity)
      : P(std::move(particles)), par_(params), kernel_(params.h), eos_{params.sound_speed, params.rho0},
        rheology_(rheology), gravity_(gravity),
        wall_contact_{0.5 * params.sound_speed / params.dx},
        contact_{params.structure_contact ? wall_contact_.omega : 0.0},
        sleep_steps_(params.sleep ? std::max<std::int64_t>(1, std::llround(std::ceil(params.sleep_time / params.dt - 1e-9)))
                                  : std::numeric_limits<std::int64_t>::max()) {
    // A new run starts its integrator state from x, v, rho; a restart brings its own.
    const bool fresh = P.x_n.size() != P.n_material;
    P.resize_material_state();
    if (P.key.size() != P.n_owned()) P.assign_keys();
    P.calm.resize(P.size(), 0.0);
    for (std::size_t i = 0; fresh && i < P.n_material; ++i) {
      P.x_n[i] = P.x[i]; P.v_n[i] = P.v[i]; P.rho_n[i] = P.rho[i];
    }
    nl_.set_initial_stride(D == 2 ? 64 : 256);
    wall_nl_.set_initial_stride(D == 2 ? 64 : 256);
  }

  Particles<D> P;

  void add_image_generator(const ImageGenerator<D>& g) { images_.push_back(g); }
  void add_plane(const DomainPlane<D>& p) { planes_.push_back(p); }
  void add_solid(const SolidBox<D>& b) { solids_.push_back(b); }

  // The force the material exerts on each owned virtual particle (index n_material + k), by
  // momentum exchange (WallReactionPass), with the state of the last step's force pass. A
  // structure's force is the sum over its walls (on every rank: walls are owned once).
  std::vector<Vec<D>> wall_forces() {
    std::vector<Vec<D>> f(P.n_wall, Vec<D>::Zero());
    if (!P.n_wall) return f;
    P.refresh_sigma_rho2();  // the same values as in the last force pass (also before one)
    const ForceParameters k = force_parameters();
    WallReactionPass<D> pass{P, k, f, P.n_material};
    pair_loop<D>(P.x, wall_nl_, kernel_, P.n_material, P.n_owned(), pass);
    return f;
  }
  // The contact force the material exerts on each structure (add_solid order), at the state of
  // the last force pass: minus the sum of m_i times the push each owned material particle gets
  // from its faces. A structure's whole load is this plus its walls' wall_forces().
  std::vector<Vec<D>> solid_forces() const {
    std::vector<Vec<D>> f(solids_.size(), Vec<D>::Zero());
    for (std::size_t b = 0; b < solids_.size(); ++b)
      for (std::size_t i = 0; i < P.n_material; ++i) f[b] -= P.mass[i] * structure_push(solids_[b], P.x[i], P.v[i]);
    return f;
  }
  // After particles left through an open wall, this rank's images, halo and lists no longer
  // match its arrays until the next step rebuilds them.
  bool lists_stale() const { return lists_stale_; }
  // Rebuilds them at the evaluation state of the last step, for probes that walk them
  // (wall_forces). Collective: every rank calls it when any rank's lists are stale. The next
  // step rebuilds as it would have without it.
  void refresh_lists() {
    build_lists();
    refresh_images();
    partition().exchange(P, HaloStage::first_pass);
    partition().exchange(P, HaloStage::walls);
    lists_stale_ = false;
    work_rebuilt_ = true;
  }
  // The decomposition over ranks (not owned; it must outlive the solver). Null: serial.
  void set_partition(Partition<D>* p) { partition_ = p; }

  double time() const { return time_; }
  std::int64_t steps() const { return step_; }
  double dt() const { return par_.dt; }
  std::int64_t removed() const { return removed_; }
  // The deepest any material particle has gone past a wall plane or into a structure so far
  // (m, >= 0).
  double max_penetration() const { return max_penetration_; }
  double removed_mass() const { return removed_mass_; }
  // The energy the removed particles carried out of the domain, as they left: the sum of
  // 1/2 m v^2 - m g.x over them (x unwrapped; the potential from the origin: add g.datum times
  // removed_mass() for the potential above a datum).
  double removed_energy() const { return removed_energy_; }
  const WendlandC2<D>& kernel() const { return kernel_; }
  const LinearEos& eos() const { return eos_; }
  const Vec<D>& gravity() const { return gravity_; }
  const StageTimes& stage_times() const { return times_; }
  std::size_t neighbour_pairs() const { return nl_.total(); }
  // The wall passes' work: list entries of the virtual particles, and how many have material
  // in reach.
  std::size_t wall_pairs() const { return P.n_wall ? wall_nl_.total() : 0; }
  std::size_t walls_in_reach() const { return P.n_wall ? wall_nl_.nonempty() : 0; }
  std::int64_t list_rebuilds() const { return rebuilds_; }
  // Material particles asleep (numerics.sleep), and whether particle j is.
  std::size_t asleep() const {
    std::size_t n = 0;
    for (std::size_t i = 0; i < P.n_material; ++i) n += asleep(i);
    return n;
  }
  bool asleep(std::size_t j) const { return P.calm[j] >= static_cast<double>(sleep_steps_); }

  SolverState state() const {
    return {step_, v_max_, removed_, removed_mass_, removed_energy_, max_penetration_, last_sort_, rebuild_,
            peak_speed_};
  }
  // Where material particle i stood at the last list build (x_n when a rebuild is due).
  const Vec<D>& build_position(std::size_t i) const { return rebuild_ ? P.x_n[i] : x_build_[i]; }

  // Continues a checkpointed run, instead of evaluate(): `s` is state(), the material's
  // integrator state is in P, and P.x holds its build positions. The lists are built at those
  // positions again, so the next steps see the same neighbours in the same order (and the
  // same rebuild schedule) as the run that was interrupted.
  void resume(const SolverState& s) {
    step_ = s.step;
    time_ = step_ * par_.dt;
    v_max_ = s.v_max;
    removed_ = s.removed;
    removed_mass_ = s.removed_mass;
    removed_energy_ = s.removed_energy;
    max_penetration_ = s.max_penetration;
    last_sort_ = s.last_sort;
    peak_speed_ = s.peak_speed;
    rebuild_ = true;
    if (s.rebuild) return;
    build_lists();
    x_build_.assign(P.x.begin(), P.x.begin() + P.n_material);
    rebuild_ = false;
  }

  // One leap-frog step. Returns the failure if the watchdog fired.
  std::optional<Failure> step() {
    predict_half_step();          // Eqs. 22-23, and x at the mid-increment
    update_neighbours();          // images of free-slip and periodic planes (the "halo"),
                                  // cell-linked lists when particles moved half the skin
    plan_work();                  // what the passes compute: the material awake (settle), and
                                  // the walls with awake material in reach
    extrapolate_walls();          // virtual particles: v, p, rho from the material (Adami 2012)
    partition().exchange(P, HaloStage::walls);
    compute_gradients_stress();   // Eqs. 12-13, 15, 20 (first pass)
    refresh_images();             // second exchange: stress and density gradient
    partition().exchange(P, HaloStage::first_pass);
    extrapolate_wall_stress();    // virtual particles: the material's shear stress
    partition().exchange(P, HaloStage::walls);
    compute_rates();              // Eqs. 9-10 (second pass) and the Eq. 28 sum
    apply_boundary_forces();      // wall contact (in place of Eq. 21), structure contact
    update_full_step();           // Eqs. 24-26, x with v_{n+1/2}
    shift_particles();            // Eqs. 28-33
    settle();                     // material at rest with its neighbours sleeps, and wakes
    ++step_;
    time_ = step_ * par_.dt;
    return enforce_domain();      // periodic wrap, open walls, watchdog
  }

  // Evaluates the first pass at the current state without stepping (for probes at t = 0).
  void evaluate() {
    for (std::size_t i = 0; i < P.n_material; ++i) { P.x[i] = P.x_n[i]; P.v[i] = P.v_n[i]; P.rho[i] = P.rho_n[i]; }
    rebuild_ = true;
    update_neighbours();
    extrapolate_walls();
    partition().exchange(P, HaloStage::walls);
    compute_gradients_stress();
    refresh_images();
    partition().exchange(P, HaloStage::first_pass);
    extrapolate_wall_stress();
    partition().exchange(P, HaloStage::walls);
  }

 private:
  template <class F>
  static double timed(F&& f) {
    const auto t0 = omp_get_wtime();
    f();
    return omp_get_wtime() - t0;
  }

  // Eqs. 22-23 bring rho and v to the mid-increment with the last rates. Positions go to the
  // mid-increment with v_n as well: with forces evaluated at x_n (the paper's order), the
  // scheme is only first order in v; at x_{n+1/2} it is second order (tests/unit).
  void predict_half_step() {
    const double dt = par_.dt;
    times_.update += timed([&] {
#pragma omp parallel for schedule(static)
      for (std::size_t i = 0; i < P.n_material; ++i) {
        P.x[i] = LeapFrog::half(P.x_n[i], P.v_n[i], dt);
        P.v[i] = LeapFrog::half(P.v_n[i], P.dv[i], dt);
        P.rho[i] = std::max(LeapFrog::half(P.rho_n[i], P.drho[i], dt), par_.density_floor);
      }
    });
  }

  double list_radius() const { return kernel_.support() + par_.skin * par_.h; }

  // Verlet lists: the images and the neighbour lists reach 2h + skin, so they stay valid
  // until some particle has moved half the skin; until then only image fields are copied.
  void update_neighbours() {
    times_.neighbours += timed([&] {
      if (!rebuild_) {
        double d2 = 0.0;
#pragma omp parallel for reduction(max : d2) schedule(static)
        for (std::size_t i = 0; i < P.n_material; ++i) d2 = std::max(d2, (P.x[i] - x_build_[i]).squaredNorm());
        const double half_skin = 0.5 * par_.skin * par_.h;
        rebuild_ = d2 > half_skin * half_skin;
      }
      rebuild_ = partition().any(rebuild_);  // all ranks rebuild together
      if (!rebuild_) {
        copy_image_fields(/*with_stress=*/false);
        partition().exchange(P, HaloStage::positions);
        points_.assign(P.x);
        return;
      }
      partition().migrate(P, static_cast<std::size_t>(step_));
      if (par_.reorder_interval > 0 && step_ - last_sort_ >= par_.reorder_interval) {
        sort_material_by_cell();
        last_sort_ = step_;
      }
      build_lists();
      x_build_.assign(P.x.begin(), P.x.begin() + P.n_material);
      rebuild_ = false;
      lists_stale_ = false;
      work_rebuilt_ = true;
      ++rebuilds_;
    });
  }

  // Images, halo and neighbour lists at the current positions.
  void build_lists() {
    make_images();
    partition().build_halo(P, list_radius());
    find_neighbours();
    find_friction_images();
  }

  // Images of the boundary planes (core/solver_images.hpp).
  void find_friction_images();
  void make_images();
  void build_composites();
  void copy_image_fields(bool with_stress);

  void refresh_images() { copy_image_fields(/*with_stress=*/true); }

  void find_neighbours() {
    {
      const double radius = list_radius();
      points_.assign(P.x);
      grid_.build(P.x, radius, &P.key);
      const std::size_t nm = P.n_material, no = P.n_owned(), hw = P.halo_wall_begin;
      nl_.build(grid_, points_.view(), 0, nm, radius, [](std::size_t, std::size_t) { return true; });
      // Walls list material and image neighbours only: [0, nm) and [n_owned, n) but for the
      // halo's walls; a wall with no material in reach is not searched.
      if (P.n_wall) {
        auto material = [nm, no, hw](std::size_t j) { return j < nm || (j >= no && j < hw); };
        grid_.mark(material);
        wall_nl_.build(grid_, points_.view(), nm, no, radius,
                       [&](std::size_t, std::size_t j) { return material(j); },
                       [&](std::size_t w) { return grid_.stencil_marked(P.x[w]); });
      }
    }
  }

  void sort_material_by_cell() {
    CellGrid<D> g;
    g.build(std::vector<Vec<D>>(P.x.begin(), P.x.begin() + P.n_material), list_radius());
    reorder_material(g.cell_order(), P.n_material);
  }

 public:
  // Keeps material particles order[0..n_keep) in that order, drops the rest; walls follow.
  void reorder_material(const std::vector<std::uint32_t>& order, std::size_t n_keep) {
    reorder_fields(P, order, n_keep);
    rebuild_ = true;
    lists_stale_ = true;
  }

 private:
  void compute_gradients_stress() {
    times_.gradients += timed([&] {
      P.refresh_volume();
      GradientPass<D, Rheology>::pack(P, gradient_records_);
      GradientPass<D, Rheology> pass{P, eos_, rheology_, kernel_.W(0.0), gradient_records_.data()};
      pair_loop<D>(points_.view(), nl_, kernel_, 0, n_awake(), pass, awake());
    });
  }

  void extrapolate_walls() {
    if (!P.n_wall) return;
    times_.walls += timed([&] {
      WallPass<D> pass{P, eos_, gravity_};
      pair_loop<D>(points_.view(), wall_nl_, kernel_, walls_begin(), walls_end(), pass, live_walls());
    });
  }

  void extrapolate_wall_stress() {
    if (!P.n_wall) return;
    times_.walls += timed([&] {
      WallStressPass<D, Rheology> pass{P, eos_, rheology_, gravity_};
      pair_loop<D>(points_.view(), wall_nl_, kernel_, walls_begin(), walls_end(), pass, live_walls());
    });
  }

  void compute_rates() {
    times_.forces += timed([&] {
      P.refresh_sigma_rho2();
      ForcePass<D>::pack(P, image_mu_.empty() ? nullptr : image_mu_.data(), force_records_);
      if (image_mu_.empty()) {
        ForcePass<D> pass{P, force_parameters(), gravity_, force_records_.data()};
        pair_loop<D>(points_.view(), nl_, kernel_, 0, n_awake(), pass, awake());
      } else {
        floor_push_.resize(P.n_material);
        ForcePass<D, true> pass{P, force_parameters(), gravity_, force_records_.data(), floor_push_.data()};
        pair_loop<D>(points_.view(), nl_, kernel_, 0, n_awake(), pass, awake());
      }
    });
  }

  ForceParameters force_parameters() const {
    return {par_.h, par_.sound_speed, par_.rho0, par_.alpha, par_.delta, kernel_.W(par_.dx)};
  }

  // The wall contact. A free-slip or Coulomb wall (and a mirror floor) is its material's mirror
  // images, which push back what comes near; what still gets past the plane is pushed out by a
  // FaceContact as stiff as the material, omega = c / (2 dx) (omega dt = 0.175 at the paper's
  // step, Eq. 27 with C_CFL = 0.2 and h = 1.75 dx). The paper's Eq. 21,
  // f = c^2 ((r0/d)^4 - (r0/d)^2) / d within r0 = dx/4, is not used: its stiffness
  // |df/dd| >= 2 c^2 / r0^2 gives omega dt >= 4 sqrt(2) (h/dx) C_CFL = 1.98 at C_CFL = 0.2,
  // at or past the leap-frog's stability limit of 2 over its whole range, so a particle that
  // reaches it is thrown back faster than it came (4.4 m/s in, 42 m/s out, on the baffle
  // strip at dx = 10 mm: docs/theory/numerical-choices.md).
  //
  // Thin structures. At coarse dx a baffle is only a few particles thick, and its virtual
  // particles fill less than the 2h of support: to the material in front of it the empty lee
  // looks like a free surface, and the pressure of a pile can push a particle into the face.
  // So a structure also pushes out what has got into it, by the same contact. It acts from
  // the face inwards, not before it, so the virtual particles alone stop the material in
  // front: a particle thrown at a face at 6 m/s stops v / (omega e) = 1.3 mm inside it at
  // dx = 10 mm.
  Vec<D> structure_push(const SolidBox<D>& box, const Vec<D>& x, const Vec<D>& v) const {
    Vec<D> n;
    const double d = box.clearance(x, n);
    return contact_.acceleration(d, n, v);
  }

  void apply_boundary_forces() {
    if (planes_.empty() && solids_.empty()) return;
    const double dt = par_.dt;
#pragma omp parallel for schedule(static)
    for (std::size_t i = 0; i < P.n_material; ++i) {
      if (asleep(i)) continue;
      for (const auto& box : solids_) P.dv[i] += structure_push(box, P.x[i], P.v[i]);
      for (const auto& pl : planes_) {
        if (!pl.contact) continue;
        const Vec<D> push = wall_contact_.acceleration(pl.distance(P.x[i]), pl.normal, P.v[i]);
        P.dv[i] += push;
        if (pl.friction > 0.0 && push != Vec<D>::Zero())
          P.dv[i] += CoulombTraction<D>{pl.friction, 0.0}.contact(push.dot(pl.normal), pl.normal, P.v[i] + dt * P.dv[i], dt);
      }
      // The viscous push of a Coulomb floor's images (Eq. 10, weighted by mu in the force
      // pass) has its friction too: a heap settling onto the floor leans on it.
      if (!image_mu_.empty()) {
        const double push = floor_push_[i].norm();
        if (push > 0.0)
          P.dv[i] += CoulombTraction<D>{1.0, 0.0}.contact(push, floor_push_[i] / push, P.v[i] + dt * P.dv[i], dt);
      }
    }
  }

  // Eqs. 24-25, and Eq. 26 in its second-order form x_{n+1} = x_n + dt v_{n+1/2}.
  void update_full_step() {
    const double dt = par_.dt;
    times_.update += timed([&] {
#pragma omp parallel for schedule(static)
      for (std::size_t i = 0; i < P.n_material; ++i) {
        LeapFrog::full(P.rho_n[i], P.drho[i], dt);
        P.rho_n[i] = std::max(P.rho_n[i], par_.density_floor);
        LeapFrog::full(P.v_n[i], P.dv[i], dt);
        LeapFrog::full(P.x_n[i], P.v[i], dt);
      }
    });
  }

  // Eq. 28 magnitude and Eq. 33 threshold; Eq. 29 corrections with the gradients of pass 1.
  void shift_particles() {
    double vmax2 = 0.0;
#pragma omp parallel for reduction(max : vmax2) schedule(static)
    for (std::size_t i = 0; i < P.n_material; ++i) vmax2 = std::max(vmax2, P.v_n[i].squaredNorm());
    const double vmax_old = v_max_;
    v_max_ = partition().max(std::sqrt(vmax2));
    if (!par_.shifting) return;
    const double h = par_.h;
    const double scale = -par_.shifting_coefficient * (par_.dt * vmax_old / h) * (4.0 * h * h);
    times_.update += timed([&] {
#pragma omp parallel for schedule(static)
      for (std::size_t i = 0; i < P.n_material; ++i) {
        const double w = P.kernel_sum[i];
        if (w < par_.shifting_threshold || asleep(i)) continue;
        Vec<D> dr = scale * P.shift[i];
        // Near the free surface (Lind et al. 2012): no shift along the surface normal, which
        // would otherwise push particles out and slowly inflate a body at rest.
        if (w < par_.shifting_surface) {
          const double nn = P.surface_normal[i].squaredNorm();
          if (nn > 0.0) dr -= (dr.dot(P.surface_normal[i]) / nn) * P.surface_normal[i];
        }
        P.x_n[i] += dr;                             // Eq. 30
        P.rho_n[i] = std::max(P.rho_n[i] + dr.dot(P.grad_rho[i]), par_.density_floor);  // Eqs. 29, 31
        P.v_n[i] += P.grad_v[i] * dr;               // Eqs. 29, 32
      }
    });
  }

  // Periodic wrap, symmetry planes, open walls and the watchdog (core/solver_domain.hpp).
  std::optional<Failure> enforce_domain();

  // Sleep. A material particle falls asleep once, for sleep_steps steps in a row, it and every
  // material particle of its list (images and halo included) were slower than the sleep speed
  // and its |Drho/Dt| stayed below rho0 v_s / h (the rate a divergence v_s / h gives). Asleep,
  // it keeps x, rho, p, sigma and its first-pass gradients, v = 0 and Dv/Dt = Drho/Dt = 0, so
  // the integrator leaves it where it is; its own pair sums are not computed, and its
  // neighbours read its frozen fields. It wakes at the end of a step in which any particle of
  // its list moved faster than the sleep speed: material, or a wall whose extrapolated
  // velocity (WallPass) shows the material around it moving. Both decisions are made at the
  // end of the step, so that the next step's halo exchange and images carry them.
  double sleep_speed() const { return par_.sleep_speed * peak_speed_; }
  bool frozen(std::size_t j) const { return P.calm[j] > static_cast<double>(sleep_steps_); }

  void settle() {
    if (!par_.sleep) return;
    peak_speed_ = std::max(peak_speed_, v_max_);
    const double vs2 = sleep_speed() * sleep_speed(), drho_max = par_.rho0 * sleep_speed() / par_.h;
    const double S = static_cast<double>(sleep_steps_);
    std::size_t events = 0;
    times_.update += timed([&] {
#pragma omp parallel for reduction(+ : events) schedule(dynamic, 256)
      for (std::size_t i = 0; i < P.n_material; ++i) {
        if (P.calm[i] >= S) {  // asleep: wakes, or is frozen from its second step on
          bool moved = false;
          for (const std::uint32_t* j = nl_.begin(i); !moved && j != nl_.end(i); ++j) moved = P.v[*j].squaredNorm() > vs2;
          if (moved) { P.calm[i] = 0.0; ++events; }
          else if (P.calm[i] == S) { P.calm[i] = S + 1.0; ++events; }
          continue;
        }
        bool calm = P.v_n[i].squaredNorm() < vs2 && std::abs(P.drho[i]) < drho_max;
        for (const std::uint32_t* j = nl_.begin(i); calm && j != nl_.end(i); ++j)
          calm = P.is_wall(*j) || P.v[*j].squaredNorm() < vs2;
        P.calm[i] = calm ? P.calm[i] + 1.0 : 0.0;
        if (P.calm[i] >= S) {
          P.v_n[i].setZero(); P.dv[i].setZero(); P.drho[i] = 0.0;
          ++events;
        }
      }
    });
    sleep_events_ += events;
  }

  // The material and walls the passes compute, made again after a sleep event or a list
  // build. A wall is computed when any material in its reach is awake or fell asleep at the
  // last step (otherwise its inputs are those of its last evaluation), at every list build
  // (its list changed), and when nothing is in its reach (WallPass resets it).
  void plan_work() {
    rebuilt_walls_ = work_rebuilt_;
    if (!par_.sleep) return;
    // Every rank: an event of another rank changes the calm of this rank's halo.
    if (!partition().any(sleep_events_ > 0) && !work_rebuilt_) return;
    times_.update += timed([&] {
      awake_.clear();
      for (std::uint32_t i = 0; i < P.n_material; ++i)
        if (!asleep(i)) awake_.push_back(i);
      all_awake_ = awake_.size() == P.n_material;
      live_.clear();
      if (!all_awake_)
        for (std::size_t w = P.n_material; w < P.n_owned() && P.n_wall; ++w) {
          bool live = wall_nl_.count(w) == 0;
          for (const std::uint32_t* j = wall_nl_.begin(w); !live && j != wall_nl_.end(w); ++j) live = !frozen(*j);
          if (live) live_.push_back(static_cast<std::uint32_t>(w));
        }
    });
    sleep_events_ = 0;
    work_rebuilt_ = false;
  }
  // The passes' ranges: every particle while none sleeps (the contiguous path), else the lists.
  std::size_t n_awake() const { return all_awake_ ? P.n_material : awake_.size(); }
  const std::uint32_t* awake() const { return all_awake_ ? nullptr : awake_.data(); }
  bool every_wall() const { return all_awake_ || rebuilt_walls_; }
  std::size_t walls_begin() const { return every_wall() ? P.n_material : 0; }
  std::size_t walls_end() const { return every_wall() ? P.n_owned() : live_.size(); }
  const std::uint32_t* live_walls() const { return every_wall() ? nullptr : live_.data(); }

 public:
  void set_period(double period) { period_ = period; }

 private:
  Partition<D>& partition() const {
    static Partition<D> serial;
    return partition_ ? *partition_ : serial;
  }
  Partition<D>* partition_ = nullptr;
  SolverParameters par_;
  WendlandC2<D> kernel_;
  LinearEos eos_;
  Rheology rheology_;
  Vec<D> gravity_;
  FaceContact<D> wall_contact_;  // planes
  FaceContact<D> contact_;       // structures (numerics.structure_contact)
  std::vector<ImageGenerator<D>> images_;
  std::vector<std::vector<int>> friction_of_;  // per subset of generators: those with friction
  std::vector<double> image_mu_;  // per particle: mu of a Coulomb floor's image, else 0
  std::vector<Vec<D>> floor_push_;  // per material particle: mu x the images' Eq. 10 force
  // The fields of every particle that the two material passes read from j, packed per particle.
  Records<GradientPass<D, Rheology>::kRecordWidth> gradient_records_;
  Records<ForcePass<D>::kRecordWidth> force_records_;
  PaddedPoints<D> points_;  // P.x as the SIMD selection reads it, refreshed with the image positions
  std::vector<Isometry<D>> composite_;
  std::vector<bool> valid_subset_;
  std::vector<DomainPlane<D>> planes_;
  std::vector<SolidBox<D>> solids_;
  CellGrid<D> grid_;
  NeighbourList nl_, wall_nl_;
  StageTimes times_;
  std::vector<Vec<D>> x_build_;  // material positions at the last list build
  bool rebuild_ = true;
  bool lists_stale_ = false;
  std::int64_t rebuilds_ = 0, last_sort_ = -1000000;
  double time_ = 0.0;
  std::int64_t step_ = 0;
  double v_max_ = 0.0;
  double period_ = 0.0;
  // Sleep: the steps a particle must stay calm, the material and walls the passes compute
  // (while some material sleeps), and whether those lists must be made again.
  std::int64_t sleep_steps_;
  double peak_speed_ = 0.0;
  std::vector<std::uint32_t> awake_, live_;
  bool all_awake_ = true, rebuilt_walls_ = false, work_rebuilt_ = true;
  std::size_t sleep_events_ = 0;
  std::int64_t removed_ = 0;
  double max_penetration_ = 0.0;
  double removed_mass_ = 0.0;
  double removed_energy_ = 0.0;
};

}  // namespace sph

#include "core/solver_domain.hpp"
#include "core/solver_images.hpp"
