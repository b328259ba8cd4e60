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

#include <float.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define PRIMITIVE_FLOATS 20

/* fminf and fmaxf stay library calls under -fno-fast-math (their NaN rules); these compile to one instruction */
static inline float lesser(float a, float b) { return b < a ? b : a; }
static inline float greater(float a, float b) { return b > a ? b : a; }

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
        return sqrtf(outside) + lesser(inside, 0.0f);
    }
    float axial = fabsf(l[0]) - size[1];
    float radial = sqrtf(l[1] * l[1] + l[2] * l[2]) - size[0];
    float a = greater(axial, 0.0f), r = greater(radial, 0.0f);
    return sqrtf(a * a + r * r) + lesser(greater(axial, radial), 0.0f);
}

/* Smallest distance of x to the set; primitives whose ball is farther than the best so far are skipped. */
static float set_distance(const float *primitives, int count, const float *x) {
    float best = INFINITY;
    for (int m = 0; m < count; m++) {
        const float *p = primitives + m * PRIMITIVE_FLOATS;
        /* skip when |x - centre| - radius >= best, compared squared (no root) */
        float dx = x[0] - p[15], dy = x[1] - p[16], dz = x[2] - p[17], reach = best + p[18];
        if (reach <= 0.0f || dx * dx + dy * dy + dz * dz >= reach * reach) continue;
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
 * link_poses (N, A, 4, 4): world poses of the chain's A links (row-major); link_index (L): the L links with spheres.
 * object_rotation (3, 3), object_offset (3): world -> object frame.
 * closed_rotation (N, 3, 3), closed_offset (N, 3): world -> the movable part's closed placement.
 * link_ball (L): radius about the link origin holding its spheres; link_floor (L): the floor stops it.
 * sphere_link (S), sphere_local (S, 3), sphere_radius (S): spheres, grouped by link in link order.
 * boxes (2, 6): (centre, half size) around the base (object frame) and the movable part (closed frame).
 * Exact below exact_within, a lower bound of at least exact_within elsewhere. out (N).
 */
typedef struct {
    int links;
    const int *link_index, *link_floor;
    const float *link_ball;
    int spheres;
    const int *sphere_link;
    const float *sphere_local, *sphere_radius, *boxes, *base;
    int base_count;
    const float *movable;
    int movable_count;
    const float *object_rotation, *object_offset;
} Spheres;

/* The clearance of one configuration: pose (A, 4, 4) its chain's link poses; closed_rotation (3, 3) and
 * closed_offset (3) world -> the movable part's closed placement. It returns at the first sphere found closer than
 * stop_below (a value below it, not the smallest): a caller that only asks whether the clearance is below a
 * threshold stops there. The spheres of the links not ruled out by their link's ball are placed and boxed in
 * loops over the spheres (they vectorize), then scanned in order. */
static float configuration_clearance(const Spheres *g, const float *link_poses, const float *cr, const float *co,
                                     float exact_within, float stop_below) {
    float best = INFINITY;
    int s = 0, n = 0;
    /* the kept spheres: world centre, object-frame and closed-frame points (columns), radius, floor flag */
    float wx[g->spheres], wy[g->spheres], wz[g->spheres], ox[g->spheres], oy[g->spheres], oz[g->spheres],
        kx[g->spheres], ky[g->spheres], kz[g->spheres], radius[g->spheres], to_base[g->spheres],
        to_movable[g->spheres];
    int on_floor[g->spheres];
    for (int l = 0; l < g->links; l++) {
        const float *pose = link_poses + 16 * g->link_index[l];
        float rotation[9], position[3];
        for (int i = 0; i < 3; i++) {
            for (int c = 0; c < 3; c++) rotation[3 * i + c] = pose[4 * i + c];
            position[i] = pose[4 * i + 3];
        }
        int first = s;
        while (s < g->spheres && g->sphere_link[s] == l) s++;
        float in_object[3], in_closed[3];
        transform(g->object_rotation, g->object_offset, position, in_object);
        transform(cr, co, position, in_closed);
        float ball = g->link_ball[l];
        float bound = lesser(box_gap(g->boxes, in_object), box_gap(g->boxes + 6, in_closed)) - ball;
        float floor_bound = g->link_floor[l] ? position[2] - ball : INFINITY;
        if (bound >= exact_within && floor_bound >= exact_within) {
            best = lesser(best, lesser(bound, floor_bound));
            continue;
        }
        for (int i = first; i < s; i++) {
            const float *x = g->sphere_local + 3 * i;
            wx[n + i - first] = rotation[0] * x[0] + rotation[1] * x[1] + rotation[2] * x[2] + position[0];
            wy[n + i - first] = rotation[3] * x[0] + rotation[4] * x[1] + rotation[5] * x[2] + position[1];
            wz[n + i - first] = rotation[6] * x[0] + rotation[7] * x[1] + rotation[8] * x[2] + position[2];
            radius[n + i - first] = g->sphere_radius[i];
            on_floor[n + i - first] = g->link_floor[l];
        }
        n += s - first;
    }
    const float *r = g->object_rotation, *o = g->object_offset, *b = g->boxes, *m = g->boxes + 6;
    for (int i = 0; i < n; i++) {
        ox[i] = r[0] * wx[i] + r[1] * wy[i] + r[2] * wz[i] + o[0];
        oy[i] = r[3] * wx[i] + r[4] * wy[i] + r[5] * wz[i] + o[1];
        oz[i] = r[6] * wx[i] + r[7] * wy[i] + r[8] * wz[i] + o[2];
        kx[i] = cr[0] * wx[i] + cr[1] * wy[i] + cr[2] * wz[i] + co[0];
        ky[i] = cr[3] * wx[i] + cr[4] * wy[i] + cr[5] * wz[i] + co[1];
        kz[i] = cr[6] * wx[i] + cr[7] * wy[i] + cr[8] * wz[i] + co[2];
        /* box_gap, per column */
        to_base[i] = greater(greater(greater(-INFINITY, fabsf(ox[i] - b[0]) - b[3]), fabsf(oy[i] - b[1]) - b[4]),
                             fabsf(oz[i] - b[2]) - b[5]);
        to_movable[i] = greater(greater(greater(-INFINITY, fabsf(kx[i] - m[0]) - m[3]), fabsf(ky[i] - m[1]) - m[4]),
                                fabsf(kz[i] - m[2]) - m[5]);
    }
    for (int i = 0; i < n; i++) {
        float near = exact_within + radius[i], base_distance = to_base[i], movable_distance = to_movable[i];
        if (base_distance < near) {
            float point[3] = {ox[i], oy[i], oz[i]};
            base_distance = set_distance(g->base, g->base_count, point);
        }
        if (movable_distance < near) {
            float point[3] = {kx[i], ky[i], kz[i]};
            movable_distance = set_distance(g->movable, g->movable_count, point);
        }
        float d = lesser(base_distance, movable_distance) - radius[i];
        if (on_floor[i]) d = lesser(d, wz[i] - radius[i]);
        if (d < best) best = d;
        if (best < stop_below) return best;
    }
    return best;
}

void clearance(int n, int all_links, const float *link_poses, int links, const int *link_index,
               const float *object_rotation, const float *object_offset,
               const float *closed_rotation, const float *closed_offset,
               const float *link_ball, const int *link_floor,
               int spheres, const int *sphere_link, const float *sphere_local, const float *sphere_radius,
               const float *boxes, const float *base, int base_count, const float *movable, int movable_count,
               float exact_within, float *out) {
    Spheres g = {links, link_index, link_floor, link_ball, spheres, sphere_link, sphere_local, sphere_radius, boxes,
                 base, base_count, movable, movable_count, object_rotation, object_offset};
    for (int k = 0; k < n; k++)
        out[k] = configuration_clearance(&g, link_poses + 16 * (size_t)k * all_links, closed_rotation + 9 * k,
                                         closed_offset + 3 * k, exact_within, -INFINITY);
}

typedef struct {
    int revolute;
    float axis[3], origin[3], hat[9], hat_squared[9];
    float lower, upper, finger_radius;
    const float *movable;
    const float *box;
    int movable_count;
} Joint;

/* A door's transform from its placement at joint value v to its closed one: rotation (3, 3) row-major, offset (3). */
static void closed_transform(const Joint *j, float v, float *rotation, float *offset) {
    float c = cosf(v), s = sinf(v);
    for (int i = 0; i < 9; i++) rotation[i] = (i % 4 == 0 ? 1.0f : 0.0f) - s * j->hat[i] + (1.0f - c) * j->hat_squared[i];
    for (int i = 0; i < 3; i++)
        offset[i] = j->origin[i] - (rotation[3 * i] * j->origin[0] + rotation[3 * i + 1] * j->origin[1] + rotation[3 * i + 2] * j->origin[2]);
}

/* Signed distances of LANES points (x, y, z: columns) to the nearest of count primitives (see primitive_distance,
 * the same arithmetic): the loops run over the points, so they vectorize, and no primitive is culled. */
#define LANES 8
static void lane_set_distance(const float *primitives, int count, const float *x, const float *y, const float *z,
                              float *out) {
    for (int i = 0; i < LANES; i++) out[i] = INFINITY;
    for (int m = 0; m < count; m++) {
        const float *p = primitives + m * PRIMITIVE_FLOATS, *size = p + 12;
        if (p[19] == 0.0f) {
            for (int i = 0; i < LANES; i++) {
                float l0 = p[0] * x[i] + p[1] * y[i] + p[2] * z[i] + p[9];
                float l1 = p[3] * x[i] + p[4] * y[i] + p[5] * z[i] + p[10];
                float l2 = p[6] * x[i] + p[7] * y[i] + p[8] * z[i] + p[11];
                float q0 = fabsf(l0) - size[0], q1 = fabsf(l1) - size[1], q2 = fabsf(l2) - size[2];
                float outside = 0.0f;
                outside = q0 > 0.0f ? outside + q0 * q0 : outside;
                outside = q1 > 0.0f ? outside + q1 * q1 : outside;
                outside = q2 > 0.0f ? outside + q2 * q2 : outside;
                float inside = greater(greater(greater(-INFINITY, q0), q1), q2);
                float d = sqrtf(outside) + lesser(inside, 0.0f);
                out[i] = lesser(out[i], d);
            }
        } else {
            for (int i = 0; i < LANES; i++) {
                float l0 = p[0] * x[i] + p[1] * y[i] + p[2] * z[i] + p[9];
                float l1 = p[3] * x[i] + p[4] * y[i] + p[5] * z[i] + p[10];
                float l2 = p[6] * x[i] + p[7] * y[i] + p[8] * z[i] + p[11];
                float axial = fabsf(l0) - size[1];
                float radial = sqrtf(l1 * l1 + l2 * l2) - size[0];
                float a = greater(axial, 0.0f), r = greater(radial, 0.0f);
                float d = sqrtf(a * a + r * r) + lesser(greater(axial, radial), 0.0f);
                out[i] = lesser(out[i], d);
            }
        }
    }
}

/* Deepest finger penetration over P points at joint value v, or depth_floor where none is deeper; *contact gets its
 * point (the first of the deepest). The points go LANES at a time through lane_set_distance; a batch whose gaps to
 * the part's box already rule out a deeper one is skipped. A caller that asks only whether the finger penetrates
 * passes depth_floor 0. */
static float depth_at(const Joint *j, const float *points, int count, float v, int *contact, float depth_floor) {
    float deepest = depth_floor, rotation[9], offset[3];
    if (j->revolute) closed_transform(j, v, rotation, offset);  /* once per value, not per point */
    for (int first = 0; first < count; first += LANES) {
        float x[LANES], y[LANES], z[LANES], distance[LANES];
        int lanes = count - first < LANES ? count - first : LANES;
        float nearest_gap = INFINITY;
        for (int i = 0; i < LANES; i++) {
            const float *point = points + 3 * (first + (i < lanes ? i : 0));  /* spare lanes repeat the first */
            float c[3];
            if (j->revolute) {
                transform(rotation, offset, point, c);
            } else {  /* a slide: the subtraction alone, as the torch code does it */
                for (int d = 0; d < 3; d++) c[d] = point[d] - v * j->axis[d];
            }
            x[i] = c[0], y[i] = c[1], z[i] = c[2];
            nearest_gap = lesser(nearest_gap, box_gap(j->box, c));
        }
        if (j->finger_radius - nearest_gap <= deepest) continue;
        lane_set_distance(j->movable, j->movable_count, x, y, z, distance);
        for (int i = 0; i < lanes; i++) {
            float depth = j->finger_radius - distance[i];
            if (depth > deepest) {
                deepest = depth;
                if (contact) *contact = first + i;
            }
        }
    }
    return deepest;
}

static float clamp(float v, float lower, float upper) { return lesser(greater(v, lower), upper); }

/* KinematicDynamics.push for one sample and step: the joint value after the finger pushes the part. */
static float push_step(const Joint *j, const float *points, int count, const float *motion, float v, int iterations) {
    const float step = j->revolute ? 1e-2f : 3e-3f;
    int contact = 0;
    float depth = depth_at(j, points, count, v, &contact, 0.0f);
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
    float speed = greater(sqrtf(velocity[0] * velocity[0] + velocity[1] * velocity[1] + velocity[2] * velocity[2]), 1e-6f);
    float carry = lesser(fabsf(along) / speed, depth) / speed;
    v = clamp(v + direction * carry, j->lower, j->upper);
    for (int i = 0; i < iterations - 1; i++) {
        depth = depth_at(j, points, count, v, 0, 0.0f);
        if (depth <= 0.0f) break;
        float moved = depth_at(j, points, count, v + direction * step, 0, -INFINITY);  /* its value: the slope */
        float slope = greater(depth - moved, 1e-3f) / step;
        v = clamp(v + direction * lesser(depth / slope, 0.25f), j->lower, j->upper);
    }
    return v;
}

/* Joint values (K, T) of K samples pushed along T evaluated steps from value (K).
 * finger (K, T, P, 3): finger sphere centres (object frame); motion (K, T, 3): their mean's motion
 * over each step. axis, origin: the joint (object frame); box (6): around the movable part (closed frame). */
static Joint make_joint(int revolute, const float *axis, const float *origin, float lower, float upper,
                        float finger_radius, const float *movable, int movable_count, const float *box) {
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
    return j;
}

void push(int samples, int steps, int count, const float *finger, const float *motion, const float *value,
          int revolute, const float *axis, const float *origin, float lower, float upper, float finger_radius,
          int iterations, const float *movable, int movable_count, const float *box, float *out) {
    Joint j = make_joint(revolute, axis, origin, lower, upper, finger_radius, movable, movable_count, box);
    for (int k = 0; k < samples; k++) {
        float v = value[k];
        for (int t = 0; t < steps; t++) {
            size_t at = (size_t)k * steps + t;
            v = push_step(&j, finger + at * count * 3, count, motion + at * 3, v, iterations);
            out[at] = v;
        }
    }
}

typedef struct {
    int joints;
    const int *joint_type;
    const float *joint_axis, *joint_origin;
    const int *origin_turns;
} Chain;

/* The link poses (J + 1, 4, 4) of one configuration q (dof). */
static void configuration_frames(const Chain *chain, const float *q, float *out) {
    int joints = chain->joints;
    const int *joint_type = chain->joint_type, *origin_turns = chain->origin_turns;
    const float *joint_axis = chain->joint_axis, *joint_origin = chain->joint_origin;
    double r[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, p[3] = {0, 0, 0}, turned[9];
    float *frame = out;
    int index = 0;
    for (int j = 0; j <= joints; j++) {
        if (j > 0) {
            const float *o = joint_origin + 12 * (j - 1), *a = joint_axis + 3 * (j - 1);
            int type = joint_type[j - 1];
            for (int i = 0; i < 3; i++) p[i] += r[3 * i] * o[9] + r[3 * i + 1] * o[10] + r[3 * i + 2] * o[11];
            if (origin_turns[j - 1]) {
                for (int i = 0; i < 3; i++)
                    for (int c = 0; c < 3; c++)
                        turned[3 * i + c] = r[3 * i] * o[c] + r[3 * i + 1] * o[3 + c] + r[3 * i + 2] * o[6 + c];
                for (int i = 0; i < 9; i++) r[i] = turned[i];
            }
            if (type == 1) {
                /* single precision suffices here (q is float32, the frames are too) and costs half the time */
                const float angle = q[index++];
                const double s = sinf(angle), c = cosf(angle);
                int axis = fabsf(a[0]) == 1.0f ? 0 : (fabsf(a[1]) == 1.0f ? 1 : (fabsf(a[2]) == 1.0f ? 2 : -1));
                if (axis >= 0) {
                    /* about a coordinate axis: only the two other columns turn */
                    int u = (axis + 1) % 3, v = (axis + 2) % 3;
                    double signed_s = s * a[axis];
                    for (int i = 0; i < 3; i++) {
                        double cu = r[3 * i + u], cv = r[3 * i + v];
                        r[3 * i + u] = cu * c + cv * signed_s;
                        r[3 * i + v] = cv * c - cu * signed_s;
                    }
                } else {
                    /* R <- R Rot(a, angle), Rodrigues: Rot = I + sin K + (1 - cos) K^2 */
                    double x = a[0], y = a[1], z = a[2], w = 1.0 - c;
                    double rot[9] = {1 - w * (y * y + z * z), -s * z + w * x * y, s * y + w * x * z,
                                     s * z + w * x * y, 1 - w * (x * x + z * z), -s * x + w * y * z,
                                     -s * y + w * x * z, s * x + w * y * z, 1 - w * (x * x + y * y)};
                    for (int i = 0; i < 3; i++)
                        for (int col = 0; col < 3; col++)
                            turned[3 * i + col] = r[3 * i] * rot[col] + r[3 * i + 1] * rot[3 + col] + r[3 * i + 2] * rot[6 + col];
                    for (int i = 0; i < 9; i++) r[i] = turned[i];
                }
            } else if (type == 2) {
                double value = q[index++];
                for (int i = 0; i < 3; i++) p[i] += (r[3 * i] * a[0] + r[3 * i + 1] * a[1] + r[3 * i + 2] * a[2]) * value;
            }
        }
        for (int i = 0; i < 3; i++) {
            frame[4 * i] = (float)r[3 * i];
            frame[4 * i + 1] = (float)r[3 * i + 1];
            frame[4 * i + 2] = (float)r[3 * i + 2];
            frame[4 * i + 3] = (float)p[i];
        }
        frame[12] = frame[13] = frame[14] = 0.0f;
        frame[15] = 1.0f;
        frame += 16;
    }
}

/* Link frames of N configurations of a serial chain (policies/kinematics.py: KinematicChain._frames).
 *
 * joint_type (J): 0 fixed, 1 revolute, 2 prismatic; joint_axis (J, 3): unit axes in the joint frames;
 * joint_origin (J, 12): each joint frame in its parent link (3x3 rotation row-major, then the translation);
 * origin_turns (J): whether that rotation differs from the identity.
 * q (N, dof): the moving joints' values, root to tip. out (N, J + 1, 4, 4): the world poses of the root (the
 * identity) and of each joint's child link, row-major. Sums run in double, as one chain is a product of J frames.
 */
void chain_frames(int n, int joints, const int *joint_type, const float *joint_axis, const float *joint_origin,
                  const int *origin_turns, int dof, const float *q, float *out) {
    Chain chain = {joints, joint_type, joint_axis, joint_origin, origin_turns};
    for (int k = 0; k < n; k++) configuration_frames(&chain, q + (size_t)k * dof, out + (size_t)k * (joints + 1) * 16);
}

/* Joint trajectories (K, T, n) under velocity inputs (K, T, n) (policies/robot_model.py: RobotModel.integrate).
 *
 * The realized velocity follows the inputs within acceleration_limit * step per step (acceleration_limit (n) may be
 * NULL: the inputs are the velocity), starting from velocity0 (n) (NULL: rest). With base >= 0 the inputs base,
 * base + 1 (vx, vy) are base-frame velocities, rotated by the yaw (input base + 2) at the start of each step.
 */
/* One sample's joint trajectory (T, n) under inputs (T, n); see integrate. */
static void sample_integrate(int steps, int n, const float *q0, const float *inputs, float step,
                             const float *velocity0, const float *acceleration_limit, int base, float *out) {
    double q[64], v[64];
    for (int j = 0; j < n; j++) {
        q[j] = q0[j];
        v[j] = velocity0 ? velocity0[j] : 0.0;
    }
    for (int t = 0; t < steps; t++) {
        const float *u = inputs + (size_t)t * n;
        float *row = out + (size_t)t * n;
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
            const float yaw = (float)q[base + 2];  /* single-precision trigonometry, as the torch code has it */
            const double c = cosf(yaw), s = sinf(yaw);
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

void integrate(int samples, int steps, int n, const float *q0, const float *inputs, float step,
               const float *velocity0, const float *acceleration_limit, int base, float *out) {
    for (int k = 0; k < samples; k++)
        sample_integrate(steps, n, q0, inputs + (size_t)k * steps * n, step, velocity0, acceleration_limit, base,
                         out + (size_t)k * steps * n);
}

/* Farthest-point sampling (baselines/affordance/pointnet2.py: farthest_point_sample).
 *
 * xyz (B, N, 3): clouds; out (B, count): indices, the first point 0, each next the farthest (squared distance,
 * summed x, y, z in that order, as the torch code does) from those before; ties go to the lowest index.
 * scratch (4N): the cloud's x, y and z as columns, and each point's nearest squared distance as its bits. Bits of
 * non-negative floats order as the floats do, and integer minima and maxima vectorize without fast-math flags.
 */
void farthest_point_sample(int batch, int n, const float *xyz, int count, float *scratch, long long *out) {
    float *x = scratch, *y = scratch + n, *z = scratch + 2 * (size_t)n;
    uint32_t *nearest = (uint32_t *)(scratch + 3 * (size_t)n);
    for (int b = 0; b < batch; b++) {
        const float *cloud = xyz + (size_t)b * n * 3;
        for (int i = 0; i < n; i++) {
            x[i] = cloud[3 * i];
            y[i] = cloud[3 * i + 1];
            z[i] = cloud[3 * i + 2];
            nearest[i] = 0x7f800000u;  /* +infinity */
        }
        int latest = 0;
        for (int s = 0; s < count; s++) {
            out[(size_t)b * count + s] = latest;
            float px = x[latest], py = y[latest], pz = z[latest];
            uint32_t best = 0;
            for (int i = 0; i < n; i++) {
                float dx = x[i] - px, dy = y[i] - py, dz = z[i] - pz;
                float d = dx * dx + dy * dy + dz * dz;
                uint32_t bits;
                memcpy(&bits, &d, sizeof bits);
                uint32_t kept = bits < nearest[i] ? bits : nearest[i];
                nearest[i] = kept;
                best = kept > best ? kept : best;
            }
            int next = 0;
            while (nearest[next] != best) next++;
            latest = next;
        }
    }
}

/* Ball query (baselines/affordance/pointnet2.py: ball_query).
 *
 * xyz (B, N, 3), centres (B, S, 3); out (B, S, count): the first count points in index order whose distance
 * (the root of the squares summed x, y, z, as torch.cdist without matrix products) to the centre is at most the
 * radius, the first of them repeated where fewer lie within (a centre that is not one of the points and has none
 * within gets point 0).
 */
void ball_query(int batch, int n, const float *xyz, int centres_count, const float *centres, float radius, int count,
                long long *out) {
    for (int b = 0; b < batch; b++) {
        const float *cloud = xyz + (size_t)b * n * 3;
        for (int s = 0; s < centres_count; s++) {
            const float *c = centres + ((size_t)b * centres_count + s) * 3;
            long long *row = out + ((size_t)b * centres_count + s) * count;
            int found = 0;
            for (int i = 0; i < n && found < count; i++) {
                float dx = cloud[3 * i] - c[0], dy = cloud[3 * i + 1] - c[1], dz = cloud[3 * i + 2] - c[2];
                if (sqrtf(dx * dx + dy * dy + dz * dz) <= radius) row[found++] = i;
            }
            long long first = found ? row[0] : 0;
            for (int k = found; k < count; k++) row[k] = first;
        }
    }
}

/* Rotation vector (3) of a rotation (3x3 row-major) (policies/costs.py: so3_log), stable near 0 and pi. */
/* It returns the angle; *sine and *cosine get its sine and cosine (sin(acos c) = sqrt((1 - c)(1 + c)), no sin call). */
static double so3_log(const double *r, double *phi, double *sine, double *cosine_out) {
    double cosine = fmin(fmax((r[0] + r[4] + r[8] - 1.0) / 2.0, -1.0), 1.0), angle = acos(cosine);
    double skew[3] = {r[7] - r[5], r[2] - r[6], r[3] - r[1]};
    *sine = sqrt((1.0 - cosine) * (1.0 + cosine));
    *cosine_out = cosine;
    double scale = angle < 1e-4 ? 0.5 + angle * angle / 12.0 : angle / (2.0 * fmax(*sine, 1e-12));
    if (angle <= M_PI - 1e-2) {
        for (int i = 0; i < 3; i++) phi[i] = skew[i] * scale;
        return angle;
    }
    /* near pi: a a^T = (S - cos I) / (1 - cos), its largest diagonal entry's column is the axis */
    double outer[9], denominator = fmax(1.0 - cosine, 1e-12);
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) outer[3 * i + j] = ((r[3 * i + j] + r[3 * j + i]) / 2.0 - (i == j ? cosine : 0.0)) / denominator;
    int column = 0;
    for (int i = 1; i < 3; i++)
        if (outer[4 * i] > outer[4 * column]) column = i;
    double a[3] = {outer[column], outer[3 + column], outer[6 + column]};
    double norm = fmax(sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]), 1e-12), sign = 1.0;
    if ((a[0] * skew[0] + a[1] * skew[1] + a[2] * skew[2]) / norm < 0.0) sign = -1.0;
    for (int i = 0; i < 3; i++) phi[i] = sign * a[i] / norm * angle;
    return angle;
}

/* Twist (6) = (rho, phi) of a rigid transform given as rotation (3x3 row-major) and translation (policies/costs.py:
 * se3_log). */
static void se3_log(const double *r, const double *p, double *twist) {
    double *phi = twist + 3, sine, cosine;
    /* |phi| is the angle: its sine and cosine come with it */
    const double theta = so3_log(r, phi, &sine, &cosine);
    double coefficient = theta < 1e-4 ? 1.0 / 12.0 : (1.0 - theta * sine / (2.0 * (1.0 - cosine))) / (theta * theta);
    double turned[3] = {phi[1] * p[2] - phi[2] * p[1], phi[2] * p[0] - phi[0] * p[2], phi[0] * p[1] - phi[1] * p[0]};
    double twice[3] = {phi[1] * turned[2] - phi[2] * turned[1], phi[2] * turned[0] - phi[0] * turned[2],
                       phi[0] * turned[1] - phi[1] * turned[0]};
    for (int i = 0; i < 3; i++) twist[i] = p[i] - 0.5 * turned[i] + coefficient * twice[i];
}

/* Rotation (3x3 row-major) by angle about a unit axis (Rodrigues). */
static void axis_rotation(const float *axis, double angle, double *r) {
    double x = axis[0], y = axis[1], z = axis[2], s = sin(angle), w = 1.0 - cos(angle);
    double rotation[9] = {1 - w * (y * y + z * z), -s * z + w * x * y, s * y + w * x * z,
                          s * z + w * x * y, 1 - w * (x * x + z * z), -s * x + w * y * z,
                          -s * y + w * x * z, s * x + w * y * z, 1 - w * (x * x + y * y)};
    for (int i = 0; i < 9; i++) r[i] = rotation[i];
}

/* Mean (3) of a link's points local (P, 3) in the object frame, their positions into points (P, 3). */
static void finger_points(const float *pose, int count, const float *local, const float *object_rotation,
                          const float *object_offset, float *points, float *mean) {
    float rotation[9], position[3];
    for (int i = 0; i < 3; i++) {
        for (int c = 0; c < 3; c++) rotation[3 * i + c] = pose[4 * i + c];
        position[i] = pose[4 * i + 3];
        mean[i] = 0.0f;
    }
    for (int p = 0; p < count; p++) {
        float world[3];
        transform(rotation, position, local + 3 * p, world);
        transform(object_rotation, object_offset, world, points + 3 * p);
        for (int i = 0; i < 3; i++) mean[i] += points[3 * p + i];
    }
    for (int i = 0; i < 3; i++) mean[i] /= (float)count;
}

/* The kinematic rollout model and the controller's mode cost in one call: costs (K) of input sequences (K, T, n).
 *
 * It is KinematicDynamics.rollout (policies/dynamics.py) followed by the reaching or the interacting CostFunction
 * of policies/costs.py: mode_cost, the pose reference attached to the part while interacting, as MPPIPolicy has it.
 * Inputs as integrate; the evaluated steps (E) and their weights; the chain as chain_frames with its end-effector
 * and shoulder links (-1: none); the spheres and object as clearance; the part's joint in the object frame (axis,
 * origin, limits) and in the world (world_axis, world_origin), at object_q now; the finger's points (P, 3) in
 * finger_link, their radius and the push iterations; reference (4, 4) the pose; cost (17): collision weight, depth
 * weight, tolerance; joint-limit weight, quadratic weight; max reach, reach weight, slope; six pose weights;
 * object weight, object target; joint_lower, joint_upper (n).
 */
void rollout_cost(int samples, int steps, int n, const float *q0, const float *velocity0, const float *inputs,
                  float step, const float *acceleration_limit, int base, int evaluated, const int *evaluated_index,
                  const float *evaluated_weight, int joints, const int *joint_type, const float *joint_axis,
                  const float *joint_origin, const int *origin_turns, int ee_link, int shoulder_link, int links,
                  const int *link_index, const float *link_ball, const int *link_floor, int spheres,
                  const int *sphere_link, const float *sphere_local, const float *sphere_radius, const float *boxes,
                  const float *base_primitives, int base_count, const float *movable, int movable_count,
                  const float *object_rotation, const float *object_offset, int revolute, const float *axis,
                  const float *origin, float lower, float upper, const float *world_axis, const float *world_origin,
                  float object_q, int finger_link, int finger_count, const float *finger_local, float finger_radius,
                  int iterations, int interacting, const float *reference, const float *cost,
                  const float *joint_lower, const float *joint_upper, float *out) {
    Chain chain = {joints, joint_type, joint_axis, joint_origin, origin_turns};
    Spheres g = {links, link_index, link_floor, link_ball, spheres, sphere_link, sphere_local, sphere_radius, boxes,
                 base_primitives, base_count, movable, movable_count, object_rotation, object_offset};
    Joint j = make_joint(revolute, axis, origin, lower, upper, finger_radius, movable, movable_count, boxes + 6);
    float trajectory[steps * n], frames[(joints + 1) * 16], points[finger_count * 3], start_mean[3] = {0.0f, 0.0f, 0.0f};
    /* world -> the movable part's closed placement at object_q (reaching: the part does not move) */
    float closed_rotation[9], closed_offset[3];
    {
        double rc[9], oc[3];
        if (revolute) {
            axis_rotation(axis, -(double)object_q, rc);
            for (int i = 0; i < 3; i++) oc[i] = origin[i] - (rc[3 * i] * origin[0] + rc[3 * i + 1] * origin[1] + rc[3 * i + 2] * origin[2]);
        } else {
            for (int i = 0; i < 9; i++) rc[i] = i % 4 == 0;
            for (int i = 0; i < 3; i++) oc[i] = -(double)object_q * axis[i];
        }
        for (int i = 0; i < 3; i++) {
            for (int c = 0; c < 3; c++)
                closed_rotation[3 * i + c] = (float)(rc[3 * i] * object_rotation[c] + rc[3 * i + 1] * object_rotation[3 + c] + rc[3 * i + 2] * object_rotation[6 + c]);
            closed_offset[i] = (float)(rc[3 * i] * object_offset[0] + rc[3 * i + 1] * object_offset[1] + rc[3 * i + 2] * object_offset[2] + oc[i]);
        }
    }
    if (interacting) {
        configuration_frames(&chain, q0, frames);
        finger_points(frames + 16 * finger_link, finger_count, finger_local, object_rotation, object_offset, points, start_mean);
    }
    double reference_r[9], reference_p[3];
    for (int i = 0; i < 3; i++) {
        for (int c = 0; c < 3; c++) reference_r[3 * i + c] = reference[4 * i + c];
        reference_p[i] = reference[4 * i + 3];
    }
    for (int k = 0; k < samples; k++) {
        sample_integrate(steps, n, q0, inputs + (size_t)k * steps * n, step, velocity0, acceleration_limit, base, trajectory);
        float v = object_q, previous_mean[3] = {start_mean[0], start_mean[1], start_mean[2]};
        double total = 0.0;
        for (int e = 0; e < evaluated; e++) {
            const float *q = trajectory + (size_t)evaluated_index[e] * n;
            configuration_frames(&chain, q, frames);
            const float *ee = frames + 16 * ee_link;
            double stage = 0.0;
            if (interacting) {
                float mean[3], motion[3];
                finger_points(frames + 16 * finger_link, finger_count, finger_local, object_rotation, object_offset, points, mean);
                for (int i = 0; i < 3; i++) {
                    motion[i] = mean[i] - previous_mean[i];
                    previous_mean[i] = mean[i];
                }
                v = push_step(&j, points, finger_count, motion, v, iterations);
                double off = (double)v - cost[15];
                stage += cost[14] * off * off;
            } else {
                /* exact only below -tolerance, where the cost needs it; with no depth weight any value below will do */
                float below = -cost[2];
                float clearance = configuration_clearance(&g, frames, closed_rotation, closed_offset, below,
                                                          cost[1] == 0.0f ? below : -INFINITY);
                float depth = greater(-clearance - cost[2], 0.0f);
                if (depth > 0.0f) stage += cost[0] + cost[1] * depth;
            }
            for (int i = 0; i < n; i++) {
                double above = (double)q[i] - joint_upper[i], below = (double)joint_lower[i] - q[i];
                if (above > 0.0) stage += cost[3] + cost[4] * above * above;
                if (below > 0.0) stage += cost[3] + cost[4] * below * below;
            }
            if (shoulder_link >= 0) {
                const float *shoulder = frames + 16 * shoulder_link;
                double dx = ee[3] - shoulder[3], dy = ee[7] - shoulder[7], dz = ee[11] - shoulder[11];
                double excess = sqrt(dx * dx + dy * dy + dz * dz) - cost[5];
                if (excess > 0.0) stage += cost[6] + cost[7] * excess;
            } else if (-cost[5] > 0.0) {
                stage += cost[6] - cost[7] * cost[5];
            }
            /* the pose reference, carried with the part while interacting */
            double rr[9], rp[3];
            for (int i = 0; i < 9; i++) rr[i] = reference_r[i];
            for (int i = 0; i < 3; i++) rp[i] = reference_p[i];
            if (interacting) {
                double change = (double)v - object_q, mr[9], mt[3];
                if (revolute) {
                    axis_rotation(world_axis, change, mr);
                    for (int i = 0; i < 3; i++)
                        mt[i] = world_origin[i] - (mr[3 * i] * world_origin[0] + mr[3 * i + 1] * world_origin[1] + mr[3 * i + 2] * world_origin[2]);
                } else {
                    for (int i = 0; i < 9; i++) mr[i] = i % 4 == 0;
                    for (int i = 0; i < 3; i++) mt[i] = change * world_axis[i];
                }
                for (int i = 0; i < 3; i++) {
                    for (int c = 0; c < 3; c++)
                        rr[3 * i + c] = mr[3 * i] * reference_r[c] + mr[3 * i + 1] * reference_r[3 + c] + mr[3 * i + 2] * reference_r[6 + c];
                    rp[i] = mr[3 * i] * reference_p[0] + mr[3 * i + 1] * reference_p[1] + mr[3 * i + 2] * reference_p[2] + mt[i];
                }
            }
            /* error = reference^-1 ee: (R^T R_ee, R^T (p_ee - p)) */
            double er[9], ep[3], twist[6];
            for (int i = 0; i < 3; i++) {
                for (int c = 0; c < 3; c++)
                    er[3 * i + c] = rr[i] * ee[c] + rr[3 + i] * ee[4 + c] + rr[6 + i] * ee[8 + c];
                ep[i] = rr[i] * (ee[3] - rp[0]) + rr[3 + i] * (ee[7] - rp[1]) + rr[6 + i] * (ee[11] - rp[2]);
            }
            se3_log(er, ep, twist);
            for (int i = 0; i < 6; i++) stage += cost[8 + i] * twist[i] * twist[i];
            total += evaluated_weight[e] * stage;
        }
        out[k] = (float)total;
    }
}

/* Solves the symmetric positive definite system a x = b (6x6, in place: a is overwritten) by Cholesky. */
static void solve6(double *a, double *b) {
    for (int j = 0; j < 6; j++) {
        double d = a[7 * j];
        for (int k = 0; k < j; k++) d -= a[6 * j + k] * a[6 * j + k];
        d = sqrt(d);
        a[7 * j] = d;
        for (int i = j + 1; i < 6; i++) {
            double v = a[6 * i + j];
            for (int k = 0; k < j; k++) v -= a[6 * i + k] * a[6 * j + k];
            a[6 * i + j] = v / d;
        }
    }
    for (int i = 0; i < 6; i++) {
        for (int k = 0; k < i; k++) b[i] -= a[6 * i + k] * b[k];
        b[i] /= a[7 * i];
    }
    for (int i = 5; i >= 0; i--) {
        for (int k = i + 1; k < 6; k++) b[i] -= a[6 * k + i] * b[k];
        b[i] /= a[7 * i];
    }
}

/* The resolved-rate input (policies/ik_prior.py: ResolvedRatePrior.velocity) for B configurations q (B, n) and
 * poses (B, 4, 4): out (B, n).
 *
 * The chain as chain_frames with its end-effector and shoulder links (-1: none); base: the index of the base's x
 * input (y and yaw follow; -1: no base, every input is solved); joint and velocity bounds (n); rest_pull (n): the
 * rest posture times the posture mask, posture_mask (n); config (13): gain, max tip speed, damping, axis weight,
 * posture gain, stance gain, stance reach, stance min and max distance, arm reach, limit zone, limit margin and
 * the Jacobian's finite-difference step. The Jacobian is taken in float32 as RobotModel.tip_jacobian takes it,
 * the rest in double; the damped system is solved by Cholesky instead of an inverse.
 */
void resolved_rate(int batch, int n, const float *q_all, const float *pose_all, int joints, const int *joint_type,
                   const float *joint_axis, const float *joint_origin, const int *origin_turns, int ee_link,
                   int shoulder_link, int base, const float *joint_lower, const float *joint_upper,
                   const float *velocity_lower, const float *velocity_upper, const float *rest_pull,
                   const float *posture_mask, const float *config, float *out) {
    Chain chain = {joints, joint_type, joint_axis, joint_origin, origin_turns};
    double gain = config[0], max_tip_speed = config[1], damping = config[2], axis_weight = config[3];
    double posture_gain = config[4], stance_gain = config[5], stance_reach = config[6], stance_min = config[7];
    double stance_max = config[8], arm_reach = config[9], limit_zone = config[10], limit_margin = config[11];
    float step = config[12];
    float frames[(joints + 1) * 16], moved[n], plus[6], minus[6];
    double jacobian[6 * n], velocity[n];
    for (int b = 0; b < batch; b++) {
        const float *q = q_all + (size_t)b * n, *pose = pose_all + 16 * (size_t)b;
        float *result = out + (size_t)b * n;
        /* inputs -> joint velocities: the base's (vx, vy) turn by its yaw */
        float c_yaw = base >= 0 ? cosf(q[base + 2]) : 1.0f, s_yaw = base >= 0 ? sinf(q[base + 2]) : 0.0f;
        for (int i = 0; i < n; i++) {
            for (int side = 0; side < 2; side++) {
                float sign = side ? -1.0f : 1.0f;
                for (int j = 0; j < n; j++) moved[j] = q[j];
                if (base >= 0 && i == base) {
                    moved[base] = q[base] + sign * (step * c_yaw);
                    moved[base + 1] = q[base + 1] + sign * (step * s_yaw);
                } else if (base >= 0 && i == base + 1) {
                    moved[base] = q[base] + sign * (step * -s_yaw);
                    moved[base + 1] = q[base + 1] + sign * (step * c_yaw);
                } else {
                    moved[i] = q[i] + sign * step;
                }
                configuration_frames(&chain, moved, frames);
                const float *ee = frames + 16 * ee_link;
                float *f = side ? minus : plus;
                f[0] = ee[3], f[1] = ee[7], f[2] = ee[11], f[3] = ee[2], f[4] = ee[6], f[5] = ee[10];
            }
            for (int r = 0; r < 6; r++) jacobian[r * n + i] = (plus[r] - minus[r]) / (2.0f * step);
        }
        configuration_frames(&chain, q, frames);
        const float *ee = frames + 16 * ee_link;
        double tip[3] = {ee[3], ee[7], ee[11]}, axis[3] = {ee[2], ee[6], ee[10]};
        double point[3] = {pose[3], pose[7], pose[11]}, finger_axis[3] = {pose[2], pose[6], pose[10]};
        double error[6], position_error[3], distance = 0.0;
        for (int i = 0; i < 3; i++) {
            position_error[i] = point[i] - tip[i];
            distance += position_error[i] * position_error[i];
        }
        distance = sqrt(distance);
        double speed = fmin(gain * distance, max_tip_speed);
        for (int i = 0; i < 3; i++) {
            error[i] = position_error[i] / fmax(distance, 1e-9) * speed;
            error[3 + i] = gain * axis_weight * (finger_axis[i] - axis[i]);
        }
        for (int r = 3; r < 6; r++)
            for (int i = 0; i < n; i++) jacobian[r * n + i] *= axis_weight;
        for (int i = 0; i < n; i++) velocity[i] = 0.0;
        int first = 0, last = n;  /* the solved (arm) inputs */
        if (base >= 0) {
            const float *shoulder_pose = frames + 16 * shoulder_link;
            double shoulder[3] = {shoulder_pose[3], shoulder_pose[7], shoulder_pose[11]};
            double behind[2] = {-finger_axis[0], -finger_axis[1]}, direction[2];
            if (sqrt(behind[0] * behind[0] + behind[1] * behind[1]) < 0.3) {
                direction[0] = shoulder[0] - point[0], direction[1] = shoulder[1] - point[1];
            } else {
                direction[0] = behind[0], direction[1] = behind[1];
            }
            double norm = fmax(sqrt(direction[0] * direction[0] + direction[1] * direction[1]), 1e-9);
            double height = point[2] - shoulder[2];
            double horizontal = sqrt(fmax(stance_reach * stance_reach - height * height, 0.0));
            horizontal = fmin(fmax(horizontal, stance_min), stance_max);
            double world[2];
            for (int i = 0; i < 2; i++) world[i] = stance_gain * (point[i] + horizontal * direction[i] / norm - shoulder[i]);
            double yaw = q[base + 2], facing = atan2(point[1] - q[base + 1], point[0] - q[base]);
            double turn = fmod(facing - yaw + M_PI, 2.0 * M_PI);
            if (turn < 0.0) turn += 2.0 * M_PI;
            turn -= M_PI;
            double c = cos(yaw), s = sin(yaw);
            velocity[base] = c * world[0] + s * world[1];
            velocity[base + 1] = -s * world[0] + c * world[1];
            velocity[base + 2] = stance_gain * turn;
            double reach[3] = {point[0] - shoulder[0], point[1] - shoulder[1], point[2] - shoulder[2]};
            double gate = fmin(fmax((arm_reach - sqrt(reach[0] * reach[0] + reach[1] * reach[1] + reach[2] * reach[2])) / 0.2, 0.0), 1.0);
            for (int r = 0; r < 6; r++) {
                double feed = 0.0;
                for (int i = base; i < base + 3; i++) feed += jacobian[r * n + i] * velocity[i];
                error[r] = (error[r] - feed) * gate;
            }
            if (base == 0) first = 3; else last = n - 3;
        }
        int m = last - first;
        double weight[m], pull[m], gram[36], right[6];
        for (int i = 0; i < m; i++) {
            int j = first + i;
            double room = fmin(q[j] - joint_lower[j], joint_upper[j] - q[j]);
            weight[i] = fmin(fmax(room / limit_zone, 0.05), 1.0);
            pull[i] = posture_gain * (rest_pull[j] - q[j] * posture_mask[j]);
        }
        for (int r = 0; r < 6; r++) {
            for (int c = 0; c < 6; c++) {
                double sum = 0.0;
                for (int i = 0; i < m; i++) sum += jacobian[r * n + first + i] * weight[i] * jacobian[c * n + first + i];
                gram[6 * r + c] = sum + (r == c ? damping * damping : 0.0);
            }
            /* the posture pull projected into the task's null space: solve for (error - arm pull) */
            double arm_pull = 0.0;
            for (int i = 0; i < m; i++) arm_pull += jacobian[r * n + first + i] * pull[i];
            right[r] = error[r] - arm_pull;
        }
        solve6(gram, right);
        for (int i = 0; i < m; i++) {
            int j = first + i;
            double v = pull[i];
            for (int r = 0; r < 6; r++) v += weight[i] * jacobian[r * n + j] * right[r];
            v = fmin(v, gain * (joint_upper[j] - limit_margin - q[j]));
            velocity[j] = fmax(v, gain * (joint_lower[j] + limit_margin - q[j]));
        }
        double ratio = 1.0;
        for (int j = 0; j < n; j++) ratio = fmax(ratio, fmax(velocity[j] / velocity_upper[j], velocity[j] / velocity_lower[j]));
        for (int j = 0; j < n; j++) result[j] = (float)(velocity[j] / ratio);
    }
}

/* One shared-MLP layer's LayerNorm and ReLU (baselines/affordance/pointnet2.py: _mlp), after its product.
 *
 * x (rows, C): the linear layer's product without its bias, overwritten with
 * max(0, gamma * (v - mean) / sqrt(var + eps) + beta), v = x + bias, mean and (biased) variance per row.
 * group > 1: out (rows / group, C) also gets the maximum over each run of group rows (the set abstraction's pooling).
 * Sums run over SUM_LANES partial sums, so they vectorize without reassociation flags.
 */
#define SUM_LANES 16

static float lane_sum(const float *v, int n, float shift, int squares) {
    float partial[SUM_LANES] = {0.0f};
    int c = 0;
    for (; c + SUM_LANES <= n; c += SUM_LANES)
        for (int j = 0; j < SUM_LANES; j++) {
            float d = v[c + j] - shift;
            partial[j] += squares ? d * d : d;
        }
    for (int width = SUM_LANES / 2; width > 0; width /= 2)  /* a tree: a few vector adds, not SUM_LANES dependent ones */
        for (int j = 0; j < width; j++) partial[j] += partial[j + width];
    float total = partial[0];
    for (; c < n; c++) {
        float d = v[c] - shift;
        total += squares ? d * d : d;
    }
    return total;
}

void layer_norm_relu(int rows, int channels, float *x, const float *bias, const float *gamma, const float *beta,
                     float eps, int group, float *out) {
    for (int r = 0; r < rows; r++) {
        float *v = x + (size_t)r * channels;
        for (int c = 0; c < channels; c++) v[c] += bias[c];
        float mean = lane_sum(v, channels, 0.0f, 0) / channels;
        float scale = 1.0f / sqrtf(lane_sum(v, channels, mean, 1) / channels + eps);
        for (int c = 0; c < channels; c++) v[c] = greater((v[c] - mean) * scale * gamma[c] + beta[c], 0.0f);
        if (group > 1) {
            float *pooled = out + (size_t)(r / group) * channels;
            if (r % group == 0)
                for (int c = 0; c < channels; c++) pooled[c] = v[c];
            else
                for (int c = 0; c < channels; c++) pooled[c] = greater(pooled[c], v[c]);
        }
    }
}

/* ------------------------------------------------------------------ MPPI (policies/mppi.py)
 *
 * One optimizer iteration in three calls around the rollout cost: mppi_sample writes the
 * candidate sequences, mppi_update weighs them by their costs, mppi_shift moves sequences
 * forward in time. Sequences are (T, n) row-major; policies/mppi.py's torch code defines
 * what they compute.
 */

/* out (K, T, n): the fixed rows (the nominal (T, n), cached (C, T, n), candidates (E, T, n)), then the perturbed rows
 * nominal + std * noise; every row clamped to [lower, upper]. std, lower and upper are (T, n), the same row at every
 * step, so the loops run over whole sequences. noise is white, (K - fixed, T, n), where knots == 0, else drawn at the
 * knots, (K - fixed, knots, n), and interpolated over T by interpolation (T, knots).
 * Products and sums are rounded one by one, as torch's elementwise operations are: white noise gives its samples to
 * the bit. */
__attribute__((optimize("fp-contract=off")))
void mppi_sample(int samples, int steps, int n, const float *nominal, int cached_count, const float *cached,
                 int candidate_count, const float *candidates, const float *noise, int knots,
                 const float *interpolation, const float *std, const float *lower, const float *upper, float *out) {
    size_t length = (size_t)steps * n;
    int fixed = 1 + cached_count + candidate_count;
    memcpy(out, nominal, length * sizeof(float));
    if (cached_count) memcpy(out + length, cached, cached_count * length * sizeof(float));
    if (candidate_count) memcpy(out + (1 + cached_count) * length, candidates, candidate_count * length * sizeof(float));
    for (int k = fixed; k < samples; k++) {
        float *row = out + k * length;
        if (knots == 0) {
            const float *z = noise + (k - fixed) * length;
            for (size_t j = 0; j < length; j++) row[j] = z[j] * std[j];
        } else {
            const float *z = noise + (size_t)(k - fixed) * knots * n;
            for (int t = 0; t < steps; t++) {
                float *v = row + t * n;
                for (int i = 0; i < n; i++) v[i] = 0.0f;
                for (int m = 0; m < knots; m++) {
                    float w = interpolation[t * knots + m];
                    for (int i = 0; i < n; i++) v[i] += w * (z[m * n + i] * std[i]);
                }
            }
        }
        for (size_t j = 0; j < length; j++) row[j] += nominal[j];
    }
    for (int k = 0; k < samples; k++) {
        float *row = out + k * length;
        for (size_t j = 0; j < length; j++) row[j] = lesser(greater(row[j], lower[j]), upper[j]);
    }
}

/* Weigh samples x (K, T, n) by their costs (K,): clean (K,) gets the costs with NaN and +inf as FLT_MAX and -inf as
 * -FLT_MAX; the weights are softmax(-temperature J / spread), spread = max(top - J_min, 1e-9) with top the largest
 * cost (median == 0) or the lower median (median == 1). nominal (T, n) gets their weighted mean, smoothed by
 * smoothing (T, T) unless it is NULL, clamped to [lower, upper]; cached (C, T, n) the C cheapest samples, cheapest
 * first (ties in index order). */
void mppi_update(int samples, int steps, int n, const float *x, const float *costs, double temperature, int median,
                 const float *smoothing, const float *lower, const float *upper, int cached_count, float *clean,
                 float *nominal, float *cached) {
    size_t length = (size_t)steps * n;
    float low = INFINITY, high = -INFINITY;
    for (int k = 0; k < samples; k++) {
        float c = costs[k];
        clean[k] = isnan(c) || c == INFINITY ? FLT_MAX : (c == -INFINITY ? -FLT_MAX : c);
        low = lesser(low, clean[k]);
        high = greater(high, clean[k]);
    }
    float top = high;
    if (median) {  /* the ((K - 1) / 2)-th smallest: count, for each cost, those below and equal to it */
        int rank = (samples - 1) / 2;
        for (int k = 0; k < samples; k++) {
            int below = 0, equal = 0;
            for (int m = 0; m < samples; m++) {
                below += clean[m] < clean[k];
                equal += clean[m] == clean[k];
            }
            if (below <= rank && rank < below + equal) {
                top = clean[k];
                break;
            }
        }
    }
    double spread = (double)(top - low);
    if (spread < 1e-9) spread = 1e-9;
    float scale = (float)(-temperature / spread), most = -INFINITY, total = 0.0f;
    float weight[samples];
    for (int k = 0; k < samples; k++) {
        weight[k] = clean[k] * scale;
        most = greater(most, weight[k]);
    }
    for (int k = 0; k < samples; k++) total += weight[k] = expf(weight[k] - most);
    for (int k = 0; k < samples; k++) weight[k] /= total;
    float mean[length];
    memset(mean, 0, sizeof(mean));
    for (int k = 0; k < samples; k++)
        for (size_t j = 0; j < length; j++) mean[j] += weight[k] * x[k * length + j];
    for (int t = 0; t < steps; t++) {
        float *v = nominal + t * n;
        if (smoothing) {
            for (int i = 0; i < n; i++) v[i] = 0.0f;
            for (int s = 0; s < steps; s++) {
                float w = smoothing[t * steps + s];
                if (w != 0.0f)  /* a band: the window's few steps */
                    for (int i = 0; i < n; i++) v[i] += w * mean[s * n + i];
            }
        } else {
            for (int i = 0; i < n; i++) v[i] = mean[t * n + i];
        }
        for (int i = 0; i < n; i++) v[i] = lesser(greater(v[i], lower[i]), upper[i]);
    }
    unsigned char taken[samples];
    memset(taken, 0, sizeof(taken));
    for (int c = 0; c < cached_count; c++) {
        int best = -1;
        for (int k = 0; k < samples; k++)
            if (!taken[k] && (best < 0 || clean[k] < clean[best])) best = k;
        taken[best] = 1;
        memcpy(cached + c * length, x + best * length, length * sizeof(float));
    }
}

/* out (R, T, n) = x (R, T, n) moved forward in time: out[t] = weight[2t] x[index[2t]] + weight[2t+1] x[index[2t+1]]. */
void mppi_shift(int rows, int steps, int n, const int *index, const float *weight, const float *x, float *out) {
    for (int r = 0; r < rows; r++) {
        const float *in = x + (size_t)r * steps * n;
        float *to = out + (size_t)r * steps * n;
        for (int t = 0; t < steps; t++) {
            const float *a = in + index[2 * t] * n, *b = in + index[2 * t + 1] * n;
            for (int i = 0; i < n; i++) to[t * n + i] = weight[2 * t] * a[i] + weight[2 * t + 1] * b[i];
        }
    }
}

/* ------------------------------------------------------------------ set abstraction, training
 * (baselines/affordance/pointnet2.py: SetAbstraction, its _mlp layers and their max-pooling)
 *
 * One set-abstraction level's grouped rows through its shared MLP and max-pooled, as a forward and a backward pass
 * that never build the (B, S, K, C) grouped tensor: the rows of a tile of centroids (TILE_ROWS rows or one
 * centroid's K) are built in a scratch buffer, run and pooled; the forward pass saves each layer's outputs and
 * normalized values, which the backward pass reads. Row k of centroid s is [(xyz[g] - xyz[c]) / radius, features[g]],
 * g = groups[b, s, k], c = centroids[b, s].
 *
 * widths (layers + 1): the row's width (3 + features' C), then each layer's output width. params, per layer of
 * input width I and output width O: Wt (I, O) (the weight transposed), W (O, I), bias, gamma, beta (O each); grads,
 * per layer, accumulated into: dWt (I, O), dbias, dgamma, dbeta. Each layer is Linear, LayerNorm (eps), ReLU.
 * pooled (B, S, O_last): each channel's maximum over the K rows; where rows tie, the first row holds it and gets
 * the gradient (ties are repeated neighbours, whose rows are equal, or ReLU zeros, which pass none).
 * Products are contracted and summed in vector order: values and gradients agree with torch's within rounding, not
 * to the bit (and a ReLU input within rounding of 0 may pass its gradient in one and not the other).
 */
#define TILE_ROWS 128

/* c (rows, m) += a (rows, kk) @ b (kk, m): a read as a[r * a_row + p * a_col] (a transposed reads as such), b and c
 * row-major with leading widths b_width and c_width. Blocks of 4 rows by 16 columns keep their sums in registers
 * over the whole of kk; the columns past the last block run one by one. */
typedef float v8 __attribute__((vector_size(32)));

static inline v8 load8(const float *p) {
    v8 v;
    memcpy(&v, p, sizeof v);
    return v;
}

static inline void add8(float *p, v8 v) {
    v8 old = load8(p);
    old += v;
    memcpy(p, &old, sizeof old);
}

__attribute__((optimize("fp-contract=fast")))
static void gemm_add(int rows, int kk, int m, const float *a, int a_row, int a_col, const float *b, int b_width,
                     float *c, int c_width) {
    int blocked = m - m % 16;
    int r = 0;
    for (; r + 4 <= rows; r += 4)
        for (int j = 0; j < blocked; j += 16) {
            v8 s00 = {0}, s01 = {0}, s10 = {0}, s11 = {0}, s20 = {0}, s21 = {0}, s30 = {0}, s31 = {0};
            for (int p = 0; p < kk; p++) {
                v8 b0 = load8(b + (size_t)p * b_width + j), b1 = load8(b + (size_t)p * b_width + j + 8);
                const float *ap = a + (size_t)r * a_row + (size_t)p * a_col;
                float x0 = ap[0], x1 = ap[a_row], x2 = ap[2 * (size_t)a_row], x3 = ap[3 * (size_t)a_row];
                s00 += x0 * b0, s01 += x0 * b1, s10 += x1 * b0, s11 += x1 * b1;
                s20 += x2 * b0, s21 += x2 * b1, s30 += x3 * b0, s31 += x3 * b1;
            }
            float *cp = c + (size_t)r * c_width + j;
            add8(cp, s00), add8(cp + 8, s01), add8(cp + c_width, s10), add8(cp + c_width + 8, s11);
            add8(cp + 2 * (size_t)c_width, s20), add8(cp + 2 * (size_t)c_width + 8, s21);
            add8(cp + 3 * (size_t)c_width, s30), add8(cp + 3 * (size_t)c_width + 8, s31);
        }
    for (; r < rows; r++)
        for (int j = 0; j < blocked; j += 16) {
            v8 s0 = {0}, s1 = {0};
            for (int p = 0; p < kk; p++) {
                float x = a[(size_t)r * a_row + (size_t)p * a_col];
                s0 += x * load8(b + (size_t)p * b_width + j), s1 += x * load8(b + (size_t)p * b_width + j + 8);
            }
            add8(c + (size_t)r * c_width + j, s0), add8(c + (size_t)r * c_width + j + 8, s1);
        }
    for (r = 0; r < rows; r++)
        for (int j = blocked; j < m; j++) {
            float sum = 0.0f;
            for (int p = 0; p < kk; p++) sum += a[(size_t)r * a_row + (size_t)p * a_col] * b[(size_t)p * b_width + j];
            c[(size_t)r * c_width + j] += sum;
        }
}

typedef struct {
    int layers, k, tile;  /* tile: centroids per tile */
    const int *widths;
    const float *params;
    float eps;
    size_t total;    /* rows in all: B S K */
    float *saved;    /* per layer: y (total, O) after ReLU, xhat (total, O) before gamma and beta, rstd (total) */
    float *rows;     /* tile K x widths[0] */
    float *dy, *dv;  /* tile K x the widest width each */
} Abstraction;

static const float *layer_params(const Abstraction *a, int l) {
    const float *p = a->params;
    for (int i = 0; i < l; i++) p += 2 * (size_t)a->widths[i] * a->widths[i + 1] + 3 * (size_t)a->widths[i + 1];
    return p;
}

static float *layer_grads(const Abstraction *a, float *grads, int l) {
    for (int i = 0; i < l; i++) grads += (size_t)a->widths[i] * a->widths[i + 1] + 3 * (size_t)a->widths[i + 1];
    return grads;
}

/* layer l's saved y (part 0), xhat (part 1) or rstd (part 2) from row ``row`` on */
static float *saved_at(const Abstraction *a, int l, int part, size_t row) {
    float *p = a->saved;
    for (int i = 0; i < l; i++) p += a->total * (2 * (size_t)a->widths[i + 1] + 1);
    size_t out = a->widths[l + 1];
    return part == 2 ? p + 2 * a->total * out + row : p + part * a->total * out + row * out;
}

/* the floats each row saves: per layer its outputs, its normalized values and its rstd */
static size_t saved_per_row(int layers, const int *widths) {
    size_t per_row = 0;
    for (int l = 0; l < layers; l++) per_row += 2 * (size_t)widths[l + 1] + 1;
    return per_row;
}

/* saved NULL: the activations of one tile at a time, in the scratch (a forward pass without a backward one);
 * returns 0 where its scratch could not be allocated */
static int abstraction_setup(Abstraction *a, int batch, int s_count, int layers, int k, const int *widths,
                             const float *params, float eps, float *saved) {
    a->layers = layers, a->k = k, a->widths = widths, a->params = params, a->eps = eps;
    a->tile = k < TILE_ROWS ? TILE_ROWS / k : 1;
    size_t rows = (size_t)a->tile * k, per_row = saved_per_row(layers, widths);
    a->total = saved ? (size_t)batch * s_count * k : rows;
    int widest = widths[0];
    for (int l = 0; l < layers; l++) widest = widths[l + 1] > widest ? widths[l + 1] : widest;
    a->rows = malloc(sizeof(float) * (rows * widths[0] + 2 * rows * widest + (saved ? 0 : rows * per_row)));
    if (!a->rows) return 0;
    a->dy = a->rows + rows * widths[0];
    a->dv = a->dy + rows * widest;
    a->saved = saved ? saved : a->dv + rows * widest;
    return 1;
}

/* the rows of centroids first .. first + count - 1 (flat (b, s) indices) */
static void build_rows(const Abstraction *a, int n, int s_count, int c_feat, const float *xyz, const float *features,
                       const long long *centroids, const long long *groups, float inv_radius, size_t first,
                       int count) {
    int width = a->widths[0];
    for (int t = 0; t < count; t++) {
        size_t at = first + t, b = at / s_count;
        const float *cloud = xyz + b * n * 3, *centre = cloud + 3 * centroids[at];
        const long long *group = groups + at * a->k;
        for (int r = 0; r < a->k; r++) {
            float *row = a->rows + ((size_t)t * a->k + r) * width;
            const float *p = cloud + 3 * group[r];
            for (int d = 0; d < 3; d++) row[d] = (p[d] - centre[d]) * inv_radius;
            if (c_feat) memcpy(row + 3, features + (b * n + group[r]) * c_feat, sizeof(float) * c_feat);
        }
    }
}

/* the tile's rows (rows of them, from row ``row`` of the level) through the layers, saving what backward reads */
static void run_rows(const Abstraction *a, size_t row, int rows) {
    const float *x = a->rows;
    for (int l = 0; l < a->layers; l++) {
        int in = a->widths[l], out = a->widths[l + 1];
        const float *p = layer_params(a, l);
        const float *wt = p, *bias = p + 2 * (size_t)in * out, *gamma = bias + out, *beta = gamma + out;
        float *y = saved_at(a, l, 0, row), *xhat = saved_at(a, l, 1, row), *rstd = saved_at(a, l, 2, row);
        for (int r = 0; r < rows; r++) memcpy(xhat + (size_t)r * out, bias, sizeof(float) * out);
        gemm_add(rows, in, out, x, in, 1, wt, out, xhat, out);
        for (int r = 0; r < rows; r++) {
            float *v = xhat + (size_t)r * out, *o = y + (size_t)r * out;
            float mean = lane_sum(v, out, 0.0f, 0) / out;
            float scale = 1.0f / sqrtf(lane_sum(v, out, mean, 1) / out + a->eps);
            rstd[r] = scale;
            for (int c = 0; c < out; c++) {
                v[c] = (v[c] - mean) * scale;
                o[c] = greater(v[c] * gamma[c] + beta[c], 0.0f);
            }
        }
        x = y;
    }
}

/* how many floats abstraction_forward saves for abstraction_backward */
size_t abstraction_saved_floats(int batch, int s_count, int k, int layers, const int *widths) {
    return (size_t)batch * s_count * k * saved_per_row(layers, widths);
}

/* saved: abstraction_saved_floats floats for abstraction_backward, or NULL where none runs */
int abstraction_forward(int batch, int n, int s_count, int k, int c_feat, const float *xyz, const float *features,
                        const long long *centroids, const long long *groups, float inv_radius, int layers,
                        const int *widths, const float *params, float eps, float *saved, float *pooled) {
    Abstraction a;
    if (!abstraction_setup(&a, batch, s_count, layers, k, widths, params, eps, saved)) return 0;
    int out = widths[layers];
    size_t centroids_count = (size_t)batch * s_count;
    for (size_t first = 0; first < centroids_count; first += a.tile) {
        int count = centroids_count - first < (size_t)a.tile ? (int)(centroids_count - first) : a.tile;
        size_t row = saved ? first * k : 0;  /* without a backward pass each tile reuses the scratch */
        build_rows(&a, n, s_count, c_feat, xyz, features, centroids, groups, inv_radius, first, count);
        run_rows(&a, row, count * k);
        for (int t = 0; t < count; t++) {
            float *o = pooled + (first + t) * out;
            const float *top = saved_at(&a, layers - 1, 0, row + (size_t)t * k);
            memcpy(o, top, sizeof(float) * out);
            for (int r = 1; r < k; r++)
                for (int c = 0; c < out; c++) o[c] = greater(o[c], top[(size_t)r * out + c]);
        }
    }
    free(a.rows);
    return 1;
}

/* dz (rows, O): the gradient at a layer's outputs, overwritten; into dv (rows, O) the gradient at its linear
 * products, accumulating dbias, dgamma and dbeta */
static void norm_backward(int rows, int out, const float *y, const float *xhat, const float *rstd, const float *gamma,
                          float *dz, float *dv, float *dbias, float *dgamma, float *dbeta) {
    for (int r = 0; r < rows; r++) {
        const float *yr = y + (size_t)r * out, *hr = xhat + (size_t)r * out;
        float *dzr = dz + (size_t)r * out, *dvr = dv + (size_t)r * out;
        for (int c = 0; c < out; c++) {
            dzr[c] = yr[c] > 0.0f ? dzr[c] : 0.0f;
            dgamma[c] += dzr[c] * hr[c];
            dbeta[c] += dzr[c];
            dvr[c] = dzr[c] * gamma[c];  /* d xhat */
        }
        float m1 = lane_sum(dvr, out, 0.0f, 0) / out;
        for (int c = 0; c < out; c++) dzr[c] = dvr[c] * hr[c];  /* dz is free again: d xhat * xhat */
        float m2 = lane_sum(dzr, out, 0.0f, 0) / out;
        for (int c = 0; c < out; c++) {
            dvr[c] = rstd[r] * (dvr[c] - m1 - hr[c] * m2);
            dbias[c] += dvr[c];
        }
    }
}

/* from what abstraction_forward saved; dfeatures (B, N, C) accumulates each row's gradient at its neighbour (NULL:
 * the features need none) */
int abstraction_backward(int batch, int n, int s_count, int k, int c_feat, const float *xyz, const float *features,
                         const long long *centroids, const long long *groups, float inv_radius, int layers,
                         const int *widths, const float *params, float eps, float *saved, const float *dpooled,
                         float *grads, float *dfeatures) {
    Abstraction a;
    if (!abstraction_setup(&a, batch, s_count, layers, k, widths, params, eps, saved)) return 0;
    int last_width = widths[layers], features_wanted = dfeatures && c_feat;
    size_t centroids_count = (size_t)batch * s_count;
    for (size_t first = 0; first < centroids_count; first += a.tile) {
        int count = centroids_count - first < (size_t)a.tile ? (int)(centroids_count - first) : a.tile;
        int rows = count * k;
        size_t row = first * k;
        /* the pooled gradient goes to each channel's first maximal row of its centroid */
        memset(a.dy, 0, sizeof(float) * (size_t)rows * last_width);
        for (int t = 0; t < count; t++) {
            const float *values = saved_at(&a, layers - 1, 0, row + (size_t)t * k);
            const float *dp = dpooled + (first + t) * last_width;
            for (int c = 0; c < last_width; c++) {
                int best = 0;
                for (int r = 1; r < k; r++)
                    if (values[(size_t)r * last_width + c] > values[(size_t)best * last_width + c]) best = r;
                a.dy[((size_t)t * k + best) * last_width + c] = dp[c];
            }
        }
        build_rows(&a, n, s_count, c_feat, xyz, features, centroids, groups, inv_radius, first, count);
        for (int l = layers - 1; l >= 0; l--) {
            int in = widths[l], out = widths[l + 1];
            const float *p = layer_params(&a, l);
            const float *w = p + (size_t)in * out, *gamma = p + 2 * (size_t)in * out + out;
            float *g = layer_grads(&a, grads, l);
            float *dbias = g + (size_t)in * out;
            norm_backward(rows, out, saved_at(&a, l, 0, row), saved_at(&a, l, 1, row), saved_at(&a, l, 2, row), gamma,
                          a.dy, a.dv, dbias, dbias + out, dbias + 2 * out);
            const float *x = l ? saved_at(&a, l - 1, 0, row) : a.rows;
            gemm_add(in, rows, out, x, 1, in, a.dv, out, g, out);  /* dWt += x^T dv */
            if (l > 0 || features_wanted) {  /* the gradient at the layer's inputs: dv W */
                memset(a.dy, 0, sizeof(float) * (size_t)rows * in);
                gemm_add(rows, out, in, a.dv, out, 1, w, in, a.dy, in);
            }
        }
        if (features_wanted)
            for (int t = 0; t < count; t++) {
                size_t at = first + t, b = at / s_count;
                const long long *group = groups + at * k;
                for (int r = 0; r < k; r++) {
                    const float *d = a.dy + ((size_t)t * k + r) * widths[0] + 3;
                    float *to = dfeatures + (b * n + group[r]) * c_feat;
                    for (int c = 0; c < c_feat; c++) to[c] += d[c];
                }
            }
    }
    free(a.rows);
    return 1;
}
