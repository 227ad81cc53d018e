"""Named simulation worlds: ``paper`` (the paper's reproduction, the project's original lenient settings) and
``realistic`` (what a real pick does to a grasp, every number sourced or measured).

A world is chosen by ``SimConfig.world`` (``world = "realistic"`` in the ``[sim]`` table of a run's TOML,
``--world`` on the command line) and decides the settings that make the simulation lenient or realistic:

========================  ===============================  ==================================================
setting                   ``paper``                        ``realistic``
========================  ===============================  ==================================================
contact friction          ``uniform``: every surface 1.0,  ``object``: the object's own friction decides every
                          MuJoCo's larger-of-two rule      contact of the object (contact priority)
object materials          500 kg/m³, μ 1.0                 the object's URDF or material table, else
                                                           1000 kg/m³ and μ 0.5 (Dex-Net 2.0)
depth seen by the         exact                            the D435-like sensor model of
labeller                                                   :mod:`grasprefine.sensing`
drop pose                 as loaded                        on the convex hull's most probable resting face
settling damping          none                             5 s⁻¹ (removed before any trial)
inertia floor             none                             radius of gyration ≥ 1 mm about every axis
after the hold            nothing                          transport 0.3 m at 0.25 m/s, 1.2 m/s² (URScript
                                                           ``movel``); shake: five tugs of the object's weight,
                                                           0.5 s each (GraspDataGen) (:mod:`~.carry`)
finger drive inertia      none (the fingers' 50 g)         0.2 kg per finger (removes the grip-force artefact)
friction stiffness        MuJoCo impratio 10               impratio 100 (cuts the in-hand creep below the
                                                           friction limit about tenfold)
objective of a command    ``paper``: N trials, all must    ``robust``: robust success over the uncertainty
that names none           succeed                          model's samples
========================  ===============================  ==================================================

A trial's ``lost_in`` names the phase that lost an object (``lift``, ``hold``, ``transport``, ``shake``).

``paper`` gives bit-identical results to the simulator before worlds existed (same settled state, same
trials, same ``SimConfig.digest``); it is ``SimConfig()``'s world for that continuity (see ``docs/simulator.md``).
The commands simulate in ``realistic`` unless told (:data:`COMMAND_WORLD`).
Adding a world means one entry in :data:`WORLDS`, stating the settings it changes from ``paper``'s.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from grasprefine.objects.materials import MaterialDefaults
from grasprefine.sensing import DepthSensorConfig
from grasprefine.sim.carry import ShakeConfig, TransportConfig

FRICTION_MODELS = ("uniform", "object")
"""``uniform``: object and table take ``PhysicsConfig.friction``, the pads ``GripperConfig.pad_friction``, and
MuJoCo combines two geoms by the larger value. ``object``: object geoms have a higher contact priority than
anything they touch, so every contact of the object uses the object's (sliding, torsional, rolling) friction."""

DROP_POSES = ("as_loaded", "most_stable")
"""``as_loaded``: the object keeps the orientation it was loaded in. ``most_stable``: it is turned onto the
resting face of its convex hull that is most probable under a quasi-static drop (trimesh's
``compute_stable_poses``, after Goldberg et al., "Part pose statistics", ICRA 1999)."""


@dataclass(frozen=True)
class World:
    """The settings a world decides; each defaults to ``paper``'s, the simulator's before worlds existed.

    Attributes:
        name: its key in :data:`WORLDS`.
        summary: one line for help texts and reports.
        friction_model: one of :data:`FRICTION_MODELS`.
        materials: mass and friction of objects whose own description does not say (the object loader's
            defaults, :class:`~grasprefine.objects.MaterialDefaults`).
        sensor: the depth-sensor model applied to the image handed to the labeller.
        drop_pose: one of :data:`DROP_POSES`.
        settle_damping: damping rate of the object's free motion while it settles, 1/s (the linear damping is
            this times the mass, the angular this times the mean principal moment); 0 disables. It is removed
            before the settled state is saved, so trials run undamped.
        min_gyration_radius: every principal moment of the object's inertia is raised to at least
            mass × this², metres; 0 disables.
        transport: after the hold, the held object is carried aside (None: no transport).
        shake: after the transport, the held object is shaken (None: no shake).
        finger_drive_inertia: inertia of each finger's drive reflected to the finger's slide, kilograms (MuJoCo
            joint ``armature``): the geared motor a real gripper's fingers hang on; 0: the fingers' mass alone.
        impratio: MuJoCo's ratio of the normal to the frictional rows' regularisation, unless
            ``PhysicsConfig.impratio`` sets it: the higher, the less a contact creeps below its friction limit.
        objective: the objective (a name of :data:`grasprefine.objectives.OBJECTIVES`) a command judges grasps
            by in this world when none is asked for; not part of the simulation's settings or digest.
    """

    name: str
    summary: str
    friction_model: str = "uniform"
    materials: MaterialDefaults = field(default_factory=MaterialDefaults.ideal)
    sensor: DepthSensorConfig = field(default_factory=DepthSensorConfig.ideal)
    drop_pose: str = "as_loaded"
    settle_damping: float = 0.0
    min_gyration_radius: float = 0.0
    transport: TransportConfig | None = None
    shake: ShakeConfig | None = None
    finger_drive_inertia: float = 0.0
    impratio: float = 10.0
    objective: str = "paper"

    def __post_init__(self) -> None:
        if self.friction_model not in FRICTION_MODELS:
            raise ValueError(f"friction_model must be one of {FRICTION_MODELS}, got {self.friction_model!r}")
        if self.drop_pose not in DROP_POSES:
            raise ValueError(f"drop_pose must be one of {DROP_POSES}, got {self.drop_pose!r}")
        if self.settle_damping < 0 or self.min_gyration_radius < 0 or self.finger_drive_inertia < 0:
            raise ValueError("settle_damping, min_gyration_radius and finger_drive_inertia must be non-negative")
        if not self.impratio > 0:
            raise ValueError(f"impratio must be positive, got {self.impratio}")


PAPER = World(
    name="paper",
    summary="the paper's reproduction as recorded: friction 1.0 everywhere, 500 kg/m³, exact depth, lift and hold",
)

REALISTIC = World(
    name="realistic",
    summary="sourced materials and depth sensor, the object's friction on every contact, transport and shake",
    friction_model="object",
    materials=MaterialDefaults.household(),
    sensor=DepthSensorConfig.realistic(),
    drop_pose="most_stable",
    # Velocity e-folds in 0.2 s, the shortest settling time. Measured on urdfs:0–39 and four thin rods and
    # plates dropped as loaded (so that they topple): mean settling time 0.55 s undamped, 0.42 s at 5 s⁻¹,
    # 0.45 s at 20 s⁻¹; longest 3.3, 1.2 and 1.8 s. Dropped on their most stable face they travel a median
    # 0.01 mm (at most 0.05 mm) from where they land, against 8.7 mm (at most 108 mm) dropped as loaded.
    settle_damping=5.0,
    # A solid 3.5 mm rod has a radius of gyration of 1 mm about its axis; thinner pieces (wire, needles,
    # URDF inertias rounded towards 0) are given at least this, so the rotation about a thin axis is no
    # faster than that of a 3.5 mm rod under the same contact torques.
    min_gyration_radius=0.001,
    # After the hold, a pick's two loads: a UR5 carrying the object 0.3 m aside at URScript's default linear
    # speed and acceleration, then GraspDataGen's shake test (five tugs of the object's weight).
    transport=TransportConfig(),
    shake=ShakeConfig(),
    # Measured (benchmarks/grip_force_timestep.py): with the fingers' 50–61 g alone, a squeeze above 20 N makes
    # the jaws chatter at the 2 ms step and drops objects a 1 ms step holds (RG2 at 40 N: 80 of 132 urdfs
    # candidates held against 119; 2F-85 at 235 N: 16 of 54 against 48). With 0.2 kg of drive inertia per finger
    # the 2 ms step holds what the 1 ms step does at every force (RG2 40 N: 120/132; 2F-85 20/100/235 N:
    # 49/51/52 of 54), at no cost in time. A geared finger drive reflects a rotor's inertia times the square of
    # its transmission ratio to the finger, easily kilograms; 0.2 kg is the least tried that removes the artefact.
    finger_drive_inertia=0.2,
    # Measured (benchmarks/friction_impratio.py, the 128 labeller candidates of urdfs 0–24, 3 trials each): at
    # impratio 10 a third of the trials (119/384) end lifted_rotated, objects pivoting in the hand under torques
    # far below their torsional limit (MuJoCo's elliptic cone sets the torsional row's regularisation to the
    # sliding rows' times (μ / γ)², in m⁻²); 30 leaves 37, 100, 300 and 1000 leave 9 and agree within one trial
    # of 384, at 170, 196 and 219 ms per trial against 170 at 10. 100 is the least tried at which the outcomes
    # stop changing.
    impratio=100.0,
    # Three perturbed trials of this world pass grasps that fail a third of the time over the uncertainty of a
    # real pick (docs/benchmarks.md, "Objectives"); robust success is what this world is for.
    objective="robust",
)

WORLDS: dict[str, World] = {world.name: world for world in (PAPER, REALISTIC)}
"""Every world, by the name ``SimConfig.world`` takes."""

DEFAULT_WORLD = "paper"
"""The world of ``SimConfig()``: ``paper``, so that results, stored runs and cache keys made before worlds
existed stay valid; choose ``realistic`` for physically sourced results."""

COMMAND_WORLD = "realistic"
"""The world every command that simulates uses unless told (``--world``, or ``[sim] world`` in a run's file):
the one whose judgement lands in the band real robots show; ``--world paper`` reproduces the paper."""
