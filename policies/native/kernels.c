/* Native kernels of the kinematic rollout model (policies/dynamics.py), float32, one thread.
 *
 * The torch versions in policies/dynamics.py define what these compute; these do the
 * same per sample in plain loops, so the culling (skip what cannot be near) happens
 * per sphere and per primitive instead of per batch, and nothing goes through
 * hundreds of small tensor operations. tests/test_native.py holds them to the torch
 * versions.
 *
 * A primitive is PRIMITIVE_FLOATS floats: the reference-frame -> primitive-frame
 * transform (3x3 rotation row-major, then the translation), its size (box half
 * extents, or cylinder radius, half length, 0; cylinders along local x), the
 * centre and radius of a ball that holds it (in the reference frame), and its
 * kind (0 box, 1 cylinder).
 */

#include <math.h>
#include <stddef.h>

#define PRIMITIVE_FLOATS 20

static float primitive_distance(const float *p, const float *x) {
    float l[3];
    for (int i = 0; i < 3; i++) l[i] = p[3 * i] * x[0] + p[3 * i + 1] * x[1] + p[3 * i + 2] * x[2] + p[9 + i];
    const float *size = p + 12;
    if (p[19] == 0.0f) {
        float q[3], outside = 0.0f, inside = -INFINITY;
        for (int i = 0; i < 3; i++) {
            q[i] = fabsf(l[i]) - size[i];
            if (q[i] > 0.0f) outside += q[i] * q[i];
            if (q[i] > inside) inside = q[i];
        }
        return sqrtf(outside) + fminf(inside, 0.0f);
    }
    float axial = fabsf(l[0]) - size[1];
    float radial = sqrtf(l[1] * l[1] + l[2] * l[2]) - size[0];
    float a = fmaxf(axial, 0.0f), r = fmaxf(radial, 0.0f);
    return sqrtf(a * a + r * r) + fminf(fmaxf(axial, radial), 0.0f);
}

/* Smallest distance of x to the set; primitives whose ball is farther than the best so far are skipped. */
static float set_distance(const float *primitives, int count, const float *x) {
    float best = INFINITY;
    for (int m = 0; m < count; m++) {
        const float *p = primitives + m * PRIMITIVE_FLOATS;
        float dx = x[0] - p[15], dy = x[1] - p[16], dz = x[2] - p[17];
        if (sqrtf(dx * dx + dy * dy + dz * dz) - p[18] >= best) continue;
        float d = primitive_distance(p, x);
        if (d < best) best = d;
    }
    return best;
}

/* Largest per-axis gap of x to a box (centre, half size): a lower bound on the distance to anything in it. */
static float box_gap(const float *box, const float *x) {
    float gap = -INFINITY;
    for (int i = 0; i < 3; i++) {
        float g = fabsf(x[i] - box[i]) - box[3 + i];
        if (g > gap) gap = g;
    }
    return gap;
}

static void transform(const float *rotation, const float *offset, const float *x, float *out) {
    for (int i = 0; i < 3; i++)
        out[i] = rotation[3 * i] * x[0] + rotation[3 * i + 1] * x[1] + rotation[3 * i + 2] * x[2] + offset[i];
}

/* Clearance of N configurations.
 *
 * link_rotation (N, L, 3, 3), link_position (N, L, 3): world poses of the L links with spheres.
 * object_rotation (3, 3), object_offset (3): world -> object frame.
 * closed_rotation (N, 3, 3), closed_offset (N, 3): world -> the movable part's closed placement.
 * link_ball (L): radius about the link origin holding its spheres; link_floor (L): the floor stops it.
 * sphere_link (S), sphere_local (S, 3), sphere_radius (S): spheres, grouped by link in link order.
 * boxes (2, 6): (centre, half size) around the base (object frame) and the movable part (closed frame).
 * Exact below exact_within, a lower bound of at least exact_within elsewhere. out (N).
 */
void clearance(int n, int links, const float *link_rotation, const float *link_position,
               const float *object_rotation, const float *object_offset,
               const float *closed_rotation, const float *closed_offset,
               const float *link_ball, const int *link_floor,
               int spheres, const int *sphere_link, const float *sphere_local, const float *sphere_radius,
               const float *boxes, const float *base, int base_count, const float *movable, int movable_count,
               float exact_within, float *out) {
    for (int k = 0; k < n; k++) {
        const float *cr = closed_rotation + 9 * k, *co = closed_offset + 3 * k;
        float best = INFINITY;
        int s = 0;
        for (int l = 0; l < links; l++) {
            const float *rotation = link_rotation + 9 * (k * links + l), *position = link_position + 3 * (k * links + l);
            int first = s;
            while (s < spheres && sphere_link[s] == l) s++;
            float in_object[3], in_closed[3];
            transform(object_rotation, object_offset, position, in_object);
            transform(cr, co, position, in_closed);
            float ball = link_ball[l];
            float bound = fminf(box_gap(boxes, in_object), box_gap(boxes + 6, in_closed)) - ball;
            float floor_bound = link_floor[l] ? position[2] - ball : INFINITY;
            if (bound >= exact_within && floor_bound >= exact_within) {
                best = fminf(best, fminf(bound, floor_bound));
                continue;
            }
            for (int i = first; i < s; i++) {
                float centre[3], object_point[3], closed_point[3], radius = sphere_radius[i];
                transform(rotation, position, sphere_local + 3 * i, centre);
                transform(object_rotation, object_offset, centre, object_point);
                transform(cr, co, centre, closed_point);
                float near = exact_within + radius;
                float to_base = box_gap(boxes, object_point), to_movable = box_gap(boxes + 6, closed_point);
                if (to_base < near) to_base = set_distance(base, base_count, object_point);
                if (to_movable < near) to_movable = set_distance(movable, movable_count, closed_point);
                float d = fminf(to_base, to_movable) - radius;
                if (link_floor[l]) d = fminf(d, centre[2] - radius);
                if (d < best) best = d;
            }
        }
        out[k] = best;
    }
}

typedef struct {
    int revolute;
    float axis[3], origin[3], hat[9], hat_squared[9];
    float lower, upper, finger_radius;
    const float *movable;
    const float *box;
    int movable_count;
} Joint;

/* Object-frame point x in the movable part's closed placement with the part at joint value v. */
static void to_closed(const Joint *j, float v, const float *x, float *out) {
    if (!j->revolute) {
        for (int i = 0; i < 3; i++) out[i] = x[i] - v * j->axis[i];
        return;
    }
    float c = cosf(v), s = sinf(v), rotation[9], offset[3];
    for (int i = 0; i < 9; i++) rotation[i] = (i % 4 == 0 ? 1.0f : 0.0f) - s * j->hat[i] + (1.0f - c) * j->hat_squared[i];
    for (int i = 0; i < 3; i++)
        offset[i] = j->origin[i] - (rotation[3 * i] * j->origin[0] + rotation[3 * i + 1] * j->origin[1] + rotation[3 * i + 2] * j->origin[2]);
    transform(rotation, offset, x, out);
}

/* Deepest finger penetration over P points at joint value v; *contact gets its point. Points whose
 * gap to the part's box already rules out a deeper one are skipped. */
static float depth_at(const Joint *j, const float *points, int count, float v, int *contact) {
    float deepest = -INFINITY;
    for (int p = 0; p < count; p++) {
        float x[3];
        to_closed(j, v, points + 3 * p, x);
        if (j->finger_radius - box_gap(j->box, x) <= deepest) continue;
        float depth = j->finger_radius - set_distance(j->movable, j->movable_count, x);
        if (depth > deepest) {
            deepest = depth;
            if (contact) *contact = p;
        }
    }
    return deepest;
}

static float clamp(float v, float lower, float upper) { return fminf(fmaxf(v, lower), upper); }

/* KinematicDynamics.push for one sample and step: the joint value after the finger pushes the part. */
static float push_step(const Joint *j, const float *points, int count, const float *motion, float v, int iterations) {
    const float step = j->revolute ? 1e-2f : 3e-3f;
    int contact = 0;
    float depth = depth_at(j, points, count, v, &contact);
    if (depth <= 0.0f) return v;
    const float *point = points + 3 * contact;
    float velocity[3];
    if (j->revolute) {
        float r[3] = {point[0] - j->origin[0], point[1] - j->origin[1], point[2] - j->origin[2]};
        velocity[0] = j->axis[1] * r[2] - j->axis[2] * r[1];
        velocity[1] = j->axis[2] * r[0] - j->axis[0] * r[2];
        velocity[2] = j->axis[0] * r[1] - j->axis[1] * r[0];
    } else {
        for (int i = 0; i < 3; i++) velocity[i] = j->axis[i];
    }
    float along = motion[0] * velocity[0] + motion[1] * velocity[1] + motion[2] * velocity[2];
    float direction = along == 0.0f ? 1.0f : (along > 0.0f ? 1.0f : -1.0f);
    float speed = fmaxf(sqrtf(velocity[0] * velocity[0] + velocity[1] * velocity[1] + velocity[2] * velocity[2]), 1e-6f);
    float carry = fminf(fabsf(along) / speed, depth) / speed;
    v = clamp(v + direction * carry, j->lower, j->upper);
    for (int i = 0; i < iterations - 1; i++) {
        depth = depth_at(j, points, count, v, 0);
        if (depth <= 0.0f) break;
        float moved = depth_at(j, points, count, v + direction * step, 0);
        float slope = fmaxf(depth - moved, 1e-3f) / step;
        v = clamp(v + direction * fminf(depth / slope, 0.25f), j->lower, j->upper);
    }
    return v;
}

/* Joint values (K, T) of K samples pushed along T evaluated steps from value (K).
 * finger (K, T, P, 3): finger sphere centres (object frame); motion (K, T, 3): their mean's motion
 * over each step. axis, origin: the joint (object frame); box (6): around the movable part (closed frame). */
void push(int samples, int steps, int count, const float *finger, const float *motion, const float *value,
          int revolute, const float *axis, const float *origin, float lower, float upper, float finger_radius,
          int iterations, const float *movable, int movable_count, const float *box, float *out) {
    Joint j = {.revolute = revolute, .lower = lower, .upper = upper, .finger_radius = finger_radius,
               .movable = movable, .movable_count = movable_count, .box = box};
    for (int i = 0; i < 3; i++) {
        j.axis[i] = axis[i];
        j.origin[i] = origin[i];
    }
    float a = axis[0], b = axis[1], c = axis[2];
    float hat[9] = {0.0f, -c, b, c, 0.0f, -a, -b, a, 0.0f};
    for (int r = 0; r < 3; r++)
        for (int col = 0; col < 3; col++) {
            j.hat[3 * r + col] = hat[3 * r + col];
            j.hat_squared[3 * r + col] = hat[3 * r] * hat[col] + hat[3 * r + 1] * hat[3 + col] + hat[3 * r + 2] * hat[6 + col];
        }
    for (int k = 0; k < samples; k++) {
        float v = value[k];
        for (int t = 0; t < steps; t++) {
            size_t at = (size_t)k * steps + t;
            v = push_step(&j, finger + at * count * 3, count, motion + at * 3, v, iterations);
            out[at] = v;
        }
    }
}

/* Link frames of N configurations of a serial chain (policies/kinematics.py: KinematicChain._frames).
 *
 * joint_type (J): 0 fixed, 1 revolute, 2 prismatic; joint_axis (J, 3): unit axes in the joint frames;
 * joint_origin (J, 12): each joint frame in its parent link (3x3 rotation row-major, then the translation).
 * q (N, dof): the moving joints' values, root to tip. out (N, J + 1, 12): the root (identity) and each joint's
 * child link, as rotation row-major then position. Sums run in double, as one chain is a product of J frames.
 */
void chain_frames(int n, int joints, const int *joint_type, const float *joint_axis, const float *joint_origin,
                  int dof, const float *q, float *out) {
    for (int k = 0; k < n; k++) {
        double r[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, p[3] = {0, 0, 0};
        float *frame = out + (size_t)k * (joints + 1) * 12;
        for (int i = 0; i < 9; i++) frame[i] = (float)r[i];
        for (int i = 0; i < 3; i++) frame[9 + i] = 0.0f;
        int index = 0;
        for (int j = 0; j < joints; j++) {
            const float *o = joint_origin + 12 * j, *a = joint_axis + 3 * j;
            double turned[9];
            for (int i = 0; i < 3; i++) {
                p[i] += r[3 * i] * o[9] + r[3 * i + 1] * o[10] + r[3 * i + 2] * o[11];
                for (int c = 0; c < 3; c++)
                    turned[3 * i + c] = r[3 * i] * o[c] + r[3 * i + 1] * o[3 + c] + r[3 * i + 2] * o[6 + c];
            }
            for (int i = 0; i < 9; i++) r[i] = turned[i];
            if (joint_type[j] == 1) {
                /* R <- R Rot(a, angle), Rodrigues: Rot = I + sin K + (1 - cos) K^2 */
                double angle = q[(size_t)k * dof + index++], s = sin(angle), c = 1.0 - cos(angle);
                double x = a[0], y = a[1], z = a[2];
                double rot[9] = {1 - c * (y * y + z * z), -s * z + c * x * y, s * y + c * x * z,
                                 s * z + c * x * y, 1 - c * (x * x + z * z), -s * x + c * y * z,
                                 -s * y + c * x * z, s * x + c * y * z, 1 - c * (x * x + y * y)};
                for (int i = 0; i < 3; i++)
                    for (int col = 0; col < 3; col++)
                        turned[3 * i + col] = r[3 * i] * rot[col] + r[3 * i + 1] * rot[3 + col] + r[3 * i + 2] * rot[6 + col];
                for (int i = 0; i < 9; i++) r[i] = turned[i];
            } else if (joint_type[j] == 2) {
                double value = q[(size_t)k * dof + index++];
                for (int i = 0; i < 3; i++) p[i] += (r[3 * i] * a[0] + r[3 * i + 1] * a[1] + r[3 * i + 2] * a[2]) * value;
            }
            frame += 12;
            for (int i = 0; i < 9; i++) frame[i] = (float)r[i];
            for (int i = 0; i < 3; i++) frame[9 + i] = (float)p[i];
        }
    }
}

/* Joint trajectories (K, T, n) under velocity inputs (K, T, n) (policies/robot_model.py: RobotModel.integrate).
 *
 * The realized velocity follows the inputs within acceleration_limit * step per step (acceleration_limit (n) may be
 * NULL: the inputs are the velocity), starting from velocity0 (n) (NULL: rest). With base >= 0 the inputs base,
 * base + 1 (vx, vy) are base-frame velocities, rotated by the yaw (input base + 2) at the start of each step.
 */
void integrate(int samples, int steps, int n, const float *q0, const float *inputs, float step,
               const float *velocity0, const float *acceleration_limit, int base, float *out) {
    for (int k = 0; k < samples; k++) {
        double q[64], v[64];
        for (int j = 0; j < n; j++) {
            q[j] = q0[j];
            v[j] = velocity0 ? velocity0[j] : 0.0;
        }
        for (int t = 0; t < steps; t++) {
            const float *u = inputs + ((size_t)k * steps + t) * n;
            float *row = out + ((size_t)k * steps + t) * n;
            for (int j = 0; j < n; j++) {
                if (acceleration_limit) {
                    double change = (double)acceleration_limit[j] * step, wanted = u[j] - v[j];
                    v[j] += wanted > change ? change : (wanted < -change ? -change : wanted);
                } else {
                    v[j] = u[j];
                }
            }
            double world_x = v[0], world_y = v[1];
            if (base >= 0) {
                double c = cos(q[base + 2]), s = sin(q[base + 2]);
                world_x = c * v[base] - s * v[base + 1];
                world_y = s * v[base] + c * v[base + 1];
            }
            for (int j = 0; j < n; j++) {
                double velocity = v[j];
                if (base >= 0 && j == base) velocity = world_x;
                if (base >= 0 && j == base + 1) velocity = world_y;
                q[j] += velocity * step;
                row[j] = (float)q[j];
            }
        }
    }
}
