/* One sub-step of the compensated PI joint-velocity controller (pi_controller.py), float64, one thread.
 *
 * PIJointVelController._numpy_torques defines what this computes; it calls Pinocchio
 * for the inverse dynamics where this runs a recursive Newton-Euler pass of its own
 * over the articulation's links. tests/test_pi_controller.py holds the two together.
 *
 * The robot model (the ints and the doubles built by pi_controller.native_model):
 *   ints:    links L, joints n, then per link its parent (-1 for the fixed root), its
 *            joint's dof index (-1 for a fixed joint) and the joint's type
 *            (0 fixed, 1 revolute, 2 prismatic); links in topological order.
 *   doubles: per link LINK_DOUBLES: the joint frame in the parent link (3x3 rotation
 *            row-major, translation), the child link in the joint frame (the same),
 *            the mass, the centre of mass in the link frame and the inertia about it
 *            (3x3, link frame); then the gravity (3, root frame) and per joint kd, ki,
 *            effort, acceleration step; then dt and the integral limit.
 * The controller state per env: qd_d[n], integral[n], u_next[n]. The joint axis is the
 * joint frame's x axis (PhysX's convention).
 */

#include <math.h>

#define MAX_LINKS 64
#define LINK_DOUBLES 37

typedef struct { double r[9], t[3]; } frame;

static void compose(const frame *a, const double *r, const double *t, frame *out) {
    /* out = a * (r, t) */
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++)
            out->r[3 * i + j] = a->r[3 * i] * r[j] + a->r[3 * i + 1] * r[3 + j] + a->r[3 * i + 2] * r[6 + j];
        out->t[i] = a->r[3 * i] * t[0] + a->r[3 * i + 1] * t[1] + a->r[3 * i + 2] * t[2] + a->t[i];
    }
}

static void cross(const double *a, const double *b, double *out) {
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
}

static void rotate(const double *r, const double *v, double *out) {
    for (int i = 0; i < 3; i++) out[i] = r[3 * i] * v[0] + r[3 * i + 1] * v[1] + r[3 * i + 2] * v[2];
}

/* Joint forces tau[n] = M(q) qdd + C(q, qd) qd + g(q), by recursive Newton-Euler in the root frame (exported for
 * the tests). */
void joint_forces(const int *model_ints, const double *model, const double *q, const double *qd,
                  const double *qdd, double *tau) {
    const int links = model_ints[0], joints = model_ints[1];
    const int *parent = model_ints + 2, *dof = parent + links, *type = dof + links;
    const double *gravity = model + links * LINK_DOUBLES;
    frame pose[MAX_LINKS];
    double omega[MAX_LINKS][3], alpha[MAX_LINKS][3], com_acc[MAX_LINKS][3], com[MAX_LINKS][3], anchor[MAX_LINKS][3];
    double axis[MAX_LINKS][3], force[MAX_LINKS][3], moment[MAX_LINKS][3];
    for (int j = 0; j < joints; j++) tau[j] = 0.0;
    for (int i = 0; i < links; i++) {
        const double *m = model + i * LINK_DOUBLES;
        const int p = parent[i];
        if (p < 0) {  /* the fixed root: every point accelerates at -g, which carries gravity down the chain */
            for (int k = 0; k < 9; k++) pose[i].r[k] = (k % 4 == 0) ? 1.0 : 0.0;
            for (int k = 0; k < 3; k++) {
                pose[i].t[k] = 0.0; omega[i][k] = 0.0; alpha[i][k] = 0.0;
                com_acc[i][k] = -gravity[k]; anchor[i][k] = 0.0; com[i][k] = 0.0; axis[i][k] = 0.0;
            }
            continue;
        }
        frame joint, moved;
        compose(&pose[p], m, m + 9, &joint);
        const double x = dof[i] >= 0 ? q[dof[i]] : 0.0, v = dof[i] >= 0 ? qd[dof[i]] : 0.0;
        const double a = dof[i] >= 0 ? qdd[dof[i]] : 0.0;
        for (int k = 0; k < 3; k++) axis[i][k] = joint.r[3 * k];
        if (type[i] == 1) {  /* a turn by x about the joint's x axis */
            const double c = cos(x), s = sin(x);
            const double turn[9] = {1, 0, 0, 0, c, -s, 0, s, c}, none[3] = {0, 0, 0};
            compose(&joint, turn, none, &moved);
        } else {
            moved = joint;
            if (type[i] == 2)
                for (int k = 0; k < 3; k++) moved.t[k] += x * axis[i][k];
        }
        compose(&moved, m + 12, m + 21, &pose[i]);
        /* the child's point at the joint (moved.t) moves with the parent's point there, plus the joint's motion */
        double lever[3], spin[3], whirl[3], tangential[3];
        for (int k = 0; k < 3; k++) { anchor[i][k] = moved.t[k]; lever[k] = moved.t[k] - com[p][k]; }
        cross(alpha[p], lever, tangential);
        cross(omega[p], lever, spin);
        cross(omega[p], spin, whirl);
        double point_acc[3];
        for (int k = 0; k < 3; k++) point_acc[k] = com_acc[p][k] + tangential[k] + whirl[k];
        double joint_rate[3];
        for (int k = 0; k < 3; k++) joint_rate[k] = axis[i][k] * v;
        double coriolis[3];
        cross(omega[p], joint_rate, coriolis);
        for (int k = 0; k < 3; k++) {
            omega[i][k] = omega[p][k];
            alpha[i][k] = alpha[p][k];
        }
        if (type[i] == 1) {
            for (int k = 0; k < 3; k++) {
                omega[i][k] += joint_rate[k];
                alpha[i][k] += axis[i][k] * a + coriolis[k];
            }
        } else if (type[i] == 2) {
            for (int k = 0; k < 3; k++) point_acc[k] += axis[i][k] * a + 2.0 * coriolis[k];
        }
        double offset[3];
        rotate(pose[i].r, m + 25, offset);
        for (int k = 0; k < 3; k++) { com[i][k] = pose[i].t[k] + offset[k]; lever[k] = com[i][k] - anchor[i][k]; }
        cross(alpha[i], lever, tangential);
        cross(omega[i], lever, spin);
        cross(omega[i], spin, whirl);
        for (int k = 0; k < 3; k++) com_acc[i][k] = point_acc[k] + tangential[k] + whirl[k];
        /* the link's own force and moment about its anchor: m a_c, and I alpha + omega x I omega + (c - s) x m a_c */
        double inertia[9], temp[9];  /* R I R^T: the inertia in the root frame */
        const double *r = pose[i].r, *body = m + 28;
        for (int row = 0; row < 3; row++)
            for (int col = 0; col < 3; col++)
                temp[3 * row + col] = r[3 * row] * body[col] + r[3 * row + 1] * body[3 + col] + r[3 * row + 2] * body[6 + col];
        for (int row = 0; row < 3; row++)
            for (int col = 0; col < 3; col++)
                inertia[3 * row + col] = temp[3 * row] * r[3 * col] + temp[3 * row + 1] * r[3 * col + 1] + temp[3 * row + 2] * r[3 * col + 2];
        double i_alpha[3], i_omega[3], gyro[3], arm[3];
        rotate(inertia, alpha[i], i_alpha);
        rotate(inertia, omega[i], i_omega);
        cross(omega[i], i_omega, gyro);
        for (int k = 0; k < 3; k++) force[i][k] = m[24] * com_acc[i][k];
        cross(lever, force[i], arm);
        for (int k = 0; k < 3; k++) moment[i][k] = i_alpha[k] + gyro[k] + arm[k];
    }
    for (int i = links - 1; i > 0; i--) {
        const int p = parent[i];
        if (dof[i] >= 0)
            tau[dof[i]] = type[i] == 1
                ? axis[i][0] * moment[i][0] + axis[i][1] * moment[i][1] + axis[i][2] * moment[i][2]
                : axis[i][0] * force[i][0] + axis[i][1] * force[i][1] + axis[i][2] * force[i][2];
        double lever[3], arm[3];
        for (int k = 0; k < 3; k++) lever[k] = anchor[i][k] - anchor[p][k];
        cross(lever, force[i], arm);
        for (int k = 0; k < 3; k++) {
            force[p][k] += force[i][k];
            moment[p][k] += moment[i][k] + arm[k];
        }
    }
}

/* One sub-step for each of envs: state (envs, 2, n) float32 holds the measured q and qd, controller (envs, 3, n)
 * is updated in place, tau (envs, n) float32 receives the joint forces. */
void pi_substep(int envs, const int *model_ints, const double *model, const float *state, double *controller,
                float *tau) {
    const int links = model_ints[0], n = model_ints[1];
    const double *gains = model + links * LINK_DOUBLES + 3;
    const double *kd = gains, *ki = gains + n, *effort = gains + 2 * n, *accel_step = gains + 3 * n;
    const double dt = gains[4 * n], limit = gains[4 * n + 1];
    double q[MAX_LINKS], qd[MAX_LINKS], err[MAX_LINKS], acc[MAX_LINKS], full[MAX_LINKS], bias[MAX_LINKS];
    for (int e = 0; e < envs; e++) {
        const float *measured = state + 2 * n * e;
        double *qd_d = controller + 3 * n * e, *integral = qd_d + n, *u_next = qd_d + 2 * n;
        int over = 0;
        for (int j = 0; j < n; j++) {
            q[j] = measured[j];
            qd[j] = measured[n + j];
            /* the desired velocity follows u at the acceleration limit; its change over dt is the feedforward */
            const double step = fmin(fmax(u_next[j] - qd_d[j], -accel_step[j]), accel_step[j]);
            qd_d[j] = qd_d[j] + step;
            err[j] = qd[j] - qd_d[j];
            acc[j] = step / dt - kd[j] * err[j] - ki[j] * integral[j];
        }
        joint_forces(model_ints, model, q, qd_d, acc, full);
        for (int j = 0; j < n; j++) over |= fabs(full[j]) > effort[j];
        double scale = 1.0;
        if (over) {
            /* scale the whole acceleration until every force fits (clipping joint by joint breaks the decoupling) */
            double zero[MAX_LINKS] = {0};
            joint_forces(model_ints, model, q, qd_d, zero, bias);
            double smallest = INFINITY;
            int limited = 0;
            for (int j = 0; j < n; j++) {
                const double inertial = full[j] - bias[j], demand = fabs(inertial);
                if (demand > 1e-9) {
                    const double sign = inertial > 0.0 ? 1.0 : -1.0;
                    const double ratio = (effort[j] - sign * bias[j]) / demand;
                    if (ratio < smallest) smallest = ratio;
                    limited = 1;
                }
            }
            scale = limited ? fmin(fmax(smallest, 0.0), 1.0) : 1.0;
            for (int j = 0; j < n; j++)
                full[j] = fmin(fmax(bias[j] + scale * (full[j] - bias[j]), -effort[j]), effort[j]);
        }
        if (scale >= 1.0)  /* anti-windup: integrate only while the command is realizable */
            for (int j = 0; j < n; j++) integral[j] = fmin(fmax(integral[j] + err[j] * dt, -limit), limit);
        for (int j = 0; j < n; j++) tau[n * e + j] = (float)full[j];
    }
}
