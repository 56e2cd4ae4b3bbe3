// The joint-space laws (controllers/pd.py, pid.py, computed_torque.py, passivity.py, lyapunov.py) and
// the helpers the other laws share.
#include "unit.hpp"

namespace mocosim::native {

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


// the gains in use: as given, or where omega_j > 0 by the tuning of [14.10] from the inertia bound a_j
// (pd.py: Kp = a w^2, Kd = 2 a w; pid.py triple_pole_gains: Kp = 3 a w^2, Kd = max(3 a w - Fv, 0), Ki = a w^3)
Gains gains(Unit& u) {
    Gains g{u.vec(Var::Kp), u.vec(Var::Kd), u.kind == PID ? Vec(u.vec(Var::Ki)) : Vec::Zero(u.n)};
    Map w = u.vec(Var::omega);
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


void pid_output(Unit& u, const Map& e, const Map& de, const Map& dq) {  // [14.5]
    Gains g = gains(u);
    const Vec &Kp = g.Kp, &Kd = g.Kd, &Ki = g.Ki;
    Map tau_max = u.vec(Var::tau_max);
    bool ff = *u.at(Var::feedforward) != 0;
    Map tau = u.vec(Var::tau);
    for (int i = 0; i < u.n; i++) {
        double raw = Kp[i] * e[i] + Kd[i] * (ff ? de[i] : -dq[i]) + Ki[i] * u.x[i];
        double lim = tau_max[i] > 0 ? tau_max[i] : INFINITY;
        tau[i] = std::min(std::max(raw, -lim), lim);
    }
    u.vec(Var::integral) = u.x;
    u.vec(Var::Kp_used) = Kp;
}

void law_output(Unit& u) {
    if (u.kind == TASK_COMPUTED_TORQUE || u.kind == TASK_PID) { task_output(u); return; }  // no joint reference
    int n = u.n;
    Map q = u.vec(Var::q), dq = u.vec(Var::dq), qd = u.vec(Var::q_d), dqd = u.vec(Var::dq_d), ddqd = u.vec(Var::ddq_d);
    Map e = u.vec(Var::e), de = u.vec(Var::de), tau = u.vec(Var::tau);
    e = qd - q;
    de = dqd - dq;
    if (u.kind == PID) { pid_output(u, e, de, dq); return; }
    if (u.kind == ADAPTIVE_COMPUTED_TORQUE) { craig_output(u, e, de); return; }
    if (is_adaptive(u.kind)) { adaptive_output(u, e); return; }
    double* V = u.at(Var::V);
    if (u.kind == PADEN_PANJA || u.kind == PADEN_PANJA_FILTERED || u.kind == PASSIVITY_REFERENCE_VELOCITY) {  // [14.57] [14.67] [14.69]
        Map Kp = u.vec(Var::Kp), Kd = u.vec(Var::Kd);
        bool fc = *u.at(Var::friction_comp) != 0;
        Vec qv(q), dqv(dq);
        if (u.kind == PASSIVITY_REFERENCE_VELOCITY) {
            Map L = u.vec(Var::Lambda);
            Vec dq_r = dqd + L.cwiseProduct(e), ddq_r = ddqd + L.cwiseProduct(de);
            Vec e_r = de + L.cwiseProduct(e);
            u.tau = rnea_cw(u, qv, dqv, dq_r, ddq_r) + Kp.cwiseProduct(e) + Kd.cwiseProduct(e_r);
            if (fc) add_friction(u, dqv, u.tau);
            u.vec(Var::e_r) = e_r;
            *V = 0.5 * quadratic_A(u, qv, e_r) + 0.5 * e.dot(Kp.cwiseProduct(e));
        } else {
            Vec ff = rnea_cw(u, qv, dqv, Vec(dqd), Vec(ddqd));
            if (fc) add_friction(u, dqv, ff);
            const Vec& pe = u.kind == PADEN_PANJA ? Vec(e) : u.x;  // the filtered error e~ [14.67]
            u.tau = ff + Kp.cwiseProduct(pe) + Kd.cwiseProduct(de);
            *V = 0.5 * quadratic_A(u, qv, Vec(de)) + 0.5 * pe.dot(Kp.cwiseProduct(pe));
            if (u.kind == PADEN_PANJA_FILTERED) u.vec(Var::e_tilde) = u.x;
        }
        tau = u.tau;
        return;
    }
    if (u.kind == LYAPUNOV_WEN) {  // [14.71] / [14.72] / [14.73]
        Map Kp = u.vec(Var::Kp), Kd = u.vec(Var::Kd);
        int variant = (int)*u.at(Var::variant);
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
        if (*u.at(Var::friction_comp) != 0) add_friction(u, dqv, u.tau);
        tau = u.tau;
        *V = 0.5 * quadratic_A(u, qv, Vec(de)) + 0.5 * e.dot(Kp.cwiseProduct(e));
        return;
    }
    if (u.kind == PD_GRAVITY) {  // [14.12] / [14.56]
        Gains gn = gains(u);
        const Vec &Kp = gn.Kp, &Kd = gn.Kd;
        bool at_desired = *u.at(Var::gravity_at_desired) != 0;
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
    Map Ki = u.vec(Var::Ki), w = u.vec(Var::w);
    Vec Kp, Kd;
    bandwidth_gains(u.vec(Var::omega), u.vec(Var::xi), Kp, Kd);
    if (u.kind == COMPUTED_TORQUE_POSITION)
        w = Kp.cwiseProduct(e) - Kd.cwiseProduct(dq) + Ki.cwiseProduct(u.x);
    else
        w = ddqd + Kd.cwiseProduct(de) + Kp.cwiseProduct(e) + Ki.cwiseProduct(u.x);
    bool predictive = u.kind == COMPUTED_TORQUE_PREDICTIVE;  // [14.31]: the model at the desired state
    Vec qm = predictive ? Vec(qd) : Vec(q), dqm = predictive ? Vec(dqd) : Vec(dq);
    u.tau = pinocchio::rnea(u.model, *u.data, qm, dqm, Vec(w));
    add_friction(u, dqm, u.tau);
    tau = u.tau;
    *V = 0.5 * de.dot(de) + 0.5 * e.dot(Kp.cwiseProduct(e));
    (void)n;
}

}  // namespace mocosim::native
