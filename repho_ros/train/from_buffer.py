"""What the training environments take from the adaptive buffer: start frames and states
(:func:`start_sampler`) and, when kinematic updates are targets, the tracked reference, the original
input blended with the buffer's accepted segments (:func:`blended_target_states`)."""

from __future__ import annotations

import numpy as np

from repho_ros.buffer.blend import blend_qpos, blend_qvel


def start_sampler(buffer, base_reference, direction: str):
    """``TrackingEnv.set_start_sampler``'s ``sample(n, rng) -> (frames (n,), (qpos (n, nq), qvel (n, nv)))``:
    start frames from ``buffer`` for ``direction``, states from a start slot (slot 0: the original input
    frame, from ``base_reference``)."""

    def sample(n: int, rng: np.random.Generator):
        frames = buffer.sample_starts(direction, n, rng)
        qpos = base_reference.qpos[frames].copy()
        qvel = base_reference.qvel[frames].copy()
        simulated, slot_q, slot_v = buffer.start_states(frames, rng)
        if slot_q is not None and simulated.any():
            qpos[simulated], qvel[simulated] = slot_q[simulated], slot_v[simulated]
        return frames, (qpos, qvel)

    return sample


def blended_target_states(
    base_qpos: np.ndarray, base_qvel: np.ndarray, overlay: tuple, hoi_model, fps: float
) -> tuple[np.ndarray, np.ndarray]:
    """States qpos (T, nq), qvel (T, nv) of ``blend(base, overlay, weight)`` per frame
    (``repho_ros.buffer.blend``), for the input base_qpos (T, nq), base_qvel (T, nv) and
    ``overlay = (weight (T,), qpos (T, nq), qvel (T, nv))`` at ``fps`` [1/s].

    Frames with weight 1 take the segment's simulated velocities; frames being blended in
    (0 < weight < 1) and their neighbours take central differences of the blended poses, so the
    velocities match the motion of the spliced target."""
    from repho_ros.sim.kinematics import finite_difference_qvel

    weight, over_q, over_v = overlay
    on = weight > 0
    new_q, new_v = base_qpos.copy(), base_qvel.copy()
    new_q[on] = blend_qpos(base_qpos[on], over_q[on], weight[on])
    new_v[on] = blend_qvel(base_qvel[on], over_v[on], weight[on])
    ramp = on & (weight < 1.0)
    ramp[:-1] |= ramp[1:]  # and the frames next to a ramp, whose central differences it changes
    ramp[1:] |= ramp[:-1].copy()
    if ramp.any():
        new_v[ramp] = finite_difference_qvel(hoi_model, new_q, fps)[ramp]
    return new_q, new_v


def same_overlay(a: tuple | None, b: tuple | None) -> bool:
    """Whether two ``AdaptiveBuffer.target_overlay()`` results (None or ``(weight, qpos, qvel)``) are equal."""
    if a is None or b is None:
        return a is None and b is None
    return all(np.array_equal(x, y) for x, y in zip(a, b))
