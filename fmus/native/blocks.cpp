// Native laws, trajectories and the differentiator as FMI 2.0 co-simulation units over
// pinocchio: the same equations and variables as their Python Blocks (controllers/), selected by
// resources/unit.txt (written by fmus/native.py from the declaration; robot.hpp `Layout`)
// and, for laws, resources/model.txt: the robot as the controller believes it (the format of
// plant.cpp's). Every variable (Real or Integer) lives in one array indexed by value reference.
// Outputs are computed on demand from the inputs last set (direct feedthrough); doStep advances
// the state x. FMU state get/set/serialize copies (t, x, values).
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

#include "robot.hpp"

namespace {

using Vec = Eigen::VectorXd;
using Map = Eigen::Map<Eigen::VectorXd>;

enum Kind { CT, CT_POSITION, CT_PREDICTIVE, PD_GRAVITY, PID, PADEN_PANJA, PADEN_PANJA_FILTERED, SLOTINE_LI, WEN,
            ADAPTIVE_SL, ADAPTIVE_SL_KP, ADAPTIVE_DC, ADAPTIVE_CT, TASK_CT, TASK_PID, CONSTANT, QUINTIC, SINES, TASK_QUINTIC, DIFFERENTIATOR };
bool is_law(Kind k) { return k < CONSTANT; }
bool is_trajectory(Kind k) { return k >= CONSTANT && k < DIFFERENTIATOR; }
bool is_adaptive(Kind k) { return k == ADAPTIVE_SL || k == ADAPTIVE_SL_KP || k == ADAPTIVE_DC || k == ADAPTIVE_CT; }

struct Unit {
    Kind kind;
    int n = 0;
    std::vector<double> v;                       // every variable, by value reference
    std::map<std::string, std::pair<int, int>> layout;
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

    double* at(const char* name) { return &v[layout.at(name).first]; }
    Map vec(const char* name) { return Map(at(name), n); }
    Map full(const char* name) { auto& l = layout.at(name); return Map(&v[l.first], l.second); }  // any size
    pinocchio::FrameIndex ee = 0;
    Vec X0;                                      // task_quintic: the tool's pose at q_start
    Vec chi_b;                                   // adaptive laws: the belief's chi (from the model, at load)
    std::vector<bool> mask;                      // adaptive laws: the adapted entries (`adapt`, fixed at init)
    bool initialised = false;                    // past fmi2ExitInitializationMode
};

bool load_model(Unit& u, const std::string& dir) {
    mocosim::Robot r;
    if (!mocosim::load_robot(dir, r) || r.n != u.n) return false;
    u.model = r.model;
    u.Fv = r.Fv; u.Fc = r.Fc; u.Foff = r.Foff;
    u.ee = r.ee;
    u.data = new pinocchio::Data(u.model);
    u.has_model = true;
    return true;
}

// every Block this library implements, by name (fmus/native.py reads this table: the one list)
const std::map<std::string, Kind> kinds = {
        {"computed_torque", CT}, {"computed_torque_position", CT_POSITION},
        {"computed_torque_predictive", CT_PREDICTIVE}, {"pd_gravity", PD_GRAVITY}, {"pid", PID},
        {"paden_panja", PADEN_PANJA}, {"paden_panja_filtered", PADEN_PANJA_FILTERED},
        {"passivity_reference_velocity", SLOTINE_LI}, {"lyapunov_wen", WEN},
        {"adaptive_slotine_li", ADAPTIVE_SL}, {"adaptive_slotine_li_kp", ADAPTIVE_SL_KP},
        {"adaptive_desired_compensation", ADAPTIVE_DC}, {"adaptive_computed_torque", ADAPTIVE_CT},
        {"task_computed_torque", TASK_CT}, {"task_pid", TASK_PID},
        {"constant", CONSTANT}, {"quintic", QUINTIC}, {"sines", SINES}, {"task_quintic", TASK_QUINTIC},
        {"differentiator", DIFFERENTIATOR}};

Vec belief_chi(const Unit& u);

bool load(Unit& u, const std::string& dir) {
    mocosim::Layout L;
    if (!mocosim::load_layout(dir, L)) return false;
    auto k = kinds.find(L.kind);
    if (k == kinds.end()) return false;
    u.kind = k->second;
    u.n = L.n;
    u.layout = L.vars;
    u.first_output = L.first_output;
    if (!L.bound.empty()) u.a = Eigen::Map<Vec>(L.bound.data(), u.n);
    u.v.assign(L.size, 0.0);
    std::copy(L.start.begin(), L.start.end(), u.v.begin());
    // the state: chi_hat (+ Craig's dq_prev, filtered ddq, has-previous flag), the differentiator's, an integral
    int nx = u.kind == ADAPTIVE_CT ? 16 * u.n + 1 : is_adaptive(u.kind) ? 14 * u.n
             : u.kind == DIFFERENTIATOR ? 2 * u.n + 2 : u.kind == TASK_PID ? 6 : u.n;
    u.x = Vec::Zero(nx);
    u.w = Vec::Zero(u.n);
    u.tau = Vec::Zero(u.n);
    if (!is_law(u.kind) && u.kind != TASK_QUINTIC) return true;
    if (!load_model(u, dir)) return false;  // the laws' and the IK's robot
    if (is_adaptive(u.kind)) u.chi_b = belief_chi(u);
    return true;
}

// friction of the controller's model: Fv dq + Fc s + Foff |s|, s = sign(dq) (model.py `friction`)
void add_friction(const Unit& u, const Vec& dq, Vec& tau) {
    for (int i = 0; i < u.n; i++) {
        double s = (dq[i] > 0) - (dq[i] < 0);
        tau[i] += u.Fv[i] * dq[i] + u.Fc[i] * s + u.Foff[i] * std::fabs(s);
    }
}

// A(q) a + C(q, v) w + Q(q) from three Newton-Euler calls (C is bilinear-symmetric), as
// RobotModel.rnea_cw: rnea(q, 0, a) + (rnea(q, v + w, 0) - rnea(q, v - w, 0)) / 4
Vec rnea_cw(Unit& u, const Vec& q, const Vec& v, const Vec& w, const Vec& a) {
    Vec z = Vec::Zero(u.n);
    Vec t0 = pinocchio::rnea(u.model, *u.data, q, z, a);
    Vec t1 = pinocchio::rnea(u.model, *u.data, q, Vec(v + w), z);
    Vec t2 = pinocchio::rnea(u.model, *u.data, q, Vec(v - w), z);
    return t0 + 0.25 * (t1 - t2);
}

// x^T A(q) x with A from the CRBA (upper triangle mirrored)
double quadratic_A(Unit& u, const Vec& q, const Vec& x) {
    pinocchio::crba(u.model, *u.data, mocosim::CRef(q));
    Eigen::MatrixXd A = u.data->M.selfadjointView<Eigen::Upper>();
    return x.dot(A * x);
}

// Kp = omega^2, Kd = 2 xi omega per coordinate [14.26] (computed_torque.py bandwidth_gains)
void bandwidth_gains(const Map& omega, const Map& xi, Vec& Kp, Vec& Kd) {
    Kp = omega.cwiseProduct(omega);
    Kd = 2.0 * xi.cwiseProduct(omega);
}

// ---- the adaptive laws (controllers/adaptive.py): chi of RobotModel.chi(), 14 n entries: per body
// [m, mc, I] (10), then rotor inertia, Fv, Fc, Foff per joint
Vec belief_chi(const Unit& u) {
    int n = u.n, k = 10 * n;
    Vec chi(14 * n);
    for (int i = 1; i <= n; i++) chi.segment<10>(10 * (i - 1)) = u.model.inertias[i].toDynamicParameters();
    chi.segment(k, n) = u.model.armature;
    chi.segment(k + n, n) = u.Fv;
    chi.segment(k + 2 * n, n) = u.Fc;
    chi.segment(k + 3 * n, n) = u.Foff;
    return chi;
}

// adapt_mask: 0 every entry, 1 the last body's 10 inertial ones (the payload), 2 the 10 n inertial ones
std::vector<bool> adapt_mask(int n, int mode) {
    int k = 10 * n;
    std::vector<bool> m(14 * n, mode != 1);
    if (mode == 1) for (int i = k - 10; i < k; i++) m[i] = true;
    if (mode == 2) for (int i = k; i < 14 * n; i++) m[i] = false;
    return m;
}

// the adapted entries: fixed once initialised (the parameter `adapt` is), computed each time before
const std::vector<bool>& mask_of(Unit& u) {
    if (!u.initialised || u.mask.empty()) u.mask = adapt_mask(u.n, (int)*u.at("adapt"));
    return u.mask;
}

Eigen::MatrixXd joint_regressor(Unit& u, const Vec& q, const Vec& v, const Vec& a) {
    return pinocchio::computeJointTorqueRegressor(u.model, *u.data, q, v, a);
}

// [Y, diag(acc), diag(vel), diag(s), diag(|s|)], s = sign(sgn) (model.py regressor / regressor_sl)
Eigen::MatrixXd with_rotor_and_friction(const Unit& u, const Eigen::MatrixXd& Y, const Vec& acc, const Vec& vel,
                                        const Vec& sgn) {
    int n = u.n, k = 10 * n;
    Eigen::MatrixXd Phi = Eigen::MatrixXd::Zero(n, 14 * n);
    Phi.leftCols(k) = Y;
    for (int i = 0; i < n; i++) {
        double s = (sgn[i] > 0) - (sgn[i] < 0);
        Phi(i, k + i) = acc[i];
        Phi(i, k + n + i) = vel[i];
        Phi(i, k + 2 * n + i) = s;
        Phi(i, k + 3 * n + i) = std::fabs(s);
    }
    return Phi;
}

// e_r and Phi of the adaptive law: [14.94] at (q, dq, dq_r, ddq_r), or [14.3] at the desired state (DC)
Eigen::MatrixXd adaptive_terms(Unit& u, Vec& e_r) {
    Vec q = u.vec("q"), dq = u.vec("dq"), qd = u.vec("q_d"), dqd = u.vec("dq_d"), ddqd = u.vec("ddq_d");
    Map L = u.vec("Lambda");
    Vec e = qd - q, de = dqd - dq;
    e_r = de + L.cwiseProduct(e);
    if (u.kind == ADAPTIVE_DC) return with_rotor_and_friction(u, joint_regressor(u, qd, dqd, ddqd), ddqd, dqd, dqd);
    Vec dq_r = dqd + L.cwiseProduct(e), ddq_r = ddqd + L.cwiseProduct(de), z = Vec::Zero(u.n);
    Eigen::MatrixXd Y = joint_regressor(u, q, z, ddq_r);
    Y += 0.25 * (joint_regressor(u, q, Vec(dq + dq_r), z) - joint_regressor(u, q, Vec(dq - dq_r), z));
    return with_rotor_and_friction(u, Y, ddq_r, dq_r, dq);
}

void adaptive_output(Unit& u, const Map& e) {  // [14.87] (+ Kp e [14.98]; + Kp e + Kn |e| e_r [14.105])
    Vec e_r;
    Eigen::MatrixXd Phi = adaptive_terms(u, e_r);
    Map Kd = u.vec("Kd");
    u.tau = Phi * u.x + Kd.cwiseProduct(e_r);
    bool kp = u.kind != ADAPTIVE_SL;
    if (kp) u.tau += u.vec("Kp").cwiseProduct(e);
    if (u.kind == ADAPTIVE_DC) u.tau += *u.at("Kn") * e.norm() * e_r;
    u.vec("tau") = u.tau;
    u.vec("e_r") = e_r;
    // V [14.88] (+ 1/2 e^T Kp e [14.103]) + 1/2 chi~^T F chi~, chi~ = chi_belief - chi_hat, F = 1/gamma
    double V = 0.5 * quadratic_A(u, Vec(u.vec("q")), e_r);
    if (kp) V += 0.5 * e.dot(u.vec("Kp").cwiseProduct(e));
    const double* gamma = u.at("gamma");
    const std::vector<bool>& mask = mask_of(u);
    const Vec& chi = u.chi_b;
    Vec par = Vec::Zero(14 * u.n);
    for (int i = 0; i < 14 * u.n; i++) {
        double d = chi[i] - u.x[i];
        if (mask[i] && gamma[i] > 0) par[i] = d * d * (1.0 / gamma[i]);
    }
    *u.at("V") = V + 0.5 * par.sum();
    Map(u.at("chi_hat"), 14 * u.n) = u.x;
}

void adaptive_initial_state(Unit& u) {  // chi_hat(0): the belief's chi, or 0 on the adapted entries
    u.x.setZero();
    u.x.head(14 * u.n) = u.chi_b;
    if (*u.at("estimate0") != 0) {
        const std::vector<bool>& mask = mask_of(u);
        for (int i = 0; i < 14 * u.n; i++) if (mask[i]) u.x[i] = 0.0;
    }
}

void adaptive_step(Unit& u, double h) {  // chi_hat += h F^-1 Phi^T e_r on the adapted entries [14.96]
    Vec e_r;
    Eigen::MatrixXd Phi = adaptive_terms(u, e_r);
    Vec g = Phi.transpose() * e_r;
    const double* gamma = u.at("gamma");
    const std::vector<bool>& mask = mask_of(u);
    for (int i = 0; i < 14 * u.n; i++) u.x[i] += h * (mask[i] ? gamma[i] * g[i] : 0.0);
}

// the gains in use: as given, or where omega_j > 0 by the tuning of [14.10] from the inertia bound a_j
// (pd.py: Kp = a w^2, Kd = 2 a w; pid.py triple_pole_gains: Kp = 3 a w^2, Kd = max(3 a w - Fv, 0), Ki = a w^3)
struct Gains { Vec Kp, Kd, Ki; };
Gains gains(Unit& u) {
    Gains g{u.vec("Kp"), u.vec("Kd"), u.kind == PID ? Vec(u.vec("Ki")) : Vec::Zero(u.n)};
    Map w = u.vec("omega");
    for (int j = 0; j < u.n; j++) {
        if (!(w[j] > 0)) continue;
        double a = u.a.size() == u.n ? u.a[j] : NAN;
        if (u.kind == PID) {
            g.Kp[j] = 3 * a * w[j] * w[j];
            g.Kd[j] = std::max(3 * a * w[j] - u.Fv[j], 0.0);
            g.Ki[j] = a * w[j] * w[j] * w[j];
        } else {
            g.Kp[j] = a * w[j] * w[j];
            g.Kd[j] = 2 * a * w[j];
        }
    }
    return g;
}

// ---- task space (computed_torque.py TaskComputedTorque, TaskPID; task.py): X = [p, theta u] of the
// end-effector frame, J its LOCAL_WORLD_ALIGNED Jacobian, e_x = [p_d - p, log(R_d R^T)]
// ---- task-space kinematics of the end-effector frame (task.py pose_vector, task_error; model.py)
Vec pose_vector(Unit& u, const Vec& q) {  // X = [p, log(R)] of the tool
    pinocchio::framesForwardKinematics(u.model, *u.data, q);
    const pinocchio::SE3& T = u.data->oMf[u.ee];
    Vec X(6);
    X.head<3>() = T.translation();
    X.tail<3>() = pinocchio::log3(Eigen::Matrix3d(T.rotation()));
    return X;
}

Vec task_error_at(Unit& u, const Vec& X, const Vec& q) {  // [p_d - p, log(R_d R^T)]
    pinocchio::framesForwardKinematics(u.model, *u.data, q);
    const pinocchio::SE3& T = u.data->oMf[u.ee];
    Eigen::Vector3d th = X.segment<3>(3);
    Eigen::Matrix3d R_d = pinocchio::exp3(th);
    Vec e(6);
    e.head<3>() = X.head<3>() - T.translation();
    e.tail<3>() = pinocchio::log3(Eigen::Matrix3d(R_d * T.rotation().transpose()));
    return e;
}

Eigen::MatrixXd jacobian_at(Unit& u, const Vec& q) {
    Eigen::Matrix<double, 6, Eigen::Dynamic> J = Eigen::Matrix<double, 6, Eigen::Dynamic>::Zero(6, u.n);  // (the
    pinocchio::computeFrameJacobian(u.model, *u.data, q, u.ee, pinocchio::LOCAL_WORLD_ALIGNED, J);  // library's type)
    return J;
}

Vec jdot_qdot(Unit& u, const Vec& q, const Vec& dq) {  // J_dot dq: the classical acceleration at ddq = 0
    pinocchio::forwardKinematics(u.model, *u.data, q, dq, Vec::Zero(u.n));
    pinocchio::Motion a = pinocchio::getFrameClassicalAcceleration(u.model, *u.data, u.ee, pinocchio::LOCAL_WORLD_ALIGNED);
    Vec out(6);
    out << a.linear(), a.angular();
    return out;
}

struct Task { Eigen::MatrixXd J; Vec e_x, de_x; };

Task task_terms(Unit& u, const Vec& q, const Vec& dq) {
    Task k;
    k.J = jacobian_at(u, q);
    k.e_x = task_error_at(u, Vec(u.full("X_d")), q);
    k.de_x = Vec(u.full("dX_d")) - k.J * dq;
    return k;
}

// J^T (J J^T + lambda^2 I)^-1 = (J^T J + lambda^2 I)^-1 J^T, the smaller Gram matrix solved: the
// damped generalized inverse (task.py generalized_inverse)
Eigen::MatrixXd generalized_inverse(const Eigen::MatrixXd& J, double damping) {
    long m = J.rows(), n = J.cols();
    if (n < m) {
        Eigen::MatrixXd M = J.transpose() * J + damping * damping * Eigen::MatrixXd::Identity(n, n);
        return M.partialPivLu().solve(Eigen::MatrixXd(J.transpose()));
    }
    Eigen::MatrixXd M = J * J.transpose() + damping * damping * Eigen::MatrixXd::Identity(m, m);
    return J.transpose() * M.partialPivLu().solve(Eigen::MatrixXd::Identity(m, m));
}


// ---- task_quintic (trajectories.py TaskQuintic; task.py inverse_geometry)
// q_d = g(X_d) [14.18]: damped Newton from q0, the null space toward q_rest; stops once e^T e < 1e-12
Vec inverse_geometry(Unit& u, const Vec& X, const Vec& q0, const Vec& q_rest, double damping) {
    Vec q = q0;
    for (int it = 0; it < 50; it++) {
        Vec e = task_error_at(u, X, q);
        Eigen::MatrixXd J = jacobian_at(u, q);
        Eigen::MatrixXd Jp = generalized_inverse(J, damping);
        Vec step = Jp * e + (Eigen::MatrixXd::Identity(u.n, u.n) - Jp * J) * (0.1 * (q_rest - q));
        q = q + step;
        if (e.dot(e) < 1e-12) break;
    }
    return q;
}

struct Quintic { Vec X, dX, ddX, q, dq, ddq; };
Quintic task_quintic(Unit& u, double t) {  // the line and its joint-space image [14.18]-[14.20]
    double T = *u.at("T");
    double s = std::min(std::max((t - *u.at("t_start")) / T, 0.0), 1.0);
    Vec D = Vec::Zero(6);
    D.head<3>() = u.full("dp");
    double pos = 10 * std::pow(s, 3) - 15 * std::pow(s, 4) + 6 * std::pow(s, 5);
    double vel = (30 * std::pow(s, 2) - 60 * std::pow(s, 3) + 30 * std::pow(s, 4)) / T;
    double acc = (60 * s - 180 * std::pow(s, 2) + 120 * std::pow(s, 3)) / (T * T);
    Quintic k;
    k.X = u.X0 + D * pos;
    k.dX = D * vel;
    k.ddX = D * acc;
    double damping = *u.at("damping");
    k.q = inverse_geometry(u, k.X, u.x, Vec(u.vec("q_start")), damping);
    Eigen::MatrixXd Jp = generalized_inverse(jacobian_at(u, k.q), damping);
    k.dq = Jp * k.dX;
    k.ddq = Jp * (k.ddX - jdot_qdot(u, k.q, k.dq));
    return k;
}

void task_output(Unit& u) {  // [14.33]-[14.35] (resolved acceleration), or the PID through J^T (Fig. 14.2)
    int n = u.n;
    Vec q = u.vec("q"), dq = u.vec("dq");
    Task k = task_terms(u, q, dq);
    Vec Kp(6);
    if (u.kind == TASK_CT) {
        Vec Kd;
        bandwidth_gains(u.full("omega"), u.full("xi"), Kp, Kd);
        Vec w = Vec(u.full("ddX_d")) + Kd.cwiseProduct(k.de_x) + Kp.cwiseProduct(k.e_x);
        Eigen::MatrixXd Jp = generalized_inverse(k.J, *u.at("damping"));
        Vec ddq = Jp * (w - jdot_qdot(u, q, dq));
        Eigen::MatrixXd N = Eigen::MatrixXd::Identity(n, n) - Jp * k.J;  // the null space's posture term
        ddq += N * (*u.at("Kn") * (Vec(u.vec("q_rest")) - q) - *u.at("Dn") * dq);
        u.tau = pinocchio::rnea(u.model, *u.data, q, dq, ddq);
        add_friction(u, dq, u.tau);
    } else {
        Kp = u.full("Kp");
        Vec F = Kp.cwiseProduct(k.e_x) + Vec(u.full("Kd")).cwiseProduct(k.de_x) + Vec(u.full("Ki")).cwiseProduct(u.x);
        u.tau = k.J.transpose() * F - Vec(u.vec("Dq")).cwiseProduct(dq);
        if (*u.at("gravity") != 0) u.tau += pinocchio::computeGeneralizedGravity(u.model, *u.data, q);
    }
    u.vec("tau") = u.tau;
    u.full("e_x") = k.e_x;
    u.full("de_x") = k.de_x;
    *u.at("V") = 0.5 * k.de_x.dot(k.de_x) + 0.5 * k.e_x.dot(Kp.cwiseProduct(k.e_x));
}

// ---- Craig's adaptive computed torque [14.74]-[14.84] (adaptive.py AdaptiveComputedTorque): state
// [chi_hat (14 n), dq of the previous instant (n), filtered ddq (n), has-previous flag]
void craig_output(Unit& u, const Map& e, const Map& de) {
    int n = u.n;
    Vec Kp, Kd;
    bandwidth_gains(u.vec("omega"), u.vec("xi"), Kp, Kd);
    Vec q = u.vec("q"), dq = u.vec("dq"), w = Vec(u.vec("ddq_d")) + Kd.cwiseProduct(de) + Kp.cwiseProduct(e);
    Vec chi = u.x.head(14 * n);
    u.tau = with_rotor_and_friction(u, joint_regressor(u, q, dq, w), w, dq, dq) * chi;  // Phi(q, dq, w) chi_hat
    u.vec("tau") = u.tau;
    u.vec("e_r") = Vec(de) + Vec(e);
    // [14.81] V = x^T P x + chi~^T F chi~, P of craig_P: p11 = (1 + Kp)/(2 Kd) + Kd/(2 Kp), p12 = 1/(2 Kp),
    // p22 = (1 + Kp)/(2 Kp Kd)
    double V = 0, par = 0;
    for (int j = 0; j < n; j++) {
        double p11 = (1 + Kp[j]) / (2 * Kd[j]) + Kd[j] / (2 * Kp[j]), p12 = 1 / (2 * Kp[j]);
        double p22 = (1 + Kp[j]) / (2 * Kp[j] * Kd[j]);
        V += e[j] * e[j] * p11 + 2 * e[j] * p12 * de[j] + de[j] * de[j] * p22;
    }
    const double* gamma = u.at("gamma");
    const std::vector<bool>& mask = mask_of(u);
    const Vec& chib = u.chi_b;
    for (int i = 0; i < 14 * n; i++) {
        double d = chib[i] - chi[i];
        if (mask[i] && gamma[i] > 0) par += d * d * (1.0 / gamma[i]);
    }
    *u.at("V") = V + par;
    Map(u.at("chi_hat"), 14 * n) = chi;
}

void craig_step(Unit& u, double h) {  // [14.84], the accelerations measured or estimated
    int n = u.n;
    Vec chi = u.x.head(14 * n), dq_prev = u.x.segment(14 * n, n), ddq_f = u.x.segment(15 * n, n);
    bool has_prev = u.x[16 * n] != 0;
    Vec q = u.vec("q"), dq = u.vec("dq"), ddq(n);
    if (*u.at("acceleration") != 0) {
        ddq = u.vec("ddq");
    } else {
        Vec raw = has_prev ? Vec((dq - dq_prev) / h) : Vec::Zero(n);
        double alpha = h / (*u.at("T_acc") + h);
        ddq = ddq_f + alpha * (raw - ddq_f);
    }
    Vec Kp, Kd;
    bandwidth_gains(u.vec("omega"), u.vec("xi"), Kp, Kd);
    Vec e = Vec(u.vec("q_d")) - q, de = Vec(u.vec("dq_d")) - dq, y(n);
    for (int j = 0; j < n; j++) y[j] = 1 / (2 * Kp[j]) * e[j] + (1 + Kp[j]) / (2 * Kp[j] * Kd[j]) * de[j];  // b^T P x
    Vec z0 = Vec::Zero(n);
    Vec base = with_rotor_and_friction(u, joint_regressor(u, q, z0, z0), z0, z0, z0) * chi;
    Eigen::MatrixXd A_hat(n, n);  // A(q, chi_hat) column by column: Phi(q, 0, e_c) chi - Phi(q, 0, 0) chi
    for (int c = 0; c < n; c++) {
        Vec ec = Vec::Unit(n, c);
        A_hat.col(c) = with_rotor_and_friction(u, joint_regressor(u, q, z0, ec), ec, z0, z0) * chi - base;
    }
    Vec zz = A_hat.partialPivLu().solve(y);
    Vec g = with_rotor_and_friction(u, joint_regressor(u, q, dq, ddq), ddq, dq, dq).transpose() * zz;
    const double* gamma = u.at("gamma");
    const std::vector<bool>& mask = mask_of(u);
    for (int i = 0; i < 14 * n; i++) u.x[i] = chi[i] + h * (mask[i] ? gamma[i] * g[i] : 0.0);
    u.x.segment(14 * n, n) = dq;
    u.x.segment(15 * n, n) = ddq;
    u.x[16 * n] = 1.0;
}

void pid_output(Unit& u, const Map& e, const Map& de, const Map& dq) {  // [14.5]
    Gains g = gains(u);
    const Vec &Kp = g.Kp, &Kd = g.Kd, &Ki = g.Ki;
    Map tau_max = u.vec("tau_max");
    bool ff = *u.at("feedforward") != 0;
    Map tau = u.vec("tau");
    for (int i = 0; i < u.n; i++) {
        double raw = Kp[i] * e[i] + Kd[i] * (ff ? de[i] : -dq[i]) + Ki[i] * u.x[i];
        double lim = tau_max[i] > 0 ? tau_max[i] : INFINITY;
        tau[i] = std::min(std::max(raw, -lim), lim);
    }
    u.vec("integral") = u.x;
    u.vec("Kp_used") = Kp;
}

void law_output(Unit& u) {
    if (u.kind == TASK_CT || u.kind == TASK_PID) { task_output(u); return; }  // no joint reference
    int n = u.n;
    Map q = u.vec("q"), dq = u.vec("dq"), qd = u.vec("q_d"), dqd = u.vec("dq_d"), ddqd = u.vec("ddq_d");
    Map e = u.vec("e"), de = u.vec("de"), tau = u.vec("tau");
    e = qd - q;
    de = dqd - dq;
    if (u.kind == PID) { pid_output(u, e, de, dq); return; }
    if (u.kind == ADAPTIVE_CT) { craig_output(u, e, de); return; }
    if (is_adaptive(u.kind)) { adaptive_output(u, e); return; }
    double* V = u.at("V");
    if (u.kind == PADEN_PANJA || u.kind == PADEN_PANJA_FILTERED || u.kind == SLOTINE_LI) {  // [14.57] [14.67] [14.69]
        Map Kp = u.vec("Kp"), Kd = u.vec("Kd");
        bool fc = *u.at("friction_comp") != 0;
        Vec qv(q), dqv(dq);
        if (u.kind == SLOTINE_LI) {
            Map L = u.vec("Lambda");
            Vec dq_r = dqd + L.cwiseProduct(e), ddq_r = ddqd + L.cwiseProduct(de);
            Vec e_r = de + L.cwiseProduct(e);
            u.tau = rnea_cw(u, qv, dqv, dq_r, ddq_r) + Kp.cwiseProduct(e) + Kd.cwiseProduct(e_r);
            if (fc) add_friction(u, dqv, u.tau);
            u.vec("e_r") = e_r;
            *V = 0.5 * quadratic_A(u, qv, e_r) + 0.5 * e.dot(Kp.cwiseProduct(e));
        } else {
            Vec ff = rnea_cw(u, qv, dqv, Vec(dqd), Vec(ddqd));
            if (fc) add_friction(u, dqv, ff);
            const Vec& pe = u.kind == PADEN_PANJA ? Vec(e) : u.x;  // the filtered error e~ [14.67]
            u.tau = ff + Kp.cwiseProduct(pe) + Kd.cwiseProduct(de);
            *V = 0.5 * quadratic_A(u, qv, Vec(de)) + 0.5 * pe.dot(Kp.cwiseProduct(pe));
            if (u.kind == PADEN_PANJA_FILTERED) u.vec("e_tilde") = u.x;
        }
        tau = u.tau;
        return;
    }
    if (u.kind == WEN) {  // [14.71] / [14.72] / [14.73]
        Map Kp = u.vec("Kp"), Kd = u.vec("Kd");
        int variant = (int)*u.at("variant");
        Vec qv(q), dqv(dq), ff;
        auto A = [&](const Vec& at) -> Eigen::MatrixXd {
            pinocchio::crba(u.model, *u.data, mocosim::CRef(at));
            return u.data->M.selfadjointView<Eigen::Upper>();
        };
        auto C = [&](const Vec& at, const Vec& v) -> Eigen::MatrixXd {
            return pinocchio::computeCoriolisMatrix(u.model, *u.data, at, v);
        };
        auto Q = [&](const Vec& at) -> Vec { return pinocchio::computeGeneralizedGravity(u.model, *u.data, at); };
        if (variant == 71) ff = A(qv) * ddqd + C(qv, Vec(dqd)) * dqd + Q(qv);
        else if (variant == 72) ff = A(qv) * ddqd + C(qv, dqv) * dqv + Q(qv);
        else if (variant == 73) ff = pinocchio::rnea(u.model, *u.data, Vec(qd), Vec(dqd), Vec(ddqd));
        else ff = Vec::Constant(n, NAN);  // no such variant: a non-finite output ends the run
        u.tau = ff + Kp.cwiseProduct(e) + Kd.cwiseProduct(de);
        if (*u.at("friction_comp") != 0) add_friction(u, dqv, u.tau);
        tau = u.tau;
        *V = 0.5 * quadratic_A(u, qv, Vec(de)) + 0.5 * e.dot(Kp.cwiseProduct(e));
        return;
    }
    if (u.kind == PD_GRAVITY) {  // [14.12] / [14.56]
        Gains gn = gains(u);
        const Vec &Kp = gn.Kp, &Kd = gn.Kd;
        bool at_desired = *u.at("gravity_at_desired") != 0;
        Vec qg = at_desired ? Vec(qd) : Vec(q);
        const Vec g = pinocchio::computeGeneralizedGravity(u.model, *u.data, qg);
        tau = Kp.cwiseProduct(e) - Kd.cwiseProduct(dq) + g;
        pinocchio::crba(u.model, *u.data, mocosim::CRef(Vec(q)));
        Eigen::MatrixXd A = u.data->M.selfadjointView<Eigen::Upper>();
        *V = 0.5 * dq.dot(A * dq) + 0.5 * e.dot(Kp.cwiseProduct(e));
        if (at_desired) {  // U* of [14.55]: + U(q) - U(q_d) + e^T Q(q_d)
            double U = pinocchio::computePotentialEnergy(u.model, *u.data, Vec(q));
            double Ud = pinocchio::computePotentialEnergy(u.model, *u.data, Vec(qd));
            *V += U - Ud + e.dot(g);
        }
        return;
    }
    // computed torque [14.22] with w of [14.24] / [14.29]; Kp = omega^2, Kd = 2 xi omega [14.26]
    Map Ki = u.vec("Ki"), w = u.vec("w");
    Vec Kp, Kd;
    bandwidth_gains(u.vec("omega"), u.vec("xi"), Kp, Kd);
    if (u.kind == CT_POSITION)
        w = Kp.cwiseProduct(e) - Kd.cwiseProduct(dq) + Ki.cwiseProduct(u.x);
    else
        w = ddqd + Kd.cwiseProduct(de) + Kp.cwiseProduct(e) + Ki.cwiseProduct(u.x);
    bool predictive = u.kind == CT_PREDICTIVE;  // [14.31]: the model at the desired state
    Vec qm = predictive ? Vec(qd) : Vec(q), dqm = predictive ? Vec(dqd) : Vec(dq);
    u.tau = pinocchio::rnea(u.model, *u.data, qm, dqm, Vec(w));
    add_friction(u, dqm, u.tau);
    tau = u.tau;
    *V = 0.5 * de.dot(de) + 0.5 * e.dot(Kp.cwiseProduct(e));
    (void)n;
}

void trajectory_output(Unit& u) {
    int n = u.n;
    Map q = u.vec("q_d"), dq = u.vec("dq_d"), ddq = u.vec("ddq_d");
    if (u.kind == TASK_QUINTIC) {
        Quintic k = task_quintic(u, u.t);
        u.full("X_d") = k.X;
        u.full("dX_d") = k.dX;
        u.full("ddX_d") = k.ddX;
        q = k.q;
        dq = k.dq;
        ddq = k.ddq;
    } else if (u.kind == CONSTANT) {
        q = u.vec("q_goal");
        dq.setZero();
        ddq.setZero();
    } else if (u.kind == QUINTIC) {  // rest-to-rest: 10 s^3 - 15 s^4 + 6 s^5
        double T = *u.at("T");
        double s = std::min(std::max((u.t - *u.at("t_start")) / T, 0.0), 1.0);
        Map q0 = u.vec("q_start"), q1 = u.vec("q_goal");
        double pos = 10 * std::pow(s, 3) - 15 * std::pow(s, 4) + 6 * std::pow(s, 5);
        double vel = (30 * std::pow(s, 2) - 60 * std::pow(s, 3) + 30 * std::pow(s, 4)) / T;
        double acc = (60 * s - 180 * std::pow(s, 2) + 120 * std::pow(s, 3)) / (T * T);
        for (int i = 0; i < n; i++) {
            double D = q1[i] - q0[i];
            q[i] = q0[i] + D * pos;
            dq[i] = D * vel;
            ddq[i] = D * acc;
        }
    } else {  // SINES: sum over 3 harmonics, anchored at q_offset; rows of (3, n) are harmonics
        const double *a = u.at("amplitude"), *w = u.at("omega"), *ph = u.at("phase");
        Map q0 = u.vec("q_offset");
        for (int j = 0; j < n; j++) {
            double p = 0, v = 0, c = 0;
            for (int i = 0; i < 3; i++) {
                int k = i * n + j;
                double arg = w[k] * u.t + ph[k];
                p += a[k] * (std::sin(arg) - std::sin(ph[k]));
                v += a[k] * w[k] * std::cos(arg);
                c += -a[k] * w[k] * w[k] * std::sin(arg);
            }
            q[j] = q0[j] + p;
            dq[j] = v;
            ddq[j] = c;
        }
    }
}

// sensing.py Differentiator: y_k = y_{k-1} + alpha ((q_k - q_{k-1}) / h - y_{k-1}), alpha = h / (T_f + h);
// 0 before two samples. State [q_prev (n), y_prev (n), h_prev, started]
Vec differentiator_estimate(Unit& u) {
    int n = u.n;
    double h = u.x[2 * n], started = u.x[2 * n + 1];
    if (!(started != 0) || h <= 0) return Vec::Zero(n);
    Vec raw = (Vec(u.vec("q")) - u.x.head(n)) / h;
    double alpha = h / (*u.at("T_f") + h);
    return u.x.segment(n, n) + alpha * (raw - u.x.segment(n, n));
}

void refresh(Unit& u) {
    if (u.fresh) return;
    if (is_law(u.kind)) law_output(u);
    else if (is_trajectory(u.kind)) trajectory_output(u);
    else u.vec("dq") = differentiator_estimate(u);
    u.fresh = true;
}

struct State {
    double t;
    std::vector<double> x, v;
};

}  // namespace

extern "C" {

// the names of `kinds`, comma-separated: what this build implements
const char* mocosim_native_units() {
    static std::string names;
    if (names.empty())
        for (const auto& k : kinds) names += (names.empty() ? "" : ",") + k.first;
    return names.c_str();
}

fmi2Component fmi2Instantiate(fmi2String, fmi2Type type, fmi2String, fmi2String res, const fmi2CallbackFunctions*,
                              fmi2Boolean, fmi2Boolean) {
    if (type != fmi2CoSimulation || !res) return nullptr;
    Unit* u = nullptr;
    try {
        std::string dir = mocosim::resource_dir(res);
        u = new Unit();
        if (!load(*u, dir)) { delete u->data; delete u; return nullptr; }
    } catch (...) {  // a layout without a declared name, a file that cannot be read: no exception crosses FMI
        if (u) { delete u->data; delete u; }
        return nullptr;
    }
    return u;
}
void fmi2FreeInstance(fmi2Component c) { auto* u = static_cast<Unit*>(c); delete u->data; delete u; }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean, fmi2Real, fmi2Real start, fmi2Boolean, fmi2Real) {
    static_cast<Unit*>(c)->t = start;
    return fmi2OK;
}
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    auto* u = static_cast<Unit*>(c);
    u->initialised = false;  // the adapt mask of the parameters now set
    if (is_adaptive(u->kind)) adaptive_initial_state(*u);
    else if (u->kind == TASK_QUINTIC) {  // the warm start of the first solve, and the line's start
        u->x = u->vec("q_start");
        u->X0 = pose_vector(*u, u->x);
    } else u->x.setZero();
    u->initialised = true;
    u->fresh = false;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real out[]) {
    auto* u = static_cast<Unit*>(c);
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] >= u->v.size()) return fmi2Error;
        if ((int)vr[i] >= u->first_output) {
            try { refresh(*u); } catch (...) { return fmi2Error; }  // no exception crosses the FMI boundary
        }
        out[i] = u->v[vr[i]];
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real in[]) {
    auto* u = static_cast<Unit*>(c);
    for (size_t i = 0; i < nvr; i++) {
        if ((int)vr[i] >= u->first_output) return fmi2Error;  // outputs cannot be set
        u->v[vr[i]] = in[i];
    }
    u->fresh = false;
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer out[]) {
    auto* u = static_cast<Unit*>(c);
    for (size_t i = 0; i < nvr; i++) {
        if ((int)vr[i] >= u->first_output) return fmi2Error;
        out[i] = (fmi2Integer)u->v[vr[i]];
    }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer in[]) {
    auto* u = static_cast<Unit*>(c);
    for (size_t i = 0; i < nvr; i++) {
        if ((int)vr[i] >= u->first_output) return fmi2Error;
        u->v[vr[i]] = in[i];
    }
    u->fresh = false;
    return fmi2OK;
}
static fmi2Status do_step(Unit* u, double t, double h) {
    if (u->kind == CT || u->kind == CT_POSITION || u->kind == CT_PREDICTIVE) {
        Map Ki = u->vec("Ki");
        if ((Ki.array() != 0).any()) u->x += h * (u->vec("q_d") - u->vec("q"));
    } else if (u->kind == PID) {  // the integral, frozen outside [e_int_min, e_int_max] and when saturating
        Map e_max = u->vec("e_int_max"), e_min = u->vec("e_int_min"), tau_max = u->vec("tau_max");
        Gains g = gains(*u);
        const Vec &Kp = g.Kp, &Kd = g.Kd, &Ki = g.Ki;
        Map q = u->vec("q"), dq = u->vec("dq");
        Map qd = u->vec("q_d"), dqd = u->vec("dq_d");
        bool ff = *u->at("feedforward") != 0;
        for (int i = 0; i < u->n; i++) {
            double e = qd[i] - q[i], de = dqd[i] - dq[i];
            double raw = Kp[i] * e + Kd[i] * (ff ? de : -dq[i]) + Ki[i] * u->x[i];
            double lim = tau_max[i] > 0 ? tau_max[i] : INFINITY;
            bool active = !(e_max[i] > 0 && std::fabs(e) > e_max[i]) && std::fabs(e) >= e_min[i];
            auto sign = [](double v) { return (v > 0) - (v < 0); };
            if (std::fabs(raw) > lim && sign(raw) == sign(e)) active = false;
            u->x[i] += h * (active ? e : 0.0);
        }
    } else if (u->kind == ADAPTIVE_CT) {
        craig_step(*u, h);
    } else if (u->kind == TASK_PID) {  // the integral of e_x (when any Ki is nonzero)
        if ((u->full("Ki").array() != 0).any()) u->x += h * task_terms(*u, Vec(u->vec("q")), Vec(u->vec("dq"))).e_x;
    } else if (is_adaptive(u->kind)) {
        adaptive_step(*u, h);
    } else if (u->kind == TASK_QUINTIC) {  // the warm start of the next solve: this instant's q_d
        u->x = task_quintic(*u, t).q;
    } else if (u->kind == DIFFERENTIATOR) {
        Vec y = differentiator_estimate(*u);
        int n = u->n;
        u->x.head(n) = u->vec("q");
        u->x.segment(n, n) = y;
        u->x[2 * n] = h;
        u->x[2 * n + 1] = 1.0;
    } else if (u->kind == PADEN_PANJA_FILTERED) {  // de~/dt = -Lambda e~ + de
        Map L = u->vec("Lambda");
        Vec de = u->vec("dq_d") - u->vec("dq");
        u->x += h * (-L.cwiseProduct(u->x) + de);
    }
    u->t = t + h;
    u->fresh = false;
    return fmi2OK;
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean) {
    try { return do_step(static_cast<Unit*>(c), t, h); } catch (...) { return fmi2Error; }  // none crosses FMI
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* s) {
    auto* u = static_cast<Unit*>(c);
    try {
        auto* st = *s ? static_cast<State*>(*s) : new State();
        *s = st;
        st->t = u->t;
        st->x.assign(u->x.data(), u->x.data() + u->x.size());
        st->v = u->v;
    } catch (...) { return fmi2Error; }  // no exception crosses the FMI boundary
    return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    auto* u = static_cast<Unit*>(c);
    auto* st = static_cast<State*>(s);
    if (!st || st->v.size() != u->v.size() || st->x.size() != (size_t)u->x.size()) return fmi2Error;
    u->t = st->t;
    u->x = Map(st->x.data(), (int)st->x.size());
    u->v = st->v;
    u->fresh = false;
    return fmi2OK;
}
fmi2Status fmi2FreeFMUstate(fmi2Component, fmi2FMUstate* s) {
    delete static_cast<State*>(*s);
    *s = nullptr;
    return fmi2OK;
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component, fmi2FMUstate s, size_t* size) {
    auto* st = static_cast<State*>(s);
    *size = sizeof(double) * (1 + st->x.size() + st->v.size()) + 2 * sizeof(size_t);
    return fmi2OK;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component, fmi2FMUstate s, fmi2Byte out[], size_t size) {
    auto* st = static_cast<State*>(s);
    size_t nx = st->x.size(), nv = st->v.size();
    if (size < sizeof(double) * (1 + nx + nv) + 2 * sizeof(size_t)) return fmi2Error;
    char* p = out;
    std::memcpy(p, &nx, sizeof nx); p += sizeof nx;
    std::memcpy(p, &nv, sizeof nv); p += sizeof nv;
    std::memcpy(p, &st->t, sizeof(double)); p += sizeof(double);
    std::memcpy(p, st->x.data(), nx * sizeof(double)); p += nx * sizeof(double);
    std::memcpy(p, st->v.data(), nv * sizeof(double));
    return fmi2OK;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component, const fmi2Byte in[], size_t size, fmi2FMUstate* s) {
    size_t nx, nv;
    if (size < 2 * sizeof(size_t)) return fmi2Error;
    std::memcpy(&nx, in, sizeof nx);
    std::memcpy(&nv, in + sizeof nx, sizeof nv);
    // t, then nx and nv doubles: each count checked against what is left (no sum that can wrap)
    if (!mocosim::holds_doubles(size, 2 * sizeof(size_t), 1)) return fmi2Error;
    size_t room = (size - 2 * sizeof(size_t)) / sizeof(double) - 1;
    if (nx > room || nv > room - nx) return fmi2Error;
    const char* p = in + 2 * sizeof(size_t);
    State* st = nullptr;
    try {
        st = new State();
        std::memcpy(&st->t, p, sizeof(double)); p += sizeof(double);
        st->x.resize(nx);
        st->v.resize(nv);
    } catch (...) {  // no exception crosses the FMI boundary
        delete st;
        return fmi2Error;
    }
    std::memcpy(st->x.data(), p, nx * sizeof(double)); p += nx * sizeof(double);
    std::memcpy(st->v.data(), p, nv * sizeof(double));
    *s = st;
    return fmi2OK;
}

}

MOCOSIM_FMI2_COMMON
MOCOSIM_UNSUPPORTED_FMI2
