"""Native kernels of the kinematic rollout model, of MPPI and of the point-cloud encoder, from ``kernels.c``.

The rollout model's are the input integration, the chain frames, the clearance and the
finger push; MPPI's (``policies.mppi``) its sampling, weighting and time shift; the
encoder's (``baselines.affordance.pointnet2``) farthest-point sampling, the ball query,
its shared MLPs' LayerNorm and ReLU (with the pooling) at inference, and its
set-abstraction levels' forward and backward passes in training.

``kernels.c`` is compiled on first use with the system C compiler (``$CC``, default
``cc``) into the suite's cache folder and loaded with ctypes (``agent_aware_envs.native``);
a changed source gets a new file. Without a compiler
:func:`library` returns None and the callers use their torch code, which defines
what the kernels compute (``tests/test_native.py`` holds them to it).
They take float32 tensors and run on one thread.
"""

from __future__ import annotations

import ctypes
import functools
from pathlib import Path

import torch

from agent_aware_envs import native
from policies.geometry import PrimitiveSet

SOURCE = Path(__file__).with_name("kernels.c")
PRIMITIVE_FLOATS = 20


@functools.cache
def library() -> ctypes.CDLL | None:
    """The loaded kernels, or None (with a warning) where no C compiler builds them."""
    # for this CPU: its vector instructions gave 7-19% more K = 256 iterations a second in paired runs
    lib = native.load(SOURCE, "the rollout model and the point-cloud encoder run their slower torch code",
                      extra_flags=("-march=native",))
    if lib is None:
        return None
    pointer, integer, real = ctypes.c_void_p, ctypes.c_int, ctypes.c_float
    lib.clearance.argtypes = [integer, integer, pointer, integer, pointer, pointer, pointer, pointer, pointer, pointer,
                              pointer, integer, pointer, pointer, pointer, pointer, pointer, integer, pointer, integer,
                              real, pointer]
    lib.clearance.restype = None
    lib.push.argtypes = [integer, integer, integer, pointer, pointer, pointer, integer, pointer, pointer, real, real,
                         real, integer, pointer, integer, pointer, pointer]
    lib.push.restype = None
    lib.chain_frames.argtypes = [integer, integer, pointer, pointer, pointer, pointer, integer, pointer, pointer]
    lib.chain_frames.restype = None
    lib.integrate.argtypes = [integer, integer, integer, pointer, pointer, real, pointer, pointer, integer, pointer]
    lib.integrate.restype = None
    i, p, f = integer, pointer, real
    lib.rollout_cost.argtypes = [i, i, i, p, p, p, f, p, i, i, p, p,  # inputs and evaluated steps
                                 i, p, p, p, p, i, i,  # chain
                                 i, p, p, p, i, p, p, p, p, p, i, p, i, p, p,  # spheres and object
                                 i, p, p, f, f, p, p, f,  # the part's joint and its value
                                 i, i, p, f, i,  # finger
                                 i, p, p, p, p, p]  # cost and out
    lib.rollout_cost.restype = None
    lib.resolved_rate.argtypes = [i, i, p, p, i, p, p, p, p, i, i, i, p, p, p, p, p, p, p, p]
    lib.resolved_rate.restype = None
    lib.farthest_point_sample.argtypes = [integer, integer, pointer, integer, pointer, pointer]
    lib.farthest_point_sample.restype = None
    lib.ball_query.argtypes = [integer, integer, pointer, integer, pointer, real, integer, pointer]
    lib.ball_query.restype = None
    lib.layer_norm_relu.argtypes = [integer, integer, pointer, pointer, pointer, pointer, real, integer, pointer]
    lib.layer_norm_relu.restype = None
    lib.abstraction_saved_floats.argtypes = [i, i, i, i, p]
    lib.abstraction_saved_floats.restype = ctypes.c_size_t
    lib.abstraction_forward.argtypes = [i, i, i, i, i, p, p, p, p, f, i, p, p, f, p, p]
    lib.abstraction_forward.restype = integer
    lib.abstraction_backward.argtypes = [i, i, i, i, i, p, p, p, p, f, i, p, p, f, p, p, p, p]
    lib.abstraction_backward.restype = integer
    lib.mppi_sample.argtypes = [i, i, i, p, i, p, i, p, p, i, p, p, p, p, p]
    lib.mppi_sample.restype = None
    lib.mppi_update.argtypes = [i, i, i, p, p, ctypes.c_double, i, p, p, p, i, p, p, p]
    lib.mppi_update.restype = None
    lib.mppi_shift.argtypes = [i, i, i, p, p, p, p]
    lib.mppi_shift.restype = None
    return lib


def pack_primitives(sets: list[PrimitiveSet]) -> torch.Tensor:
    """The primitives of ``sets`` as rows (M, 20) of the kernels' layout (see ``kernels.c``)."""
    rows = []
    for primitive_set in sets:
        for inverse, size in zip(primitive_set.inverse_poses.double(), primitive_set.sizes.double(), strict=True):
            rotation, translation = inverse[:3, :3], inverse[:3, 3]
            centre = -rotation.T @ translation
            if primitive_set.kind == "box":
                extent, ball, kind = size, size.norm(), 0.0
            else:
                extent, ball, kind = torch.cat([size, size.new_zeros(1)]), size.norm(), 1.0
            rows.append(torch.cat([rotation.reshape(9), translation, extent, centre, ball[None],
                                   size.new_tensor([kind])]))
    packed = torch.stack(rows) if rows else torch.zeros(0, PRIMITIVE_FLOATS, dtype=torch.float64)
    return packed.float().contiguous()


def pointer(tensor: torch.Tensor) -> int:
    """The address of a contiguous tensor's data, for the kernels (the caller keeps the tensor alive)."""
    return tensor.data_ptr()


def as_f32(tensor: torch.Tensor) -> torch.Tensor:
    """``tensor`` as the kernels read it: float32, contiguous, in CPU memory (itself where it is all three)."""
    if tensor.dtype == torch.float32 and tensor.is_cpu and tensor.is_contiguous():
        return tensor  # the common case, without two dispatched calls: a control step makes about twenty of these
    return tensor.to(device="cpu", dtype=torch.float32).contiguous()


def clearance(lib: ctypes.CDLL, link_poses, link_index, object_rotation, object_offset, closed_rotation, closed_offset,
              link_ball, link_floor, sphere_link, sphere_local, sphere_radius, boxes, base, movable,
              exact_within: float) -> torch.Tensor:
    """``kernels.c: clearance`` on tensors; returns (N,).

    The inputs include the chain's link poses (N, A, 4, 4), the indices (L,) int32 of the links with spheres, and
    world -> closed-part transforms (N, 3, 3) and (N, 3).
    """
    link_poses = as_f32(link_poses)
    closed_rotation, closed_offset = as_f32(closed_rotation), as_f32(closed_offset)
    n, all_links = link_poses.shape[:2]
    out = torch.empty(n, dtype=torch.float32)
    lib.clearance(n, all_links, pointer(link_poses), len(link_index), pointer(link_index),
                  *map(pointer, (object_rotation, object_offset, closed_rotation, closed_offset, link_ball,
                                 link_floor)),
                  len(sphere_radius), pointer(sphere_link), pointer(sphere_local), pointer(sphere_radius),
                  pointer(boxes), pointer(base), len(base), pointer(movable), len(movable), float(exact_within),
                  pointer(out))
    return out


def push(lib: ctypes.CDLL, finger, motion, value, *, revolute: bool, axis, origin, lower: float, upper: float,
         finger_radius: float, iterations: int, movable, box) -> torch.Tensor:
    """``kernels.c: push`` on tensors; returns the joint values (K, T).

    The inputs include finger points (K, T, P, 3), motions (K, T, 3) and start values (K,).
    """
    finger, motion, value = as_f32(finger), as_f32(motion), as_f32(value)
    samples, steps, count = finger.shape[:3]
    out = torch.empty(samples, steps, dtype=torch.float32)
    lib.push(samples, steps, count, pointer(finger), pointer(motion), pointer(value), int(revolute), pointer(axis),
             pointer(origin), float(lower), float(upper), float(finger_radius), int(iterations), pointer(movable),
             len(movable), pointer(box), pointer(out))
    return out


def chain_frames(lib: ctypes.CDLL, joint_type, joint_axis, joint_origin, origin_turns, q: torch.Tensor) -> torch.Tensor:
    """``kernels.c: chain_frames`` on tensors; returns the link poses (..., J + 1, 4, 4) of joint values q (..., dof).

    The chain is given as joint types (J,) int32 (0 fixed, 1 revolute, 2 prismatic), axes (J, 3) and origins (J, 12)
    float32 (rotation row-major, then translation), and whether each origin rotates (J,) int32.
    """
    q = as_f32(q)
    joints = len(joint_type)
    out = torch.empty(*q.shape[:-1], joints + 1, 4, 4, dtype=torch.float32)
    lib.chain_frames(q.numel() // q.shape[-1], joints, pointer(joint_type), pointer(joint_axis), pointer(joint_origin),
                     pointer(origin_turns), q.shape[-1], pointer(q), pointer(out))
    return out


MAX_INTEGRATED_JOINTS = 64
"""The integration's state size (``integrate``, ``rollout_cost``): robots with more joints use the torch code."""


def integrate(lib: ctypes.CDLL, q0: torch.Tensor, inputs: torch.Tensor, step_s: float, velocity0: torch.Tensor | None,
              acceleration_limit: torch.Tensor | None, base: int | None) -> torch.Tensor:
    """``kernels.c: integrate`` on tensors; returns joint trajectories (K, T, n).

    The inputs are q0 (n,), inputs (K, T, n), the start velocity (n,) or None, acceleration limits (n,) or None,
    and the index of a base's first (x) input, its y and yaw following it, or None.
    """
    samples, steps, n = inputs.shape
    q0, inputs = as_f32(q0), as_f32(inputs)
    velocity0 = None if velocity0 is None else as_f32(velocity0)
    acceleration_limit = None if acceleration_limit is None else as_f32(acceleration_limit)
    out = torch.empty(samples, steps, n, dtype=torch.float32)
    lib.integrate(samples, steps, n, pointer(q0), pointer(inputs), float(step_s),
                  None if velocity0 is None else pointer(velocity0),
                  None if acceleration_limit is None else pointer(acceleration_limit),
                  -1 if base is None else int(base), pointer(out))
    return out


def farthest_point_sample(lib: ctypes.CDLL, xyz: torch.Tensor, count: int) -> torch.Tensor:
    """``kernels.c: farthest_point_sample`` on a CPU tensor: indices (B, count) int64 of points of xyz (B, N, 3)."""
    xyz = as_f32(xyz)
    batch, n, _ = xyz.shape
    out, scratch = torch.empty(batch, count, dtype=torch.int64), torch.empty(4 * n, dtype=torch.float32)
    lib.farthest_point_sample(batch, n, pointer(xyz), count, pointer(scratch), pointer(out))
    return out


def ball_query(lib: ctypes.CDLL, xyz: torch.Tensor, centres: torch.Tensor, radius: float, count: int) -> torch.Tensor:
    """``kernels.c: ball_query`` on CPU tensors: indices (B, S, count) int64 into xyz (B, N, 3) per centre (B, S, 3)."""
    xyz, centres = as_f32(xyz), as_f32(centres)
    batch, n, _ = xyz.shape
    out = torch.empty(batch, centres.shape[1], count, dtype=torch.int64)
    lib.ball_query(batch, n, pointer(xyz), centres.shape[1], pointer(centres), float(radius), count, pointer(out))
    return out


def layer_norm_relu(lib: ctypes.CDLL, product: torch.Tensor, bias: torch.Tensor, gamma: torch.Tensor,
                    beta: torch.Tensor, eps: float, group: int = 1) -> torch.Tensor:
    """``kernels.c: layer_norm_relu``: ReLU(LayerNorm(product + bias)) of a linear layer's product (R, C), in place.

    Returns ``product``, or with ``group`` > 1 its maxima over each run of ``group`` rows (R / group, C).
    ``product`` must be a contiguous float32 CPU tensor the caller owns (it is overwritten).
    """
    rows, channels = product.shape
    if not (product.dtype == torch.float32 and product.is_contiguous()) or rows % group:
        raise ValueError(f"layer_norm_relu needs a contiguous float32 (R, C) product with R a multiple of {group}")
    bias, gamma, beta = as_f32(bias), as_f32(gamma), as_f32(beta)
    out = product if group == 1 else torch.empty(rows // group, channels, dtype=torch.float32)
    lib.layer_norm_relu(rows, channels, pointer(product), pointer(bias), pointer(gamma), pointer(beta), float(eps),
                        group, pointer(out))
    return out


def _abstraction_arguments(xyz, features, centroids, groups, radius, widths, params) -> tuple:
    """The shared leading arguments of ``kernels.c: abstraction_forward`` and ``abstraction_backward``."""
    batch, n, _ = xyz.shape
    _, s_count, k = groups.shape
    c_feat = 0 if features is None else features.shape[-1]
    return (batch, n, s_count, k, c_feat, pointer(xyz), None if features is None else pointer(features),
            pointer(centroids), pointer(groups), 1.0 / float(radius), len(widths) - 1, pointer(widths), pointer(params))


def abstraction_saved_floats(lib: ctypes.CDLL, groups_shape: tuple[int, int, int], widths: torch.Tensor) -> int:
    """How many floats ``abstraction_forward`` saves for the backward pass of groups (B, S, K) through ``widths``."""
    batch, s_count, k = groups_shape
    return lib.abstraction_saved_floats(batch, s_count, k, len(widths) - 1, pointer(widths))


def abstraction_forward(lib: ctypes.CDLL, xyz: torch.Tensor, features: torch.Tensor | None, centroids: torch.Tensor,
                        groups: torch.Tensor, radius: float, widths: torch.Tensor, params: torch.Tensor,
                        eps: float, saved: torch.Tensor | None) -> torch.Tensor:
    """``kernels.c: abstraction_forward``: the pooled features (B, S, O) of one set-abstraction level.

    Into ``saved`` (:func:`abstraction_saved_floats` floats) go each row's activations, which its backward pass
    reads, unless None (no backward pass follows).

    xyz (B, N, 3) and features (B, N, C) or None float32; centroids (B, S) and groups (B, S, K) int64; widths
    (layers + 1) int32 and params (packed as the kernel reads them) float32; all contiguous CPU tensors.
    """
    arguments = _abstraction_arguments(xyz, features, centroids, groups, radius, widths, params)
    batch, s_count, _ = groups.shape
    if saved is not None and saved.numel() < abstraction_saved_floats(lib, groups.shape, widths):
        raise ValueError("abstraction_forward: saved holds fewer floats than abstraction_saved_floats")
    pooled = torch.empty(batch, s_count, int(widths[-1]), dtype=torch.float32)
    if not lib.abstraction_forward(*arguments, float(eps), None if saved is None else pointer(saved), pointer(pooled)):
        raise MemoryError("abstraction_forward: no memory for its scratch rows")
    return pooled


def abstraction_backward(lib: ctypes.CDLL, xyz: torch.Tensor, features: torch.Tensor | None, centroids: torch.Tensor,
                         groups: torch.Tensor, radius: float, widths: torch.Tensor, params: torch.Tensor, eps: float,
                         saved: torch.Tensor, dpooled: torch.Tensor, grads: torch.Tensor,
                         dfeatures: torch.Tensor | None) -> None:
    """``kernels.c: abstraction_backward``: the gradients of one set-abstraction level, accumulated.

    The packed parameter gradients go into ``grads`` and, unless None, the features' gradient (B, N, C) into
    ``dfeatures``, from the pooled features' gradient ``dpooled`` and what :func:`abstraction_forward` saved.
    """
    arguments = _abstraction_arguments(xyz, features, centroids, groups, radius, widths, params)
    if not lib.abstraction_backward(*arguments, float(eps), pointer(saved), pointer(as_f32(dpooled)), pointer(grads),
                                    None if dfeatures is None else pointer(dfeatures)):
        raise MemoryError("abstraction_backward: no memory for its scratch rows")


def rollout_cost(lib: ctypes.CDLL, scene: tuple[list, list], q0: torch.Tensor, velocity0: torch.Tensor | None,
                 inputs: torch.Tensor, step_s: float, acceleration_limit: torch.Tensor | None, base: int | None,
                 evaluated: tuple[torch.Tensor, torch.Tensor], object_q: float, interacting: bool,
                 reference: torch.Tensor, cost: torch.Tensor, joint_lower: torch.Tensor,
                 joint_upper: torch.Tensor) -> torch.Tensor:
    """``kernels.c: rollout_cost``: costs (K,) of input sequences (K, T, n).

    ``scene`` is the constant part of the arguments (chain, spheres, object and joint; finger), as
    ``KinematicDynamics`` packs it; ``evaluated`` the evaluated steps (E,) int32 and their weights (E,);
    ``reference`` the (4, 4) pose; ``cost`` the 17 cost parameters (``policies.costs.mode_cost_parameters``).
    """
    samples, steps, n = inputs.shape
    q0, inputs, reference, cost = as_f32(q0), as_f32(inputs), as_f32(reference), as_f32(cost)
    joint_lower, joint_upper = as_f32(joint_lower), as_f32(joint_upper)
    velocity0 = None if velocity0 is None else as_f32(velocity0)
    index, weight = evaluated
    out = torch.empty(samples, dtype=torch.float32)
    before, after = scene
    lib.rollout_cost(samples, steps, n, pointer(q0), None if velocity0 is None else pointer(velocity0), pointer(inputs),
                     float(step_s), None if acceleration_limit is None else pointer(acceleration_limit),
                     -1 if base is None else int(base), len(index), pointer(index), pointer(weight), *before,
                     float(object_q), *after, int(interacting), pointer(reference), pointer(cost), pointer(joint_lower),
                     pointer(joint_upper), pointer(out))
    return out


def resolved_rate_constants(chain: tuple, ee_link: int, shoulder_link: int | None, base: int | None, bounds: tuple,
                            posture: tuple, config: torch.Tensor) -> tuple:
    """The constant arguments of :func:`resolved_rate`, packed once (the caller keeps the tensors alive).

    ``chain`` is ``KinematicChain``'s packed chain; ``bounds`` the joint and velocity bounds (lower, upper, lower,
    upper), each (n,); ``posture`` the rest posture times the posture mask and the mask, each (n,); ``config`` the 13
    settings of ``ResolvedRateConfig`` in the kernel's order; all float32 and contiguous but the chain's int32 parts.
    """
    return (len(chain[0]), *map(pointer, chain), ee_link, -1 if shoulder_link is None else shoulder_link,
            -1 if base is None else base, *map(pointer, bounds), *map(pointer, posture), pointer(config))


def resolved_rate(lib: ctypes.CDLL, q: torch.Tensor, pose: torch.Tensor, constants: tuple) -> torch.Tensor:
    """``kernels.c: resolved_rate``: inputs (..., n) for joint values q (..., n) and poses (..., 4, 4), one per q.

    ``constants`` are the robot's and the settings' (:func:`resolved_rate_constants`).
    """
    q, pose = as_f32(q), as_f32(pose)
    n = q.shape[-1]
    out = torch.empty(q.shape, dtype=torch.float32)
    lib.resolved_rate(q.numel() // n, n, pointer(q), pointer(pose), *constants, pointer(out))
    return out
