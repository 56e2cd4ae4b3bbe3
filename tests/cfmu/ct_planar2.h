/* Computed torque [14.22] + [14.24] for the Slotine-Li two-link arm in a horizontal plane, written
   from its closed-form model (Slotine and Li, Applied Nonlinear Control, example 9.1), not from
   mocosim: m1 = 1 kg, l1 = 1 m, lc1 = 0.5 m, I1 = 0.12 kg m^2, me = 2 kg, lce = 0.6 m, Ie = 0.25 kg m^2,
   delta_e = 30 deg:
     a1 = I1 + m1 lc1^2 + Ie + me lce^2 + me l1^2, a2 = Ie + me lce^2, a3 = me l1 lce cos delta_e,
     a4 = me l1 lce sin delta_e
     H11 = a1 + 2 a3 cos q2 + 2 a4 sin q2, H12 = H21 = a2 + a3 cos q2 + a4 sin q2, H22 = a2
     h = a3 sin q2 - a4 cos q2, C q' = [-h (2 q1' q2' + q2'^2), h q1'^2]
     Gamma = H w + C q',  w = ddq_d + Kd (dq_d - dq) + Kp (q_d - q),  Kp = omega^2, Kd = 2 xi omega
   `variant` makes it subtly wrong, as a controller from elsewhere may be: 1, the Coriolis term with
   the wrong sign; 2, Kd = xi omega (a factor 2 lost). Shared by the FMI 2.0 and 3.0 FMUs. */
#include <math.h>

static void ct_planar2(const double q[2], const double dq[2], const double q_d[2], const double dq_d[2],
                       const double ddq_d[2], double omega, double xi, int variant, double tau[2]) {
    const double a1 = 0.12 + 1.0 * 0.25 + 0.25 + 2.0 * 0.36 + 2.0 * 1.0;
    const double a2 = 0.25 + 2.0 * 0.36;
    const double a3 = 2.0 * 1.0 * 0.6 * cos(M_PI / 6), a4 = 2.0 * 1.0 * 0.6 * sin(M_PI / 6);
    const double Kp = omega * omega, Kd = (variant == 2 ? 1.0 : 2.0) * xi * omega;
    double w[2];
    for (int j = 0; j < 2; j++) w[j] = ddq_d[j] + Kd * (dq_d[j] - dq[j]) + Kp * (q_d[j] - q[j]);
    const double c = cos(q[1]), s = sin(q[1]);
    const double H11 = a1 + 2 * a3 * c + 2 * a4 * s, H12 = a2 + a3 * c + a4 * s, H22 = a2;
    const double h = (variant == 1 ? -1.0 : 1.0) * (a3 * s - a4 * c);
    tau[0] = H11 * w[0] + H12 * w[1] - h * (2 * dq[0] * dq[1] + dq[1] * dq[1]);
    tau[1] = H12 * w[0] + H22 * w[1] + h * dq[0] * dq[0];
}
