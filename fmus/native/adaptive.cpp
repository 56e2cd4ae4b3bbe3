// The adaptive laws (controllers/adaptive.py): Slotine-Li and its variants [14.87]-[14.105], Craig's
// adaptive computed torque [14.74]-[14.84].
#include "unit.hpp"

// chi: the regressor's 10 inertial parameters per body, then rotor inertia, Fv, Fc, Foff per joint (RobotModel.chi),
// the size the Python declarations give (declared.hpp n_chi)
static_assert(mocosim::n_chi(mocosim::ADAPTIVE_SLOTINE_LI, 1) == 14 && mocosim::n_chi(mocosim::ADAPTIVE_SLOTINE_LI, 2) == 28
              && mocosim::n_chi(mocosim::ADAPTIVE_COMPUTED_TORQUE, 3) == 42 && mocosim::n_chi(mocosim::ADAPTIVE_SLOTINE_LI_KP, 1) == 14
              && mocosim::n_chi(mocosim::ADAPTIVE_DESIRED_COMPENSATION, 1) == 14,
              "the adaptive laws' chi is 14 per joint here: their Python declarations (n_chi) say otherwise");

namespace mocosim::native {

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
    if (!u.initialised || u.mask.empty()) u.mask = adapt_mask(u.n, (int)*u.at(Var::adapt));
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
    Vec q = u.vec(Var::q), dq = u.vec(Var::dq), qd = u.vec(Var::q_d), dqd = u.vec(Var::dq_d), ddqd = u.vec(Var::ddq_d);
    Map L = u.vec(Var::Lambda);
    Vec e = qd - q, de = dqd - dq;
    e_r = de + L.cwiseProduct(e);
    if (u.kind == ADAPTIVE_DESIRED_COMPENSATION) return with_rotor_and_friction(u, joint_regressor(u, qd, dqd, ddqd), ddqd, dqd, dqd);
    Vec dq_r = dqd + L.cwiseProduct(e), ddq_r = ddqd + L.cwiseProduct(de), z = Vec::Zero(u.n);
    Eigen::MatrixXd Y = joint_regressor(u, q, z, ddq_r);
    Y += 0.25 * (joint_regressor(u, q, Vec(dq + dq_r), z) - joint_regressor(u, q, Vec(dq - dq_r), z));
    return with_rotor_and_friction(u, Y, ddq_r, dq_r, dq);
}

void adaptive_output(Unit& u, const Map& e) {  // [14.87] (+ Kp e [14.98]; + Kp e + Kn |e| e_r [14.105])
    Vec e_r;
    Eigen::MatrixXd Phi = adaptive_terms(u, e_r);
    Map Kd = u.vec(Var::Kd);
    u.tau = Phi * u.x + Kd.cwiseProduct(e_r);
    bool kp = u.kind != ADAPTIVE_SLOTINE_LI;
    if (kp) u.tau += u.vec(Var::Kp).cwiseProduct(e);
    if (u.kind == ADAPTIVE_DESIRED_COMPENSATION) u.tau += *u.at(Var::Kn) * e.norm() * e_r;
    u.vec(Var::tau) = u.tau;
    u.vec(Var::e_r) = e_r;
    // V [14.88] (+ 1/2 e^T Kp e [14.103]) + 1/2 chi~^T F chi~, chi~ = chi_belief - chi_hat, F = 1/gamma
    double V = 0.5 * quadratic_A(u, Vec(u.vec(Var::q)), e_r);
    if (kp) V += 0.5 * e.dot(u.vec(Var::Kp).cwiseProduct(e));
    const double* gamma = u.at(Var::gamma);
    const std::vector<bool>& mask = mask_of(u);
    const Vec& chi = u.chi_b;
    Vec par = Vec::Zero(14 * u.n);
    for (int i = 0; i < 14 * u.n; i++) {
        double d = chi[i] - u.x[i];
        if (mask[i] && gamma[i] > 0) par[i] = d * d * (1.0 / gamma[i]);
    }
    *u.at(Var::V) = V + 0.5 * par.sum();
    Map(u.at(Var::chi_hat), 14 * u.n) = u.x;
}

void adaptive_initial_state(Unit& u) {  // chi_hat(0): the belief's chi, or 0 on the adapted entries
    u.x.setZero();
    u.x.head(14 * u.n) = u.chi_b;
    if (*u.at(Var::estimate0) != 0) {
        const std::vector<bool>& mask = mask_of(u);
        for (int i = 0; i < 14 * u.n; i++) if (mask[i]) u.x[i] = 0.0;
    }
}

void adaptive_step(Unit& u, double h) {  // chi_hat += h F^-1 Phi^T e_r on the adapted entries [14.96]
    Vec e_r;
    Eigen::MatrixXd Phi = adaptive_terms(u, e_r);
    Vec g = Phi.transpose() * e_r;
    const double* gamma = u.at(Var::gamma);
    const std::vector<bool>& mask = mask_of(u);
    for (int i = 0; i < 14 * u.n; i++) u.x[i] += h * (mask[i] ? gamma[i] * g[i] : 0.0);
}


// ---- Craig's adaptive computed torque [14.74]-[14.84] (adaptive.py AdaptiveComputedTorque): state
// [chi_hat (14 n), dq of the previous instant (n), filtered ddq (n), has-previous flag]
void craig_output(Unit& u, const Map& e, const Map& de) {
    int n = u.n;
    Vec Kp, Kd;
    bandwidth_gains(u.vec(Var::omega), u.vec(Var::xi), Kp, Kd);
    Vec q = u.vec(Var::q), dq = u.vec(Var::dq), w = Vec(u.vec(Var::ddq_d)) + Kd.cwiseProduct(de) + Kp.cwiseProduct(e);
    Vec chi = u.x.head(14 * n);
    u.tau = with_rotor_and_friction(u, joint_regressor(u, q, dq, w), w, dq, dq) * chi;  // Phi(q, dq, w) chi_hat
    u.vec(Var::tau) = u.tau;
    u.vec(Var::e_r) = Vec(de) + Vec(e);
    // [14.81] V = x^T P x + chi~^T F chi~, P of craig_P: p11 = (1 + Kp)/(2 Kd) + Kd/(2 Kp), p12 = 1/(2 Kp),
    // p22 = (1 + Kp)/(2 Kp Kd)
    double V = 0, par = 0;
    for (int j = 0; j < n; j++) {
        double p11 = (1 + Kp[j]) / (2 * Kd[j]) + Kd[j] / (2 * Kp[j]), p12 = 1 / (2 * Kp[j]);
        double p22 = (1 + Kp[j]) / (2 * Kp[j] * Kd[j]);
        V += e[j] * e[j] * p11 + 2 * e[j] * p12 * de[j] + de[j] * de[j] * p22;
    }
    const double* gamma = u.at(Var::gamma);
    const std::vector<bool>& mask = mask_of(u);
    const Vec& chib = u.chi_b;
    for (int i = 0; i < 14 * n; i++) {
        double d = chib[i] - chi[i];
        if (mask[i] && gamma[i] > 0) par += d * d * (1.0 / gamma[i]);
    }
    *u.at(Var::V) = V + par;
    Map(u.at(Var::chi_hat), 14 * n) = chi;
}

void craig_step(Unit& u, double h) {  // [14.84], the accelerations measured or estimated
    int n = u.n;
    Vec chi = u.x.head(14 * n), dq_prev = u.x.segment(14 * n, n), ddq_f = u.x.segment(15 * n, n);
    bool has_prev = u.x[16 * n] != 0;
    Vec q = u.vec(Var::q), dq = u.vec(Var::dq), ddq(n);
    if (*u.at(Var::acceleration) != 0) {
        ddq = u.vec(Var::ddq);
    } else {
        Vec raw = has_prev ? Vec((dq - dq_prev) / h) : Vec::Zero(n);
        double alpha = h / (*u.at(Var::T_acc) + h);
        ddq = ddq_f + alpha * (raw - ddq_f);
    }
    Vec Kp, Kd;
    bandwidth_gains(u.vec(Var::omega), u.vec(Var::xi), Kp, Kd);
    Vec e = Vec(u.vec(Var::q_d)) - q, de = Vec(u.vec(Var::dq_d)) - dq, y(n);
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
    const double* gamma = u.at(Var::gamma);
    const std::vector<bool>& mask = mask_of(u);
    for (int i = 0; i < 14 * n; i++) u.x[i] = chi[i] + h * (mask[i] ? gamma[i] * g[i] : 0.0);
    u.x.segment(14 * n, n) = dq;
    u.x.segment(15 * n, n) = ddq;
    u.x[16 * n] = 1.0;
}

}  // namespace mocosim::native
