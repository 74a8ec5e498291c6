"""Every file of the predictcpgait subject, located from the repository root
(docs/formulation.md, "Data files")."""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from .. import paths
from ..errors import DataError

__all__ = ["SubjectFiles", "CpChildData"]


@dataclass(frozen=True)
class SubjectFiles:
    """Paths of the predictcpgait layout (``root`` holds ``OpenSimModel/`` and ``PredictiveSimulations/``).

    Build with :meth:`locate` (resolves ``$PREDGAIT_DATA`` / ``../shared/data`` / a plain clone) or
    directly from a root folder. Nothing is read until a loader is called; :meth:`check` lists
    every missing file at once.
    """

    root: Path
    subject: str = "subject1"

    @classmethod
    def locate(cls, root: str | os.PathLike | None = None, subject: str = "subject1") -> "SubjectFiles":
        return cls(paths.predictcpgait_root(root), subject)

    def __post_init__(self):
        object.__setattr__(self, "root", Path(self.root))

    # -- folders ---------------------------------------------------------------------------
    @property
    def subject_dir(self) -> Path:
        return self.root / "OpenSimModel" / self.subject

    @property
    def spasticity_dir(self) -> Path:
        return self.subject_dir / "Spasticity" / "SpasticGainEstimation" / "forceModel"

    @property
    def experimental_dir(self) -> Path:
        return self.root / "PredictiveSimulations" / "ExperimentalData"

    # -- files -----------------------------------------------------------------------------
    @property
    def model(self) -> Path:
        """OpenSim 3.x model (``subject1_MRI.osim``)."""
        return self.subject_dir / f"{self.subject}_MRI.osim"

    def mt_parameters(self, variant: str = "personalized") -> Path:
        """``MTParameters_{generic,personalized}.mat`` (5×86)."""
        if variant not in ("generic", "personalized"):
            raise ValueError(f"variant must be 'generic' or 'personalized', not {variant!r}")
        return self.subject_dir / "ParameterEstimation" / f"MTParameters_{variant}.mat"

    @property
    def reference_tracking(self) -> Path:
        return self.subject_dir / "ReferenceTracking" / "ReferenceTracking.mat"

    @property
    def cp_ik(self) -> Path:
        """Mean CP gait cycle, deg/m (``KS_Gait_average_r.mot``)."""
        return self.subject_dir / "IK" / "Gait" / "KS_Gait_average_r.mot"

    @property
    def emg(self) -> Path:
        return self.subject_dir / "EMG" / "Gait" / "EMG_filt.mat"

    @property
    def synergies(self) -> Path:
        return self.subject_dir / "Synergies" / "Synergies.mat"

    @property
    def spasticity_knee(self) -> Path:
        """GPOPS-II output for the hamstrings (note the two spaces in the name)."""
        return self.spasticity_dir / "output_knee_forceModel_6  7  8.mat"

    @property
    def spasticity_ankle(self) -> Path:
        """GPOPS-II output for the gastrocnemii (two spaces in the name)."""
        return self.spasticity_dir / "output_ankle_forceModel_19  20  21.mat"

    def experimental(self, side: str = "r") -> Path:
        """``ExperimentalData_{r,l}.mat``."""
        if side not in ("r", "l"):
            raise ValueError(f"side must be 'r' or 'l', not {side!r}")
        return self.experimental_dir / f"ExperimentalData_{side}.mat"

    def muscle_info(self, side: str) -> Path:
        """Polynomial coefficients of one leg (docs/formulation.md, "Muscle–tendon geometry")."""
        return self.subject_dir / "Polynomials" / f"MuscleInfo_{self.subject}_{side}.mat"

    def muscle_spanning(self, side: str) -> Path:
        """43×6 muscle/DOF crossing matrix of one leg."""
        return self.subject_dir / "Polynomials" / f"muscle_spanning_joint_INFO_{self.subject}_{side}.mat"

    @property
    def dummy_motion(self) -> Path:
        return self.subject_dir / "Polynomials" / "dummy_motion.mot"

    @property
    def dummy_qdot(self) -> Path:
        return self.subject_dir / "Polynomials" / "dummy_qdot.mat"

    @property
    def setup_ma(self) -> Path:
        return self.subject_dir / "Polynomials" / "SetupMA.xml"

    def muscle_model(self, which: str) -> Path:
        """``MuscleModel/{Fa,Fp,Fv}param.mat`` (``which`` in ``"Fa"``, ``"Fp"``, ``"Fv"``)."""
        return self.root / "MuscleModel" / f"{which}param.mat"

    def all_files(self) -> dict[str, Path]:
        """Name → path of every file the package reads."""
        out = {
            "model": self.model,
            "mt_generic": self.mt_parameters("generic"),
            "mt_personalized": self.mt_parameters("personalized"),
            "reference_tracking": self.reference_tracking,
            "cp_ik": self.cp_ik,
            "emg": self.emg,
            "synergies": self.synergies,
            "spasticity_knee": self.spasticity_knee,
            "spasticity_ankle": self.spasticity_ankle,
            "dummy_motion": self.dummy_motion,
            "dummy_qdot": self.dummy_qdot,
            "setup_ma": self.setup_ma,
        }
        for s in ("l", "r"):
            out[f"experimental_{s}"] = self.experimental(s)
            out[f"muscle_info_{s}"] = self.muscle_info(s)
            out[f"muscle_spanning_{s}"] = self.muscle_spanning(s)
        for w in ("Fa", "Fp", "Fv"):
            out[f"muscle_model_{w}"] = self.muscle_model(w)
        return out

    def missing(self) -> list[tuple[str, Path]]:
        return [(k, p) for k, p in self.all_files().items() if not p.is_file()]

    def check(self) -> "SubjectFiles":
        """Return self if every file exists, else raise one DataError naming each missing file."""
        miss = self.missing()
        if miss:
            lines = "; ".join(f"{k}: {p}" for k, p in miss)
            raise DataError(self.root, f"{len(miss)} missing file(s): {lines}",
                            field=",".join(k for k, _ in miss))
        return self


#: Alias used in the project brief.
CpChildData = SubjectFiles
