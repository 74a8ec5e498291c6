"""predgait.data: gait-data readers and writers with explicit units.

Modules:
    motion        OpenSim .mot/.sto → :class:`Motion` (time s; ``in_degrees`` flag), atomic writer
    grf           GRF .mot (ground_force_<side>_v*/p*, ground_torque_<side>_*) + ExternalLoads .xml
    predictcpgait readers of the predictcpgait layout (MT parameters, experimental data, TD
                  reference, CP IK, bounds inputs); re-exports the neuro readers
    neuro         EMG envelopes, synergies, spasticity gains
    gait_trials   gait cycles of one leg (angles, torques, EMG) for the muscle-parameter estimation
    subject       :class:`SubjectFiles` (every path of the subject layout, ``.check()``)
    processing    filtfilt low-pass, resampling, spline derivatives, joint bounds (docs/formulation.md,
                  "Bounds"), heel strike
    names         DOF / muscle name lists, body weight, unit tags
"""
from .motion import Motion, read_motion, write_motion  # noqa: F401
from .subject import CpChildData, SubjectFiles  # noqa: F401
