"""Simulation and tracking-environment settings (defaults: InterMimic's, see reference.md section 2)."""

from __future__ import annotations

from dataclasses import dataclass

from repho_ros.config import doc_field

PRESETS = ("full", "body")

#: PD gains per joint group, [kp (N m / rad), kd (N m s / rad)].
DEFAULT_PD_GAINS = {
    "leg": [800.0, 80.0], "toe": [500.0, 50.0], "torso": [1000.0, 100.0], "neck": [500.0, 50.0],
    "arm": [500.0, 50.0], "wrist": [300.0, 30.0], "finger": [100.0, 10.0],
}


@dataclass
class SimConfig:
    """The MuJoCo humanoid + object model."""

    preset: str = doc_field("full", "full = 51 joints x 3 hinges (153 actuators); body = rigid hands (63)")
    control_hz: float = doc_field(30.0, "control rate = the data frame rate [Hz]")
    physics_hz: float = doc_field(120.0, "physics rate, an integer multiple of control_hz [Hz]")
    body_mass_kg: float = doc_field(70.0, "total humanoid mass [kg] (uniform density over the shapes)")
    armature: float = doc_field(0.02, "hinge armature [kg m^2]")
    finger_range_deg: float = doc_field(90.0, "finger hinge range +- [deg] (body hinges: +-180)")
    pd_gains: dict = doc_field(DEFAULT_PD_GAINS, "PD gains per group {group: [kp, kd]}")
    self_collision: bool = doc_field(False, "collide the hands with the torso and legs (off: no human-human contacts)")
    object_density_kg_m3: float = doc_field(200.0, "object density [kg/m^3]")
    object_friction: float = doc_field(0.6, "object friction (used for human-object contacts)")
    ground_friction: float = doc_field(0.9, "floor friction (used for everything touching the floor)")
    max_convex_hulls: int = doc_field(64, "most convex parts of a concave object's decomposition")
    decomposition_threshold: float = doc_field(0.05, "CoACD concavity threshold")
    cache_dir: str = doc_field("", "decomposition cache dir ('' = $REPHO_CACHE_DIR or ~/.cache/repho_ros)")
    num_object_points: int = doc_field(1024, "object surface points for d_t / object errors")
    object_points_seed: int = doc_field(0, "seed of the object surface sampling")
    ref_contact_m: float = doc_field(0.03, "reference hand contact when a hand joint is this close to the object surface [m]")
    solver_iterations: int = doc_field(20, "MuJoCo constraint solver iterations")
    integrator: str = doc_field("implicitfast", "MuJoCo integrator")

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return int(round(self.physics_hz / self.control_hz))


@dataclass
class RewardConfig:
    """Coefficients lambda of the reward terms exp(-lambda * E)."""

    body_pos: float = doc_field(30.0, "key-body position: E = mean ||p - p_ref||^2 [1/m^2]")
    body_rot: float = doc_field(2.5, "key-body rotation: E = mean geodesic angle [1/rad]")
    body_vel: float = doc_field(0.0, "key-body linear velocity: E = mean ||v - v_ref||^2 [s^2/m^2]")
    body_angvel: float = doc_field(0.0, "key-body angular velocity: E = mean ||w - w_ref||^2 [s^2/rad^2]")
    obj_pos: float = doc_field(5.0, "object position: E = ||p - p_ref||^2 [1/m^2]")
    obj_rot: float = doc_field(0.1, "object rotation: E = geodesic angle [1/rad]")
    obj_vel: float = doc_field(0.1, "object linear velocity: E = ||v - v_ref||^2 [s^2/m^2]")
    obj_angvel: float = doc_field(0.0, "object angular velocity: E = ||w - w_ref||^2 [s^2/rad^2]")
    interaction: float = doc_field(5.0, "d_t term: E = weighted sum ||d - d_ref||^2 [1/m^2]")
    interaction_min_sq_m2: float = doc_field(0.01, "weights 1 / max(||d||^2, this) [m^2]")
    contact: float = doc_field(5.0, "hand contact: r = 0.5 (1 + exp(-lambda * mismatch)) per reference-contact hand")
    contact_dist: float = doc_field(5.0, "hand-object distance beyond the reference's, for reference-contact hands [1/m]")
    dof_energy: float = doc_field(2e-5, "energy: E = mean (hinge acceleration)^2 [s^4/rad^2]")
    obj_energy: float = doc_field(2e-5, "object energy: E = ||a||^2 + ||alpha||^2 [s^4/m^2]")
    contact_energy: float = doc_field(1e-9, "contact energy: E = (sum of human-object force norms)^2 [1/N^2]")


@dataclass
class TerminationConfig:
    """Early-termination rules (InterMimic's), each switchable."""

    root_height: bool = doc_field(True, "terminate when the pelvis is below min_root_height_m")
    min_root_height_m: float = doc_field(0.3, "lowest allowed pelvis height [m]")
    body_error: bool = doc_field(True, "terminate on a large mean key-body position error")
    max_body_error_m: float = doc_field(0.5, "largest allowed mean key-body error [m]")
    object_error: bool = doc_field(True, "terminate on a large mean object-point error")
    max_object_error_m: float = doc_field(0.5, "largest allowed mean object surface-point error [m]")
    interaction: bool = doc_field(True, "terminate when the d_t (interaction graph) deviation ratio is large")
    max_interaction_ratio: float = doc_field(2.0, "largest allowed weighted |d - d_ref| / weighted |d_ref|")
    interaction_floor_m: float = doc_field(0.1, "lower bound of the ratio's denominator [m]")
    contact_loss: bool = doc_field(True, "terminate when a reference hand contact is missing too long")
    max_contact_loss_steps: int = doc_field(10, "consecutive steps a reference hand contact may be missing")


@dataclass
class EnvConfig:
    """The HOI tracking environment (observations, actions, rewards, terminations, episodes)."""

    sim: SimConfig = doc_field(SimConfig, "the MuJoCo model")
    goal_offsets: list = doc_field([1, 16], "reference frames t+k observed as goals [control steps]")
    residual_actions: bool = doc_field(True, "PD target = reference pose (x) exp(action_scale * a); False: exp(action_scale * a)")
    action_scale: float = doc_field(0.15, "action to exp-map scale [rad per unit]")
    max_episode_steps: int = doc_field(300, "episode time-out [control steps]")
    num_threads: int = doc_field(0, "physics threads (0 = all cores)")
    contact_force_n: float = doc_field(0.1, "simulated hand contact when the hand-object net force exceeds this [N]")
    d_encoding_decay: float = doc_field(5.0, "d_t is observed as d/|d| exp(-decay |d|) [1/m]")
    max_abs_qvel: float = doc_field(200.0, "a world whose |qvel| exceeds this is unstable and is reset [rad/s, m/s]")
    obs_clip: float = doc_field(100.0, "observations are clipped to +- this")
    record_rollouts: bool = doc_field(True, "keep finished episodes for pop_finished_rollouts")
    max_pending_states: int = doc_field(200000, "cap on states held for pop_finished_rollouts (oldest dropped)")
    reward: RewardConfig = doc_field(RewardConfig, "reward coefficients")
    termination: TerminationConfig = doc_field(TerminationConfig, "termination rules")
