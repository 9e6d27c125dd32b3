"""Simulation and tracking-environment settings (defaults: InterMimic's, see reference.md section 2)."""

from __future__ import annotations

from dataclasses import dataclass

from repho_ros.config import doc_field

PRESETS = ("full", "body")

#: PD gains per joint group, [kp (N m / rad), kd (N m s / rad)].
DEFAULT_PD_GAINS = {
    "leg": [800.0, 80.0],
    "toe": [500.0, 50.0],
    "torso": [1000.0, 100.0],
    "neck": [500.0, 50.0],
    "arm": [500.0, 50.0],
    "wrist": [300.0, 30.0],
    "finger": [100.0, 10.0],
}

#: Masses [kg] of the BEHAVE / InterCap objects at template scale 1: estimates for the real, mostly hollow
#: objects (a cardboard box, a hard-shell case), not measured values. Density x the solid template volume
#: would make the suitcase 12 kg and the yoga ball 27 kg, more than the humanoid's PD-driven hands can hold.
DEFAULT_OBJECT_MASSES_KG = {
    "backpack": 2.0,
    "basketball": 0.6,
    "boxlarge": 2.0,
    "boxlong": 1.5,
    "boxmedium": 1.5,
    "boxsmall": 1.0,
    "boxtiny": 0.5,
    "chair": 5.0,
    "chairblack": 7.0,
    "chairwood": 5.0,
    "cup": 0.3,
    "fantabottle": 0.55,
    "keyboard": 0.8,
    "monitor": 4.0,
    "plasticcontainer": 1.5,
    "racket": 0.3,
    "skateboard": 2.5,
    "soccerball": 0.45,
    "stool": 3.0,
    "suitcase": 4.0,
    "tablesmall": 5.0,
    "tablesquare": 10.0,
    "toolbox": 3.0,
    "trashbin": 1.5,
    "umbrella": 0.5,
    "yogaball": 1.2,
    "yogamat": 1.5,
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
    object_density_kg_m3: float = doc_field(
        200.0, "density of an object not in object_masses_kg [kg/m^3] (over the solid mesh volume)"
    )
    object_masses_kg: dict = doc_field(
        DEFAULT_OBJECT_MASSES_KG,
        "mass per object name at template scale 1 [kg], times scale^2 (a shell); objects not listed use the density",
    )
    object_mass_kg: float = doc_field(0.0, "object mass [kg] whatever its name (0 = object_masses_kg or the density)")
    object_friction: float = doc_field(0.6, "object friction (used for human-object contacts)")
    object_condim: int = doc_field(
        3,
        "MuJoCo contact dimensionality of human-object contacts: 3 = sliding friction only; 4 adds "
        "torsional friction, which resists the object pivoting about the axis through two opposing "
        "point contacts (two hands squeezing a box), so a held object does not swing in the grip",
    )
    object_torsional_friction_m: float = doc_field(
        0.005, "torsional friction of human-object contacts (with object_condim >= 4): a contact patch radius [m]"
    )
    ground_friction: float = doc_field(0.9, "floor friction (used for everything touching the floor)")
    max_convex_hulls: int = doc_field(64, "most convex parts of a concave object's decomposition")
    decomposition_threshold: float = doc_field(0.05, "CoACD concavity threshold")
    cache_dir: str = doc_field("", "decomposition cache dir ('' = $REPHO_CACHE_DIR or ~/.cache/repho_ros)")
    num_object_points: int = doc_field(1024, "object surface points for d_t / object errors")
    object_points_seed: int = doc_field(0, "seed of the object surface sampling")
    ref_contact_m: float = doc_field(
        0.03, "reference hand contact when a hand joint is this close to the object surface [m]"
    )
    carry_contact_m: float = doc_field(
        0.15,
        "while the reference object is off the floor (carried), a hand this close "
        "to it is a reference contact too: something must hold it [m] (0 = off)",
    )
    object_above_floor: bool = doc_field(
        True,
        "lift reference object poses that sink into the floor (z = 0) until "
        "their lowest surface point is on it (noisy reconstructions often sink)",
    )
    settle_resting_object: bool = doc_field(
        True,
        "turn a reference object resting on the floor into its nearest "
        "stable resting pose, on the floor (a tilted resting box would topple)",
    )
    settle_blend_s: float = doc_field(
        0.33,
        "the settling correction fades out over this long before and after a "
        "resting spell (no jump at a pick-up or put-down) [s]",
    )
    hold_untouched_object_m: float = doc_field(
        0.1,
        "a resting reference object that no hand is this near keeps "
        "one pose (nothing moves it; reconstructions make it wander) [m] "
        "(0 = off)",
    )
    hold_max_travel_m: float = doc_field(
        0.15,
        "a resting spell whose start and end poses are closer than this "
        "keeps one object pose throughout (the object was not pushed along) [m]",
    )
    untouched_clearance_m: float = doc_field(
        0.06,
        "such a held resting object is slid horizontally to stay this far from the legs and torso (at most 10 cm) [m]",
    )
    carry_seat_min_height_m: float = doc_field(
        0.0,
        "a reference object whose lowest point is above this with both hands within carry_seat_reach_m "
        "is carried, and is moved onto the hands; it rests where it is picked up and put down "
        "(sim/rigid_hold.py: a reconstruction's object leaves the hands by its own depth error) [m] (0 = off)",
    )
    carry_hold_rotation: bool = doc_field(
        True,
        "a carried object keeps one rotation in the hands' frame, the one it lay in before they picked it "
        "up (a reconstruction turns a held box by tens of degrees)",
    )
    carry_hold_height: bool = doc_field(
        True,
        "a carried object keeps its height below the hands, from where it rested on the floor before the "
        "pick-up to where it rests after the put-down (linear in between)",
    )
    carry_hold_depth: bool = doc_field(
        False,
        "a carried object keeps its distance in front of the hands (along their horizontal forward axis), "
        "from where it rested before the pick-up to where it rests after the put-down (linear in between; a "
        "reconstruction slides a held box 10-20 cm along the palms; off: on lift_box 7 it took training seed 0 "
        "from SR-F 1.00 to 0.50, docs/RESULTS.md, 'Carried objects in the hands')",
    )
    carry_rest_in_place: bool = doc_field(
        False,
        "a carried object rests, before the carry, in the pose the hands pick it up in and, after it, in the "
        "pose they put it down in (a reconstruction slides a resting box by tens of centimetres; off: the "
        "carry's move fades out over carry_fade_s; docs/RESULTS.md, 'Carried objects in the hands')",
    )
    carry_min_lift_s: float = doc_field(
        1.0, "a carry lifts the object above carry_seat_min_height_m for at least this long [s]"
    )
    carry_gap_s: float = doc_field(
        1.0,
        "a gap of at most this long between two carries, in which the object does not rest, is carried too "
        "(a reconstruction's object leaves the hands for a moment while it stays in the air) [s]",
    )
    carry_fade_s: float = doc_field(
        1.0, "the horizontal move of a carried object fades out over this long before and after the carry [s]"
    )
    carry_seat_reach_m: float = doc_field(0.35, "both hands this close to the object surface can carry it [m]")
    carry_seat_max_shift_m: float = doc_field(0.4, "largest move of a carried object onto the hands [m]")
    carry_seat_smooth_s: float = doc_field(
        0.2,
        "std of the Gaussian smoothing over time of a carried object's position and of the hands' height it "
        "follows [s] (the reconstruction's per-frame jitter otherwise shakes the held reference object)",
    )
    resting_clearance_m: float = doc_field(0.05, "the reference object rests when its lowest point is below this [m]")
    unsupported_object_max_m: float = doc_field(
        0.15,
        "a reference object that no hand is near (hold_untouched_object_m) rests too while its lowest point "
        "is below this: nothing holds it up (a reconstruction lifts a resting object by centimetres); "
        "higher objects are left alone (a worn backpack) [m] (0 = off)",
    )
    ground_ends_tolerance_m: float = doc_field(
        0.01,
        "at the first and last valid frames (where the policies start) feet whose lowest point is "
        "farther than this from the floor are moved onto it (0 = always) [m]",
    )
    ground_ends_window_m: float = doc_field(
        0.08,
        "...unless farther than this (a jump, a seat): such an end is left alone (0 = no grounding) [m]",
    )
    ground_ends_blend_s: float = doc_field(0.5, "that vertical shift fades out over this long into the clip [s]")
    carry_clearance_m: float = doc_field(
        0.03, "the reference object is off the floor when its lowest surface point is this high [m]"
    )
    grasp_snap: bool = doc_field(
        True,
        "move the reference's holding hands onto the object, grasp_squeeze_m inside "
        "it (sim/grasp.py): a hand that only touches a free object cannot hold it up",
    )
    grasp_touch_depth_m: float = doc_field(
        0.004, "depth of a holding hand's deepest geom in the object after the snap [m]"
    )
    grasp_squeeze_m: float = doc_field(
        0.05,
        "PD targets of the arms of a two-handed hold move each wrist this far toward "
        "the other one (the grip) [m] (0 = off)",
    )
    grasp_centre_two_hands: bool = doc_field(
        False,
        "in a two-handed hold the snap also slides each palm along the object's surface to where the line "
        "between the wrists, moved through the object's centre at the wrists' height, leaves the object, so "
        "the palms squeeze opposite faces instead of an edge or the top (sim/grasp.py)",
    )
    grasp_lead_s: float = doc_field(0.2, "a hand also holds this long before a holding spell starts [s]")
    grasp_smooth_frames: int = doc_field(5, "moving-average width of the grasp arm offsets over time [frames]")
    grasp_max_reach_m: float = doc_field(0.2, "a holding hand farther than this from the object is not moved [m]")
    solver_iterations: int = doc_field(20, "MuJoCo constraint solver iterations")
    integrator: str = doc_field("implicitfast", "MuJoCo integrator")
    contact_cone: str = doc_field("pyramidal", "MuJoCo friction cone: pyramidal | elliptic")
    impratio: float = doc_field(
        1.0, "MuJoCo friction-to-normal impedance ratio (> 1 makes friction stiffer, with elliptic cones)"
    )
    noslip_iterations: int = doc_field(0, "MuJoCo noslip solver iterations (0 = off; > 0 removes friction creep)")

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return int(round(self.physics_hz / self.control_hz))

    def object_mass_for(self, name: str, scale: float) -> float:
        """The configured mass [kg] of object ``name`` at ``scale``; 0 = use the density."""
        if self.object_mass_kg > 0:
            return float(self.object_mass_kg)
        return float(self.object_masses_kg.get(name, 0.0)) * float(scale) ** 2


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
    contact_dist: float = doc_field(
        5.0, "hand-object distance beyond the reference's, for reference-contact hands [1/m]"
    )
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
    object_kept: bool = doc_field(
        True,
        "terminate when, while the input reference holds the object up, the simulated object touches the floor "
        "or leaves the reference's by more than the follow tolerance (sim/termination.py); false = the paper's "
        "(InterMimic's) five rules alone, for comparison with its tables",
    )
    lift_clearance_m: float = doc_field(
        0.1, "the reference holds the object up while its lowest point is higher than this above the floor [m]"
    )
    lift_margin_s: float = doc_field(
        0.2, "object_kept leaves out this much of each end of a held-up spell (the pick-up and put-down) [s]"
    )
    object_follow_m: float = doc_field(
        0.25,
        "a held-up object's centre may be this far from the reference's, plus 3 robust standard deviations of "
        "the reference object's jitter [m]",
    )


@dataclass
class EnvConfig:
    """The HOI tracking environment (observations, actions, rewards, terminations, episodes)."""

    sim: SimConfig = doc_field(SimConfig, "the MuJoCo model")
    goal_offsets: list = doc_field([1, 16], "reference frames t+k observed as goals [control steps]")
    raw_goal_features: bool = doc_field(
        True,
        "observe each goal's raw reference pose and object pose (9 J + 9 per goal) besides its differences; "
        "they are redundant with the differences plus the physical state, so False shrinks the networks' "
        "first layers (observations.py)",
    )
    rigid_fingertip_features: str = doc_field(
        "all",
        "what the observation keeps of the fingertips that the body preset welds to the hands: all | distances "
        "(their d_t only; positions, rotations and velocities follow from the wrist's) | none (the full preset "
        "actuates the fingers and always observes them)",
    )
    residual_actions: bool = doc_field(
        True, "PD target = reference pose (x) exp(action_scale * a); False: exp(action_scale * a)"
    )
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
