// The native laws, trajectories and differentiator (libmocosim_blocks): the unit every one of
// them is, and what each source file defines for the others. blocks.cpp: loading and the FMI
// functions; laws.cpp: the joint-space laws; adaptive.cpp: the adaptive laws; task.cpp: task
// space, the trajectories and the differentiator. The build compiles them side by side
// (fmus/native.py LIBRARIES: blocks.cpp and laws.cpp as one translation unit).
#pragma once

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/energy.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/spatial.hpp>
#include <pinocchio/algorithm/regressor.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "declared.hpp"
#include "robot.hpp"


namespace mocosim::native {

using Vec = Eigen::VectorXd;
using Map = Eigen::Map<Eigen::VectorXd>;

// Kind, Var, is_law, is_trajectory, n_chi, Declared: declared.hpp, generated from the Python declarations
inline bool is_adaptive(Kind k) {
    return k == ADAPTIVE_SLOTINE_LI || k == ADAPTIVE_SLOTINE_LI_KP || k == ADAPTIVE_DESIRED_COMPENSATION
           || k == ADAPTIVE_COMPUTED_TORQUE;
}

struct Unit {
    Kind kind;
    int n = 0;
    std::vector<double> v;                       // every variable, by value reference
    int slot[N_VARS];                            // each declared variable's first value reference (-1: not this unit's)
    int size[N_VARS];                            // and its number of elements
    bool has_model = false;
    pinocchio::Model model;
    pinocchio::Data* data = nullptr;
    Vec Fv, Fc, Foff;
    Vec x;                                       // state (the integral of e; chi_hat for the adaptive laws)
    double t = 0.0;
    bool fresh = false;
    Vec w, tau;                                  // work vectors
    Vec a;                                       // the inertia bound a_j (unit.txt `bound`; NaN without)
    int first_output = 0;                        // value references >= this cannot be set

    int first(Var x) const {                     // a variable another unit declares: a bug, thrown (an FMI error)
        int s = slot[(int)x];
        if (s < 0) throw std::out_of_range(std::string("the unit declares no variable ") + VAR_NAMES[(int)x]);
        return s;
    }
    double* at(Var x) { return &v[first(x)]; }
    Map vec(Var x) { return Map(at(x), n); }
    Map full(Var x) { return Map(at(x), size[(int)x]); }  // any size
    pinocchio::FrameIndex ee = 0;
    Vec X0;                                      // task_quintic: the tool's pose at q_start
    Vec chi_b;                                   // adaptive laws: the belief's chi (from the model, at load)
    std::vector<bool> mask;                      // adaptive laws: the adapted entries (`adapt`, fixed at init)
    bool initialised = false;                    // past fmi2ExitInitializationMode
    mocosim::Logger log;                         // the importer's logger

    // the FMI 2.0 adapter's unit (fmi2.hpp; blocks.cpp)
    static constexpr const char* WHAT = "the unit";
    static constexpr const char* LOAD_ERROR =
        "resources/unit.txt (or the law's resources/model.txt) is missing or names no unit of this library";
    ~Unit() { delete data; }
    bool load(const std::string& dir);
    std::vector<double>& vars() { return v; }
    Vec& state() { return x; }
    void exit_initialization();
    double read(fmi2ValueReference vr);
    void inputs_set() { fresh = false; }
    void step(double t, double h);
    void restored() { fresh = false; }
};

struct Gains { Vec Kp, Kd, Ki; };
struct Task { Eigen::MatrixXd J; Vec e_x, de_x; };
struct Quintic { Vec X, dX, ddX, q, dq, ddq; };

// laws.cpp
void add_friction(const Unit& u, const Vec& dq, Vec& tau);
Vec rnea_cw(Unit& u, const Vec& q, const Vec& v, const Vec& w, const Vec& a);
double quadratic_A(Unit& u, const Vec& q, const Vec& x);
void bandwidth_gains(const Map& omega, const Map& xi, Vec& Kp, Vec& Kd);
Gains gains(Unit& u);
void law_output(Unit& u);
// adaptive.cpp
Vec belief_chi(const Unit& u);
const std::vector<bool>& mask_of(Unit& u);
void adaptive_output(Unit& u, const Map& e);
void adaptive_initial_state(Unit& u);
void adaptive_step(Unit& u, double h);
void craig_output(Unit& u, const Map& e, const Map& de);
void craig_step(Unit& u, double h);
// task.cpp
Vec pose_vector(Unit& u, const Vec& q);
Task task_terms(Unit& u, const Vec& q, const Vec& dq);
Quintic task_quintic(Unit& u, double t);
void task_output(Unit& u);
void trajectory_output(Unit& u);
Vec differentiator_estimate(Unit& u);

}  // namespace mocosim::native
