"""Optional real SMPL-H model files (licensed, never shipped): finding and loading them with smplx.

``pip install smplx`` and point ``model_dir`` at the folder holding ``smplh/SMPLH_{MALE,FEMALE,NEUTRAL}``
``.pkl``/``.npz`` files. VisTracker's convention is ``SMPLH(use_pca=False, flat_hand_mean=True)``.
Without model files everything uses the built-in mean-shape :class:`~repho_ros.body.skeleton.Skeleton`.
"""

from __future__ import annotations

from pathlib import Path

from repho_ros.errors import InputError

GENDERS = ("male", "female", "neutral")


def find_model_file(model_dir: str | Path, gender: str) -> Path:
    """The SMPL-H file for ``gender`` under ``model_dir`` (``model_dir`` or ``model_dir/smplh``)."""
    if gender not in GENDERS:
        raise InputError(model_dir, f"unknown gender {gender!r}; expected one of {GENDERS}", "gender")
    root = Path(model_dir)
    if not root.is_dir():
        raise InputError(root, "SMPL-H model directory not found (it must hold smplh/SMPLH_<GENDER>.pkl or .npz)")
    for base in (root / "smplh", root):
        for ext in (".pkl", ".npz"):
            path = base / f"SMPLH_{gender.upper()}{ext}"
            if path.is_file():
                return path
    raise InputError(root, f"no SMPLH_{gender.upper()}.pkl or .npz in {root} or {root / 'smplh'}")


def load_smplh(model_dir: str | Path, gender: str = "neutral"):
    """An ``smplx.SMPLH`` model in VisTracker's convention (raises :class:`InputError` on a bad path)."""
    path = find_model_file(model_dir, gender)
    try:
        import smplx
    except ImportError:
        raise InputError(
            path, "reading SMPL-H model files needs the optional package smplx (pip install smplx)"
        ) from None
    return smplx.SMPLH(model_path=str(path), gender=gender, use_pca=False, flat_hand_mean=True, ext=path.suffix[1:])
