// Task space (controllers/computed_torque.py TaskComputedTorque, TaskPID; task.py), the
// trajectories (trajectories.py) and the differentiator (sensing.py).
#include "unit.hpp"

namespace mocosim::native {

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


Task task_terms(Unit& u, const Vec& q, const Vec& dq) {
    Task k;
    k.J = jacobian_at(u, q);
    k.e_x = task_error_at(u, Vec(u.full(Var::X_d)), q);
    k.de_x = Vec(u.full(Var::dX_d)) - k.J * dq;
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

Quintic task_quintic(Unit& u, double t) {  // the line and its joint-space image [14.18]-[14.20]
    double T = *u.at(Var::T);
    double s = std::min(std::max((t - *u.at(Var::t_start)) / T, 0.0), 1.0);
    Vec D = Vec::Zero(6);
    D.head<3>() = u.full(Var::dp);
    double pos = 10 * std::pow(s, 3) - 15 * std::pow(s, 4) + 6 * std::pow(s, 5);
    double vel = (30 * std::pow(s, 2) - 60 * std::pow(s, 3) + 30 * std::pow(s, 4)) / T;
    double acc = (60 * s - 180 * std::pow(s, 2) + 120 * std::pow(s, 3)) / (T * T);
    Quintic k;
    k.X = u.X0 + D * pos;
    k.dX = D * vel;
    k.ddX = D * acc;
    double damping = *u.at(Var::damping);
    k.q = inverse_geometry(u, k.X, u.x, Vec(u.vec(Var::q_start)), damping);
    Eigen::MatrixXd Jp = generalized_inverse(jacobian_at(u, k.q), damping);
    k.dq = Jp * k.dX;
    k.ddq = Jp * (k.ddX - jdot_qdot(u, k.q, k.dq));
    return k;
}

void task_output(Unit& u) {  // [14.33]-[14.35] (resolved acceleration), or the PID through J^T (Fig. 14.2)
    int n = u.n;
    Vec q = u.vec(Var::q), dq = u.vec(Var::dq);
    Task k = task_terms(u, q, dq);
    Vec Kp(6);
    if (u.kind == TASK_COMPUTED_TORQUE) {
        Vec Kd;
        bandwidth_gains(u.full(Var::omega), u.full(Var::xi), Kp, Kd);
        Vec w = Vec(u.full(Var::ddX_d)) + Kd.cwiseProduct(k.de_x) + Kp.cwiseProduct(k.e_x);
        Eigen::MatrixXd Jp = generalized_inverse(k.J, *u.at(Var::damping));
        Vec ddq = Jp * (w - jdot_qdot(u, q, dq));
        Eigen::MatrixXd N = Eigen::MatrixXd::Identity(n, n) - Jp * k.J;  // the null space's posture term
        ddq += N * (*u.at(Var::Kn) * (Vec(u.vec(Var::q_rest)) - q) - *u.at(Var::Dn) * dq);
        u.tau = pinocchio::rnea(u.model, *u.data, q, dq, ddq);
        add_friction(u, dq, u.tau);
    } else {
        Kp = u.full(Var::Kp);
        Vec F = Kp.cwiseProduct(k.e_x) + Vec(u.full(Var::Kd)).cwiseProduct(k.de_x) + Vec(u.full(Var::Ki)).cwiseProduct(u.x);
        u.tau = k.J.transpose() * F - Vec(u.vec(Var::Dq)).cwiseProduct(dq);
        if (*u.at(Var::gravity) != 0) u.tau += pinocchio::computeGeneralizedGravity(u.model, *u.data, q);
    }
    u.vec(Var::tau) = u.tau;
    u.full(Var::e_x) = k.e_x;
    u.full(Var::de_x) = k.de_x;
    *u.at(Var::V) = 0.5 * k.de_x.dot(k.de_x) + 0.5 * k.e_x.dot(Kp.cwiseProduct(k.e_x));
}


void trajectory_output(Unit& u) {
    int n = u.n;
    Map q = u.vec(Var::q_d), dq = u.vec(Var::dq_d), ddq = u.vec(Var::ddq_d);
    if (u.kind == TASK_QUINTIC) {
        Quintic k = task_quintic(u, u.t);
        u.full(Var::X_d) = k.X;
        u.full(Var::dX_d) = k.dX;
        u.full(Var::ddX_d) = k.ddX;
        q = k.q;
        dq = k.dq;
        ddq = k.ddq;
    } else if (u.kind == CONSTANT) {
        q = u.vec(Var::q_goal);
        dq.setZero();
        ddq.setZero();
    } else if (u.kind == QUINTIC) {  // rest-to-rest: 10 s^3 - 15 s^4 + 6 s^5
        double T = *u.at(Var::T);
        double s = std::min(std::max((u.t - *u.at(Var::t_start)) / T, 0.0), 1.0);
        Map q0 = u.vec(Var::q_start), q1 = u.vec(Var::q_goal);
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
        const double *a = u.at(Var::amplitude), *w = u.at(Var::omega), *ph = u.at(Var::phase);
        Map q0 = u.vec(Var::q_offset);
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
    Vec raw = (Vec(u.vec(Var::q)) - u.x.head(n)) / h;
    double alpha = h / (*u.at(Var::T_f) + h);
    return u.x.segment(n, n) + alpha * (raw - u.x.segment(n, n));
}

}  // namespace mocosim::native
