// The physical limit of the closed loop the FMU runs time (benchmarks/closed_loop.py): the same maths
// with no FMI and no Python. Plant: RK4 over pinocchio's ABA, m substeps per period, the torque
// held, friction Fv dq + Fc s + Foff |s| with s = tanh(dq / v_eps) (fmus/native/plant.cpp);
// trajectory: the rest-to-rest quintic (trajectories.py Quintic); law: computed torque [14.22],
// w = ddq_d + Kd e' + Kp e, tau = RNEA(q, dq, w) + the model's friction with s = sign(dq)
// (computed_torque.py). Every instant: read the plant, the reference, the law; then step.
//
//     bare_loop DIR     DIR/model.txt (fmus/native.py model_text), DIR/loop.txt:
//                       n K h m v_eps omega xi t_start T, then the rows q0, dq0, q_start, q_goal
// prints `us_per_step X` (the best of 3 passes) and `q_end q_1 ... q_n`.
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>

#include "robot.hpp"

using Vec = Eigen::VectorXd;
using mocosim::CRef;

int main(int argc, char** argv) {
    if (argc != 2) { std::fprintf(stderr, "usage: bare_loop DIR\n"); return 2; }
    std::string dir = argv[1];
    mocosim::Robot r;
    if (!mocosim::load_robot(dir, r)) { std::fprintf(stderr, "cannot read %s/model.txt\n", dir.c_str()); return 2; }
    std::ifstream f(dir + "/loop.txt");
    int n, K, m;
    double h, veps, omega, xi, t_start, T;
    if (!(f >> n >> K >> h >> m >> veps >> omega >> xi >> t_start >> T) || n != r.n) return 2;
    Vec q0(n), dq0(n), qs(n), qg(n);
    for (Vec* v : {&q0, &dq0, &qs, &qg}) for (int i = 0; i < n; i++) f >> (*v)[i];
    pinocchio::Data plant(r.model), law(r.model);
    const Vec& Fv = r.Fv; const Vec& Fc = r.Fc; const Vec& Foff = r.Foff;
    double Kp = omega * omega, Kd = 2 * xi * omega, dt = h / m;
    Vec x(2 * n), tau(n), t2(n), k1(2 * n), k2(2 * n), k3(2 * n), k4(2 * n), xs(2 * n), qd(n), dqd(n), ddqd(n), w(n);
    auto rhs = [&](const Vec& s, Vec& out) {  // [dq, aba(q, dq, tau - friction)]
        t2 = tau;
        for (int i = 0; i < n; i++) {
            double v = s[n + i], sg = veps > 0 ? std::tanh(v / veps) : (v > 0) - (v < 0);
            t2[i] -= Fv[i] * v + Fc[i] * sg + Foff[i] * std::fabs(sg);
        }
        pinocchio::aba(r.model, plant, CRef(s.head(n)), CRef(s.tail(n)), CRef(t2));
        out.head(n) = s.tail(n);
        out.tail(n) = plant.ddq;
    };
    double best = INFINITY;
    for (int pass = 0; pass < 3; pass++) {
        x << q0, dq0;
        auto start = std::chrono::steady_clock::now();
        for (int k = 0; k <= K; k++) {
            double t = k * h;
            double s = std::min(std::max((t - t_start) / T, 0.0), 1.0);  // the quintic of trajectories.py
            double pos = 10 * std::pow(s, 3) - 15 * std::pow(s, 4) + 6 * std::pow(s, 5);
            double vel = (30 * std::pow(s, 2) - 60 * std::pow(s, 3) + 30 * std::pow(s, 4)) / T;
            double acc = (60 * s - 180 * std::pow(s, 2) + 120 * std::pow(s, 3)) / (T * T);
            qd = qs + (qg - qs) * pos;
            dqd = (qg - qs) * vel;
            ddqd = (qg - qs) * acc;
            w = ddqd + Kd * (dqd - x.tail(n)) + Kp * (qd - x.head(n));  // [14.24]
            tau = pinocchio::rnea(r.model, law, CRef(x.head(n)), CRef(x.tail(n)), CRef(w));
            for (int i = 0; i < n; i++) {
                double v = x[n + i], sg = (v > 0) - (v < 0);
                tau[i] += Fv[i] * v + Fc[i] * sg + Foff[i] * std::fabs(sg);
            }
            if (k == K) break;
            for (int j = 0; j < m; j++) {  // RK4, the torque held over the period
                rhs(x, k1);
                xs = x + 0.5 * dt * k1; rhs(xs, k2);
                xs = x + 0.5 * dt * k2; rhs(xs, k3);
                xs = x + dt * k3; rhs(xs, k4);
                x += (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4);
            }
        }
        double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start).count() / K;
        best = std::min(best, us);
    }
    std::printf("us_per_step %.6g\nq_end", best);
    for (int i = 0; i < n; i++) std::printf(" %.17g", x[i]);
    std::printf("\n");
    return 0;
}
